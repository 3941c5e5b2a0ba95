//! The built-in design against its committed CalculiX reference (`data/fea/bending-actuator.json`,
//! embedded as `DEFAULT_FEA_DATASET_JSON`): the dataset is FEA of this design, the design's
//! `[calibration]` was fitted to exactly these bytes, and the calibrated rod reproduces the solves
//! held out of the fit to the bounds asked of the built-in design — tip within 1 % of the length on
//! average and 3 % at worst, tip tangent within 2° on average — where the uncalibrated rod does
//! not.

use softkin::Dataset;
use softkin_sim::design::fnv1a64;
use softkin_sim::{default_design, tip_errors, Reference, SolveOptions, DEFAULT_FEA_DATASET_JSON};
use std::collections::BTreeSet;

/// The dataset's samples as calibration references, split (fitted, held out) by
/// `source.holdout`.
fn references() -> (Dataset, Vec<Reference>, Vec<Reference>) {
    let loaded = Dataset::from_json_str(DEFAULT_FEA_DATASET_JSON).unwrap();
    assert!(loaded.rejected.is_empty(), "{:?}", loaded.rejected);
    let ds = loaded.dataset;
    let holdout: BTreeSet<String> = ds.source.to_value()["holdout"]
        .as_array()
        .expect("the reference records its held-out solves")
        .iter()
        .map(|v| v.as_str().unwrap().to_owned())
        .collect();
    let (mut fit, mut held) = (Vec::new(), Vec::new());
    for s in &ds.samples {
        let r = Reference::from_sample(s).unwrap();
        if holdout.contains(&r.solve) {
            held.push(r);
        } else {
            fit.push(r);
        }
    }
    (ds, fit, held)
}

#[test]
fn the_reference_is_fea_of_the_built_in_design_and_its_calibration_was_fitted_to_it() {
    let design = default_design();
    let (ds, fit, held) = references();
    assert_eq!(ds.source.to_value()["kind"], "fea");
    assert_eq!(
        ds.source.to_value()["design_hash"].as_str(),
        Some(design.physics_hash().as_str()),
        "the committed FEA is of another design than the built-in one"
    );
    let p = design
        .calibration
        .as_ref()
        .and_then(|c| c.provenance.as_ref())
        .expect("the built-in design records its calibration's provenance");
    assert_eq!(p.dataset, "data/fea/bending-actuator.json");
    assert_eq!(
        p.dataset_hash,
        fnv1a64(DEFAULT_FEA_DATASET_JSON.as_bytes()),
        "the dataset changed since the calibration: run softkin calibrate again (data/fea/README.md)"
    );
    let solves = |r: &[Reference]| r.iter().map(|r| r.solve.clone()).collect::<BTreeSet<_>>();
    assert_eq!(p.samples, fit.len());
    assert_eq!(p.solves, solves(&fit).len());
    assert_eq!(p.held_out_solves, solves(&held).len());
    // Gravity and no gravity, four load levels per solve.
    let gravity = fit
        .iter()
        .chain(&held)
        .filter(|r| r.gravity[1] != 0.0)
        .count();
    assert!(gravity > 0 && gravity < fit.len() + held.len());
    assert_eq!((fit.len() + held.len()) % 4, 0);
}

#[test]
fn the_calibrated_rod_reproduces_the_held_out_solves() {
    let design = default_design();
    let (_, _, held) = references();
    assert!(
        held.iter().map(|r| &r.solve).collect::<BTreeSet<_>>().len() >= 3,
        "too few held-out solves to check the calibration on"
    );
    let length = design.length;
    let stats = |d: &softkin_sim::Design| {
        let e = tip_errors(d, &held, &SolveOptions::default()).unwrap();
        let n = e.len() as f64;
        let tip: Vec<f64> = e.iter().map(|e| e.position / length).collect();
        (
            tip.iter().sum::<f64>() / n,
            tip.iter().copied().fold(0.0, f64::max),
            e.iter().map(|e| e.tangent.to_degrees()).sum::<f64>() / n,
        )
    };
    let (mean, max, tangent) = stats(&design);
    println!(
        "held out ({} samples): tip {:.2} % of L on average, {:.2} % at worst, tangent {:.2}°",
        held.len(),
        100.0 * mean,
        100.0 * max,
        tangent
    );
    assert!(mean <= 0.01, "mean tip error {:.2} % of L", 100.0 * mean);
    assert!(max <= 0.03, "worst tip error {:.2} % of L", 100.0 * max);
    assert!(tangent <= 2.0, "mean tangent error {tangent:.2}°");
    let mut uncal = design.clone();
    uncal.calibration = None;
    let (u_mean, _, u_tangent) = stats(&uncal);
    println!(
        "uncalibrated: tip {:.2} % of L on average, tangent {:.2}°",
        100.0 * u_mean,
        u_tangent
    );
    assert!(
        u_mean > 3.0 * mean && u_tangent > 3.0 * tangent,
        "the calibration should matter: uncalibrated {u_mean} / {u_tangent}°"
    );
}

#[test]
fn the_working_range_lies_inside_the_rods_strain_range() {
    // Issue 10: the strain guard's range must cover the design's working range. Its corners
    // (every non-empty chamber subset at [range] max_pressure, with and without gravity −y)
    // bend and stretch the rod most.
    let design = default_design();
    let max = design
        .range
        .expect("the built-in design records its range")
        .max_pressure;
    let sim = softkin_sim::Simulator::new(&design, &SolveOptions::default()).unwrap();
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for subset in 1..8u32 {
        let p: Vec<f64> = (0..3)
            .map(|k| if subset & (1 << k) != 0 { max } else { 0.0 })
            .collect();
        for g in [[0.0; 3], [0.0, -9.81, 0.0]] {
            let sol = sim
                .solve(&softkin_sim::LoadCase::pressures(p.clone()).with_gravity(g))
                .unwrap();
            sol.within_strain_range()
                .unwrap_or_else(|e| panic!("{p:?} Pa, gravity {g:?}: {e}"));
            lo = lo.min(sol.fibre_strain[0]);
            hi = hi.max(sol.fibre_strain[1]);
        }
    }
    println!(
        "fibre strains over the working range's corners: {:+.1} % to {:+.1} % (the rod's range \
         {:?})",
        100.0 * lo,
        100.0 * hi,
        softkin_sim::FIBRE_STRAIN_RANGE
    );
    // The corners reach well into the nonlinear law (a rigid-section rod at 90° and more).
    assert!(lo < -0.1 && hi > 0.1, "{lo} {hi}");
}
