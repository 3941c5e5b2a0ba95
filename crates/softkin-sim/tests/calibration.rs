//! The `[calibration]` terms of the rod model and their fit to reference tip poses
//! (`softkin_sim::calibrate`): what the terms do to a solve (closed forms), that the fit recovers
//! known terms, and that data which cannot determine them is refused, naming the terms.

use softkin_sim::{
    calibrate, default_design, CalibrateError, CalibrateOptions, Calibration, Design, LoadCase,
    MaterialModel, Reference, SectionKind, Simulator, SolveOptions,
};

const MBAR: f64 = 100.0;

/// The built-in design without its calibration: the terms below are the tests' own.
fn uncalibrated_default() -> Design {
    let mut d = default_design();
    d.calibration = None;
    d
}

/// The uncalibrated default design with linear-elastic materials of the same small-strain
/// moduli: the closed forms below (curvature ∝ force/stiffness factor) are exact for the linear
/// section law; the hyperelastic law bends them by its strain dependence (tested in
/// `section_law.rs`).
fn linear_default() -> Design {
    let mut d = uncalibrated_default();
    for m in std::iter::once(&mut d.body).chain(d.cap.iter_mut()) {
        m.model = MaterialModel::LinearElastic {
            youngs_modulus: m.youngs_modulus(),
        };
    }
    d
}

fn with_terms(d: &Design, b: f64, a: f64, f: f64, g: f64) -> Design {
    with_coupled_terms(d, b, a, f, g, 0.0)
}

fn with_coupled_terms(d: &Design, b: f64, a: f64, f: f64, g: f64, h: f64) -> Design {
    let mut d = d.clone();
    d.calibration = Some(Calibration {
        bending_stiffness: b,
        axial_stiffness: a,
        chamber_force: f,
        chamber_force_growth: g,
        chamber_force_coupling: h,
        provenance: None,
    });
    d
}

/// Curvature and axial strain at the middle of the chambered part.
fn mid_strains(d: &Design, case: &LoadCase) -> (f64, f64) {
    let sol = Simulator::new(d, &SolveOptions::default())
        .unwrap()
        .solve(case)
        .unwrap();
    let (a, b) = d.chambered_range();
    let mid = 0.5 * (a + b);
    let k = sol
        .s
        .iter()
        .enumerate()
        .min_by(|x, y| (x.1 - mid).abs().total_cmp(&(y.1 - mid).abs()))
        .unwrap()
        .0;
    assert_eq!(d.section_kind_at(sol.s[k]), SectionKind::Chambered);
    let u = sol.curvature[k];
    (u[0].hypot(u[1]), sol.strain[k][2] - 1.0)
}

#[test]
fn terms_scale_curvature_and_stretch_as_the_closed_form_says() {
    // One chamber, no gravity: the material carries F = c·p·A·(1 + g·p/E) at the chamber
    // centroid, so the (constant) curvature is F·r_c/(b·E·I) and the axial strain F/(a·E·A):
    // against the uncalibrated rod, exactly c(1 + g·p/E)/b and c(1 + g·p/E)/a (linear law).
    let d = linear_default();
    let p = 230.0 * MBAR;
    let case = LoadCase::pressures(vec![p, 0.0, 0.0]);
    let (k0, e0) = mid_strains(&d, &case);
    let (b, a, c, g) = (0.7, 1.3, 1.2, 2.5);
    let (k1, e1) = mid_strains(&with_terms(&d, b, a, c, g), &case);
    let force = c * (1.0 + g * p / d.body.youngs_modulus());
    println!("curvature {k0:.6} → {k1:.6} 1/m, axial strain {e0:.3e} → {e1:.3e}");
    assert!(
        (k1 / k0 - force / b).abs() < 1e-9 * force / b,
        "curvature ratio {} against {}",
        k1 / k0,
        force / b
    );
    assert!(
        (e1 / e0 - force / a).abs() < 1e-9 * force / a,
        "strain ratio {} against {}",
        e1 / e0,
        force / a
    );
    // The identity changes nothing, to the last digit.
    let same = mid_strains(&with_terms(&d, 1.0, 1.0, 1.0, 0.0), &case);
    assert_eq!(same, (k0, e0));
    // The coupling leaves a chamber alone untouched, to the last digit.
    let alone = mid_strains(&with_coupled_terms(&d, b, a, c, g, 0.8), &case);
    assert_eq!(alone, (k1, e1));
}

#[test]
fn the_coupling_takes_the_neighbours_pressure_off_each_chamber_force() {
    // Chambers 0 and 1 at p each: each force is c·p·A·(1 + g·p/E − h·p/E), so curvature and axial
    // strain scale by c(1 + (g − h)·p/E)/b and /a against the uncalibrated rod (linear law); with
    // p in chamber 0 and 2p in chamber 1 the forces differ, (1 + (g·p − 2h·p)/E) and
    // (1 + (2g·p − h·p)/E), and so does the direction of the bend.
    let d = linear_default();
    let p = 200.0 * MBAR;
    let e = d.body.youngs_modulus();
    let (b, a, c, g, h) = (0.9, 1.2, 1.1, 3.0, 1.5);
    let case = LoadCase::pressures(vec![p, p, 0.0]);
    let (k0, e0) = mid_strains(&d, &case);
    let (k1, e1) = mid_strains(&with_coupled_terms(&d, b, a, c, g, h), &case);
    let force = c * (1.0 + (g - h) * p / e);
    assert!(
        (k1 / k0 - force / b).abs() < 1e-9 * force / b,
        "curvature ratio {} against {}",
        k1 / k0,
        force / b
    );
    assert!(
        (e1 / e0 - force / a).abs() < 1e-9 * force / a,
        "strain ratio {} against {}",
        e1 / e0,
        force / a
    );
    // Unequal pressures: the uncalibrated rod with the pressures scaled by the two factors is
    // the calibrated one (chamber i's force is its pressure times its factor).
    let cal = with_coupled_terms(&d, 1.0, 1.0, c, g, h);
    let t = cal.calibration.as_ref().unwrap();
    let (f0, f1) = (
        t.chamber_force_factor(p, 2.0 * p, e),
        t.chamber_force_factor(2.0 * p, p, e),
    );
    assert!((f0 - c * (1.0 + (g * p - 2.0 * h * p) / e)).abs() < 1e-15);
    assert!((f1 - c * (1.0 + (2.0 * g * p - h * p) / e)).abs() < 1e-15);
    let sim = |d: &Design, pr: Vec<f64>| {
        Simulator::new(d, &SolveOptions::default())
            .unwrap()
            .solve(&LoadCase::pressures(pr))
            .unwrap()
            .tip_position()
    };
    let want = sim(&d, vec![p * f0, 2.0 * p * f1, 0.0]);
    let got = sim(&cal, vec![p, 2.0 * p, 0.0]);
    let diff = (0..3).map(|i| (got[i] - want[i]).abs()).fold(0.0, f64::max);
    assert!(diff < 1e-9, "{got:?} against {want:?}");
    // Floored at 0: a coupling that would turn a chamber's force around leaves it at zero.
    assert_eq!(t.chamber_force_factor(p, 100.0 * p, e), 0.0);
}

#[test]
fn terms_parse_validate_round_trip_and_leave_the_hash() {
    let d = softkin_sim::thick_walls_design();
    let text = format!(
        "{}\n[calibration]\nbending_stiffness = 0.8\nchamber_force_growth = 1.5\n\n\
         [calibration.provenance]\ndataset = \"fea.json\"\nsamples = 12\ntip_error_mean = 0.004\n",
        softkin_sim::THICK_WALLS_TOML
    );
    let c = Design::from_toml_str(&text).unwrap();
    let t = c.calibration.as_ref().unwrap();
    assert_eq!(
        (
            t.bending_stiffness,
            t.axial_stiffness,
            t.chamber_force,
            t.chamber_force_growth,
            t.chamber_force_coupling
        ),
        (0.8, 1.0, 1.0, 1.5, 0.0),
        "absent factors are 1, absent growth and coupling 0"
    );
    let p = t.provenance.as_ref().unwrap();
    assert_eq!(
        (p.dataset.as_str(), p.samples, p.tip_error_mean),
        ("fea.json", 12, Some(0.004))
    );
    assert_eq!(
        c.physics_hash(),
        d.physics_hash(),
        "calibration is not physics"
    );
    let back = Design::from_toml_str(&c.to_toml_string()).unwrap();
    assert_eq!(back, c);
    for (key, bad, word) in [
        ("bending_stiffness", "-0.5", "positive"),
        ("axial_stiffness", "0.0", "positive"),
        ("chamber_force", "-1.0", "positive"),
        ("chamber_force_growth", "-0.1", "fall"),
        ("chamber_force_coupling", "-0.2", "neighbours"),
    ] {
        let t = format!(
            "{}\n[calibration]\n{key} = {bad}\n",
            softkin_sim::THICK_WALLS_TOML
        );
        let e = Design::from_toml_str(&t).unwrap_err();
        let full = format!("calibration.{key}");
        assert_eq!(e.key(), Some(full.as_str()), "{e}");
        assert!(e.to_string().contains(word), "{e}");
    }
    let t = format!(
        "{}\n[calibration]\nbending = 0.5\n",
        softkin_sim::THICK_WALLS_TOML
    );
    let e = Design::from_toml_str(&t).unwrap_err();
    assert_eq!(e.key(), Some("calibration.bending"), "{e}");
}

/// Reference samples made by the rod with known terms: pressure sweeps with and without gravity,
/// two load levels per solve.
fn references(truth: &Design, gravity: bool) -> Vec<Reference> {
    let sim = Simulator::new(truth, &SolveOptions::default()).unwrap();
    let combos = [
        [150.0, 0.0, 0.0],
        [0.0, 200.0, 40.0],
        [120.0, 120.0, 0.0],
        [60.0, 0.0, 210.0],
        [200.0, 80.0, 150.0],
        [30.0, 170.0, 90.0],
    ];
    let mut out = Vec::new();
    for (i, c) in combos.iter().enumerate() {
        for level in [0.5, 1.0] {
            let g = if gravity && i % 2 == 1 {
                [0.0, -9.81, 0.0]
            } else {
                [0.0; 3]
            };
            let p: Vec<f64> = c.iter().map(|x| x * MBAR * level).collect();
            let sol = sim
                .solve(&LoadCase::pressures(p.clone()).with_gravity(g))
                .unwrap();
            out.push(Reference {
                id: format!("case-{i:04}@{level:.2}"),
                solve: format!("case-{i:04}"),
                pressure: p,
                gravity: g,
                tip_position: sol.tip_position(),
                tip_tangent: sol.tip_tangent(),
            });
        }
    }
    out
}

#[test]
fn the_fit_recovers_known_terms() {
    let d = uncalibrated_default();
    let truth = with_coupled_terms(&d, 0.75, 1.4, 1.25, 3.0, 1.2);
    let refs = references(&truth, true);
    let fit = calibrate(&d, &refs, &CalibrateOptions::default()).unwrap();
    let t = &fit.terms;
    println!(
        "fitted {:.8} {:.8} {:.8} {:.8} {:.8} in {} evaluations, rms {:.1e}",
        t.bending_stiffness,
        t.axial_stiffness,
        t.chamber_force,
        t.chamber_force_growth,
        t.chamber_force_coupling,
        fit.iterations,
        fit.rms
    );
    for (got, want, name) in [
        (t.bending_stiffness, 0.75, "bending_stiffness"),
        (t.axial_stiffness, 1.4, "axial_stiffness"),
        (t.chamber_force, 1.25, "chamber_force"),
        (t.chamber_force_growth, 3.0, "chamber_force_growth"),
        (t.chamber_force_coupling, 1.2, "chamber_force_coupling"),
    ] {
        assert!(
            (got - want).abs() < 1e-5 * want,
            "{name}: {got} against {want}"
        );
    }
    let worst = fit.fitted.iter().map(|e| e.position).fold(0.0, f64::max);
    assert!(worst < 1e-8, "worst tip error {worst} m");
    let before = fit
        .fitted_uncalibrated
        .iter()
        .map(|e| e.position)
        .fold(0.0, f64::max);
    assert!(
        before > 1e-3,
        "the uncalibrated rod should be off: {before} m"
    );
}

#[test]
fn the_growth_stays_at_zero_when_the_force_is_proportional() {
    let d = uncalibrated_default();
    let truth = with_terms(&d, 1.1, 0.9, 0.95, 0.0);
    let fit = calibrate(&d, &references(&truth, true), &CalibrateOptions::default()).unwrap();
    assert!(
        fit.terms.chamber_force_growth.abs() < 1e-6,
        "{:?}",
        fit.terms
    );
    assert!(
        fit.terms.chamber_force_coupling.abs() < 1e-6,
        "{:?}",
        fit.terms
    );
    assert!(
        (fit.terms.bending_stiffness - 1.1).abs() < 1e-5,
        "{:?}",
        fit.terms
    );
}

#[test]
fn data_that_cannot_separate_the_terms_is_refused() {
    // Exactly degenerate with the linear section law (the hyperelastic one separates the terms
    // weakly, through its strain dependence).
    let d = linear_default();
    let truth = with_terms(&d, 0.8, 1.0, 1.0, 0.0);
    // Without gravity a stiffer section and a weaker chamber force bend alike.
    let e = calibrate(&d, &references(&truth, false), &CalibrateOptions::default()).unwrap_err();
    match &e {
        CalibrateError::Undetermined(msg) => {
            assert!(msg.contains("bending_stiffness"), "{msg}");
            assert!(msg.contains("chamber_force"), "{msg}");
        }
        other => panic!("wanted Undetermined, got {other}"),
    }
    // One solve is too few.
    let refs: Vec<Reference> = references(&truth, true).into_iter().take(2).collect();
    let e = calibrate(&d, &refs, &CalibrateOptions::default()).unwrap_err();
    assert!(matches!(e, CalibrateError::Undetermined(_)), "{e}");
    // A non-finite number is named with its sample.
    let mut refs = references(&truth, true);
    refs[3].tip_position[1] = f64::NAN;
    let e = calibrate(&d, &refs, &CalibrateOptions::default()).unwrap_err();
    assert!(
        e.to_string().starts_with(&format!("sample {}", refs[3].id)),
        "{e}"
    );
    // So is a sample with the wrong number of pressures.
    let mut refs = references(&truth, true);
    refs[0].pressure.pop();
    let e = calibrate(&d, &refs, &CalibrateOptions::default()).unwrap_err();
    assert!(e.to_string().contains("2 pressures"), "{e}");
}
