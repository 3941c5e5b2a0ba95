//! FEA as the rod's reference: the samples of an FEA dataset a calibration fits and holds
//! out ([`references`]), and every sample re-solved by the rod with and without the design's
//! calibration, judged by tip position, tip tangent and backbone deviation ([`compare`]), split
//! into the solves the calibration was fitted to and those it held out (`source.holdout`).

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};
use softkin::{Dataset, Point3, Sample, Vector3};

use crate::{
    calibrate, tip_errors, CalibrateOptions, CalibrationFit, Design, LoadCase, Reference,
    Simulator, Solution, SolveOptions, TipError,
};

/// Why an FEA dataset cannot serve as the reference: the message names the dataset and the
/// sample or key, and says what would be valid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct FeaReferenceError(pub String);

impl FeaReferenceError {
    fn new(message: String) -> FeaReferenceError {
        FeaReferenceError(message)
    }

    fn of(e: impl std::fmt::Display) -> FeaReferenceError {
        FeaReferenceError(e.to_string())
    }
}

macro_rules! fail {
    ($($t:tt)*) => {
        return Err(FeaReferenceError(format!($($t)*)))
    };
}

/// The solve a sample belongs to: its id up to the load level (`case-0007@0.50` → `case-0007`).
pub fn solve_of(id: &str) -> &str {
    id.split('@').next().unwrap_or(id)
}

/// Reference samples of a dataset for calibrating `design` (checks the design hash, failed and
/// unfinished cases, the samples' pressures and poses); returns (fitted, held out).
///
/// `partial` (a campaign collected before it finished): failed and unfinished cases are left
/// out instead of refused — every sample of a failed solve, so that a solve is used whole or not
/// at all — and held-out solves without samples are skipped; each is said on stderr.
pub fn references(
    ds: &softkin::Dataset,
    design: &Design,
    name: &str,
    partial: bool,
    note: &mut dyn FnMut(String),
) -> Result<(Vec<Reference>, Vec<Reference>), FeaReferenceError> {
    check_design_hash(ds, design, name)?;
    let fea = ds.source.fea();
    let unfinished: Vec<&str> = fea
        .and_then(|f| f.unfinished.as_ref())
        .map(|u| u.iter().map(String::as_str).collect())
        .unwrap_or_default();
    let failed: BTreeSet<&str> = ds.failed.iter().map(|f| solve_of(&f.id)).collect();
    check_finished(ds, name, partial, (&failed, &unfinished), note)?;
    let holdout: BTreeSet<String> = fea
        .and_then(|f| f.holdout.clone())
        .unwrap_or_default()
        .into_iter()
        .collect();
    let solves: BTreeSet<&str> = ds
        .samples
        .iter()
        .map(|s| solve_of(&s.id))
        .filter(|s| !(partial && failed.contains(s)))
        .collect();
    let missing: Vec<&str> = holdout
        .iter()
        .map(String::as_str)
        .filter(|h| !solves.contains(h))
        .collect();
    match missing.first() {
        Some(h) if !partial => {
            fail!("{name}: source.holdout names solve {h}, which has no sample in the dataset")
        }
        Some(_) => note(format!(
            "{name}: held-out solve(s) without samples skipped: {}",
            missing.join(", ")
        )),
        None => {}
    }
    split_references(ds, design, name, &solves, &holdout)
}

/// That `ds` (named `name`) records the physics hash of `design`.
fn check_design_hash(
    ds: &softkin::Dataset,
    design: &Design,
    name: &str,
) -> Result<(), FeaReferenceError> {
    let hash = design.physics_hash();
    match ds.source.design_hash() {
        None => fail!(
            "{name} records no design_hash in its source, so nothing says which design it was \
             made of; datasets of `softkin fea collect` and `softkin simulate` record it"
        ),
        Some(h) if h != hash => fail!(
            "{name} was made of another design ({} with hash {h}); this design ({}) hashes to \
             {hash}: calibrate a design on its own FEA",
            ds.source.design_name().unwrap_or("unnamed"),
            design.name
        ),
        Some(_) => {}
    }
    Ok(())
}

/// The `failed` solves and `unfinished` cases of `ds` (named `name`): refused, or with
/// `partial` said through `note` (they are left out).
fn check_finished(
    ds: &softkin::Dataset,
    name: &str,
    partial: bool,
    (failed, unfinished): (&BTreeSet<&str>, &[&str]),
    note: &mut dyn FnMut(String),
) -> Result<(), FeaReferenceError> {
    if partial {
        if !failed.is_empty() {
            note(format!(
                "{name}: left out {} failed solve(s): {}",
                failed.len(),
                failed.iter().copied().collect::<Vec<_>>().join(", ")
            ));
        }
        if !unfinished.is_empty() {
            note(format!(
                "{name}: {} case(s) were not finished when the campaign was collected \
                 (first: {}); calibrating on the {} finished",
                unfinished.len(),
                unfinished[0],
                ds.samples
                    .iter()
                    .map(|s| solve_of(&s.id))
                    .filter(|s| !failed.contains(s))
                    .collect::<BTreeSet<_>>()
                    .len()
            ));
        }
    }
    if let Some(f) = ds.failed.first().filter(|_| !partial) {
        fail!(
            "{name}: case {} did not finish ({}){}; calibrate on a dataset whose every solve \
             finished (rerun or drop the case and collect again)",
            f.id,
            f.reason,
            if ds.failed.len() > 1 {
                format!(", and {} more", ds.failed.len() - 1)
            } else {
                String::new()
            }
        );
    }
    if let Some(u) = unfinished.first().filter(|_| !partial) {
        fail!(
            "{name}: case {u} is missing (not finished when the campaign was collected); finish \
             the campaign and collect again, or calibrate on the finished solves with --partial"
        );
    }
    Ok(())
}

/// The references of the samples of `solves` in `ds` (named `name`), each checked against
/// `design`'s chambers: (fitted, held out by `holdout`); at least one to fit.
fn split_references(
    ds: &softkin::Dataset,
    design: &Design,
    name: &str,
    solves: &BTreeSet<&str>,
    holdout: &BTreeSet<String>,
) -> Result<(Vec<Reference>, Vec<Reference>), FeaReferenceError> {
    let (mut fit, mut held) = (Vec::new(), Vec::new());
    for s in &ds.samples {
        if !solves.contains(solve_of(&s.id)) {
            continue;
        }
        if s.pressure.len() != design.chambers.len() {
            fail!(
                "{name}: sample {}: {} pressures for a design with {} chambers",
                s.id,
                s.pressure.len(),
                design.chambers.len()
            );
        }
        let r = Reference::from_sample(s)
            .map_err(|e| FeaReferenceError::new(format!("{name}: sample {}: {e}", s.id)))?;
        if holdout.contains(&r.solve) {
            held.push(r);
        } else {
            fit.push(r);
        }
    }
    if fit.is_empty() {
        fail!("{name} has no samples to fit (every solve is held out, or there are none)");
    }
    Ok((fit, held))
}

/// How the rod reproduces one FEA sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Error {
    /// Distance between the tips `[m]`.
    pub tip: f64,
    /// Angle between the tip tangents `[deg]`.
    pub tangent: f64,
    /// Mean distance of the FEA backbone's points from the rod's centre line `[m]`.
    pub mean_deviation: f64,
}

/// One FEA sample and the rod's errors on it, calibrated and uncalibrated.
#[derive(Debug, Clone)]
pub struct Row {
    /// The sample's id (`case-0007@0.50`).
    pub id: String,
    /// Whether its solve was held out of the calibration.
    pub held_out: bool,
    /// Chamber pressures `[Pa]` and gravity `[m/s²]`.
    pub load: (Vec<f64>, [f64; 3]),
    /// The design's rod as given (its calibration).
    pub calibrated: Error,
    /// The design's rod without any calibration.
    pub uncalibrated: Error,
}

/// The rod's centre line as points.
pub fn centre_line(sol: &Solution) -> Vec<Point3> {
    sol.backbone
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect()
}

/// The rod's errors against one FEA sample's condensed backbone and reference tip frame.
fn error_of(
    (backbone, frame): (&softkin::Backbone, &softkin::ReferenceFrame),
    sol: &Solution,
) -> Error {
    let line = centre_line(sol);
    let tip = backbone
        .points
        .last()
        .map_or(Vector3::zeros(), |p| p.coords);
    let n = backbone.points.len().max(1) as f64;
    Error {
        tip: (Vector3::from(sol.tip_position()) - tip).norm(),
        tangent: softkin::angle_between(&Vector3::from(sol.tip_tangent()), &frame.t).to_degrees(),
        mean_deviation: backbone
            .points
            .iter()
            .map(|p| softkin::distance_to_polyline(p, &line))
            .sum::<f64>()
            / n,
    }
}

/// The load case of a sample: its pressures and gravity.
pub fn case_of(s: &Sample) -> LoadCase {
    LoadCase::pressures(s.pressure.clone()).with_gravity([s.gravity.x, s.gravity.y, s.gravity.z])
}

/// The rod (with `design`'s calibration and without) on every sample of `fea`, a dataset of
/// the same design (refused otherwise).
pub fn compare(design: &Design, fea: &Dataset, name: &str) -> Result<Vec<Row>, FeaReferenceError> {
    let hash = design.physics_hash();
    match fea.source.design_hash() {
        Some(h) if h == hash => {}
        other => fail!(
            "{name} is not FEA of the design {:?} (its design hash {}, the design's {hash})",
            design.name,
            other.unwrap_or("is missing")
        ),
    }
    let holdout: BTreeSet<&str> = fea
        .source
        .fea()
        .and_then(|f| f.holdout.as_ref())
        .map(|h| h.iter().map(String::as_str).collect())
        .unwrap_or_default();
    let mut uncal = design.clone();
    uncal.calibration = None;
    let opts = SolveOptions::default();
    let (cal_sim, uncal_sim) = (
        Simulator::new(design, &opts).map_err(FeaReferenceError::of)?,
        Simulator::new(&uncal, &opts).map_err(FeaReferenceError::of)?,
    );
    let mut rows = Vec::new();
    for s in &fea.samples {
        let case = case_of(s);
        // Condensed once, judged against both rods.
        let (backbone, frame) = s
            .condense()
            .map_err(|e| FeaReferenceError::new(format!("{name}: sample {}: {e}", s.id)))?;
        if backbone.points.is_empty() {
            fail!("{name}: sample {} has no backbone", s.id);
        }
        let solve = |sim: &Simulator| -> Result<Error, FeaReferenceError> {
            let sol = sim.solve(&case).map_err(|e| {
                FeaReferenceError::new(format!("the rod on {name} sample {}: {e}", s.id))
            })?;
            Ok(error_of((&backbone, &frame), &sol))
        };
        rows.push(Row {
            id: s.id.clone(),
            held_out: holdout.contains(solve_of(&s.id)),
            load: (s.pressure.clone(), [s.gravity.x, s.gravity.y, s.gravity.z]),
            calibrated: solve(&cal_sim)?,
            uncalibrated: solve(&uncal_sim)?,
        });
    }
    Ok(rows)
}

/// Mean and max of tip error (fraction of `length`) and tangent error, and the mean backbone
/// deviation, of `errors`.
pub fn summary(errors: &[Error], length: f64) -> Option<[f64; 5]> {
    if errors.is_empty() {
        return None;
    }
    let n = errors.len() as f64;
    let max = |f: &dyn Fn(&Error) -> f64| errors.iter().map(f).fold(0.0, f64::max);
    let mean = |f: &dyn Fn(&Error) -> f64| errors.iter().map(f).sum::<f64>() / n;
    Some([
        mean(&|e| e.tip) / length,
        max(&|e| e.tip) / length,
        mean(&|e| e.tangent),
        max(&|e| e.tangent),
        mean(&|e| e.mean_deviation),
    ])
}

/// One error of the rod against one FEA sample, as `rod-vs-fea.json` records it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorRecord {
    /// Distance between the tips `[m]`.
    pub tip_error: f64,
    /// Angle between the tip tangents `[deg]`.
    pub tangent_error_deg: f64,
    /// Mean distance of the FEA backbone from the rod's centre line `[m]`.
    pub mean_deviation: f64,
}

impl From<Error> for ErrorRecord {
    fn from(e: Error) -> Self {
        ErrorRecord {
            tip_error: e.tip,
            tangent_error_deg: e.tangent,
            mean_deviation: e.mean_deviation,
        }
    }
}

/// One sample of `rod-vs-fea.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleRecord {
    /// The sample's id.
    pub id: String,
    /// `fitted` or `held_out`.
    pub split: String,
    /// Chamber pressures `[Pa]`.
    pub pressure: Vec<f64>,
    /// Gravity `[m/s²]`.
    pub gravity: [f64; 3],
    /// The rod with the design's calibration.
    pub calibrated: ErrorRecord,
    /// The rod without calibration.
    pub uncalibrated: ErrorRecord,
}

/// The rod against an FEA dataset, every sample (`rod-vs-fea.json` of the demo).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RodVsFea {
    /// The design's name.
    pub design: String,
    /// The FEA dataset.
    pub dataset: String,
    /// The design's length `[m]`.
    pub length: f64,
    /// Every sample.
    pub samples: Vec<SampleRecord>,
}

impl RodVsFea {
    /// The record of `rows` ([`compare`]) of `design` against `dataset`.
    pub fn new(rows: &[Row], design: &Design, dataset: &str) -> RodVsFea {
        RodVsFea {
            design: design.name.clone(),
            dataset: dataset.to_owned(),
            length: design.length,
            samples: rows
                .iter()
                .map(|r| SampleRecord {
                    id: r.id.clone(),
                    split: if r.held_out { "held_out" } else { "fitted" }.into(),
                    pressure: r.load.0.clone(),
                    gravity: r.load.1,
                    calibrated: r.calibrated.into(),
                    uncalibrated: r.uncalibrated.into(),
                })
                .collect(),
        }
    }
}

/// The fit and the tip errors of the rod with and without the fitted terms, on the fitted and
/// on the held-out references.
pub struct Outcome {
    /// The fit on the fitted references.
    pub fit: CalibrationFit,
    /// The references fitted.
    pub fit_refs: Vec<Reference>,
    /// The references held out.
    pub held_refs: Vec<Reference>,
    /// The held-out tip errors with the fitted terms.
    pub held_cal: Vec<TipError>,
    /// The held-out tip errors without calibration.
    pub held_uncal: Vec<TipError>,
}

impl Outcome {
    /// Distinct solves of the fitted and of the held-out references.
    pub fn solves(&self) -> (usize, usize) {
        let count = |refs: &[Reference]| {
            refs.iter()
                .map(|r| r.solve.as_str())
                .collect::<BTreeSet<_>>()
                .len()
        };
        (count(&self.fit_refs), count(&self.held_refs))
    }

    /// The errors the provenance quotes: held out where there are held-out solves, else fitted.
    pub fn check(&self) -> &[TipError] {
        if self.held_cal.is_empty() {
            &self.fit.fitted
        } else {
            &self.held_cal
        }
    }
}

/// Calibrates `design` on the references of `ds` and measures the result on both splits.
pub fn calibrate_on(
    design: &Design,
    (ds, name): (&softkin::Dataset, &str),
    partial: bool,
    (steps, max_iterations): (usize, usize),
    note: &mut dyn FnMut(String),
) -> Result<Outcome, FeaReferenceError> {
    let (fit_refs, held_refs) = references(ds, design, name, partial, note)?;
    if fit_refs.iter().all(|r| r.gravity.iter().all(|&g| g == 0.0)) {
        fail!(
            "{name}: no sample has gravity; under pressure alone a factor on the chamber force \
             and the same factor on the bending and axial stiffness give the same shapes, so \
             the terms cannot be told apart (a fit would wander off to any scale). Calibrate on \
             a campaign with a known load beside the pressures: `softkin fea … --gravity \
             0,-9.81,0` (gravity across the axis)"
        );
    }
    let solve = SolveOptions {
        steps,
        ..SolveOptions::default()
    };
    let opts = CalibrateOptions {
        solve: solve.clone(),
        max_iterations,
        ..CalibrateOptions::default()
    };
    let fit = calibrate(design, &fit_refs, &opts)
        .map_err(|e| FeaReferenceError(format!("{name}: {e}")))?;
    let mut uncal = design.clone();
    uncal.calibration = None;
    let mut cal = design.clone();
    cal.calibration = Some(fit.terms.clone());
    let held_cal = tip_errors(&cal, &held_refs, &solve)
        .map_err(|e| FeaReferenceError(format!("{name}: {e}")))?;
    let held_uncal = tip_errors(&uncal, &held_refs, &solve)
        .map_err(|e| FeaReferenceError(format!("{name}: {e}")))?;
    Ok(Outcome {
        fit,
        fit_refs,
        held_refs,
        held_cal,
        held_uncal,
    })
}

/// Mean and maximum tip error (fraction of the length) and tangent error (degrees) of a set of
/// samples.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorSummary {
    /// Samples.
    pub samples: usize,
    /// Mean tip error, a fraction of the length.
    pub tip_error_mean: f64,
    /// Largest tip error, a fraction of the length.
    pub tip_error_max: f64,
    /// Mean tangent error `[deg]`.
    pub tangent_error_mean_deg: f64,
    /// Largest tangent error `[deg]`.
    pub tangent_error_max_deg: f64,
}

impl ErrorSummary {
    /// The summary of `errors` on a rod of `length`, none without errors.
    pub fn of(errors: &[TipError], length: f64) -> Option<ErrorSummary> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let tip: Vec<f64> = errors.iter().map(|e| e.position / length).collect();
        let ang: Vec<f64> = errors.iter().map(|e| e.tangent.to_degrees()).collect();
        Some(ErrorSummary {
            samples: errors.len(),
            tip_error_mean: tip.iter().sum::<f64>() / n,
            tip_error_max: tip.iter().copied().fold(0.0, f64::max),
            tangent_error_mean_deg: ang.iter().sum::<f64>() / n,
            tangent_error_max_deg: ang.iter().copied().fold(0.0, f64::max),
        })
    }
}

/// One split of a calibration report: its solves and the rod's errors with and without the
/// terms (null without samples).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitSummary {
    /// Distinct solves.
    pub solves: usize,
    /// With the fitted terms.
    pub calibrated: Option<ErrorSummary>,
    /// Without calibration.
    pub uncalibrated: Option<ErrorSummary>,
}

/// Both splits of a calibration report.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSummary {
    /// The solves the terms were fitted to.
    pub fitted: SplitSummary,
    /// The solves held out of the fit.
    pub held_out: SplitSummary,
}

/// One reference sample of a calibration report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSample {
    /// The sample's id.
    pub id: String,
    /// Its solve.
    pub solve: String,
    /// `fitted` or `held_out`.
    pub split: String,
    /// Chamber pressures `[Pa]`.
    pub pressure: Vec<f64>,
    /// Gravity `[m/s²]`.
    pub gravity: [f64; 3],
    /// Tip error with the terms `[m]`.
    pub tip_error: f64,
    /// The same, a fraction of the length.
    pub tip_error_fraction: f64,
    /// Tangent error with the terms `[deg]`.
    pub tangent_error_deg: f64,
    /// Tip error without calibration `[m]`.
    pub uncalibrated_tip_error: f64,
    /// The same, a fraction of the length.
    pub uncalibrated_tip_error_fraction: f64,
    /// Tangent error without calibration `[deg]`.
    pub uncalibrated_tangent_error_deg: f64,
}

/// The fitted terms as the report lists them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TermsRecord {
    /// Factor on the bending stiffness.
    pub bending_stiffness: f64,
    /// Factor on the axial stiffness.
    pub axial_stiffness: f64,
    /// Factor on the chamber force.
    pub chamber_force: f64,
    /// Growth of the chamber force with pressure.
    pub chamber_force_growth: f64,
    /// Coupling of the chamber forces.
    pub chamber_force_coupling: f64,
}

/// How the fit went.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    /// Jacobian evaluations.
    pub evaluations: usize,
    /// RMS of the scaled residuals at the optimum.
    pub rms_scaled_residual: f64,
}

/// A calibration report (`softkin-calibration-report` version 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationReport {
    /// `softkin-calibration-report`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The design's name.
    pub design: String,
    /// The design's physics hash.
    pub design_hash: String,
    /// The FEA dataset.
    pub dataset: String,
    /// The FEA dataset's content hash.
    pub dataset_hash: String,
    /// The fitted terms.
    pub terms: TermsRecord,
    /// How the fit went.
    pub fit: FitRecord,
    /// Per split, the rod with and without the terms.
    pub summary: CalibrationSummary,
    /// Every reference sample.
    pub samples: Vec<CalibrationSample>,
}

fn sample_rows(
    refs: &[Reference],
    (c, u): (&[TipError], &[TipError]),
    split: &str,
    length: f64,
) -> Vec<CalibrationSample> {
    refs.iter()
        .zip(c.iter().zip(u))
        .map(|(r, (c, u))| CalibrationSample {
            id: r.id.clone(),
            solve: r.solve.clone(),
            split: split.into(),
            pressure: r.pressure.clone(),
            gravity: r.gravity,
            tip_error: c.position,
            tip_error_fraction: c.position / length,
            tangent_error_deg: c.tangent.to_degrees(),
            uncalibrated_tip_error: u.position,
            uncalibrated_tip_error_fraction: u.position / length,
            uncalibrated_tangent_error_deg: u.tangent.to_degrees(),
        })
        .collect()
}

impl CalibrationReport {
    /// The report of `o`, the calibration of `design` on the dataset `name` (content `hash`).
    pub fn new(design: &Design, o: &Outcome, (name, hash): (&str, &str)) -> CalibrationReport {
        let length = design.length;
        let (solves, held_out_solves) = o.solves();
        let mut samples = sample_rows(
            &o.fit_refs,
            (&o.fit.fitted, &o.fit.fitted_uncalibrated),
            "fitted",
            length,
        );
        samples.extend(sample_rows(
            &o.held_refs,
            (&o.held_cal, &o.held_uncal),
            "held_out",
            length,
        ));
        let t = &o.fit.terms;
        CalibrationReport {
            format: "softkin-calibration-report".into(),
            version: 1,
            design: design.name.clone(),
            design_hash: design.physics_hash(),
            dataset: name.to_owned(),
            dataset_hash: hash.to_owned(),
            terms: TermsRecord {
                bending_stiffness: t.bending_stiffness,
                axial_stiffness: t.axial_stiffness,
                chamber_force: t.chamber_force,
                chamber_force_growth: t.chamber_force_growth,
                chamber_force_coupling: t.chamber_force_coupling,
            },
            fit: FitRecord {
                evaluations: o.fit.iterations,
                rms_scaled_residual: o.fit.rms,
            },
            summary: CalibrationSummary {
                fitted: SplitSummary {
                    solves,
                    calibrated: ErrorSummary::of(&o.fit.fitted, length),
                    uncalibrated: ErrorSummary::of(&o.fit.fitted_uncalibrated, length),
                },
                held_out: SplitSummary {
                    solves: held_out_solves,
                    calibrated: ErrorSummary::of(&o.held_cal, length),
                    uncalibrated: ErrorSummary::of(&o.held_uncal, length),
                },
            },
            samples,
        }
    }

    /// The report as pretty JSON with sorted keys, ending in a newline.
    pub fn to_json_string(&self) -> String {
        let value = serde_json::to_value(self).expect("a report serialises to JSON");
        serde_json::to_string_pretty(&value).expect("JSON values print") + "\n"
    }
}
