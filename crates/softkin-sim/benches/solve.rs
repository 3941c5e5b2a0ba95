//! Solve time of the built-in simulator: the default (soft, calibrated) actuator, the other soft
//! candidates, the built-in robot arm (thick-walled segments).
//!
//! `cargo bench -p softkin-sim` (figures in BENCHMARKS.md). Short measurement windows: the
//! build machine has 2 shared cores.

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use softkin_sim::{
    default_design, latin_hypercube, solve, LoadCase, ShootingJacobian, Simulator, SolveOptions,
};
use std::hint::black_box;
use std::time::Duration;

const MBAR: f64 = 100.0;

fn cases() -> Vec<(&'static str, LoadCase)> {
    vec![
        (
            "230mbar-ch0",
            LoadCase::pressures(vec![230.0 * MBAR, 0.0, 0.0]),
        ),
        (
            "232mbar-ch0-ch1-gravity",
            LoadCase::pressures(vec![232.0 * MBAR, 232.0 * MBAR, 0.0])
                .with_gravity([0.0, -9.81, 0.0]),
        ),
    ]
}

/// The paper's two cases on `sim` (short windows), as `simulator/<case>`.
fn paper_cases(g: &mut BenchmarkGroup<'_, WallTime>, sim: &Simulator) {
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    for (name, case) in cases() {
        let sol = sim.solve(&case).expect("converges");
        assert!(sol.residual <= 1e-8);
        g.bench_function(format!("simulator/{name}"), |b| {
            b.iter(|| sim.solve(black_box(&case)))
        });
    }
}

fn single(c: &mut Criterion) {
    let design = default_design();
    let opts = SolveOptions::default();
    let sim = Simulator::new(&design, &opts).expect("default design");
    let mut g = c.benchmark_group("solve");
    paper_cases(&mut g, &sim);
    // The same solves with a forward-difference Jacobian, for comparison.
    let fd = Simulator::new(
        &design,
        &SolveOptions {
            jacobian: ShootingJacobian::ForwardDifference,
            ..opts.clone()
        },
    )
    .expect("default design");
    for (name, case) in cases() {
        g.bench_function(format!("forward-difference-jacobian/{name}"), |b| {
            b.iter(|| fd.solve(black_box(&case)))
        });
    }
    let (name, case) = &cases()[1];
    g.bench_function(format!("with-setup/{name}"), |b| {
        b.iter(|| solve(black_box(&design), black_box(case), &opts))
    });
    for steps in [50, 200] {
        let sim = Simulator::new(
            &design,
            &SolveOptions {
                steps,
                ..opts.clone()
            },
        )
        .expect("default");
        g.bench_function(format!("steps-{steps}/{name}"), |b| {
            b.iter(|| sim.solve(black_box(case)))
        });
    }
    g.finish();
}

/// Solves every case in turn; the worst residual (so nothing is optimised away).
fn solve_all(sim: &Simulator, cases: &[LoadCase]) -> f64 {
    let mut worst: f64 = 0.0;
    for case in cases {
        let sol = sim.solve(black_box(case)).expect("converges");
        worst = worst.max(sol.residual);
    }
    worst
}

/// The built-in (calibrated, soft) design over its whole working range ([0, `[range]
/// max_pressure`]³, 220 mbar) with gravity −y: 1000 cases solved cold one after the other, and
/// as `softkin simulate` solves a sweep (warm starts from neighbours, one thread). Issue 10's
/// target: ≤ 1 ms per solve.
fn sweep(c: &mut Criterion) {
    let design = default_design();
    let max = design
        .range
        .expect("the built-in design records its range")
        .max_pressure;
    let sim = Simulator::new(&design, &SolveOptions::default()).expect("default design");
    let pressures = latin_hypercube(1000, &[(0.0, max); 3], 1);
    let cases: Vec<LoadCase> = pressures
        .into_iter()
        .map(|p| LoadCase::pressures(p).with_gravity([0.0, -9.81, 0.0]))
        .collect();
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("1000-lhs-gravity/sequential", |b| {
        b.iter(|| solve_all(&sim, &cases))
    });
    g.bench_function("1000-lhs-gravity/sweep", |b| {
        b.iter(|| sweep_all(&sim, &cases))
    });
    g.finish();
}

/// The soft candidate design (designs/soft-bores.toml): the paper's two cases and a sweep over
/// its working range (to 290 mbar per chamber), with gravity.
fn soft(c: &mut Criterion) {
    let design =
        softkin_sim::Design::from_toml_str(include_str!("../../../designs/soft-bores.toml"))
            .expect("soft design");
    let sim = Simulator::new(&design, &SolveOptions::default()).expect("soft design");
    let mut g = c.benchmark_group("soft");
    paper_cases(&mut g, &sim);
    let cases: Vec<LoadCase> = latin_hypercube(200, &[(0.0, 290.0 * MBAR); 3], 1)
        .into_iter()
        .map(|p| LoadCase::pressures(p).with_gravity([0.0, -9.81, 0.0]))
        .collect();
    g.sample_size(10).measurement_time(Duration::from_secs(6));
    g.bench_function("200-lhs-290mbar-gravity/sequential", |b| {
        b.iter(|| solve_all(&sim, &cases))
    });
    g.bench_function("200-lhs-290mbar-gravity/sweep", |b| {
        b.iter(|| sweep_all(&sim, &cases))
    });
    g.finish();
}

/// The slender soft candidate (designs/soft-slender.toml), which hangs far from the straight
/// rod under gravity: the paper's cases and 50 cases over [0, 250 mbar]³ with gravity (each
/// needs the load continuation).
fn slender(c: &mut Criterion) {
    let design =
        softkin_sim::Design::from_toml_str(include_str!("../../../designs/soft-slender.toml"))
            .expect("slender design");
    let sim = Simulator::new(&design, &SolveOptions::default()).expect("slender design");
    let mut g = c.benchmark_group("slender");
    paper_cases(&mut g, &sim);
    let cases: Vec<LoadCase> = latin_hypercube(50, &[(0.0, 250.0 * MBAR); 3], 1)
        .into_iter()
        .map(|p| LoadCase::pressures(p).with_gravity([0.0, -9.81, 0.0]))
        .collect();
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("50-lhs-250mbar-gravity/sequential", |b| {
        b.iter(|| solve_all(&sim, &cases))
    });
    // The same range as `softkin simulate` solves it (`Simulator::solve_sweep`: warm starts
    // from neighbours), on one thread: the time per solve is the figure over 400.
    let cases: Vec<LoadCase> = latin_hypercube(400, &[(0.0, 250.0 * MBAR); 3], 1)
        .into_iter()
        .map(|p| LoadCase::pressures(p).with_gravity([0.0, -9.81, 0.0]))
        .collect();
    g.bench_function("400-lhs-250mbar-gravity/sweep", |b| {
        b.iter(|| sweep_all(&sim, &cases))
    });
    g.finish();
}

/// [`Simulator::solve_sweep`] on one thread; the worst residual.
fn sweep_all(sim: &Simulator, cases: &[LoadCase]) -> f64 {
    sim.solve_sweep(black_box(cases), false)
        .into_iter()
        .map(|r| r.expect("converges").residual)
        .fold(0.0, f64::max)
}

/// The built-in three-segment arm hanging from its base (as `softkin demo` sweeps it): 10
/// seeded cases over [0, 250 mbar] in its nine chambers, one after the other.
fn robot(c: &mut Criterion) {
    let robot = softkin_sim::default_robot();
    let sim = softkin_sim::RobotSimulator::new(&robot, &SolveOptions::default()).expect("arm");
    let cases: Vec<LoadCase> =
        latin_hypercube(10, &vec![(0.0, 250.0 * MBAR); robot.chamber_count()], 3)
            .into_iter()
            .map(|p| LoadCase::pressures(p).with_gravity([0.0, 0.0, 9.81]))
            .collect();
    let mut g = c.benchmark_group("robot");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(10))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("arm-10-lhs-hanging/sequential", |b| {
        b.iter(|| {
            cases
                .iter()
                .map(|case| sim.solve(black_box(case)).expect("settles").sweeps)
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, single, sweep, soft, slender, robot);
criterion_main!(benches);
