//! Benchmarks of the fits: one Hermite fit of 3 paths × 50 points, and a 10 000-sample batch.
//!
//! `cargo bench -p softkin --bench fit`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use softkin::{fit_dataset, fit_sample, Dataset, FitOptions, LoadedDataset, Model, Objective};
use std::hint::black_box;

mod shapes;
use shapes::{one, shape_rising};

fn bench(c: &mut Criterion) {
    let options = FitOptions::default();
    let one = one();
    let mut group = c.benchmark_group("fit one sample (3 paths × 50 points)");
    for model in [Model::Pcc, Model::Epcc, Model::Hermite] {
        group.bench_with_input(BenchmarkId::from_parameter(model), &model, |b, &m| {
            b.iter(|| fit_sample(black_box(&one), m, &options).unwrap())
        });
    }
    let least_squares = FitOptions {
        objective: Objective::LeastSquares,
        ..options
    };
    // A shape whose best straight ends are interior (curvature rising toward the tip): the
    // EPCC search refines a kinked minimum there rather than stopping at s = 0.
    let rising = shape_rising(50);
    group.bench_function("epcc, interior minimum", |b| {
        b.iter(|| fit_sample(black_box(&rising), Model::Epcc, &options).unwrap())
    });
    group.bench_function("hermite, least squares", |b| {
        b.iter(|| fit_sample(black_box(&one), Model::Hermite, &least_squares).unwrap())
    });
    group.finish();

    let batch = shapes::batch();
    let mut group = c.benchmark_group("hermite batch");
    group.sample_size(10);
    group.throughput(Throughput::Elements(batch.len() as u64));
    group.bench_function("10000 samples, one thread", |b| {
        b.iter(|| {
            batch
                .iter()
                .map(|s| {
                    fit_sample(s, Model::Hermite, &options)
                        .unwrap()
                        .mean_deviation
                })
                .sum::<f64>()
        })
    });
    // What `softkin fit` does with a dataset: `fit_dataset` on all cores (rayon).
    let loaded = LoadedDataset {
        dataset: Dataset {
            source: serde_json::json!({}).into(),
            samples: batch,
            failed: Vec::new(),
        },
        rejected: Vec::new(),
    };
    group.bench_function("10000 samples, all cores (fit_dataset)", |b| {
        b.iter(|| {
            fit_dataset(
                &loaded,
                Model::Hermite,
                &options,
                serde_json::json!({}),
                &|| {},
            )
            .samples
            .len()
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(4)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
