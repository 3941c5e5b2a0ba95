//! Inverse kinematics of a robot model: a chain of three arcs driven by six inputs (two per
//! segment: its curvature and its bending plane), mounted 60° apart on 10 mm connectors. Six
//! inputs for a three-coordinate position target make the solve redundant.

use softkin::{
    surface_paths, CcArc, Chain, Configuration, Dataset, FitOptions, Frame, Model, Mounting,
    Sample, Segment, Vector3,
};
use softkin_learn::{
    IkOptions, IkTarget, InverseKinematics, Networks, RobotModel, RobotTrainingSet, TrainParams,
};
use softkin_sim::latin_hypercube;

const SCALE: f64 = 20_000.0;

fn mounting() -> Frame {
    Mounting {
        twist: 60f64.to_radians(),
        offset: 0.01,
    }
    .frame()
}

/// The arcs of the inputs `p` (each in [0, 1]).
fn arcs(p: &[f64]) -> Vec<CcArc> {
    (0..3)
        .map(|k| CcArc {
            kappa: 2.0 + 6.0 * p[k],
            phi: -0.6 + 1.2 * p[3 + k],
            length: 0.1,
        })
        .collect()
}

fn robot_sample(id: String, p: &[f64]) -> Sample {
    let arcs = arcs(p);
    let chain = Chain::new(
        arcs.iter().map(|a| Configuration::Pcc(*a)).collect(),
        vec![mounting(); 2],
    )
    .unwrap();
    let mut s = Sample::from_paths(id, Vec::new());
    s.pressure = p.iter().map(|x| x * SCALE).collect();
    s.segments = arcs
        .iter()
        .zip(chain.base_frames())
        .map(|(a, base)| Segment {
            paths: surface_paths(a, 0.0175, 3, 16, 64)
                .into_iter()
                .map(|path| path.into_iter().map(|x| Some(base * x)).collect())
                .collect(),
            ..Default::default()
        })
        .collect();
    s
}

fn model(representation: Model) -> RobotModel {
    let train = Dataset {
        source: serde_json::json!({ "kind": "test" }).into(),
        samples: latin_hypercube(120, &[(0.0, 1.0); 6], 1)
            .iter()
            .enumerate()
            .map(|(i, p)| robot_sample(format!("r-{i:03}"), p))
            .collect(),
        failed: vec![],
    };
    let set = RobotTrainingSet::from_dataset(&train, representation, &FitOptions::default())
        .expect("the training set");
    let params = TrainParams {
        hidden: vec![24, 24],
        epochs: 200,
        seed: 3,
        ..TrainParams::default()
    };
    RobotModel::train(&set, &params, Networks::One, |_, _| {}).expect("training")
}

/// Position, tangent and normal of the model's chained end at pressures `p` `[Pa]`.
fn end(model: &RobotModel, p: &[f64]) -> [Vector3; 3] {
    let e = model.chain(p).unwrap().end_pose();
    let r = e.rotation.to_rotation_matrix();
    [
        e.translation.vector,
        r.matrix().column(2).into_owned(),
        r.matrix().column(0).into_owned(),
    ]
}

fn arr(v: &Vector3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

#[test]
fn the_end_pose_and_its_jacobian_are_the_chains() {
    for representation in [Model::Hermite, Model::Pcc] {
        let model = model(representation);
        let mut ik = InverseKinematics::of_robot(&model, &IkOptions::default()).unwrap();
        assert_eq!(ik.segments(), Some(3));
        let p: Vec<f64> = [0.3, 0.7, 0.5, 0.2, 0.9, 0.4]
            .iter()
            .map(|x| x * SCALE)
            .collect();
        let want = end(&model, &p);
        let frame = ik.tip_frame(&p).unwrap();
        let got = [
            Vector3::new(frame[12], frame[13], frame[14]),
            Vector3::new(frame[8], frame[9], frame[10]),
            Vector3::new(frame[0], frame[1], frame[2]),
        ];
        for (g, w) in got.iter().zip(&want) {
            assert!((g - w).norm() < 1e-12, "{representation}: {g:?} vs {w:?}");
        }
        // A target reached from a start one step away tells the Jacobian is right: the warm
        // Gauss–Newton steps converge quadratically only with the exact derivatives.
        let target_p: Vec<f64> = p.iter().map(|x| x * 1.05).collect();
        let [x, t, n] = end(&model, &target_p);
        let target = IkTarget::position(arr(&x))
            .with_tangent(arr(&t), 0.01)
            .with_normal(arr(&n), 0.01);
        let found = ik.solve(&target, Some(&p)).unwrap();
        assert!(found.reached, "{representation}: {found:?}");
        assert!(
            found.iterations <= 8,
            "{representation}: {} iterations",
            found.iterations
        );
        assert!(found.normal_error.unwrap() < 1e-4 && found.tangent_error.unwrap() < 1e-4);
    }
}

/// The part of the way from `p` to `rest` (box-scaled) that lies along the set of equal end
/// positions, (I − J⁺J)(rest − u) by central differences of the model's chain, inputs at a
/// bound (within 1e-6 of it) that it would push out held; its length relative to |rest − u| (0 at a local minimum
/// of the distance over that set).
fn null_space_pull(model: &RobotModel, bounds: &[(f64, f64)], p: &[f64], rest: &[f64]) -> f64 {
    let n = p.len();
    let scaled = |p: &[f64]| -> Vec<f64> {
        p.iter()
            .zip(bounds)
            .map(|(x, (lo, hi))| ((x - lo) / (hi - lo)).clamp(0.0, 1.0))
            .collect()
    };
    let (u, r) = (scaled(p), scaled(rest));
    let mut jac = nalgebra::DMatrix::zeros(3, n);
    for j in 0..n {
        let h = 1e-6;
        let w = bounds[j].1 - bounds[j].0;
        let (mut up, mut down) = (p.to_vec(), p.to_vec());
        up[j] += h * w;
        down[j] -= h * w;
        let d = (end(model, &up)[0] - end(model, &down)[0]) / (2.0 * h);
        jac.set_column(j, &d);
    }
    let mut free = vec![true; n];
    loop {
        let mut j_free = jac.clone();
        for j in (0..n).filter(|&j| !free[j]) {
            j_free.set_column(j, &nalgebra::Vector3::zeros());
        }
        let g = nalgebra::DVector::from_fn(n, |j, _| if free[j] { r[j] - u[j] } else { 0.0 });
        let pinv = j_free.clone().pseudo_inverse(1e-12).unwrap();
        let null = &g - &pinv * (&j_free * &g);
        match (0..n).find(|&j| {
            free[j] && ((u[j] <= 1e-6 && null[j] < 0.0) || (u[j] >= 1.0 - 1e-6 && null[j] > 0.0))
        }) {
            Some(j) => free[j] = false,
            None => {
                let all = nalgebra::DVector::from_fn(n, |j, _| r[j] - u[j]);
                return null.norm() / all.norm().max(1e-12);
            }
        }
    }
}

#[test]
fn reachable_targets_are_reached_and_redundant_solves_stay_near_the_rest() {
    let model = model(Model::Hermite);
    let mut ik = InverseKinematics::of_robot(&model, &IkOptions::default()).unwrap();
    let draws = latin_hypercube(12, &[(0.1, 0.9); 6], 7);
    let zero = vec![0.0; 6];
    let mut path = Vec::new();
    for d in &draws {
        let p: Vec<f64> = d.iter().map(|x| x * SCALE).collect();
        let [x, _, _] = end(&model, &p);
        let target = IkTarget::position(arr(&x));
        path.push(target);
        // Cold, the rest zero: reached, and a local minimum of the distance to the rest over
        // the reached set (the part of the rest's pull left along it below 1e-2, the solver's
        // criterion, here measured by central differences of the chain).
        let found = ik.solve(&target, None).unwrap();
        assert!(found.reached, "{found:?}");
        let bounds = ik.bounds();
        let pull = null_space_pull(&model, &bounds, &found.actuation, &zero);
        assert!(pull < 1.05e-2, "{pull:e} at {:?}", found.actuation);
        // The end is at the target on the model's own chain.
        let [got, _, _] = end(&model, &found.actuation);
        assert!((got - x).norm() < 1e-6);
        // With a rest given, the solution is nearer to it than the zero-rest one.
        let rest = vec![0.5 * SCALE; 6];
        let mut near = InverseKinematics::of_robot(
            &model,
            &IkOptions {
                rest: Some(rest.clone()),
                ..IkOptions::default()
            },
        )
        .unwrap();
        let other = near.solve(&target, None).unwrap();
        assert!(other.reached);
        let dist = |v: &[f64]| {
            v.iter()
                .zip(&rest)
                .map(|(a, b)| ((a - b) / SCALE).powi(2))
                .sum::<f64>()
        };
        assert!(dist(&other.actuation) <= dist(&found.actuation) + 1e-12);
    }
    // A trajectory: every target reached, each warm-started.
    let solved = ik.solve_path(&path);
    assert!(solved.iter().all(|s| s.as_ref().is_ok_and(|s| s.reached)));
}

#[test]
fn unreachable_and_malformed_targets() {
    let model = model(Model::Pcc);
    let mut ik = InverseKinematics::of_robot(&model, &IkOptions::default()).unwrap();
    // Far above the base: the closest reachable pose, not reached.
    let far = ik
        .solve(&IkTarget::position([0.0, 0.0, 1.0]), None)
        .unwrap();
    assert!(!far.reached && far.position_error > 0.5);
    let bad = ik.solve(&IkTarget::position([f64::NAN, 0.0, 0.1]), None);
    assert!(bad.unwrap_err().to_string().contains("not finite"));
    // A target in millimetres (95 m away): refused, not searched for.
    let absurd = ik.solve(&IkTarget::position([0.0, 0.0, 95.0]), None);
    assert!(absurd.unwrap_err().to_string().contains("in millimetres?"));
    let no_tangent = ik.solve(
        &IkTarget::position([0.0, 0.0, 0.2]).with_normal([1.0, 0.0, 0.0], 0.01),
        None,
    );
    assert!(no_tangent
        .unwrap_err()
        .to_string()
        .contains("needs a target tangent"));
    let skew = ik.solve(
        &IkTarget::position([0.0, 0.0, 0.2])
            .with_tangent([0.0, 0.0, 1.0], 0.01)
            .with_normal([1.0, 0.0, 0.5], 0.01),
        None,
    );
    assert!(skew.unwrap_err().to_string().contains("from perpendicular"));
    let rest = InverseKinematics::of_robot(
        &model,
        &IkOptions {
            rest: Some(vec![0.0; 4]),
            ..IkOptions::default()
        },
    );
    assert!(rest.unwrap_err().to_string().contains("the rest"));
}
