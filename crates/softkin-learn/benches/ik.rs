//! Benchmarks of inverse kinematics on models learned from the built-in simulator (3 chambers
//! over the built-in design's working range, gravity −y, the default 3→64→64→n network): one network Jacobian, a
//! warm-started target 1 mm from the previous one along a circle, and a cold target. Then the
//! same for robot models of the built-in three-segment arm (9 chambers, hanging, the demo's
//! 200 cases): the end pose with its Jacobian through the chain, a warm-started target on the
//! demo's end-effector circle (0.39 mm from the one before), and a cold target.
//!
//! `cargo bench -p softkin-learn --bench ik`

use criterion::{criterion_group, criterion_main, Criterion};
use softkin::{Dataset, FitOptions, Model};
use softkin_learn::{
    IkOptions, IkTarget, InverseKinematics, Networks, RobotModel, RobotTrainingSet, TrainParams,
    TrainingSet,
};
use softkin_sim::{
    default_design, default_robot, latin_hypercube, numbered_cases, LoadCase, RobotSimulator,
    Simulator, SolveOptions,
};
use std::hint::black_box;
use std::time::Duration;

const GRAVITY: [f64; 3] = [0.0, -9.81, 0.0];

/// The built-in design's working range per chamber `[Pa]` (what the demo sweeps).
fn p_max() -> f64 {
    default_design().range.map_or(25_000.0, |r| r.max_pressure)
}

fn sweep() -> Dataset {
    let sim = Simulator::new(&default_design(), &SolveOptions::default()).unwrap();
    let samples = latin_hypercube(200, &[(0.0, p_max()); 3], 1)
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let case = LoadCase::pressures(p).with_gravity(GRAVITY);
            sim.solve(&case)
                .unwrap()
                .to_sample(format!("case-{i:04}"), &case)
        })
        .collect();
    Dataset {
        source: serde_json::json!({ "kind": "simulate" }).into(),
        samples,
        failed: vec![],
    }
}

/// Targets 1 mm apart on a circle of radius 4 mm about the tip at the box centre, in the plane
/// normal to the base axis.
fn circle(ik: &mut InverseKinematics) -> Vec<IkTarget> {
    let centre = ik.tip(&[0.5 * p_max(); 3]).unwrap().0;
    let r = 4e-3;
    let n = (std::f64::consts::TAU * r / 1e-3).round() as usize;
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            IkTarget::position([centre[0] + r * a.cos(), centre[1] + r * a.sin(), centre[2]])
        })
        .collect()
}

fn ik(c: &mut Criterion) {
    let data = sweep();
    for model in [Model::Hermite, Model::Pcc] {
        let set = TrainingSet::from_dataset(&data, model, &FitOptions::default()).unwrap();
        let params = TrainParams {
            epochs: 300,
            seed: 1,
            ..TrainParams::default()
        };
        let trained = softkin_learn::fit(&set, &params).unwrap();
        let mut ik = InverseKinematics::new(&trained, &IkOptions::default()).unwrap();
        let targets = circle(&mut ik);
        // The circle is reachable: solved once along the path before timing.
        let path: Vec<_> = ik
            .solve_path(&targets)
            .into_iter()
            .map(Result::unwrap)
            .collect();
        assert!(
            path.iter().all(|s| s.reached),
            "the bench circle must be reachable"
        );
        let name = format!("3-64-64-{}/{model}", set.output_names().len());
        let mut g = c.benchmark_group("ik");
        g.sample_size(20).measurement_time(Duration::from_secs(4));
        let mut p = trained.predictor();
        let mut jac = vec![0.0; p.input_len() * p.output_len()];
        g.bench_function(format!("{name}/network-jacobian"), |b| {
            b.iter(|| {
                p.predict_raw_with_jacobian(black_box(&[4e4, 1e4, 2.5e4]), &mut jac)
                    .unwrap()[0]
            })
        });
        // Warm: each target from the solution of the one before it (1 mm back on the circle).
        let mut k = 0;
        let mut previous = path.last().unwrap().actuation.clone();
        g.bench_function(format!("{name}/warm-1mm"), |b| {
            b.iter(|| {
                let found = ik.solve(&targets[k], Some(&previous)).unwrap();
                k = (k + 1) % targets.len();
                previous.copy_from_slice(&found.actuation);
                found.error
            })
        });
        g.bench_function(format!("{name}/cold"), |b| {
            b.iter(|| {
                k = (k + 7) % targets.len();
                ik.solve(black_box(&targets[k]), None).unwrap().error
            })
        });
        g.finish();
    }
}

/// The demo's robot sweep: the built-in arm hanging (gravity +z), 200 cases of 0–250 mbar in
/// each of its 9 chambers.
fn robot_sweep() -> Dataset {
    let robot = default_robot();
    let sim = RobotSimulator::new(&robot, &SolveOptions::default()).unwrap();
    let pressures = latin_hypercube(200, &[(0.0, 25_000.0); 9], 3);
    let cases = numbered_cases("robot", pressures, |p| {
        LoadCase::pressures(p).with_gravity([0.0, 0.0, 9.81])
    });
    let (samples, failed) = sim.simulate(&cases, &|| {});
    assert!(failed.is_empty());
    Dataset {
        source: sim.dataset_source(serde_json::json!({})),
        samples,
        failed,
    }
}

fn robot_ik(c: &mut Criterion) {
    let data = robot_sweep();
    for model in [Model::Hermite, Model::Pcc] {
        let set = RobotTrainingSet::from_dataset(&data, model, &FitOptions::default()).unwrap();
        let params = TrainParams {
            epochs: 300,
            seed: 3,
            ..TrainParams::default()
        };
        let trained = RobotModel::train(&set, &params, Networks::One, |_, _| {}).unwrap();
        let mut ik = InverseKinematics::of_robot(&trained, &IkOptions::default()).unwrap();
        // The demo's circle: radius 1.5 mm in 24 steps about the end at 80/20/50 % of the
        // range in each segment's chambers, normal to the end tangent.
        let centre: Vec<f64> = (0..9).map(|j| [0.8, 0.2, 0.5][j % 3] * 25_000.0).collect();
        let (x, t) = ik.tip(&centre).unwrap();
        let t = softkin::Vector3::from(t);
        let e1 = (softkin::Vector3::x() - t * t.x).normalize();
        let e2 = t.cross(&e1);
        let targets: Vec<IkTarget> = (0..24)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 24.0;
                let p = softkin::Vector3::from(x) + (e1 * a.cos() + e2 * a.sin()) * 1.5e-3;
                IkTarget::position([p.x, p.y, p.z])
            })
            .collect();
        let path: Vec<_> = ik
            .solve_path(&targets)
            .into_iter()
            .map(Result::unwrap)
            .collect();
        assert!(
            path.iter().all(|s| s.reached),
            "the bench circle must be reachable"
        );
        let name = format!("robot-3x3/{model}");
        let mut g = c.benchmark_group("ik");
        g.sample_size(20).measurement_time(Duration::from_secs(4));
        g.bench_function(format!("{name}/end-pose"), |b| {
            b.iter(|| ik.tip_frame(black_box(&centre)).unwrap()[12])
        });
        let mut k = 0;
        let mut previous = path.last().unwrap().actuation.clone();
        g.bench_function(format!("{name}/warm"), |b| {
            b.iter(|| {
                let found = ik.solve(&targets[k], Some(&previous)).unwrap();
                k = (k + 1) % targets.len();
                previous.copy_from_slice(&found.actuation);
                found.error
            })
        });
        g.bench_function(format!("{name}/cold"), |b| {
            b.iter(|| {
                k = (k + 7) % targets.len();
                ik.solve(black_box(&targets[k]), None).unwrap().error
            })
        });
        g.finish();
    }
}

criterion_group!(benches, ik, robot_ik);
criterion_main!(benches);
