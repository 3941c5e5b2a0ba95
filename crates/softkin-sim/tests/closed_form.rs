//! The rod solver against closed forms for a plain rod: the circle of a pure tip moment, the
//! large-deflection elastica of a dead tip load (Bisshopp & Drucker 1945), the small self-weight
//! deflection wL⁴/(8EI), global equilibrium and the RK4 convergence order.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use softkin_sim::{Design, LoadCase, Simulator, SolveOptions};
use std::f64::consts::PI;

const L: f64 = 1.0;
const R: f64 = 0.005;
const E: f64 = 2.0e8;
const NU: f64 = 0.3;

/// A slender plain rod (L/r = 200): extensibility and shear corrections are ~1e-5.
fn rod(density: f64) -> Design {
    Design::from_toml_str(&format!(
        "name = \"plain rod\"\nlength = {L:?}\nouter_radius = {R:?}\nbase_length = 0.0\n\
         cap_length = 0.0\n[body]\nyoungs_modulus = {E:?}\npoisson_ratio = {NU:?}\n\
         density = {density:?}\n"
    ))
    .expect("valid rod")
}

fn ei() -> f64 {
    E * PI * R.powi(4) / 4.0
}

fn opts(steps: usize, points: usize, tolerance: f64) -> SolveOptions {
    SolveOptions {
        steps,
        points,
        tolerance,
        ..SolveOptions::default()
    }
}

#[test]
fn section_of_plain_rod_is_a_disc() {
    let p = rod(1000.0).section_properties(0.5);
    assert!((p.bending_stiffness[0] / ei() - 1.0).abs() < 1e-14);
    assert!((p.bending_stiffness[1] / ei() - 1.0).abs() < 1e-14);
    assert_eq!(p.bending_stiffness[2], 0.0);
    assert!((p.axial_stiffness / (E * PI * R * R) - 1.0).abs() < 1e-14);
    assert!(
        (p.torsional_stiffness / (E / (2.0 * (1.0 + NU)) * PI * R.powi(4) / 2.0) - 1.0).abs()
            < 1e-14
    );
}

#[test]
fn pure_tip_moment_gives_a_circle() {
    let design = rod(0.0);
    // κL = 1.5 rad: a large deflection.
    let kappa = 1.5 / L;
    let case = LoadCase::default().with_tip_moment([0.0, kappa * ei(), 0.0]);
    let mut last = f64::INFINITY;
    for steps in [25, 50, 100, 200, 400] {
        let sim = Simulator::new(&design, &opts(steps, 41, 1e-12)).unwrap();
        let sol = sim.solve(&case).unwrap();
        let err = sol
            .s
            .iter()
            .zip(&sol.backbone)
            .map(|(&s, p)| {
                let want = [
                    (1.0 - (kappa * s).cos()) / kappa,
                    0.0,
                    (kappa * s).sin() / kappa,
                ];
                (0..3).map(|i| (p[i] - want[i]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max)
            / L;
        println!("circle, {steps} steps: max position error {err:.3e} L");
        assert!(
            err < last,
            "steps {steps}: error {err:e} did not decrease from {last:e}"
        );
        last = err;
        // Curvature is M/EI everywhere.
        for u in &sol.curvature {
            assert!(
                (u[1] / kappa - 1.0).abs() < 1e-9,
                "curvature {u:?}, wanted {kappa}"
            );
        }
    }
    assert!(
        last < 1e-9,
        "400 steps: max error {last:e} L, wanted < 1e-9 L"
    );
}

#[test]
fn dead_tip_load_matches_bisshopp_drucker() {
    // P·L²/EI = 1 perpendicular to the axis: tip deflection 0.30172·L (Bisshopp & Drucker 1945,
    // inextensible elastica). The rod here is extensible and shearable; for L/r = 200 the
    // correction is P/(EA) ≈ r²/(4L²) ≈ 6e-6 and P/(kGA) ≈ 2e-5 of the length.
    let design = rod(0.0);
    let p = ei() / (L * L);
    let case = LoadCase::default().with_tip_force([-p, 0.0, 0.0]);
    let sol = Simulator::new(&design, &opts(200, 11, 1e-12))
        .unwrap()
        .solve(&case)
        .unwrap();
    let tip = sol.tip_position();
    let deflection = -tip[0] / L;
    let rel = (deflection / 0.30172 - 1.0).abs();
    println!(
        "elastica PL²/EI = 1: tip deflection {deflection:.6} L (Bisshopp–Drucker 0.30172 L, rel. \
         error {rel:.2e}), axial {:.6} L, {} iterations, residual {:.1e}",
        tip[2] / L,
        sol.iterations,
        sol.residual
    );
    assert!(
        rel < 1e-3,
        "tip deflection {deflection} L, wanted 0.30172 L"
    );
    assert!(tip[1].abs() < 1e-12);
}

#[test]
fn small_self_weight_gives_wl4_over_8ei() {
    let rho = 1000.0;
    let design = rod(rho);
    let w_per_g = rho * PI * R * R;
    // Tip deflection 1e-4·L under the Euler–Bernoulli formula.
    let g = 1e-4 * L * 8.0 * ei() / (w_per_g * L.powi(4));
    let case = LoadCase::default().with_gravity([0.0, -g, 0.0]);
    let sol = Simulator::new(&design, &opts(100, 11, 1e-12))
        .unwrap()
        .solve(&case)
        .unwrap();
    let w = w_per_g * g;
    let want_eb = w * L.powi(4) / (8.0 * ei());
    // Timoshenko's shear correction w·L²/(2·k·G·A).
    let p = design.section_properties(0.5);
    let want_t = want_eb + w * L * L / (2.0 * p.shear_stiffness);
    let got = -sol.tip_position()[1];
    println!(
        "self-weight: tip deflection {got:.9e} m, wL⁴/8EI = {want_eb:.9e} (rel {:.2e}), with shear \
         {want_t:.9e} (rel {:.2e})",
        (got / want_eb - 1.0).abs(),
        (got / want_t - 1.0).abs()
    );
    assert!((got / want_eb - 1.0).abs() < 1e-3);
    assert!((got / want_t - 1.0).abs() < 1e-5);
}

#[test]
fn base_reaction_balances_the_applied_loads() {
    let rho = 1000.0;
    let design = rod(rho);
    let sim = Simulator::new(&design, &opts(100, 201, 1e-12)).unwrap();
    let g = [0.3, -9.81, 1.0];
    let f = [0.02, 0.01, -0.03];
    let m = [0.001, -0.002, 0.0005];
    let sol = sim
        .solve(
            &LoadCase::default()
                .with_gravity(g)
                .with_tip_force(f)
                .with_tip_moment(m),
        )
        .unwrap();
    let mass = design.mass();
    let force_scale = ei() / (L * L);
    for i in 0..3 {
        let want = f[i] + mass * g[i];
        let err = (sol.base_force[i] - want).abs() / force_scale;
        assert!(
            err < 1e-10,
            "base force[{i}] {} N, wanted {want} N",
            sol.base_force[i]
        );
    }
    // Moment about the origin: M + p(L) × F + ∫ p(s) × ρA g ds (Simpson on the backbone; the
    // section is symmetric so the mass centroid is on the axis).
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let w = rho * PI * R * R;
    let wg = [w * g[0], w * g[1], w * g[2]];
    let n = sol.backbone.len() - 1;
    let h = L / n as f64;
    let mut want = m;
    let tip = cross(sol.tip_position(), f);
    for i in 0..3 {
        want[i] += tip[i];
    }
    for (k, p) in sol.backbone.iter().enumerate() {
        let wt = if k == 0 || k == n {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        } * h
            / 3.0;
        let c = cross(*p, wg);
        for i in 0..3 {
            want[i] += wt * c[i];
        }
    }
    for i in 0..3 {
        let err = (sol.base_moment[i] - want[i]).abs() / (ei() / L);
        assert!(
            err < 1e-8,
            "base moment[{i}] {} N·m, wanted {} N·m",
            sol.base_moment[i],
            want[i]
        );
    }
    // Without distributed loads the moment balance is exact to the solver tolerance.
    let sol = sim
        .solve(&LoadCase::default().with_tip_force(f).with_tip_moment(m))
        .unwrap();
    let tip = cross(sol.tip_position(), f);
    for i in 0..3 {
        let err = (sol.base_moment[i] - m[i] - tip[i]).abs() / (ei() / L);
        assert!(err < 1e-10, "base moment[{i}]: error {err:e} (scaled)");
    }
}

#[test]
fn rk4_converges_at_fourth_order() {
    // Large deflection under a combined tip force and moment, out of plane, tip position
    // differences between successive step doublings.
    let design = rod(1000.0);
    let case = LoadCase::default()
        .with_tip_force([-0.8 * ei(), 0.3 * ei(), 0.0])
        .with_tip_moment([0.2 * ei(), -0.5 * ei(), 0.1 * ei()])
        .with_gravity([0.0, -0.5 * ei() / (1000.0 * PI * R * R), 0.0]);
    let tip = |steps| {
        Simulator::new(&design, &opts(steps, 2, 1e-13))
            .unwrap()
            .solve(&case)
            .unwrap()
            .tip_position()
    };
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let (a, b, c) = (tip(12), tip(24), tip(48));
    let order = (dist(a, b) / dist(b, c)).log2();
    println!(
        "RK4 observed order {order:.3} (|Δ| {:.3e} → {:.3e} m), tip {c:?}",
        dist(a, b),
        dist(b, c)
    );
    assert!((3.5..=4.5).contains(&order), "observed order {order}");
}
