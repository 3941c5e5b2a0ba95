//! Calibration of the rod model to FEA of the same design: the five [`Calibration`] terms
//! (bending and axial stiffness factors of the chambered part, the chamber force, its growth
//! with the chamber's pressure and the coupling that the other chambers' pressure takes off
//! it) fitted by Levenberg–Marquardt to reference tip poses.
//!
//! # Objective
//!
//! For every reference sample (a load level of an FEA solve: chamber pressures, gravity, the
//! FEA tip position x and tip tangent t), the rod solves the same load with the candidate terms
//! and contributes six residuals,
//!
//! ```text
//! (x_rod − x) / (0.01·L)        (t_rod − t) / (2° in rad)
//! ```
//!
//! so that a tip 1 % of the length off weighs as much as a tangent 2° off (|t_rod − t| is the
//! angle between the unit tangents to second order) — the two acceptance figures of a calibrated
//! design. The unknowns are ln(bending), ln(axial), ln(chamber force) (positive by
//! construction), the growth and the coupling, both clamped at 0 (a force that falls with its
//! own pressure is not a ballooning chamber, one that grows with its neighbours' has no
//! mechanism). The Jacobian is by forward differences; every residual evaluation solves
//! all samples (in parallel).
//!
//! # Identifiability
//!
//! Pressure alone cannot tell a stronger chamber force from a softer section: both bend the rod
//! the same way. Gravity, which loads the section without the chambers, separates them; two
//! pressure levels of one solve separate the force from its growth; solves with one chamber and
//! with several pressurised separate the growth from the coupling. At the optimum the scaled
//! Jacobian's singular values are checked; a direction the samples do not determine is an error
//! that names the terms involved, never a fit that happens to land somewhere.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn, SVector, Vector3, U5};

/// The unknowns of the fit, in [`TERMS`] order.
type Params = SVector<f64, 5>;
use rayon::prelude::*;
use thiserror::Error;

use crate::design::{Calibration, Design};
use crate::rod::{LoadCase, SimError, Simulator, SolveOptions};

/// One reference sample: a load case and the tip pose the reference (FEA) reached under it.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// The sample's id (e.g. `case-0007@0.50`).
    pub id: String,
    /// The solve it belongs to (e.g. `case-0007`): held-out splits go by solve.
    pub solve: String,
    /// Chamber pressures `[Pa]`.
    pub pressure: Vec<f64>,
    /// Gravity in the base frame `[m/s²]`.
    pub gravity: [f64; 3],
    /// Reference tip position `[m]` (base frame).
    pub tip_position: [f64; 3],
    /// Reference unit tip tangent (base frame).
    pub tip_tangent: [f64; 3],
}

impl Reference {
    /// The reference pose of a dataset sample: the tip of its condensed backbone and its
    /// reference tip tangent ([`softkin::Sample::condense`]), its solve the id up to the load
    /// level (`case-0007@0.50` → `case-0007`). An error says why the sample has no backbone.
    pub fn from_sample(sample: &softkin::Sample) -> Result<Reference, String> {
        let (backbone, frame) = sample.condense().map_err(|e| e.to_string())?;
        let tip = backbone
            .tip()
            .ok_or_else(|| "it has no backbone point".to_string())?;
        Ok(Reference {
            id: sample.id.clone(),
            solve: sample.id.split('@').next().unwrap_or(&sample.id).to_owned(),
            pressure: sample.pressure.clone(),
            gravity: [sample.gravity.x, sample.gravity.y, sample.gravity.z],
            tip_position: [tip.x, tip.y, tip.z],
            tip_tangent: [frame.t.x, frame.t.y, frame.t.z],
        })
    }
}

/// How one sample is reproduced by a rod model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TipError {
    /// Distance between the rod's and the reference tip `[m]`.
    pub position: f64,
    /// Angle between the tip tangents `[rad]`.
    pub tangent: f64,
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    /// Options of every rod solve.
    pub solve: SolveOptions,
    /// Levenberg–Marquardt iterations (Jacobian evaluations) allowed, default 60.
    pub max_iterations: usize,
    /// Terms to start from (default: the identity, the uncalibrated rod).
    pub start: Calibration,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            solve: SolveOptions::default(),
            max_iterations: 60,
            start: Calibration::identity(),
        }
    }
}

/// The fitted terms and how far they moved the rod.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFit {
    /// The fitted terms (without provenance: the caller knows the dataset).
    pub terms: Calibration,
    /// Tip errors of the fitted samples with the terms, in their order.
    pub fitted: Vec<TipError>,
    /// Tip errors of the fitted samples with the design's own rod (no calibration).
    pub fitted_uncalibrated: Vec<TipError>,
    /// Levenberg–Marquardt iterations spent.
    pub iterations: usize,
    /// Root mean square of the scaled residuals at the optimum (1 ≈ 1 % of L or 2° per
    /// component).
    pub rms: f64,
}

/// Why a calibration was refused or failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CalibrateError {
    /// The design or the solve options are invalid.
    #[error("{0}")]
    Sim(#[from] SimError),
    /// A reference sample is unusable.
    #[error("sample {id}: {message}")]
    BadSample {
        /// The sample's id.
        id: String,
        /// What is wrong and what would be valid.
        message: String,
    },
    /// The samples cannot determine the terms.
    #[error("too few cases to determine the calibration terms: {0}")]
    Undetermined(String),
    /// The rod does not solve a sample even with the starting terms.
    #[error("sample {id}: the rod model does not solve it ({source})")]
    Unsolved {
        /// The sample's id.
        id: String,
        /// The solver's error.
        source: SimError,
    },
}

/// Names of the five unknowns, in their order.
const TERMS: [&str; 5] = [
    "bending_stiffness",
    "axial_stiffness",
    "chamber_force",
    "chamber_force_growth",
    "chamber_force_coupling",
];
/// The unknowns clamped at 0 (growth and coupling): the others are logarithms.
const CLAMPED: [usize; 2] = [3, 4];

/// Residual weights: 1 % of the length for positions, 2° for tangents.
fn scales(design: &Design) -> (f64, f64) {
    (0.01 * design.length, 2f64.to_radians())
}

fn terms_of(x: &Params) -> Calibration {
    Calibration {
        bending_stiffness: x[0].exp(),
        axial_stiffness: x[1].exp(),
        chamber_force: x[2].exp(),
        chamber_force_growth: x[3].max(0.0),
        chamber_force_coupling: x[4].max(0.0),
        provenance: None,
    }
}

fn params_of(c: &Calibration) -> Params {
    Params::from([
        c.bending_stiffness.ln(),
        c.axial_stiffness.ln(),
        c.chamber_force.ln(),
        c.chamber_force_growth,
        c.chamber_force_coupling,
    ])
}

/// A tip position and unit tangent.
type TipPose = ([f64; 3], [f64; 3]);

/// The rod's tip pose for every sample under a design (its own calibration included), or why
/// the rod does not solve it.
fn rod_tips(
    design: &Design,
    refs: &[Reference],
    opts: &SolveOptions,
) -> Result<Vec<Result<TipPose, SimError>>, SimError> {
    let sim = Simulator::new(design, opts)?;
    Ok(refs
        .par_iter()
        .map(|r| {
            let case = LoadCase::pressures(r.pressure.clone()).with_gravity(r.gravity);
            sim.solve(&case)
                .map(|s| (s.tip_position(), s.tip_tangent()))
        })
        .collect())
}

/// Tip errors of a design's rod (its own calibration, if any) on reference samples.
///
/// Errors: the design or options are invalid, or the rod does not solve a sample
/// ([`CalibrateError::Unsolved`] names it).
pub fn tip_errors(
    design: &Design,
    refs: &[Reference],
    opts: &SolveOptions,
) -> Result<Vec<TipError>, CalibrateError> {
    refs.iter()
        .zip(rod_tips(design, refs, opts)?)
        .map(|(r, t)| match t {
            Ok((x, t)) => Ok(error_of(r, &x, &t)),
            Err(source) => Err(CalibrateError::Unsolved {
                id: r.id.clone(),
                source,
            }),
        })
        .collect()
}

fn error_of(r: &Reference, x: &[f64; 3], t: &[f64; 3]) -> TipError {
    let (x, t) = (Vector3::from(*x), Vector3::from(*t));
    let (xr, tr) = (Vector3::from(r.tip_position), Vector3::from(r.tip_tangent));
    TipError {
        position: (x - xr).norm(),
        tangent: t.cross(&tr).norm().atan2(t.dot(&tr)),
    }
}

fn check_reference(design: &Design, r: &Reference) -> Result<(), CalibrateError> {
    let bad = |message: String| CalibrateError::BadSample {
        id: r.id.clone(),
        message,
    };
    if r.pressure.len() != design.chambers.len() {
        return Err(bad(format!(
            "{} pressures for a design with {} chambers",
            r.pressure.len(),
            design.chambers.len()
        )));
    }
    let numbers = r
        .pressure
        .iter()
        .chain(&r.gravity)
        .chain(&r.tip_position)
        .chain(&r.tip_tangent);
    if numbers.clone().any(|v| !v.is_finite()) {
        return Err(bad(
            "holds a non-finite number (pressure, gravity or tip pose); every number must be \
             finite"
                .into(),
        ));
    }
    let norm = r.tip_tangent.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-6 {
        return Err(bad(format!(
            "tip tangent has length {norm}, not a unit vector"
        )));
    }
    Ok(())
}

struct Problem<'a> {
    design: &'a Design,
    refs: &'a [Reference],
    opts: &'a SolveOptions,
    scale: (f64, f64),
    x: Params,
    r: DVector<f64>,
    best: (Params, f64),
    jacobians: std::cell::Cell<usize>,
    max_iterations: usize,
}

/// Stand-in residual of a sample the candidate rod does not solve.
const UNSOLVED: f64 = 1e3;

impl Problem<'_> {
    fn residual(&self, x: &Params) -> DVector<f64> {
        let mut d = self.design.clone();
        d.calibration = Some(terms_of(x));
        let tips = match rod_tips(&d, self.refs, self.opts) {
            Ok(t) => t,
            Err(_) => return DVector::from_element(6 * self.refs.len(), UNSOLVED),
        };
        let mut r = DVector::zeros(6 * self.refs.len());
        for (k, (rf, tip)) in self.refs.iter().zip(tips).enumerate() {
            match tip {
                Ok((x, t)) => {
                    for i in 0..3 {
                        r[6 * k + i] = (x[i] - rf.tip_position[i]) / self.scale.0;
                        r[6 * k + 3 + i] = (t[i] - rf.tip_tangent[i]) / self.scale.1;
                    }
                }
                Err(_) => r.rows_mut(6 * k, 6).fill(UNSOLVED),
            }
        }
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, U5> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U5>;
    type ParameterStorage = Owned<f64, U5>;

    fn set_params(&mut self, x: &Params) {
        self.x = *x;
        self.r = self.residual(x);
        let n = self.r.norm();
        if n < self.best.1 {
            self.best = (*x, n);
        }
    }

    fn params(&self) -> Params {
        self.x
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.r.clone())
    }

    fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, Dyn, U5>> {
        if self.jacobians.get() >= self.max_iterations {
            return None;
        }
        self.jacobians.set(self.jacobians.get() + 1);
        let j = jacobian(self, &self.x, &self.r);
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

fn jacobian(p: &Problem<'_>, x: &Params, r: &DVector<f64>) -> nalgebra::OMatrix<f64, Dyn, U5> {
    let mut j = nalgebra::OMatrix::<f64, Dyn, U5>::zeros(r.len());
    // Growth and coupling are clamped at 0: `r` belongs to the admissible point, and so do the
    // steps.
    let mut base = *x;
    for k in CLAMPED {
        base[k] = base[k].max(0.0);
    }
    for k in 0..TERMS.len() {
        let h = 1e-6 * base[k].abs().max(1e-2);
        let mut xp = base;
        xp[k] += h;
        let rp = p.residual(&xp);
        j.set_column(k, &((rp - r) / h));
    }
    j
}

/// Fit the five calibration terms of `design`'s rod to reference samples (see the
/// [module docs](self)).
///
/// Errors: an invalid design or option; a sample that does not fit the design, holds a
/// non-finite number or that the uncalibrated rod cannot solve (named); fewer samples than
/// the terms need or samples that leave a combination of terms undetermined
/// ([`CalibrateError::Undetermined`], naming the terms).
pub fn calibrate(
    design: &Design,
    refs: &[Reference],
    opts: &CalibrateOptions,
) -> Result<CalibrationFit, CalibrateError> {
    check_inputs(design, refs, opts)?;
    let mut uncal = design.clone();
    uncal.calibration = None;
    let fitted_uncalibrated = tip_errors(&uncal, refs, &opts.solve)?;
    let start = params_of(&opts.start);
    let mut problem = Problem {
        design,
        refs,
        opts: &opts.solve,
        scale: scales(design),
        x: start,
        r: DVector::zeros(0),
        best: (start, f64::INFINITY),
        jacobians: std::cell::Cell::new(0),
        max_iterations: opts.max_iterations,
    };
    problem.set_params(&start);
    let lm = LevenbergMarquardt::new()
        .with_patience(opts.max_iterations.max(1))
        .with_xtol(1e-10)
        .with_ftol(1e-12);
    let (problem, report) = lm.minimize(problem);
    let x = problem.best.0;
    let r = problem.residual(&x);
    check_identifiable(&problem, &x, &r)?;
    let terms = terms_of(&x);
    let mut cal = design.clone();
    cal.calibration = Some(terms.clone());
    let fitted = tip_errors(&cal, refs, &opts.solve)?;
    let rms = r.norm() / (r.len() as f64).sqrt();
    Ok(CalibrationFit {
        terms,
        fitted,
        fitted_uncalibrated,
        iterations: report.number_of_evaluations,
        rms,
    })
}

/// The checks before a fit: a valid design and options, references that fit the design, and
/// enough of them (two solves or more, some pressure) for the five terms.
fn check_inputs(
    design: &Design,
    refs: &[Reference],
    opts: &CalibrateOptions,
) -> Result<(), CalibrateError> {
    design.validate().map_err(SimError::from)?;
    opts.solve.check()?;
    for r in refs {
        check_reference(design, r)?;
    }
    if design.chambers.is_empty() {
        return Err(CalibrateError::Undetermined(
            "the design has no chambers: there is no chamber force to calibrate".into(),
        ));
    }
    let solves: std::collections::BTreeSet<&str> = refs.iter().map(|r| r.solve.as_str()).collect();
    if refs.len() < 2 || solves.len() < 2 {
        return Err(CalibrateError::Undetermined(format!(
            "{} samples from {} solves; five terms need samples of at least two solves, at two \
             or more pressure levels, some with gravity",
            refs.len(),
            solves.len()
        )));
    }
    if !refs.iter().any(|r| r.pressure.iter().any(|&p| p != 0.0)) {
        return Err(CalibrateError::Undetermined(
            "no sample has a chamber pressure: chamber_force and chamber_force_growth are free"
                .into(),
        ));
    }
    Ok(())
}

/// Identifiability: no small singular value of the scaled Jacobian at the optimum `x`
/// (residual `r`) mixes terms that are not at their bound.
fn check_identifiable(
    problem: &Problem<'_>,
    x: &Params,
    r: &DVector<f64>,
) -> Result<(), CalibrateError> {
    let j = jacobian(problem, x, r);
    let jd = DMatrix::from_iterator(j.nrows(), TERMS.len(), j.iter().copied());
    let svd = jd.svd(false, true);
    let sv = &svd.singular_values;
    let smax = sv.max();
    if let Some(v_t) = &svd.v_t {
        for (k, &s) in sv.iter().enumerate() {
            // Growth or coupling may sit at their bound 0 with a zero column: that is a
            // determined value.
            if s <= 1e-6 * smax {
                let row = v_t.row(k);
                let involved: Vec<&str> = (0..TERMS.len())
                    .filter(|&i| row[i].abs() > 0.2)
                    .filter(|&i| !(CLAMPED.contains(&i) && x[i] <= 0.0))
                    .map(|i| TERMS[i])
                    .collect();
                if !involved.is_empty() {
                    return Err(CalibrateError::Undetermined(format!(
                        "the samples do not separate {} (add solves with gravity, and two or more \
                         pressure levels per chamber)",
                        involved.join(" from ")
                    )));
                }
            }
        }
    }
    Ok(())
}
