//! Benchmarks of the learning stage: training a 3→64→64→8 network on 2 000 samples, and one
//! forward pass through the non-allocating predictor.
//!
//! `cargo bench -p softkin-learn --bench learn`

use criterion::{criterion_group, criterion_main, Criterion};
use softkin::Model;
use softkin_learn::{fit, Optimizer, TrainParams, TrainedModel, TrainingSet};
use std::hint::black_box;
use std::time::Duration;

/// 2 000 samples of a smooth synthetic 3 → 8 map shaped like a hermite target (pressures in Pa
/// → tip, tangent, log scales), so the benchmark needs no simulator or fits.
fn data() -> TrainingSet {
    let n = 2000;
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    let mut state = 1u64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..n {
        let p = [1e5 * uniform(), 1e5 * uniform(), 1e5 * uniform()];
        let (a, b, c) = (p[0] / 1e5, p[1] / 1e5, p[2] / 1e5);
        let bx = a - 0.5 * (b + c);
        let by = 0.866 * (b - c);
        let t = [0.3 * bx, 0.3 * by, 1.0 - 0.05 * (bx * bx + by * by)];
        x.push(p.to_vec());
        y.push(vec![
            0.05 * bx,
            0.05 * by,
            0.12 - 0.01 * (bx * bx + by * by),
            t[0],
            t[1],
            t[2],
            (0.12 + 0.01 * a).ln(),
            (0.12 + 0.01 * b * c).ln(),
        ]);
    }
    TrainingSet::new(&x, &y).unwrap()
}

/// The training benchmark's settings: 50 epochs of Adam, batch 64, default learning rate and a
/// 15 % validation split (1 700 training rows, 27 batches per epoch: 1 350 Adam steps).
fn bench_params() -> TrainParams {
    TrainParams {
        hidden: vec![64, 64],
        optimizer: Optimizer::Adam,
        epochs: 50,
        batch_size: 64,
        patience: 1000,
        seed: 1,
        ..TrainParams::default()
    }
}

fn training(c: &mut Criterion) {
    // `SOFTKIN_BENCH_SKIP_TRAIN=1` runs the inference benchmarks only.
    if std::env::var_os("SOFTKIN_BENCH_SKIP_TRAIN").is_some() {
        return;
    }
    let set = data();
    let params = bench_params();
    let mut g = c.benchmark_group("train");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("3-64-64-8/2000-samples/50-epochs-batch-64", |b| {
        b.iter(|| fit(black_box(&set), &params).unwrap())
    });
    // The default optimiser: 200 full-batch L-BFGS iterations over the same 1 700 rows.
    let lbfgs = TrainParams {
        optimizer: Optimizer::Lbfgs,
        epochs: 200,
        ..params.clone()
    };
    g.bench_function("3-64-64-8/2000-samples/200-lbfgs-iterations", |b| {
        b.iter(|| fit(black_box(&set), &lbfgs).unwrap())
    });
    g.finish();
}

fn inference(c: &mut Criterion) {
    let set = data();
    let raw = fit(
        &set,
        &TrainParams {
            epochs: 2,
            ..bench_params()
        },
    )
    .unwrap();
    let mut meta = raw.metadata().clone();
    meta.representation = Some(Model::Hermite);
    let model = TrainedModel::from_parts(meta, raw.layers().to_vec()).unwrap();
    let mut p = model.predictor();
    let inputs = [4.0e4, 1.0e4, 2.5e4];
    let mut g = c.benchmark_group("predict");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.bench_function("3-64-64-8/raw", |b| {
        b.iter(|| p.predict_raw(black_box(&inputs)).unwrap()[0])
    });
    g.bench_function("3-64-64-8/hermite-configuration", |b| {
        b.iter(|| p.predict(black_box(&inputs)).unwrap())
    });
    // The same shape without transcendental functions: the cost of the linear algebra.
    let relu = fit(
        &set,
        &TrainParams {
            epochs: 2,
            activation: softkin_learn::Activation::Relu,
            ..bench_params()
        },
    )
    .unwrap();
    let mut q = relu.predictor();
    g.bench_function("3-64-64-8/relu-raw", |b| {
        b.iter(|| q.predict_raw(black_box(&inputs)).unwrap()[0])
    });
    g.finish();
    // A pcc model has 3 outputs: train a 3-output network of the same hidden shape.
    let y3: Vec<Vec<f64>> = (0..set.len())
        .map(|i| set.target(i)[..3].to_vec())
        .collect();
    let x: Vec<Vec<f64>> = (0..set.len()).map(|i| set.input(i).to_vec()).collect();
    let raw = fit(
        &TrainingSet::new(&x, &y3).unwrap(),
        &TrainParams {
            epochs: 1,
            ..bench_params()
        },
    )
    .unwrap();
    let mut meta = raw.metadata().clone();
    meta.representation = Some(Model::Pcc);
    let mut p = TrainedModel::from_parts(meta, raw.layers().to_vec())
        .unwrap()
        .predictor();
    let mut g = c.benchmark_group("predict");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    g.bench_function("3-64-64-3/pcc-configuration", |b| {
        b.iter(|| p.predict(black_box(&inputs)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, training, inference);
criterion_main!(benches);
