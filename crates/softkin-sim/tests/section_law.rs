//! The rod's hyperelastic section law (`softkin_sim::section`): the area moments of the holed
//! sections against the closed-form section properties and a quadrature, the quintic fibre law
//! against the material's uniaxial stress, and rods under pure tension and a pure moment against
//! the equilibrium of the same fibre law integrated independently (a 1-D quadrature over the
//! disc).

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use softkin_sim::{
    area_moments, default_design, uniaxial_stress, Design, FibreLaw, LoadCase, Material,
    MaterialModel, SectionKind, Simulator, SolveOptions, FIBRE_STRAIN_RANGE,
};
use std::f64::consts::PI;

fn soft_bores() -> Design {
    Design::from_toml_str(include_str!("../../../designs/soft-bores.toml")).unwrap()
}

#[test]
fn low_moments_are_the_section_properties() {
    for (design, kind) in [
        (default_design(), SectionKind::Chambered),
        (soft_bores(), SectionKind::Chambered),
        (soft_bores(), SectionKind::Base),
        (soft_bores(), SectionKind::Cap),
    ] {
        let s = 0.5 * design.length;
        let mu = area_moments(&design, kind, s);
        let p = design.section_properties_of(kind, s);
        let a = p.area;
        let [xb, yb] = p.centroid;
        let [ixx, iyy, ixy] = p.second_moment;
        let scale = design.outer_radius_at(s);
        let close = |got: f64, want: f64, size: f64| (got - want).abs() <= 1e-12 * size;
        assert!(close(mu[0][0], a, scale * scale));
        assert!(close(mu[1][0], a * yb, scale.powi(3)));
        assert!(close(mu[0][1], a * xb, scale.powi(3)));
        assert!(
            close(mu[2][0], ixx + a * yb * yb, scale.powi(4)),
            "{kind:?}"
        );
        assert!(
            close(mu[0][2], iyy + a * xb * xb, scale.powi(4)),
            "{kind:?}"
        );
        assert!(
            close(mu[1][1], ixy + a * xb * yb, scale.powi(4)),
            "{kind:?}"
        );
    }
}

#[test]
fn high_moments_match_a_quadrature_of_the_holed_section() {
    // Sector chambers (the default design) and circular bores, with chamber 0 rotated off the
    // axes so that odd moments do not vanish by symmetry.
    for mut design in [default_design(), soft_bores()] {
        design.chambers[0].angle += 0.3;
        design.chambers.truncate(2);
        let s = 0.5 * design.length;
        let mu = area_moments(&design, SectionKind::Chambered, s);
        let r = design.outer_radius_at(s);
        // Midpoint rule on a polar grid, inside the material.
        let (nr, nt) = (1200, 2400);
        let mut q = [[0.0; 7]; 7];
        for i in 0..nr {
            let rho = r * (i as f64 + 0.5) / nr as f64;
            for j in 0..nt {
                let t = 2.0 * PI * (j as f64 + 0.5) / nt as f64;
                if design.chambers.iter().any(|c| c.contains(rho, t)) {
                    continue;
                }
                let w = rho * (r / nr as f64) * (2.0 * PI / nt as f64);
                let (x, y) = (rho * t.cos(), rho * t.sin());
                for a in 0..7 {
                    for b in 0..7 - a {
                        q[a][b] += w * y.powi(a as i32) * x.powi(b as i32);
                    }
                }
            }
        }
        for a in 0..7 {
            for b in 0..7 - a {
                let size = PI * r.powi((a + b + 2) as i32);
                let err = (mu[a][b] - q[a][b]).abs() / size;
                assert!(
                    err < 2e-4,
                    "{}: moment y^{a} x^{b}: {} vs quadrature {} ({err:.1e})",
                    design.name,
                    mu[a][b],
                    q[a][b]
                );
            }
        }
    }
}

#[test]
fn the_fibre_law_follows_the_material_over_its_range() {
    let d = soft_bores();
    for m in [d.body, d.cap.unwrap()] {
        let law = FibreLaw::of(&m);
        assert!(!law.is_linear());
        let e_mod = m.youngs_modulus();
        let c10 = match m.model {
            MaterialModel::Yeoh { c10, .. } | MaterialModel::NeoHookean { c10 } => c10,
            MaterialModel::LinearElastic { .. } => unreachable!(),
        };
        // The rod's stress is the material's, scaled to the small-strain modulus E.
        let want = |e: f64| uniaxial_stress(&m, 1.0 + e) * e_mod / (6.0 * c10);
        let [lo, hi] = FIBRE_STRAIN_RANGE;
        let peak = want(lo).abs().max(want(hi).abs());
        let mut worst = 0.0f64;
        for i in 0..=1000 {
            let e = lo + (hi - lo) * i as f64 / 1000.0;
            worst = worst.max((law.stress(e) - want(e)).abs() / peak);
        }
        println!(
            "{:?}: b = {:?}, worst stress error {worst:.2e} of the peak",
            m.model, law.b
        );
        assert!(worst < 3e-3, "{worst}");
        // Small strain: the linear law, to first order.
        assert!((law.stress(1e-7) / (e_mod * 1e-7) - 1.0).abs() < 1e-6);
        // Rising everywhere a fibre can be, far beyond the range.
        for i in 0..=1000 {
            let e = -0.99 + 6.0 * i as f64 / 1000.0;
            assert!(
                law.tangent(e) > 0.5 * e_mod,
                "slope {} at {e}",
                law.tangent(e)
            );
        }
        // Softer in tension, stiffer in compression, like the material.
        assert!(law.tangent(0.3) < 0.8 * e_mod && law.tangent(-0.25) > 1.5 * e_mod);
    }
    let steel = Material {
        model: MaterialModel::LinearElastic {
            youngs_modulus: 2e11,
        },
        poisson_ratio: 0.3,
        density: 7800.0,
    };
    assert!(FibreLaw::of(&steel).is_linear());
    assert_eq!(FibreLaw::of(&steel).stress(0.1), 2e10);
}

/// A plain rod of Ecoflex (the soft designs' body law), radius `r`, length `l`, no weight.
fn ecoflex_rod(l: f64, r: f64) -> Design {
    let body = soft_bores().body;
    let MaterialModel::Yeoh { c10, c20, c30 } = body.model else {
        unreachable!()
    };
    Design::from_toml_str(&format!(
        "name = \"ecoflex rod\"\nlength = {l:?}\nouter_radius = {r:?}\nbase_length = 0.0\n\
         cap_length = 0.0\n[body]\nyeoh = [{c10:?}, {c20:?}, {c30:?}]\npoisson_ratio = {:?}\n\
         density = 0.0\n",
        body.poisson_ratio
    ))
    .unwrap()
}

/// ∫ f(x) dA over the disc of radius r, by x = r·sin φ (strip width 2r·cos φ) and Simpson's rule.
fn disc_integral(r: f64, f: impl Fn(f64) -> f64) -> f64 {
    let n = 4000;
    let h = PI / n as f64;
    let g = |phi: f64| {
        let c = phi.cos();
        f(r * phi.sin()) * 2.0 * r * r * c * c
    };
    let mut s = g(-0.5 * PI) + g(0.5 * PI);
    for i in 1..n {
        s += g(-0.5 * PI + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

#[test]
fn pure_tension_stretches_by_the_fibre_law() {
    let (l, r) = (0.1, 0.005);
    let design = ecoflex_rod(l, r);
    let law = FibreLaw::of(&design.body);
    let area = PI * r * r;
    let sim = Simulator::new(&design, &SolveOptions::default()).unwrap();
    for strain in [0.05, 0.3, -0.2] {
        // The force that stretches every fibre by `strain`.
        let force = law.stress(strain) * area;
        let sol = sim
            .solve(&LoadCase::default().with_tip_force([0.0, 0.0, force]))
            .unwrap();
        let tip = sol.tip_position();
        println!("strain {strain}: force {force:.4} N, tip z {:.9} m", tip[2]);
        assert!((tip[2] - (1.0 + strain) * l).abs() < 1e-12, "{tip:?}");
        for e in sol.fibre_strain {
            assert!((e - strain).abs() < 1e-12, "{:?}", sol.fibre_strain);
        }
        // Against the linear law: a 30 % stretch needs a fifth less force (Yeoh: 0.804).
        if strain == 0.3 {
            let ratio = force / (design.body.youngs_modulus() * area * strain);
            assert!((0.79..0.82).contains(&ratio), "{ratio}");
        }
    }
}

#[test]
fn simulate_refuses_strains_beyond_the_range_unless_allowed() {
    let (l, r) = (0.1, 0.005);
    let design = ecoflex_rod(l, r);
    let law = FibreLaw::of(&design.body);
    let area = PI * r * r;
    let sim = Simulator::new(&design, &SolveOptions::default()).unwrap();
    // Pure tension strains every fibre alike: just inside, just beyond each end of the range.
    let [lo, hi] = FIBRE_STRAIN_RANGE;
    let strains = [hi - 0.01, hi + 0.01, lo + 0.01, lo - 0.01];
    let cases: Vec<(String, LoadCase)> = strains
        .iter()
        .map(|&e| {
            let force = law.stress(e) * area;
            (
                format!("e{e:+.2}"),
                LoadCase::default().with_tip_force([0.0, 0.0, force]),
            )
        })
        .collect();
    let (samples, failed) = sim.simulate(&cases, &|| {});
    let ids: Vec<&str> = samples.iter().map(|s| s.id.as_str()).collect();
    assert_eq!(ids, ["e+0.49", "e-0.29"]);
    let refused: Vec<&str> = failed.iter().map(|f| f.id.as_str()).collect();
    assert_eq!(refused, ["e+0.51", "e-0.31"]);
    assert!(
        failed[0]
            .reason
            .starts_with("fibres strain from +51.0 % to +51.0 %, beyond the rod model's range")
            && failed[0].reason.contains("(-30 % to +50 %"),
        "{}",
        failed[0].reason
    );
    // Allowed, the same cases are all kept and the two beyond are listed with their strains.
    let out = sim.simulate_with(&cases, true, &|| {});
    assert!(out.failed.is_empty());
    assert_eq!(out.samples.len(), 4);
    let beyond: Vec<&str> = out.beyond_range.iter().map(|b| b.0.as_str()).collect();
    assert_eq!(beyond, ["e+0.51", "e-0.31"]);
    for (b, e) in out.beyond_range.iter().zip([hi + 0.01, lo - 0.01]) {
        assert!(
            (b.1[0] - e).abs() < 1e-9 && (b.1[1] - e).abs() < 1e-9,
            "{b:?}"
        );
    }
}

#[test]
fn pure_moment_bends_a_circle_of_the_integrated_law() {
    // Outer fibres at +-30 %: the neutral axis moves to the compressed side and the rod
    // lengthens (tension is the softer side).
    let (l, r) = (0.05, 0.01);
    let design = ecoflex_rod(l, r);
    let law = FibreLaw::of(&design.body);
    let sim = Simulator::new(&design, &SolveOptions::default()).unwrap();
    // Equilibrium of the section by a 1-D quadrature: e = ε − κ·x, N = 0, M₂ = −∫σ·x dA = M.
    let kappa = 30.0;
    let n_of = |eps: f64, k: f64| disc_integral(r, |x| law.stress(eps - k * x));
    let m_of = |eps: f64, k: f64| -disc_integral(r, |x| law.stress(eps - k * x) * x);
    // ε with N = 0 at this curvature (secant iteration), and the moment that holds it.
    let (mut a, mut b) = (0.0, 0.01);
    let (mut fa, mut fb) = (n_of(a, kappa), n_of(b, kappa));
    for _ in 0..60 {
        if (fb - fa).abs() < 1e-300 {
            break;
        }
        let c = b - fb * (b - a) / (fb - fa);
        (a, fa) = (b, fb);
        b = c;
        fb = n_of(b, kappa);
        if (b - a).abs() < 1e-15 {
            break;
        }
    }
    let eps = b;
    let moment = m_of(eps, kappa);
    let sol = sim
        .solve(&LoadCase::default().with_tip_moment([0.0, moment, 0.0]))
        .unwrap();
    println!("kappa {kappa} 1/m: axial strain {eps:.6e}, moment {moment:.6e} N m");
    assert!(
        eps > 0.01,
        "the neutral axis should shift: axial strain {eps}"
    );
    for (k, u) in sol.curvature.iter().enumerate() {
        assert!(
            (u[1] - kappa).abs() < 1e-8 * kappa,
            "curvature {u:?} at {k}"
        );
        assert!(
            (sol.strain[k][2] - 1.0 - eps).abs() < 1e-9,
            "{:?}",
            sol.strain[k]
        );
    }
    // The outer fibres, reported for the strain guard: ε ± κ·r.
    let [lo, hi] = sol.fibre_strain;
    assert!((lo - (eps - kappa * r)).abs() < 1e-9 && (hi - (eps + kappa * r)).abs() < 1e-9);
    // The circle: p(s) = (1 + ε)/κ·(1 − cos κs, 0, sin κs).
    let err = sol
        .s
        .iter()
        .zip(&sol.backbone)
        .map(|(&s, p)| {
            let c = (1.0 + eps) / kappa;
            let want = [c * (1.0 - (kappa * s).cos()), 0.0, c * (kappa * s).sin()];
            (0..3).map(|i| (p[i] - want[i]).powi(2)).sum::<f64>().sqrt()
        })
        .fold(0.0, f64::max);
    // RK4 at the default 50 steps over this 86 deg bend: 1.7e-9 of the length (100 steps: 1e-10).
    assert!(err < 1e-8 * l, "circle error {err:e} m");
}
