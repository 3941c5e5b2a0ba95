//! Inverse kinematics on models learned from the built-in simulator: the model's own tips are
//! reached and their pressures recovered, simulated tips of unseen pressures are reached with a
//! true (re-simulated) error near the model's own, unreachable targets end at the closest
//! reachable pose, trajectories warm-start, bad targets are refused.

use softkin::{Dataset, FitOptions, Model, Sample};
use softkin_learn::{
    IkOptions, IkTarget, InverseKinematics, LearnError, TrainParams, TrainedModel, TrainingSet,
};
use softkin_sim::{default_design, latin_hypercube, LoadCase, Simulator, SolveOptions};
use std::sync::OnceLock;

const GRAVITY: [f64; 3] = [0.0, -9.81, 0.0];
/// The built-in actuator's working range: each chamber in [0, 220 mbar] (a single chamber bends it
/// ~97° at 220 mbar without gravity; under gravity −y it hangs ~80° from the vertical).
const P_MAX: f64 = 22_000.0;

fn simulator() -> Simulator {
    Simulator::new(&default_design(), &SolveOptions::default()).unwrap()
}

/// The simulated tip (last backbone point) of `pressure` under gravity −y.
fn simulated_tip(sim: &Simulator, pressure: &[f64]) -> [f64; 3] {
    let case = LoadCase::pressures(pressure.to_vec()).with_gravity(GRAVITY);
    let sol = sim.solve(&case).expect("the simulator solves the case");
    sol.to_sample("tip", &case)
        .condense()
        .unwrap()
        .0
        .tip()
        .unwrap()
        .coords
        .into()
}

/// A Latin-hypercube sweep of `n` cases over [0, 220 mbar]³ (the working range) under gravity −y.
fn sweep(n: usize, seed: u64) -> Dataset {
    let sim = simulator();
    let samples: Vec<Sample> = latin_hypercube(n, &[(0.0, P_MAX); 3], seed)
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
        source: serde_json::json!({ "kind": "simulate", "design": "default" }).into(),
        samples,
        failed: vec![],
    }
}

/// The hermite and pcc models of a 300-case sweep, trained once for all tests.
fn model(representation: Model) -> &'static TrainedModel {
    static MODELS: OnceLock<Vec<TrainedModel>> = OnceLock::new();
    let models = MODELS.get_or_init(|| {
        let train = sweep(300, 1);
        [Model::Hermite, Model::Pcc]
            .into_iter()
            .map(|m| {
                let set = TrainingSet::from_dataset(&train, m, &FitOptions::default()).unwrap();
                let params = TrainParams {
                    hidden: vec![32, 32],
                    epochs: 800,
                    patience: 100,
                    seed: 11,
                    ..TrainParams::default()
                };
                softkin_learn::fit(&set, &params).unwrap()
            })
            .collect()
    });
    &models[if representation == Model::Hermite {
        0
    } else {
        1
    }]
}

/// `n` pseudo-random pressures in the inner 10–90 % of the box.
fn interior_pressures(n: usize, seed: u64) -> Vec<Vec<f64>> {
    latin_hypercube(n, &[(0.1 * P_MAX, 0.9 * P_MAX); 3], seed)
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn reaches_the_models_own_tips_and_recovers_their_pressures() {
    for representation in [Model::Hermite, Model::Pcc] {
        let mut ik = InverseKinematics::new(model(representation), &IkOptions::default()).unwrap();
        let mut worst_pressure: f64 = 0.0;
        for p in interior_pressures(40, 7) {
            let (tip, tangent) = ik.tip(&p).unwrap();
            let found = ik.solve(&IkTarget::position(tip), None).unwrap();
            assert!(found.reached, "{representation} {p:?}: {found:?}");
            assert!(found.position_error <= 1e-6);
            assert!(found.tangent_error.is_none());
            // With position and tangent asked for, the same pressures reach both.
            let both = IkTarget::position(tip).with_tangent(tangent, 0.01);
            let found_both = ik.solve(&both, None).unwrap();
            assert!(found_both.reached, "{representation}: {found_both:?}");
            assert!(found_both.tangent_error.unwrap() < 1e-4);
            let off = p
                .iter()
                .zip(&found.actuation)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            worst_pressure = worst_pressure.max(off);
        }
        eprintln!(
            "{representation}: own tips reached; largest pressure difference {worst_pressure:.1} Pa"
        );
        // Three chambers, three tip coordinates: the pressures are unique and found again.
        assert!(worst_pressure < 1e-3 * P_MAX, "{worst_pressure} Pa");
    }
}

#[test]
fn simulated_tips_of_unseen_pressures_are_reached_with_a_true_error_near_the_models() {
    let sim = simulator();
    let trained = model(Model::Hermite);
    let mut ik = InverseKinematics::new(trained, &IkOptions::default()).unwrap();
    let pressures = interior_pressures(200, 3);
    let (mut reached, mut own, mut true_error) = (0, Vec::new(), Vec::new());
    for p in &pressures {
        let target = simulated_tip(&sim, p);
        // The learned model's own tip error at the true pressures.
        own.push(distance(&ik.tip(p).unwrap().0, &target));
        let found = ik.solve(&IkTarget::position(target), None).unwrap();
        reached += found.reached as usize;
        // The true tip at the pressures found.
        true_error.push(distance(&simulated_tip(&sim, &found.actuation), &target));
    }
    let (own_median, true_median) = (median(own.clone()), median(true_error.clone()));
    eprintln!(
        "{} targets: {reached} reached by the model (error ≤ 1e-6 m); model tip error at the true \
         pressures median {:.4} mm, max {:.4} mm; re-simulated error at the pressures found \
         median {:.4} mm, max {:.4} mm",
        pressures.len(),
        own_median * 1e3,
        own.iter().cloned().fold(0.0, f64::max) * 1e3,
        true_median * 1e3,
        true_error.iter().cloned().fold(0.0, f64::max) * 1e3,
    );
    assert!(reached * 100 >= 99 * pressures.len(), "{reached} reached");
    assert!(
        true_median <= 1.2 * own_median,
        "re-simulated {true_median:e} m against the model's own {own_median:e} m"
    );
}

#[test]
fn an_unreachable_target_ends_at_the_closest_reachable_pose() {
    let trained = model(Model::Hermite);
    let mut ik = InverseKinematics::new(trained, &IkOptions::default()).unwrap();
    // 5 cm beside the actuator: far outside what 220 mbar reaches.
    let target = [0.05, 0.0, 0.09];
    let found = ik.solve(&IkTarget::position(target), None).unwrap();
    assert!(!found.reached && found.error > 1e-3, "{found:?}");
    assert!(!found.at_bound.is_empty(), "{found:?}");
    // No pressure on an 11³ grid of the box comes closer.
    let bounds = ik.bounds();
    let mut grid_best = f64::INFINITY;
    for i in 0..11 {
        for j in 0..11 {
            for k in 0..11 {
                let p: Vec<f64> = [i, j, k]
                    .iter()
                    .zip(&bounds)
                    .map(|(&n, &(lo, hi))| lo + (hi - lo) * n as f64 / 10.0)
                    .collect();
                grid_best = grid_best.min(distance(&ik.tip(&p).unwrap().0, &target));
            }
        }
    }
    eprintln!(
        "unreachable: closest {:.4} mm (grid best {:.4} mm), at bounds {:?}",
        found.error * 1e3,
        grid_best * 1e3,
        found.at_bound
    );
    assert!(
        found.error <= grid_best + 1e-9,
        "{} > {grid_best}",
        found.error
    );
    assert!(found
        .actuation
        .iter()
        .zip(&bounds)
        .all(|(p, (lo, hi))| lo <= p && p <= hi));
}

#[test]
fn a_trajectory_is_warm_started_and_its_pressures_change_smoothly() {
    let trained = model(Model::Hermite);
    let mut ik = InverseKinematics::new(trained, &IkOptions::default()).unwrap();
    // A circle about the tip at the box centre, radius 1.5 mm, 60 targets (0.16 mm apart).
    let centre = ik.tip(&[0.5 * P_MAX; 3]).unwrap().0;
    let targets: Vec<IkTarget> = (0..=60)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 60.0;
            IkTarget::position([
                centre[0] + 1.5e-3 * a.cos(),
                centre[1] + 1.5e-3 * a.sin(),
                centre[2],
            ])
        })
        .collect();
    let found: Vec<_> = ik
        .solve_path(&targets)
        .into_iter()
        .map(Result::unwrap)
        .collect();
    assert!(found.iter().all(|s| s.reached), "{found:?}");
    // Warm starts: one start each after the first, a few iterations.
    assert!(found[1..].iter().all(|s| s.starts == 1), "{found:?}");
    let iterations: usize = found[1..].iter().map(|s| s.iterations).sum();
    let steps: Vec<f64> = found
        .windows(2)
        .map(|w| {
            w[0].actuation
                .iter()
                .zip(&w[1].actuation)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let largest = steps.iter().cloned().fold(0.0, f64::max);
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    eprintln!(
        "trajectory: {:.1} iterations per warm target; pressure steps mean {mean:.0} Pa, \
         largest {largest:.0} Pa",
        iterations as f64 / 60.0
    );
    assert!(iterations <= 6 * 60, "{iterations} iterations");
    // Smooth: no step more than three times the mean (a jump to another branch would be).
    assert!(largest < 3.0 * mean, "{steps:?}");
    // The closed circle ends where it began.
    let (first, last) = (&found[0].actuation, &found[60].actuation);
    assert!(first
        .iter()
        .zip(last)
        .all(|(a, b)| (a - b).abs() < 1e-3 * P_MAX));
}

#[test]
fn a_warm_start_that_fails_falls_back_to_a_cold_solve_and_counts_it() {
    let trained = model(Model::Hermite);
    let mut ik = InverseKinematics::new(trained, &IkOptions::default()).unwrap();
    let centre = ik.tip(&[0.5 * P_MAX; 3]).unwrap().0;
    // Reachable, unreachable (5 cm aside), reachable: the middle one's warm start fails, all
    // 8 cold starts are tried (none reaches it), and its count says 1 + 8 starts.
    let path = [centre, [0.05, 0.0, 0.09], centre].map(IkTarget::position);
    let found: Vec<_> = ik
        .solve_path(&path)
        .into_iter()
        .map(Result::unwrap)
        .collect();
    assert!(
        found[0].reached && !found[1].reached && found[2].reached,
        "{found:?}"
    );
    assert_eq!(found[1].starts, 9, "{:?}", found[1]);
    assert!(found[1].iterations > 0);
    // The third target is warm-started from the second's closest pose and reaches it again.
    assert!(found[2].starts >= 1);
}

#[test]
fn bad_targets_and_options_are_refused_by_name() {
    let trained = model(Model::Hermite);
    let mut ik = InverseKinematics::new(trained, &IkOptions::default()).unwrap();
    let err = |r: Result<_, LearnError>| r.unwrap_err().to_string();
    let nan = err(ik.solve(&IkTarget::position([f64::NAN, 0.0, 0.1]), None));
    assert!(nan.contains("not finite"), "{nan}");
    let zero = err(ik.solve(
        &IkTarget::position([0.0, 0.0, 0.1]).with_tangent([0.0; 3], 0.01),
        None,
    ));
    assert!(zero.contains("no direction"), "{zero}");
    let weight = err(ik.solve(
        &IkTarget::position([0.0, 0.0, 0.1]).with_tangent([0.0, 0.0, 1.0], -1.0),
        None,
    ));
    assert!(weight.contains("tangent weight"), "{weight}");
    // In a trajectory the bad row gives its error, the others are solved.
    let centre = ik.tip(&[0.5 * P_MAX; 3]).unwrap().0;
    let rows = [
        IkTarget::position(centre),
        IkTarget::position([f64::INFINITY, 0.0, 0.0]),
        IkTarget::position(centre),
    ];
    let solved = ik.solve_path(&rows);
    assert!(solved[0].as_ref().unwrap().reached && solved[2].as_ref().unwrap().reached);
    assert!(solved[1].is_err());
    // The row after the bad one is warm-started from the last solution.
    assert_eq!(solved[2].as_ref().unwrap().starts, 1);
    // Bounds outside the training range, of the wrong count, or empty.
    let wide = IkOptions {
        bounds: Some(vec![(0.0, 2.0 * P_MAX); 3]),
        ..IkOptions::default()
    };
    let e = InverseKinematics::new(trained, &wide)
        .unwrap_err()
        .to_string();
    assert!(e.contains("p0") && e.contains("training range"), "{e}");
    let two = IkOptions {
        bounds: Some(vec![(0.0, P_MAX); 2]),
        ..IkOptions::default()
    };
    let e = InverseKinematics::new(trained, &two)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 bounds") && e.contains("3 actuation inputs"),
        "{e}"
    );
    // A tighter box is kept to.
    let tight = IkOptions {
        bounds: Some(vec![(0.2 * P_MAX, 0.4 * P_MAX); 3]),
        ..IkOptions::default()
    };
    let mut ik = InverseKinematics::new(trained, &tight).unwrap();
    // The tip at 0.5 bar in every chamber lies outside what the box [0.2, 0.4] bar reaches
    // (it elongates the actuator further): the closest pose inside it, no farther than the best
    // of a grid of the box.
    let far = ik.solve(&IkTarget::position(centre), None).unwrap();
    assert!(!far.reached && !far.at_bound.is_empty(), "{far:?}");
    assert!(far
        .actuation
        .iter()
        .all(|&p| (0.2 * P_MAX..=0.4 * P_MAX).contains(&p)));
    let mut grid_best = f64::INFINITY;
    for k in 0..125 {
        let p: Vec<f64> = [k % 5, (k / 5) % 5, k / 25]
            .iter()
            .map(|&i| (0.2 + 0.05 * i as f64) * P_MAX)
            .collect();
        grid_best = grid_best.min(distance(&ik.tip(&p).unwrap().0, &centre));
    }
    assert!(far.error <= grid_best + 1e-9, "{} > {grid_best}", far.error);
    // Equal bounds fix an input: p2 stays at 0.3 bar and is not listed as at a bound; the tip
    // of a pressure set with that p2 is reached.
    let fixed = IkOptions {
        bounds: Some(vec![
            (0.0, 0.9 * P_MAX),
            (0.0, 0.9 * P_MAX),
            (0.3 * P_MAX, 0.3 * P_MAX),
        ]),
        ..IkOptions::default()
    };
    let mut ik = InverseKinematics::new(trained, &fixed).unwrap();
    let (tip, _) = ik.tip(&[0.6 * P_MAX, 0.2 * P_MAX, 0.3 * P_MAX]).unwrap();
    let found = ik.solve(&IkTarget::position(tip), None).unwrap();
    assert!(found.reached, "{found:?}");
    assert_eq!(found.actuation[2], 0.3 * P_MAX);
    assert!(!found.at_bound.contains(&2), "{found:?}");
    // A model without a representation has no tip.
    let x: Vec<Vec<f64>> = (0..16).map(|i| vec![i as f64]).collect();
    let raw = softkin_learn::fit(
        &TrainingSet::new(&x, &x).unwrap(),
        &TrainParams {
            epochs: 2,
            ..TrainParams::default()
        },
    )
    .unwrap();
    assert!(matches!(
        InverseKinematics::new(&raw, &IkOptions::default()),
        Err(LearnError::NoRepresentation)
    ));
}

#[test]
fn a_model_with_gravity_as_input_needs_the_gravity_and_solves_under_it() {
    // A network of 3 pressures and gravity (6 inputs) → hermite outputs, on synthetic data: the
    // tip moves with the pressures and sags with gravity.
    let x: Vec<Vec<f64>> = latin_hypercube(
        120,
        &[
            (0.0, P_MAX),
            (0.0, P_MAX),
            (0.0, P_MAX),
            (-9.81, 0.0),
            (-9.81, 0.0),
            (-9.81, 0.0),
        ],
        5,
    );
    let y: Vec<Vec<f64>> = x
        .iter()
        .map(|x| {
            let (a, b, c) = (x[0] / P_MAX, x[1] / P_MAX, x[2] / P_MAX);
            vec![
                0.01 * (a - 0.5 * (b + c)) + 1e-3 * x[3],
                0.0087 * (b - c) + 1e-3 * x[4],
                0.1 + 0.002 * (a + b + c),
                0.0,
                0.0,
                1.0,
                -2.3,
                -2.3,
            ]
        })
        .collect();
    let raw = softkin_learn::fit(
        &TrainingSet::new(&x, &y).unwrap(),
        &TrainParams {
            hidden: vec![16],
            epochs: 200,
            seed: 2,
            ..TrainParams::default()
        },
    )
    .unwrap();
    let mut meta = raw.metadata().clone();
    meta.representation = Some(Model::Hermite);
    meta.inputs = softkin_learn::InputSpec {
        kind: softkin_learn::InputKind::Pressure,
        actuation: 3,
        gravity_input: true,
        gravity: None,
        names: ["p0", "p1", "p2", "gx", "gy", "gz"]
            .map(String::from)
            .to_vec(),
    };
    let model = TrainedModel::from_parts(meta, raw.layers().to_vec()).unwrap();
    let e = InverseKinematics::new(&model, &IkOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("gravity"), "{e}");
    let g = [-2.0, -5.0, -1.0];
    let options = IkOptions {
        gravity: Some(g),
        ..IkOptions::default()
    };
    let mut ik = InverseKinematics::new(&model, &options).unwrap();
    let p = [0.3 * P_MAX, 0.6 * P_MAX, 0.5 * P_MAX];
    let (tip, _) = ik.tip(&p).unwrap();
    // The tip is the network's at (p, g): gravity is part of the input.
    let direct = model
        .predict_raw(&[p[0], p[1], p[2], g[0], g[1], g[2]])
        .unwrap();
    assert!((tip[0] - direct[0]).abs() < 1e-15 && (tip[1] - direct[1]).abs() < 1e-15);
    let found = ik.solve(&IkTarget::position(tip), None).unwrap();
    assert!(found.reached, "{found:?}");
    // Under another gravity the same pressures put the tip elsewhere.
    let mut other = InverseKinematics::new(
        &model,
        &IkOptions {
            gravity: Some([0.0; 3]),
            ..IkOptions::default()
        },
    )
    .unwrap();
    assert!(distance(&other.tip(&p).unwrap().0, &tip) > 1e-4);
}
