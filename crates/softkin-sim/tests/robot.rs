//! The rod model of a robot against one rod: two half rods mounted straight are the whole rod;
//! connectors and the segments beyond are carried; a pressurised segment on a straight one is
//! the one-actuator solution moved by its base frame.

use softkin_sim::{
    thick_walls_design, LoadCase, Robot, RobotSimulator, Simulator, SolveOptions, THICK_WALLS_TOML,
};
use std::f64::consts::PI;

/// A slender plain rod of length `length`, soft enough to sag by a third of its length under its weight.
fn rod_toml(length: f64) -> String {
    format!(
        "name = \"plain rod\"\nlength = {length:?}\nouter_radius = 0.005\nbase_length = 0.0\n\
         cap_length = 0.0\n[body]\nyoungs_modulus = 5.0e8\npoisson_ratio = 0.3\n\
         density = 1000.0\n"
    )
}

fn opts() -> SolveOptions {
    SolveOptions {
        steps: 400,
        ..SolveOptions::default()
    }
}

fn robot(text: &str) -> Robot {
    Robot::from_toml_str(text, |name| match name {
        "half.toml" => Ok(rod_toml(0.5)),
        "actuator.toml" => Ok(THICK_WALLS_TOML.to_owned()),
        other => Err(format!("no file {other}")),
    })
    .unwrap()
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[test]
fn two_half_rods_mounted_straight_are_the_whole_rod() {
    let whole = Simulator::new(
        &softkin_sim::Design::from_toml_str(&rod_toml(1.0)).unwrap(),
        &opts(),
    )
    .unwrap();
    let chain = RobotSimulator::new(
        &robot("[[segments]]\ndesign = \"half.toml\"\n[[segments]]\ndesign = \"half.toml\"\n"),
        &opts(),
    )
    .unwrap();
    // Sideways gravity (the whole rod sags 0.35 m of 1 m), plus a tip load.
    let case = LoadCase::pressures(vec![])
        .with_gravity([0.0, -9.81, 0.0])
        .with_tip_force([0.02, 0.0, 0.0]);
    let one = whole.solve(&case).unwrap();
    let two = chain.solve(&case).unwrap();
    let tip = two.segments[1].tip_position();
    let sag = -one.tip_position()[1];
    assert!(sag > 0.1, "sag {sag}");
    let d = norm(sub(tip, one.tip_position()));
    assert!(d < 1e-9, "the chain's end is {d:e} m from the whole rod's");
    // The joint is the whole rod's midpoint (output point 25 of 51 at s = 0.5).
    let mid_opts = SolveOptions {
        points: 51,
        ..opts()
    };
    let mid = Simulator::new(
        &softkin_sim::Design::from_toml_str(&rod_toml(1.0)).unwrap(),
        &mid_opts,
    )
    .unwrap()
    .solve(&case)
    .unwrap();
    let joint = two.segments[1].backbone[0];
    assert!(norm(sub(joint, mid.backbone[25])) < 1e-9);
    assert!(norm(sub(two.segments[0].backbone[49], joint)) < 1e-15);
    // The clamp carries everything: the base wrench is the whole rod's.
    let f = norm(sub(two.segments[0].base_force, one.base_force));
    let m = norm(sub(two.segments[0].base_moment, one.base_moment));
    assert!(
        f < 1e-9 && m < 1e-9,
        "base wrench differs by {f:e} N, {m:e} N·m"
    );
    assert!(two.sweeps > 2, "{} sweeps", two.sweeps);
}

#[test]
fn connectors_and_the_segments_beyond_are_carried() {
    let text = "[[segments]]\ndesign = \"half.toml\"\n[[segments]]\ndesign = \"half.toml\"\n\
                mounting = { offset = 0.02, mass = 0.01, twist_deg = 30 }\n";
    let chain = RobotSimulator::new(&robot(text), &opts()).unwrap();
    let g = [0.0, -9.81, 0.0];
    let sol = chain
        .solve(&LoadCase::pressures(vec![]).with_gravity(g))
        .unwrap();
    // Dead loads: the clamp's force is the whole weight, rods (2 × ρ A L/2) and connector.
    let rods = 1000.0 * PI * 0.005f64.powi(2) * 1.0;
    let want = [0.0, -9.81 * (rods + 0.01), 0.0];
    let f = norm(sub(sol.segments[0].base_force, want));
    assert!(
        f < 1e-9 * 9.81 * rods,
        "base force {:?} vs {want:?}",
        sol.segments[0].base_force
    );
    // The connector: segment 1 starts 20 mm beyond segment 0's tip, along its tangent.
    let t0 = sol.segments[0].tip_frame;
    let tip0 = sol.segments[0].tip_position();
    let axis = [t0[8], t0[9], t0[10]];
    let gap = sub(sol.segments[1].backbone[0], tip0);
    let along: f64 = gap.iter().zip(axis).map(|(a, b)| a * b).sum();
    assert!((along - 0.02).abs() < 1e-15 && (norm(gap) - 0.02).abs() < 1e-15);
    // The segment beyond pulls the first one down more than its own weight alone does.
    let alone = Simulator::new(
        &softkin_sim::Design::from_toml_str(&rod_toml(0.5)).unwrap(),
        &opts(),
    )
    .unwrap()
    .solve(&LoadCase::pressures(vec![]).with_gravity(g))
    .unwrap();
    assert!(tip0[1] < 2.0 * alone.tip_position()[1]);
}

#[test]
fn a_pressurised_segment_on_a_straight_one_is_the_actuator_moved_by_its_base() {
    let text =
        "[[segments]]\ndesign = \"actuator.toml\"\n[[segments]]\ndesign = \"actuator.toml\"\n\
                mounting = { offset = 0.01, twist_deg = 60 }\n";
    let chain = RobotSimulator::new(&robot(text), &SolveOptions::default()).unwrap();
    let p = vec![0.0, 0.0, 0.0, 20e3, 0.0, 5e3];
    let sol = chain.solve(&LoadCase::pressures(p)).unwrap();
    // Segment 0 is unloaded and stays straight; segment 1 bends as one actuator would.
    let one = Simulator::new(&thick_walls_design(), &SolveOptions::default())
        .unwrap()
        .solve(&LoadCase::pressures(vec![20e3, 0.0, 5e3]))
        .unwrap();
    let base = sol.base_frames[1];
    let l = thick_walls_design().length;
    assert!(
        (base.translation.vector - softkin_sim::nalgebra::Vector3::new(0.0, 0.0, l + 0.01)).norm()
            < 1e-15
    );
    for (got, local) in sol.segments[1].backbone.iter().zip(&one.backbone) {
        let want = base * softkin_sim::nalgebra::Point3::from(*local);
        assert!((softkin_sim::nalgebra::Point3::from(*got) - want).norm() < 1e-15);
    }
    assert!(norm(sub(sol.segments[0].tip_position(), [0.0, 0.0, l])) < 1e-12);
    // Segment 0 carries nothing, so the straight start is its solution: one sweep.
    assert_eq!(sol.sweeps, 1);
}

#[test]
fn a_case_that_does_not_fit_the_robot_is_refused() {
    let text =
        "[[segments]]\ndesign = \"actuator.toml\"\n[[segments]]\ndesign = \"actuator.toml\"\n";
    let chain = RobotSimulator::new(&robot(text), &SolveOptions::default()).unwrap();
    let e = chain.solve(&LoadCase::pressures(vec![0.0; 3])).unwrap_err();
    assert!(
        e.to_string()
            .contains("3 values given, the design has 6 chambers"),
        "{e}"
    );
    let e = chain
        .solve(&LoadCase::pressures(vec![0.0, 0.0, 0.0, 0.0, -2e5, 0.0]))
        .unwrap_err();
    assert!(e.to_string().contains("pressure[4]"), "{e}");
}

/// A simulated three-segment arm hanging from its base (gravity +z), each segment bent by one
/// chamber at 200 mbar, fitted per segment and chained: the base frames measured from the
/// paths are the solver's, and the chain shows the propagation the paper warns of for PCC.
#[test]
fn a_hanging_arm_is_fitted_per_segment_and_chained() {
    let text = "[[segments]]\ndesign = \"actuator.toml\"\n[[segments]]\ndesign = \"actuator.toml\"\n\
                mounting = { twist_deg = 60, offset = 0.01, mass = 0.004 }\n[[segments]]\n\
                design = \"actuator.toml\"\nmounting = { twist_deg = 60, offset = 0.01, mass = 0.004 }\n";
    let chain = RobotSimulator::new(&robot(text), &SolveOptions::default()).unwrap();
    let case = LoadCase::pressures(vec![2e4, 0.0, 0.0, 0.0, 2e4, 0.0, 0.0, 0.0, 2e4])
        .with_gravity([0.0, 0.0, 9.81]);
    let sol = chain.solve(&case).unwrap();
    // Through the dataset file and back, as `simulate --robot` writes it and `fit` reads it.
    let dataset = softkin::Dataset {
        samples: vec![sol.to_sample("arm", &case)],
        ..Default::default()
    };
    let loaded = softkin::Dataset::from_json_str(&dataset.to_json_string()).unwrap();
    assert!(loaded.rejected.is_empty(), "{:?}", loaded.rejected);
    let sample = &loaded.dataset.samples[0];
    assert_eq!(sample.segments.len(), 3);
    assert_eq!(sample.pressure, case.pressure);
    for k in 1..3 {
        let b = softkin::segment_base_frame(&sample.segment_sample(k).unwrap()).unwrap();
        let want = sol.base_frames[k];
        assert!((b.translation.vector - want.translation.vector).norm() < 1e-12);
        assert!(b.rotation.angle_to(&want.rotation) < 1e-10, "segment {k}");
    }
    let fit =
        |model| softkin::fit_robot_sample(sample, model, &softkin::FitOptions::default()).unwrap();
    let (pcc, hermite) = (fit(softkin::Model::Pcc), fit(softkin::Model::Hermite));
    for f in [&pcc, &hermite] {
        assert!(f.segments.iter().all(|s| s.fit.converged));
        // Every segment's own fit ends on its measured tip (both models pass through it).
        assert!(f.segments.iter().all(|s| s.fit.tip_position_error < 1e-12));
    }
    // The paper's propagation: PCC's tip tangents are off (0.4° at the end here), so the chain
    // rebuilt from them ends 1.5 mm away although each arc ends on its own tip. The spline
    // takes the tip tangent from the data, and its double-reflection normal is the rod's
    // (each segment bends in a plane here): the chain is exact to round-off.
    let (p, h) = (&pcc.chain, &hermite.chain);
    assert!(
        p.tip_position_error > 1e-3 && p.tip_error_deg.tangent > 0.1,
        "{p:?}"
    );
    assert!(
        h.tip_position_error < 1e-12 && h.tip_error_deg.tangent < 1e-9,
        "{h:?}"
    );
    assert!(h.tip_error_deg.normal.unwrap() < 1e-9);
    // Along the robot the chained PCC strays further than any of its segments alone.
    let worst = pcc
        .segments
        .iter()
        .map(|s| s.fit.mean_deviation)
        .fold(0.0, f64::max);
    assert!(
        p.mean_deviation > 2.0 * worst,
        "{} vs {worst}",
        p.mean_deviation
    );
    assert!(h.mean_deviation < 1e-5);
}

#[test]
fn the_robot_a_dataset_records_is_rebuilt_and_another_is_told_apart() {
    let arm = softkin_sim::default_robot();
    let sim = RobotSimulator::new(&arm, &opts()).unwrap();
    let source = sim.dataset_source(serde_json::json!({}));
    let back = Robot::from_source(&source)
        .unwrap()
        .expect("a simulated robot");
    assert_eq!(back.segments.len(), 3);
    for (a, b) in back.segments.iter().zip(&arm.segments) {
        assert_eq!(a.design.physics_hash(), b.design.physics_hash());
        assert!((a.mounting.twist - b.mounting.twist).abs() < 1e-12);
        assert_eq!(
            (a.mounting.offset, a.connector_mass),
            (b.mounting.offset, b.connector_mass)
        );
    }
    assert_eq!(back.mountings(), arm.mountings());
    arm.check_against(&source).unwrap();
    // Another twist, another design: each named.
    let mut twisted = arm.clone();
    twisted.segments[2].mounting.twist += 1e-3;
    let e = twisted.check_against(&source).unwrap_err();
    assert!(e.contains("segment 2 is mounted with twist"), "{e}");
    let mut other = arm.clone();
    other.segments[1].design = softkin_sim::default_design();
    let e = other.check_against(&source).unwrap_err();
    assert!(
        e.contains("segment 1's design") && e.contains("hashes to"),
        "{e}"
    );
    let mut short = arm.clone();
    short.segments.pop();
    assert!(short
        .check_against(&source)
        .unwrap_err()
        .contains("2 segments"));
    // A source of no robot: nothing to rebuild, nothing to check.
    let plain = softkin::Source::default();
    assert_eq!(Robot::from_source(&plain).unwrap(), None);
    arm.check_against(&plain).unwrap();
}
