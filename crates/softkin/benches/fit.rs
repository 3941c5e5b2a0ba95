//! Benchmarks of the fits: one Hermite fit of 3 paths × 50 points, and a 10 000-sample batch.
//!
//! `cargo bench -p softkin --bench fit`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use softkin::{
    fit_sample, integrate_profile, surface_paths_along, FitOptions, Model, Objective, Sample,
};
use std::hint::black_box;

/// A bent, twisted shape no model represents exactly: curvature falling from κ0 at the base to
/// 0.2 κ0 at the tip in a bending plane that turns by `twist` rad along the length (like an
/// actuator sagging across its bending plane under gravity).
fn shape(kappa0: f64, phi: f64, twist: f64, points: usize) -> Sample {
    let (pts, tans) = integrate_profile(0.1, points, |s| {
        (kappa0 * (1.0 - 8.0 * s), phi + twist * s / 0.1)
    });
    Sample::from_paths("bench", surface_paths_along(&pts, &tans, 0.0175, 3))
}

/// Curvature rising from 4 /m at the base to 12 /m at the tip in a fixed plane.
fn shape_rising(points: usize) -> Sample {
    let (pts, tans) = integrate_profile(0.1, points, |s| (4.0 + 80.0 * s, 0.5));
    Sample::from_paths("rising", surface_paths_along(&pts, &tans, 0.0175, 3))
}

fn bench(c: &mut Criterion) {
    let options = FitOptions::default();
    let one = shape(15.0, 0.5, 0.6, 50);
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

    let batch: Vec<Sample> = (0..10_000)
        .map(|i| {
            let f = i as f64 / 10_000.0;
            shape(2.0 + 20.0 * f, 6.0 * f, 1.5 * (f - 0.5), 50)
        })
        .collect();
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
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(4)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
