//! The thick-walled actuator (`designs/thick-walls.toml`: closed forms hold for its small
//! bends) under chamber pressure and gravity; the soft default where it
//! differs (step count).

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use softkin_sim::{
    default_design, path_angle, thick_walls_design, LoadCase, SectionKind, SimError, Simulator,
    SolveOptions,
};

const MBAR: f64 = 100.0;

fn sim() -> Simulator {
    Simulator::new(&thick_walls_design(), &SolveOptions::default()).unwrap()
}

fn kind_at(s: f64) -> SectionKind {
    thick_walls_design().section_kind_at(s)
}

fn bend(u: &[f64; 3]) -> f64 {
    u[0].hypot(u[1])
}

#[test]
fn pressure_in_chamber_0_bends_towards_minus_x_at_constant_curvature() {
    let sim = sim();
    let sol = sim
        .solve(&LoadCase::pressures(vec![230.0 * MBAR, 0.0, 0.0]))
        .unwrap();
    let tip = sol.tip_position();
    println!(
        "230 mbar in chamber 0: tip {:?} mm, tip angle {:.4}°, {} iterations, residual {:.1e}",
        tip.map(|x| x * 1e3),
        sol.tip_angle().to_degrees(),
        sol.iterations,
        sol.residual
    );
    assert!(tip[0] < -1e-3, "tip x {} m, wanted towards -x", tip[0]);
    assert!(tip[1].abs() < 1e-12, "tip y {} m, wanted 0", tip[1]);
    assert!(
        tip[2] > 0.1,
        "pressure elongates the actuator: tip z {} m",
        tip[2]
    );
    let chambered: Vec<f64> = sol
        .s
        .iter()
        .zip(&sol.curvature)
        .filter(|(&s, _)| kind_at(s) == SectionKind::Chambered)
        .map(|(_, u)| bend(u))
        .collect();
    let (lo, hi) = chambered
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &k| (a.min(k), b.max(k)));
    let spread = (hi - lo) / hi;
    println!("  chambered-part curvature {lo:.6} .. {hi:.6} rad/m, relative spread {spread:.1e}");
    assert!(chambered.len() > 30);
    assert!(spread < 0.02, "relative spread of the curvature {spread}");
    for (s, u) in sol.s.iter().zip(&sol.curvature) {
        if kind_at(*s) != SectionKind::Chambered {
            assert!(
                bend(u) < 1e-9 * hi,
                "s = {s} m ({:?}): curvature {u:?}",
                kind_at(*s)
            );
        }
    }
}

#[test]
fn gravity_makes_the_curvature_vary_and_pulls_the_tip_down() {
    let sim = sim();
    let p = 232.0 * MBAR;
    let without = sim.solve(&LoadCase::pressures(vec![p, p, 0.0])).unwrap();
    let sol = sim
        .solve(&LoadCase::pressures(vec![p, p, 0.0]).with_gravity([0.0, -9.81, 0.0]))
        .unwrap();
    let (t0, t1) = (without.tip_position(), sol.tip_position());
    println!(
        "232 mbar in chambers 0, 1 without gravity: tip {:?} mm, tip angle {:.4}°",
        t0.map(|x| x * 1e3),
        without.tip_angle().to_degrees()
    );
    println!(
        "232 mbar in chambers 0, 1, gravity -y: tip {:?} mm, tip angle {:.4}°, {} iterations, \
         residual {:.1e}",
        t1.map(|x| x * 1e3),
        sol.tip_angle().to_degrees(),
        sol.iterations,
        sol.residual
    );
    assert!(
        t1[1] < t0[1] - 1e-3,
        "gravity along -y moves the tip to -y: {} vs {}",
        t1[1],
        t0[1]
    );
    let ks: Vec<f64> = sol
        .s
        .iter()
        .zip(&sol.curvature)
        .filter(|(&s, _)| kind_at(s) == SectionKind::Chambered)
        .map(|(_, u)| bend(u))
        .collect();
    let (lo, hi) = ks
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &k| (a.min(k), b.max(k)));
    println!("  chambered-part curvature {lo:.4} .. {hi:.4} rad/m");
    assert!(
        (hi - lo) / hi > 0.2,
        "curvature {lo} .. {hi} should vary clearly"
    );
    // The base reaction carries the weight.
    let w = thick_walls_design().mass() * 9.81;
    assert!(
        (sol.base_force[1] + w).abs() < 1e-9 * w,
        "{:?} vs weight {w}",
        sol.base_force
    );
}

#[test]
fn chamber_1_gives_chamber_0_rotated_by_120_degrees() {
    let sim = sim();
    let a = sim
        .solve(&LoadCase::pressures(vec![200.0 * MBAR, 0.0, 0.0]))
        .unwrap();
    let b = sim
        .solve(&LoadCase::pressures(vec![0.0, 200.0 * MBAR, 0.0]))
        .unwrap();
    let (s, c) = (120f64.to_radians().sin(), 120f64.to_radians().cos());
    for (p, q) in a.backbone.iter().zip(&b.backbone) {
        let rot = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
        for i in 0..3 {
            assert!((rot[i] - q[i]).abs() < 1e-12, "{rot:?} vs {q:?}");
        }
    }
}

#[test]
fn paths_lie_on_the_surface_and_average_to_the_backbone() {
    let sim = Simulator::new(
        &thick_walls_design(),
        &SolveOptions {
            paths: 5,
            points: 21,
            ..SolveOptions::default()
        },
    )
    .unwrap();
    let sol = sim
        .solve(
            &LoadCase::pressures(vec![150.0 * MBAR, 50.0 * MBAR, 0.0])
                .with_gravity([0.0, -9.81, 0.0]),
        )
        .unwrap();
    assert_eq!(sol.paths.len(), 5);
    let r = thick_walls_design().outer_radius_base;
    for i in 0..sol.backbone.len() {
        let mut mean = [0.0; 3];
        for path in &sol.paths {
            assert_eq!(path.len(), 21);
            let d: f64 = (0..3)
                .map(|k| (path[i][k] - sol.backbone[i][k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(
                (d - r).abs() < 1e-12,
                "path point at {d} m from the axis, wanted {r}"
            );
            for k in 0..3 {
                mean[k] += path[i][k] / sol.paths.len() as f64;
            }
        }
        for k in 0..3 {
            assert!(
                (mean[k] - sol.backbone[i][k]).abs() < 1e-15,
                "mean {mean:?}"
            );
        }
    }
    // At the base, path 0 is on -x, then counter-clockwise.
    for (k, path) in sol.paths.iter().enumerate() {
        let a = path_angle(k, 5);
        assert!(
            (path[0][0] - r * a.cos()).abs() < 1e-15 && (path[0][1] - r * a.sin()).abs() < 1e-15
        );
        assert_eq!(path[0][2], 0.0);
    }
    assert!((sol.paths[0][0][0] + r).abs() < 1e-15);
}

#[test]
fn bad_loads_are_refused() {
    let sim = sim();
    let e = sim.solve(&LoadCase::pressures(vec![1.0, 2.0])).unwrap_err();
    assert!(
        matches!(e, SimError::BadLoad { ref field, .. } if field == "pressure"),
        "{e}"
    );
    let e = sim
        .solve(&LoadCase::pressures(vec![1.0, f64::NAN, 0.0]))
        .unwrap_err();
    assert!(e.to_string().contains("pressure[1]"), "{e}");
    let e = sim
        .solve(&LoadCase::pressures(vec![0.0; 3]).with_gravity([0.0, f64::INFINITY, 0.0]))
        .unwrap_err();
    assert!(e.to_string().contains("gravity"), "{e}");
}

#[test]
fn no_convergence_is_an_error_not_a_solution() {
    let sim = Simulator::new(
        &thick_walls_design(),
        &SolveOptions {
            max_iterations: 1,
            tolerance: 1e-14,
            ..SolveOptions::default()
        },
    )
    .unwrap();
    let e = sim
        .solve(&LoadCase::pressures(vec![232.0 * MBAR, 0.0, 0.0]).with_gravity([0.0, -9.81, 0.0]))
        .unwrap_err();
    match e {
        SimError::NotConverged {
            residual,
            iterations,
        } => {
            assert!(
                residual > 1e-14 && iterations >= 1,
                "{residual} {iterations}"
            );
        }
        other => panic!("wanted NotConverged, got {other}"),
    }
}

#[test]
fn default_step_count_is_accurate() {
    let case =
        LoadCase::pressures(vec![232.0 * MBAR, 232.0 * MBAR, 0.0]).with_gravity([0.0, -9.81, 0.0]);
    let fine = Simulator::new(
        &thick_walls_design(),
        &SolveOptions {
            steps: 1000,
            ..SolveOptions::default()
        },
    )
    .unwrap()
    .solve(&case)
    .unwrap();
    let coarse = sim().solve(&case).unwrap();
    let d: f64 = (0..3)
        .map(|k| (fine.tip_position()[k] - coarse.tip_position()[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    println!("default 50 steps vs 1000 steps: tip differs by {d:.2e} m");
    assert!(d < 1e-8, "{d}");
    // The slender soft design at the corners of its working range, hanging sideways: the
    // largest rotations and fibre strains the simulator is used for.
    let design = slender_design();
    let at = |steps| {
        Simulator::new(
            &design,
            &SolveOptions {
                steps,
                ..SolveOptions::default()
            },
        )
        .unwrap()
    };
    let (default, fine) = (at(SolveOptions::default().steps), at(1000));
    let mut worst: f64 = 0.0;
    for p in [
        [250.0, 0.0, 0.0],
        [250.0, 250.0, 0.0],
        [0.0, 0.0, 250.0],
        [250.0; 3],
    ] {
        let case = LoadCase::pressures(p.iter().map(|p| p * MBAR).collect())
            .with_gravity([0.0, -9.81, 0.0]);
        let (a, b) = (
            default.solve(&case).unwrap().tip_position(),
            fine.solve(&case).unwrap().tip_position(),
        );
        worst = worst.max((0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max));
    }
    println!("slender design: tip within {worst:.2e} m of 1000 steps");
    assert!(worst < 1e-6 * design.length, "{worst}");
    // The soft default at the corners of its working range (220 mbar), hanging sideways.
    let design = default_design();
    let at = |steps| {
        Simulator::new(
            &design,
            &SolveOptions {
                steps,
                ..SolveOptions::default()
            },
        )
        .unwrap()
    };
    let (default, fine) = (at(SolveOptions::default().steps), at(1000));
    let mut worst: f64 = 0.0;
    for p in [
        [220.0, 0.0, 0.0],
        [220.0, 220.0, 0.0],
        [0.0, 0.0, 220.0],
        [220.0; 3],
    ] {
        for g in [[0.0; 3], [0.0, -9.81, 0.0]] {
            let case = LoadCase::pressures(p.iter().map(|p| p * MBAR).collect()).with_gravity(g);
            let (a, b) = (
                default.solve(&case).unwrap().tip_position(),
                fine.solve(&case).unwrap().tip_position(),
            );
            worst = worst.max((0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max));
        }
    }
    println!("default design: tip within {worst:.2e} m of 1000 steps");
    assert!(worst < 1e-6 * design.length, "{worst}");
}

#[test]
fn rk4_order_holds_across_section_boundaries() {
    // 20, 40, 80 steps split 1/17/2, 2/34/4, 4/68/8 over base, chambers and cap: exact doublings.
    let case =
        LoadCase::pressures(vec![232.0 * MBAR, 100.0 * MBAR, 0.0]).with_gravity([0.0, -9.81, 0.0]);
    let tip = |steps| {
        Simulator::new(
            &thick_walls_design(),
            &SolveOptions {
                steps,
                points: 2,
                tolerance: 1e-13,
                ..SolveOptions::default()
            },
        )
        .unwrap()
        .solve(&case)
        .unwrap()
        .tip_position()
    };
    let dist = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    let (a, b, c) = (tip(20), tip(40), tip(80));
    let order = (dist(a, b) / dist(b, c)).log2();
    println!(
        "default actuator: RK4 observed order {order:.3} (|Δ| {:.2e} → {:.2e} m)",
        dist(a, b),
        dist(b, c)
    );
    assert!((3.5..=4.5).contains(&order), "observed order {order}");
}

#[test]
fn conical_and_one_chamber_actuators_solve() {
    let text = softkin_sim::THICK_WALLS_TOML.replacen(
        "outer_radius = 0.0175 ",
        "outer_radius = [0.0175, 0.0125] ",
        1,
    );
    let cone = softkin_sim::Design::from_toml_str(&text).unwrap();
    let sim = Simulator::new(&cone, &SolveOptions::default()).unwrap();
    let sol = sim
        .solve(&LoadCase::pressures(vec![230.0 * MBAR, 0.0, 0.0]).with_gravity([0.0, 0.0, -9.81]))
        .unwrap();
    assert!(sol.tip_position()[0] < 0.0 && sol.tip_position()[1].abs() < 1e-12);
    // Path points at the local outer radius: 12.5 mm at the tip.
    let d: f64 = (0..3)
        .map(|k| (sol.paths[0][49][k] - sol.backbone[49][k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!((d - 0.0125).abs() < 1e-12, "{d}");
    // Curvature grows towards the narrower tip (constant moment, smaller EI).
    let chambered: Vec<f64> = sol
        .s
        .iter()
        .zip(&sol.curvature)
        .filter(|(&s, _)| cone.section_kind_at(s) == SectionKind::Chambered)
        .map(|(_, u)| bend(u))
        .collect();
    assert!(chambered.last().unwrap() > chambered.first().unwrap());

    let first = text.find("[[chambers]]").unwrap();
    let second = first + 1 + text[first + 1..].find("[[chambers]]").unwrap();
    let mesh = text.find("[mesh]").unwrap();
    let one = softkin_sim::Design::from_toml_str(&format!("{}{}", &text[..second], &text[mesh..]))
        .unwrap();
    let sol = Simulator::new(&one, &SolveOptions::default())
        .unwrap()
        .solve(&LoadCase::pressures(vec![230.0 * MBAR]))
        .unwrap();
    assert!(
        sol.tip_position()[0] < 0.0 && sol.tip_position()[1].abs() < 1e-12,
        "{:?}",
        sol.tip_position()
    );
}

#[test]
fn random_load_cases_converge_to_the_tolerance() {
    // Pressures to 1 bar, gravity in any direction to 2 g, tip forces to 2 N (~2× the weight):
    // tip angles beyond 90°; some cases need the load-stepping continuation.
    let sim = sim();
    let r = |a: f64| (-a, a);
    let pts = softkin_sim::latin_hypercube(
        40,
        &[
            (0.0, 1e5),
            (0.0, 1e5),
            (0.0, 1e5),
            r(20.0),
            r(20.0),
            r(20.0),
            r(2.0),
            r(2.0),
            r(2.0),
        ],
        3,
    );
    for p in &pts {
        let case = LoadCase {
            pressure: p[0..3].to_vec(),
            gravity: [p[3], p[4], p[5]],
            tip_force: [p[6], p[7], p[8]],
            tip_moment: [0.0; 3],
        };
        let sol = sim.solve(&case).unwrap_or_else(|e| panic!("{case:?}: {e}"));
        assert!(sol.residual <= 1e-10, "{case:?}: residual {}", sol.residual);
    }
}

/// designs/soft-slender.toml.
fn slender_design() -> softkin_sim::Design {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../designs/soft-slender.toml"
    ))
    .unwrap();
    softkin_sim::Design::from_toml_str(&text).unwrap()
}

/// The built-in simulator of designs/soft-slender.toml, default options.
fn slender_simulator() -> Simulator {
    Simulator::new(&slender_design(), &SolveOptions::default()).unwrap()
}

#[test]
fn solving_near_a_solution_gives_the_same_solution_in_fewer_iterations() {
    // The slender soft design, bent some 50° (the default design's solves take 2 iterations
    // from any start).
    let sim = slender_simulator();
    let case = LoadCase::pressures(vec![20e3, 8e3, 0.0]).with_gravity([0.0, -9.81, 0.0]);
    let cold = sim.solve(&case).unwrap();
    // A nearby case (a robot's next sweep: loads a little turned and changed).
    let near_case = LoadCase::pressures(vec![19.8e3, 8.1e3, 0.0]).with_gravity([0.2, -9.8, 0.1]);
    let near = sim.solve(&near_case).unwrap();
    let warm = sim.solve_near(&case, &near).unwrap();
    println!(
        "iterations: cold {}, near {}; residual {:e}",
        cold.iterations, warm.iterations, warm.residual
    );
    assert!(warm.residual <= 1e-10, "{}", warm.residual);
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {} iterations",
        warm.iterations,
        cold.iterations
    );
    // Both meet the tolerance: the same equilibrium to far below a micrometre.
    let (a, b) = (warm.tip_position(), cold.tip_position());
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    assert!(d < 1e-9, "{d}");
    // From its own solution the start already meets the tolerance: no iteration at all.
    assert_eq!(sim.solve_near(&case, &cold).unwrap().iterations, 0);
    // The cold solve needs the load continuation (the direct attempt from the straight rod
    // stalls); it reaches the equilibrium that a walk up the load in 16 even steps, each
    // started from the last, reaches too — and in fewer iterations than a walk in fixed 1, 4
    // and 16 load steps takes (~50).
    assert!(cold.iterations <= 20, "{} iterations", cold.iterations);
    let mut walk = sim.solve(&LoadCase::pressures(vec![0.0; 3])).unwrap();
    for k in 1..=16 {
        let t = k as f64 / 16.0;
        let step = LoadCase::pressures(case.pressure.iter().map(|p| p * t).collect())
            .with_gravity(case.gravity.map(|g| g * t));
        walk = sim.solve_near(&step, &walk).unwrap();
    }
    let w = walk.tip_position();
    let d = ((w[0] - b[0]).powi(2) + (w[1] - b[1]).powi(2) + (w[2] - b[2]).powi(2)).sqrt();
    assert!(d < 1e-9, "{d}");
    // A start that is no solution at all (NaN) falls back to the usual attempts.
    let mut broken = near.clone();
    broken.base_moment = [f64::NAN; 3];
    let fallback = sim.solve_near(&case, &broken).unwrap();
    assert_eq!(fallback.tip_position(), cold.tip_position());
}

#[test]
fn a_sweep_solves_every_case_as_a_cold_solve_does_in_a_fraction_of_the_iterations() {
    // The slender soft design under gravity, over its working range: every cold solve needs the
    // load continuation (~16 iterations); in a sweep most cases start from a neighbour.
    let sim = slender_simulator();
    let mut cases: Vec<LoadCase> = softkin_sim::latin_hypercube(80, &[(0.0, 25e3); 3], 7)
        .into_iter()
        .map(|p| LoadCase::pressures(p).with_gravity([0.0, -9.81, 0.0]))
        .collect();
    // A bad case in the middle is refused on its own; the others are not disturbed.
    cases.insert(40, LoadCase::pressures(vec![f64::NAN, 0.0, 0.0]));
    let swept = sim.solve_sweep(&cases, true);
    assert_eq!(swept.len(), cases.len());
    let (mut cold_iterations, mut warm_iterations) = (0, 0);
    for (i, (case, result)) in cases.iter().zip(&swept).enumerate() {
        if i == 40 {
            let e = result.as_ref().unwrap_err();
            assert!(matches!(e, SimError::BadLoad { .. }), "{e}");
            continue;
        }
        let warm = result.as_ref().unwrap_or_else(|e| panic!("case {i}: {e}"));
        let cold = sim.solve(case).unwrap();
        assert!(warm.residual <= 1e-10, "case {i}: {}", warm.residual);
        // The same equilibrium (both meet the tolerance) and the same outputs around it.
        let (a, b) = (warm.tip_position(), cold.tip_position());
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(d < 1e-9, "case {i}: tips {d} m apart");
        assert_eq!(warm.backbone.len(), cold.backbone.len());
        cold_iterations += cold.iterations;
        warm_iterations += warm.iterations;
    }
    println!("Jacobians: cold solves {cold_iterations}, sweep {warm_iterations}");
    assert!(
        warm_iterations * 4 < cold_iterations,
        "sweep {warm_iterations} vs cold {cold_iterations} Jacobians"
    );
    // Runs do not depend on the threads: sequential and parallel sweeps agree to the bit.
    let sequential = sim.solve_sweep(&cases, false);
    for (i, (a, b)) in swept.iter().zip(&sequential).enumerate() {
        match (a, b) {
            (Ok(a), Ok(b)) => assert_eq!(a.backbone, b.backbone, "case {i}"),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            _ => panic!("case {i}: one sweep solved it, the other did not"),
        }
    }
    // A sweep of one case is that case's solve.
    let one = sim.solve_sweep(&cases[..1], false);
    assert_eq!(
        one[0].as_ref().unwrap().backbone,
        sim.solve(&cases[0]).unwrap().backbone
    );
    assert!(sim.solve_sweep(&[], true).is_empty());
}

#[test]
fn simulator_can_be_shared_across_threads() {
    fn shared<T: Send + Sync>() {}
    shared::<Simulator>();
    shared::<softkin_sim::Solution>();
}
