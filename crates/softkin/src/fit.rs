//! Fitting configurations to samples, and the `softkin-fits` file format.

use crate::backbone::{Backbone, BackboneError, ReferenceFrame};
use crate::evaluate::{evaluate, Evaluation, TipErrors};
use crate::frames::{frame_to_column_major, rmf};
use crate::hermite::{HermiteSpline, Objective, ScaleFitReport};
use crate::{CcArc, Curve, ExtendedArc, Frame, Nearest, Point3, RejectedSample, Sample, Vector3};
use nalgebra::Unit;
use rayon::prelude::*;

/// The `format` tag of fits files.
pub const FITS_FORMAT: &str = "softkin-fits";

/// Why a fit failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FitError {
    /// The sample cannot be condensed to a backbone and reference frame.
    #[error(transparent)]
    Backbone(#[from] BackboneError),
    /// The shape admits no configuration of this kind.
    #[error("{0}")]
    Degenerate(String),
    /// The fit options are out of range ([`FitOptions::check`]).
    #[error("invalid fit options: {0}")]
    Options(String),
    /// The optimiser stopped without a usable result.
    #[error("the fit did not converge after {iterations} iterations ({reason})")]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// The solver's reason.
        reason: String,
    },
}

/// A kinematic representation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// Conventional PCC: one arc (κ, φ, ℓ).
    Pcc,
    /// Extended PCC: straight base, arc, straight tip.
    Epcc,
    /// The cubic Hermite spline (tip, tip tangent, m0, m1).
    Hermite,
}

impl Model {
    /// All models, in the order tables list them.
    pub const ALL: [Model; 3] = [Model::Pcc, Model::Epcc, Model::Hermite];

    /// The model's name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Model::Pcc => "pcc",
            Model::Epcc => "epcc",
            Model::Hermite => "hermite",
        }
    }
}

impl std::fmt::Display for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Model {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pcc" => Ok(Model::Pcc),
            "epcc" => Ok(Model::Epcc),
            "hermite" => Ok(Model::Hermite),
            other => Err(format!(
                "unknown model {other:?}; the models are pcc, epcc and hermite"
            )),
        }
    }
}

/// A fitted configuration of any of the three kinds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Configuration {
    /// Conventional PCC.
    Pcc(CcArc),
    /// Extended PCC.
    Epcc(ExtendedArc),
    /// Cubic Hermite spline.
    Hermite(HermiteSpline),
}

macro_rules! delegate {
    ($self:ident, $c:ident => $e:expr) => {
        match $self {
            Configuration::Pcc($c) => $e,
            Configuration::Epcc($c) => $e,
            Configuration::Hermite($c) => $e,
        }
    };
}

impl Curve for Configuration {
    fn eval(&self, u: f64) -> Point3 {
        delegate!(self, c => c.eval(u))
    }
    fn deriv(&self, u: f64) -> Vector3 {
        delegate!(self, c => c.deriv(u))
    }
    fn deriv2(&self, u: f64) -> Vector3 {
        delegate!(self, c => c.deriv2(u))
    }
    fn arclen(&self, accuracy: f64) -> f64 {
        delegate!(self, c => c.arclen(accuracy))
    }
    fn nearest(&self, p: &Point3, accuracy: f64) -> Nearest {
        delegate!(self, c => c.nearest(p, accuracy))
    }
    fn frame(&self, u: f64) -> Frame {
        delegate!(self, c => c.frame(u))
    }
}

impl Configuration {
    /// Which model this is.
    pub fn model(&self) -> Model {
        match self {
            Configuration::Pcc(_) => Model::Pcc,
            Configuration::Epcc(_) => Model::Epcc,
            Configuration::Hermite(_) => Model::Hermite,
        }
    }

    /// Frames at the parameters `us` (each in `[0, 1]`): closed form for the arcs, the
    /// rotation-minimising frame by double reflection with `steps` steps per unit parameter for
    /// the spline.
    pub fn frames(&self, us: &[f64], steps: usize) -> Vec<Frame> {
        match self {
            Configuration::Hermite(h) => rmf(h, us, steps),
            other => us.iter().map(|&u| other.frame(u)).collect(),
        }
    }

    /// The configuration parameters as stored in fits files.
    pub fn params(&self) -> Params {
        match *self {
            Configuration::Pcc(CcArc { kappa, phi, length }) => Params::Pcc { kappa, phi, length },
            Configuration::Epcc(e) => Params::Epcc {
                kappa: e.kappa,
                phi: e.phi,
                arc_length: e.arc_length,
                base_length: e.base_length,
                tip_length: e.tip_length,
            },
            Configuration::Hermite(h) => Params::Hermite {
                tip: h.tip().coords.into(),
                tip_tangent: h.tip_tangent().into_inner().into(),
                m0: h.m0(),
                m1: h.m1(),
            },
        }
    }
}

/// Configuration parameters as they appear in `softkin-fits` files (SI units: 1/m, rad, m).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum Params {
    /// Extended PCC (listed first so that untagged reading tries the larger key set first).
    Epcc {
        /// Curvature of the middle arc `[1/m]`.
        kappa: f64,
        /// Bending-plane angle `[rad]`.
        phi: f64,
        /// Length of the arc `[m]`.
        arc_length: f64,
        /// Length of the straight base segment `[m]`.
        base_length: f64,
        /// Length of the straight tip segment `[m]`.
        tip_length: f64,
    },
    /// Conventional PCC.
    Pcc {
        /// Curvature `[1/m]`.
        kappa: f64,
        /// Bending-plane angle `[rad]`.
        phi: f64,
        /// Arc length `[m]`.
        length: f64,
    },
    /// Cubic Hermite spline.
    Hermite {
        /// Tip position `[m]`.
        tip: [f64; 3],
        /// Unit tip tangent.
        tip_tangent: [f64; 3],
        /// Base tangent scale `[m]`.
        m0: f64,
        /// Tip tangent scale `[m]`.
        m1: f64,
    },
}

impl Params {
    /// The configuration these parameters describe; `None` when a number is not finite or a
    /// length, curvature or tangent is out of range.
    pub fn configuration(&self) -> Option<Configuration> {
        if !self.is_finite() {
            return None;
        }
        match *self {
            Params::Pcc { kappa, phi, length } => (kappa >= 0.0 && length > 0.0)
                .then_some(Configuration::Pcc(CcArc { kappa, phi, length })),
            Params::Epcc {
                kappa,
                phi,
                arc_length,
                base_length,
                tip_length,
            } => (kappa >= 0.0 && arc_length >= 0.0 && base_length >= 0.0 && tip_length >= 0.0)
                .then_some(Configuration::Epcc(ExtendedArc {
                    kappa,
                    phi,
                    arc_length,
                    base_length,
                    tip_length,
                })),
            Params::Hermite {
                tip,
                tip_tangent,
                m0,
                m1,
            } => {
                let t = Vector3::from(tip_tangent);
                (m0 > 0.0 && m1 > 0.0 && t.norm() > 0.0).then(|| {
                    Configuration::Hermite(HermiteSpline::new(
                        Point3::from(tip),
                        Unit::new_normalize(t),
                        m0,
                        m1,
                    ))
                })
            }
        }
    }
}

/// Options of a fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Accuracy of distances and nearest points, relative to the backbone's length, in (0, 1e-3].
    /// Default [`DEFAULT_RELATIVE_ACCURACY`] (`docs/architecture.md` asks 1e-6 or better).
    pub relative_accuracy: f64,
    /// Double-reflection steps per unit parameter for the spline's frames, 1 to 1 000 000.
    /// Default [`DEFAULT_FRAME_STEPS`](crate::DEFAULT_FRAME_STEPS) (64).
    pub frame_steps: usize,
    /// What the Hermite fit minimises (default: the mean deviation).
    pub objective: Objective,
}

/// The default accuracy of distances and nearest points in fits, relative to the backbone's
/// length (1e-9: 0.1 nm on a 100 mm actuator).
pub const DEFAULT_RELATIVE_ACCURACY: f64 = 1e-9;

impl FitOptions {
    /// Refuse options no fit can honour, naming the field and its valid range.
    pub fn check(&self) -> Result<(), FitError> {
        let a = self.relative_accuracy;
        if !(a > 0.0 && a <= 1e-3) {
            return Err(FitError::Options(format!(
                "relative_accuracy is {a:e}; it must lie in (0, 1e-3] (default {DEFAULT_RELATIVE_ACCURACY:e})"
            )));
        }
        if !(1..=1_000_000).contains(&self.frame_steps) {
            return Err(FitError::Options(format!(
                "frame_steps is {}; it must be 1 to 1000000 (default {})",
                self.frame_steps,
                crate::frames::DEFAULT_FRAME_STEPS
            )));
        }
        Ok(())
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            relative_accuracy: DEFAULT_RELATIVE_ACCURACY,
            frame_steps: crate::frames::DEFAULT_FRAME_STEPS,
            objective: Objective::MeanDeviation,
        }
    }
}

/// The fit of one sample, as stored in `softkin-fits` files.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SampleFit {
    /// The sample's id.
    pub id: String,
    /// Configuration parameters.
    pub params: Params,
    /// Mean distance of the backbone points to the model curve `[m]`.
    pub mean_deviation: f64,
    /// Largest distance of a backbone point to the model curve `[m]`.
    pub max_deviation: f64,
    /// Distance between the model's tip and the backbone's tip `[m]`.
    pub tip_position_error: f64,
    /// Tip angle errors `[deg]`.
    pub tip_error_deg: TipErrors,
    /// The model's tip frame, 4×4 column-major.
    pub tip_frame: [f64; 16],
    /// Optimiser iterations (0 for closed forms).
    pub iterations: usize,
    /// Whether the optimiser met its convergence test (true for closed forms).
    pub converged: bool,
    /// Why the fit stopped (`converged` is its summary). Fits files of older softkins lack it:
    /// read as `unrecorded`.
    #[serde(default = "TerminationReason::unknown")]
    pub termination: TerminationReason,
    /// What a user should know about this fit (a broken convention of the data, a fit at a
    /// bound), empty when none.
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// Why a fit stopped (the fits files' `termination`, snake_case).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerminationReason {
    /// A closed form (PCC): nothing to iterate.
    ClosedForm,
    /// The convergence test was met (the predicted remaining decrease below 1e-13 of the
    /// objective; for EPCC the bracketed search closed).
    Converged,
    /// A step failed where the model promised less than the objective's evaluation noise
    /// (1e-10 relative): the minimum to that noise. Counts as converged.
    NoiseFloor,
    /// A tangent scale at its bound (e^±8 of the backbone length): the shape wants a corner
    /// or a loop. Not converged.
    AtScaleBound,
    /// The fitted spline is more than 3× as long as the backbone: it runs away between the
    /// points (a backbone that does not start at the clamped base?). Not converged.
    TooLong,
    /// The evaluation budget (100) ran out. Not converged.
    MaxIterations,
    /// The Hessian could not be inverted. Not converged.
    SingularHessian,
    /// Read from a fits file that did not record it.
    Unrecorded,
}

impl TerminationReason {
    /// Whether this ending counts as converged.
    pub fn is_converged(self) -> bool {
        matches!(
            self,
            TerminationReason::ClosedForm
                | TerminationReason::Converged
                | TerminationReason::NoiseFloor
        )
    }

    fn unknown() -> TerminationReason {
        TerminationReason::Unrecorded
    }
}

/// A `softkin-fits` file.
///
/// In the file, robot fits ([`FitsFile::robots`]) stand in the `samples` list beside the
/// one-actuator fits, told apart by their `segments` key.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(from = "RawFitsFile", into = "RawFitsFile")]
pub struct FitsFile {
    /// Always [`FITS_FORMAT`].
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// The model fitted.
    pub model: Model,
    /// Where the samples came from: the dataset's file and `source`, and its sample count.
    #[serde(default)]
    pub dataset: serde_json::Value,
    /// One fit per usable one-actuator sample.
    pub samples: Vec<SampleFit>,
    /// One fit per usable robot sample (samples with `segments`).
    pub robots: Vec<RobotSampleFit>,
    /// Samples that could not be fitted, with the reason.
    pub rejected: Vec<RejectedSample>,
}

/// The fits of one robot sample with one model: per segment, and the chain rebuilt from them
/// (`docs/robot.md`, "Fitting a robot sample").
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotSampleFit {
    /// The sample's id.
    pub id: String,
    /// Per segment, base first: the segment's own fit in its base frame, and that frame.
    pub segments: Vec<crate::SegmentFit>,
    /// The chained judgement.
    pub chain: crate::ChainJudgement,
}

impl RobotSampleFit {
    /// Each segment's *chained* base frame in the robot's base frame — segment 0 on its measured
    /// base, segment k on segment k − 1's chained base · fitted tip frame · measured mounting (as
    /// [`crate::fit_chain`] judges the chain) — and the chained end frame last (one more than the
    /// segments).
    ///
    /// # Errors
    /// Naming the segment: a frame that is not rigid, or a segment k > 0 without `mounting` (a
    /// fits file of an older softkin).
    pub fn chained_frames(&self) -> Result<Vec<Frame>, String> {
        let frame = |m: &[f64; 16], what: &str, k: usize| {
            crate::frame_from_column_major(m)
                .ok_or_else(|| format!("segment {k}: its {what} is not a rigid transform"))
        };
        let mut out = Vec::with_capacity(self.segments.len() + 1);
        for (k, seg) in self.segments.iter().enumerate() {
            let base = match out.last() {
                None => frame(&seg.base_frame, "base_frame", k)?,
                Some(prev_base) => {
                    let prev = &self.segments[k - 1];
                    let mounting = seg.mounting.as_ref().ok_or_else(|| {
                        format!(
                            "segment {k} has no mounting (a fits file of an older softkin: fit \
                             again)"
                        )
                    })?;
                    prev_base
                        * frame(&prev.fit.tip_frame, "tip_frame", k - 1)?
                        * frame(mounting, "mounting", k)?
                }
            };
            out.push(base);
        }
        if let (Some(last), Some(seg)) = (out.last().copied(), self.segments.last()) {
            out.push(last * frame(&seg.fit.tip_frame, "tip_frame", self.segments.len() - 1)?);
        }
        Ok(out)
    }
}

/// One record of a fits file's `samples` list: a robot's fits (it has `segments`) or one
/// actuator's.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(untagged)]
#[allow(clippy::large_enum_variant)] // short-lived: read or written, then unpacked
enum FitRecord {
    Robot(RobotSampleFit),
    One(SampleFit),
}

impl<'de> serde::Deserialize<'de> for FitRecord {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<FitRecord, D::Error> {
        use serde::de::Error;
        // Told apart by the key, so that a malformed record gets its own type's message.
        let v = serde_json::Value::deserialize(d)?;
        if v.get("segments").is_some() {
            serde_json::from_value(v).map(FitRecord::Robot)
        } else {
            serde_json::from_value(v).map(FitRecord::One)
        }
        .map_err(D::Error::custom)
    }
}

/// [`FitsFile`] as the file holds it.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
struct RawFitsFile {
    format: String,
    version: u32,
    model: Model,
    #[serde(default)]
    dataset: serde_json::Value,
    samples: Vec<FitRecord>,
    #[serde(default)]
    rejected: Vec<RejectedSample>,
}

impl From<RawFitsFile> for FitsFile {
    fn from(raw: RawFitsFile) -> FitsFile {
        let (mut samples, mut robots) = (Vec::new(), Vec::new());
        for r in raw.samples {
            match r {
                FitRecord::One(f) => samples.push(f),
                FitRecord::Robot(f) => robots.push(f),
            }
        }
        FitsFile {
            format: raw.format,
            version: raw.version,
            model: raw.model,
            dataset: raw.dataset,
            samples,
            robots,
            rejected: raw.rejected,
        }
    }
}

impl From<FitsFile> for RawFitsFile {
    fn from(f: FitsFile) -> RawFitsFile {
        RawFitsFile {
            format: f.format,
            version: f.version,
            model: f.model,
            dataset: f.dataset,
            samples: f
                .samples
                .into_iter()
                .map(FitRecord::One)
                .chain(f.robots.into_iter().map(FitRecord::Robot))
                .collect(),
            rejected: f.rejected,
        }
    }
}

impl Params {
    /// The parameters as plain numbers, in the order of their fields (at most 8; the rest of
    /// the array is zero), and how many there are. No allocation: decoding a network output in a
    /// control loop goes through here.
    fn numbers(&self) -> ([f64; 8], usize) {
        match *self {
            Params::Pcc { kappa, phi, length } => {
                ([kappa, phi, length, 0.0, 0.0, 0.0, 0.0, 0.0], 3)
            }
            Params::Epcc {
                kappa,
                phi,
                arc_length,
                base_length,
                tip_length,
            } => (
                [
                    kappa,
                    phi,
                    arc_length,
                    base_length,
                    tip_length,
                    0.0,
                    0.0,
                    0.0,
                ],
                5,
            ),
            Params::Hermite {
                tip,
                tip_tangent,
                m0,
                m1,
            } => {
                let [x, y, z] = tip;
                let [tx, ty, tz] = tip_tangent;
                ([x, y, z, tx, ty, tz, m0, m1], 8)
            }
        }
    }

    /// Whether every parameter is finite.
    fn is_finite(&self) -> bool {
        let (v, n) = self.numbers();
        v[..n].iter().all(|x| x.is_finite())
    }
}

impl SampleFit {
    /// Whether every number of the fit is finite (absent normal/binormal errors aside).
    pub fn is_finite(&self) -> bool {
        let e = &self.tip_error_deg;
        self.params.is_finite()
            && [
                self.mean_deviation,
                self.max_deviation,
                self.tip_position_error,
                e.tangent,
            ]
            .iter()
            .chain(e.normal.iter())
            .chain(e.binormal.iter())
            .chain(self.tip_frame.iter())
            .all(|v| v.is_finite())
    }
}

impl FitsFile {
    /// The file as JSON text: the header pretty-printed, one sample per line.
    pub fn to_json_string(&self) -> String {
        let mut out = Vec::with_capacity(512 + 700 * (self.samples.len() + self.robots.len()));
        self.write_json(&mut out)
            .expect("writing to memory cannot fail");
        String::from_utf8(out).expect("serde_json writes UTF-8")
    }

    /// [`FitsFile::to_json_string`]'s text, written to `w` as it is made (records a few
    /// thousand at a time, on all cores): the whole text is never held in memory.
    pub fn write_json(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        write!(
            w,
            "{{\n  \"format\": {},\n  \"version\": {},\n  \"model\": \"{}\",\n  \"dataset\": {},\n  \"samples\": [",
            serde_json::json!(self.format),
            self.version,
            self.model,
            self.dataset
        )?;
        let sep = |j: usize| if j == 0 { "\n    " } else { ",\n    " };
        let mut j = 0;
        for chunk in self.samples.chunks(4096) {
            let records: Vec<String> = if chunk.len() < 256 {
                chunk.iter().map(record).collect()
            } else {
                chunk.par_iter().map(record).collect()
            };
            for r in records {
                write!(w, "{}{r}", sep(j))?;
                j += 1;
            }
        }
        for r in &self.robots {
            write!(w, "{}{}", sep(j), record(r))?;
            j += 1;
        }
        w.write_all(if j == 0 {
            b"],\n  \"rejected\": ["
        } else {
            b"\n  ],\n  \"rejected\": ["
        })?;
        for (j, r) in self.rejected.iter().enumerate() {
            write!(w, "{}{}", sep(j), record(r))?;
        }
        w.write_all(if self.rejected.is_empty() {
            b"]\n}\n"
        } else {
            b"\n  ]\n}\n"
        })
    }
}

/// One record of a fits file as JSON text.
fn record<T: serde::Serialize>(r: &T) -> String {
    // Plain structs of numbers, strings and lists: serde_json cannot fail on them (a
    // non-finite number becomes `null`, which the readers refuse by name).
    serde_json::to_string(r).expect("a fits record serialises to JSON")
}

/// Fit `model` to every usable sample of `loaded` on all cores, with the bookkeeping a fits
/// file needs: the samples the dataset reader rejected, those that cannot be condensed to a
/// backbone and reference frame, and those whose fit failed ("pcc fit failed: …") all go to
/// `rejected`, sorted by their position in the dataset file; the others to `samples`, in file
/// order. `dataset` is stored as the file's `dataset` record (its file name, sample count and
/// provenance, say). `fitted` is called once per sample done (for a progress bar; it may run on
/// any thread).
pub fn fit_dataset(
    loaded: &crate::LoadedDataset,
    model: Model,
    options: &FitOptions,
    dataset: serde_json::Value,
    fitted: &(dyn Fn() + Sync),
) -> FitsFile {
    let samples = &loaded.dataset.samples;
    let index = loaded.file_indices();
    #[allow(clippy::large_enum_variant)] // one per sample, unpacked at once
    enum Done {
        One(SampleFit),
        Robot(RobotSampleFit),
    }
    let fit = |s: &Sample| -> Result<Done, String> {
        let r = if s.is_robot() {
            crate::fit_robot_sample(s, model, options)
                .map(|f| {
                    Done::Robot(RobotSampleFit {
                        id: s.id.clone(),
                        segments: f.segments,
                        chain: f.chain,
                    })
                })
                .map_err(|e| match e {
                    // The data's problems are the same for every model: said as they are.
                    crate::RobotFitError::Fit {
                        source: FitError::Backbone(_),
                        ..
                    }
                    | crate::RobotFitError::Frame { .. }
                    | crate::RobotFitError::Mounting { .. }
                    | crate::RobotFitError::Count { .. }
                    | crate::RobotFitError::Empty => e.to_string(),
                    crate::RobotFitError::Fit { .. } => format!("{model} fit failed: {e}"),
                })
        } else {
            fit_sample(s, model, options)
                .map(Done::One)
                .map_err(|e| match e {
                    // A sample that cannot be condensed is no sample for any model: its reason
                    // as is.
                    FitError::Backbone(e) => e.to_string(),
                    e => format!("{model} fit failed: {e}"),
                })
        };
        fitted();
        r
    };
    let results: Vec<Result<Done, String>> = if samples.len() < 2 {
        samples.iter().map(fit).collect()
    } else {
        samples.par_iter().map(fit).collect()
    };
    let mut rejected = loaded.rejected.clone();
    let mut fits = Vec::with_capacity(samples.len());
    let mut robots = Vec::new();
    for ((s, &index), r) in samples.iter().zip(&index).zip(results) {
        match r {
            Ok(Done::One(f)) => fits.push(f),
            Ok(Done::Robot(f)) => robots.push(f),
            Err(reason) => rejected.push(RejectedSample {
                index,
                id: Some(s.id.clone()),
                reason,
            }),
        }
    }
    rejected.sort_by_key(|r| r.index);
    FitsFile {
        format: FITS_FORMAT.into(),
        version: 1,
        model,
        dataset,
        samples: fits,
        robots,
        rejected,
    }
}

/// Fit `model` to one sample: condense it ([`Sample::condense`]) and fit the backbone.
pub fn fit_sample(
    sample: &Sample,
    model: Model,
    options: &FitOptions,
) -> Result<SampleFit, FitError> {
    options.check()?;
    let (backbone, reference) = sample.condense()?;
    let length = backbone.length();
    let accuracy = options.relative_accuracy * length;
    let mut warnings = convention_warnings(&backbone.points, length);
    // (Reversed paths reverse the axis too: their order cannot be told then.)
    if !runs_tip_to_base(&backbone.points, length) {
        warnings.extend(path_order_warning(&sample.paths, &backbone.points));
    }
    // Data that break a convention every model relies on give a fit of another shape.
    let broken_convention = !warnings.is_empty();
    let (config, iterations, termination, e) = if model == Model::Hermite {
        fit_hermite(&backbone, &reference, options, &mut warnings)?
    } else {
        let (config, iterations, converged) = fit_backbone(&backbone, &reference, model, options)?;
        let tip = config.frame(1.0);
        let e = evaluate(&config, &tip, &backbone, &reference, accuracy);
        let termination = match (model, converged) {
            (Model::Pcc, _) => TerminationReason::ClosedForm,
            (_, true) => TerminationReason::Converged,
            (_, false) => TerminationReason::MaxIterations,
        };
        (config, iterations, termination, e)
    };
    let converged = termination.is_converged() && !broken_convention;
    let tip = Frame::from_parts(e.tip_translation.into(), e.tip_rotation);
    let fit = SampleFit {
        id: sample.id.clone(),
        params: config.params(),
        mean_deviation: e.mean_deviation,
        max_deviation: e.max_deviation,
        tip_position_error: e.tip_position_error,
        tip_error_deg: e.tip_error_deg,
        tip_frame: frame_to_column_major(&tip),
        iterations,
        converged,
        termination,
        warnings,
    };
    if !fit.is_finite() {
        return Err(FitError::Degenerate(format!(
            "the {model} fit produced non-finite numbers (coordinates this large or small are not an actuator in metres)"
        )));
    }
    Ok(fit)
}

/// The Hermite fit of a condensed sample (`backbone`, `reference`): the spline, its iterations,
/// why it stopped, and its evaluation from the fit's own final nearest points; warnings about
/// the spline go to `warnings`.
fn fit_hermite(
    backbone: &Backbone,
    reference: &ReferenceFrame,
    options: &FitOptions,
    warnings: &mut Vec<String>,
) -> Result<(Configuration, usize, TerminationReason, Evaluation), FitError> {
    let length = backbone.length();
    let accuracy = options.relative_accuracy * length;
    // The fit's own final nearest points are the deviations, to the same accuracy.
    let (h, report) =
        HermiteSpline::fit(&backbone.points, reference.t, accuracy, options.objective)?;
    let tip = rmf(&h, &[1.0], options.frame_steps)[0];
    let deviations = report.nearest.iter().map(|n| n.distance).collect();
    let e = Evaluation::from_deviations(deviations, &tip, backbone, reference);
    warnings.extend(hermite_warnings(&h, &report, length));
    Ok((
        Configuration::Hermite(h),
        report.iterations,
        report.termination,
        e,
    ))
}

/// Warnings about a fitted spline `h` of a backbone of `length` `[m]`: a refit after a run-away,
/// a tangent scale at its bound, a spline that runs away between the points.
fn hermite_warnings(h: &HermiteSpline, report: &ScaleFitReport, length: f64) -> Vec<String> {
    let mut warnings = Vec::new();
    if report.fold_free {
        warnings.push(format!(
            "the unbounded fit ran away (a spline more than 3× as long as the backbone, \
             folding back onto it: a nearly straight shape, where the deviation hardly \
             depends on the scales); refitted with m0, m1 ≤ 3× the backbone's length \
             (m0 = {:.3e} m, m1 = {:.3e} m)",
            h.m0(),
            h.m1()
        ));
    }
    match report.termination {
        TerminationReason::AtScaleBound
            if report.fold_free && h.m0().max(h.m1()) >= 2.999 * length =>
        {
            warnings
                .push("a tangent scale is at the refit's bound of 3× the backbone's length".into())
        }
        TerminationReason::AtScaleBound => warnings.push(format!(
            "a tangent scale is at its bound (m0 = {:.3e} m, m1 = {:.3e} m, e^±8 of the \
             backbone's length): the shape wants a corner or a loop a cubic cannot give",
            h.m0(),
            h.m1()
        )),
        TerminationReason::TooLong => warnings.push(
            "the fitted spline is more than 3× as long as the backbone: it runs away \
             between the points"
                .into(),
        ),
        _ => {}
    }
    warnings
}

/// Warnings when a backbone breaks the conventions every model assumes (`docs/formats.md`: points
/// base → tip, clamped at the origin, leaving along +z, and a total bending below one turn), so
/// that its fit describes another shape: the fit is then marked unconverged.
fn convention_warnings(points: &[Point3], length: f64) -> Vec<String> {
    let mut out = Vec::new();
    let Some(first) = points.first() else {
        return out;
    };
    let offset = first.coords.norm();
    let reversed = runs_tip_to_base(points, length);
    if reversed {
        out.push(format!(
            "the backbone ends at the base origin and starts {:.3} mm from it: its points (or \
             the paths') run tip → base; list them base → tip (docs/formats.md)",
            offset * 1e3
        ));
    } else if offset > 0.01 * length {
        out.push(format!(
            "the backbone starts {:.3} mm from the base origin ({:.1} % of its length); every \
             model is clamped at the origin with its axis along +z (express the data in the \
             base frame)",
            offset * 1e3,
            100.0 * offset / length
        ));
    }
    // The first chord's direction: a clamped actuator leaves the base along +z. A chord of a
    // bent body is tilted by about half the turn between it and the next chord (equal chords
    // on a circle: exactly half); beyond that by more than 10°, the data's axis is not +z.
    let chords: Vec<crate::Vector3> = points
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|c| c.norm() > 0.0)
        .take(2)
        .map(|c| c.normalize())
        .collect();
    if let Some(d) = chords.first() {
        let angle = d.z.clamp(-1.0, 1.0).acos().to_degrees();
        let turn = chords
            .get(1)
            .map_or(0.0, |e| d.dot(e).clamp(-1.0, 1.0).acos().to_degrees());
        if angle - 0.5 * turn > 10.0 && !reversed {
            out.push(format!(
                "the backbone leaves the base {angle:.1}° away from +z; every model leaves the \
                 base along +z (express the data in the base frame)"
            ));
        }
    }
    let bending = total_bending_deg(points);
    if bending >= 359.0 {
        out.push(format!(
            "the backbone turns {bending:.0}° in all: at a full turn and beyond, the tip pose no \
             longer determines a constant-curvature arc or a cubic (out of the representations' \
             range, which ends below 360°)"
        ));
    }
    out
}

/// Whether a backbone ends at the base origin but starts away from it (within / beyond 1 % of
/// its length): points listed tip → base.
fn runs_tip_to_base(points: &[Point3], length: f64) -> bool {
    match (points.first(), points.last()) {
        (Some(a), Some(b)) => a.coords.norm() > 0.01 * length && b.coords.norm() <= 0.01 * length,
        _ => false,
    }
}

/// The total turning of a polyline's tangent `[°]`: the turns between its chords, taken over
/// at most 16 chords of about equal point counts (so that marker noise between neighbours does
/// not add up), plus the half of each end chord's own turn that lies beyond its neighbour (the
/// end tangents; a chord's turn taken in proportion to its length, as on an arc).
pub(crate) fn total_bending_deg(points: &[Point3]) -> f64 {
    let m = points.len();
    if m < 3 {
        return 0.0;
    }
    let chords_wanted = (m - 1).min(16);
    let picked: Vec<Point3> = (0..=chords_wanted)
        .map(|j| points[j * (m - 1) / chords_wanted])
        .collect();
    let chords: Vec<(crate::Vector3, f64)> = picked
        .windows(2)
        .filter_map(|w| {
            let c = w[1] - w[0];
            c.try_normalize(0.0).map(|u| (u, c.norm()))
        })
        .collect();
    let turns: Vec<f64> = chords
        .windows(2)
        .map(|c| c[0].0.dot(&c[1].0).clamp(-1.0, 1.0).acos())
        .collect();
    let (Some(a), Some(b)) = (turns.first(), turns.last()) else {
        return 0.0;
    };
    // A turn between chords of lengths h, h' is (α + α')/2 with α ∝ h: the end chord's α/2.
    let n = chords.len();
    let end = |turn: f64, h: f64, h_next: f64| turn * h / (h + h_next);
    let ends = end(*a, chords[0].1, chords[1].1) + end(*b, chords[n - 1].1, chords[n - 2].1);
    (turns.iter().sum::<f64>() + ends).to_degrees()
}

/// A warning when the surface paths go clockwise about the body's axis: softkin numbers them
/// counter-clockwise seen from the tip (about +z, path 0 opposite chamber 0), and the reference
/// frame's normal and binormal are taken from that order. The base ring (each path's first
/// present point) is compared with the backbone's first chord; `None` without a ring (fewer than
/// 3 paths with a point) or for a ring too flat to tell.
fn path_order_warning(paths: &[Vec<Option<Point3>>], backbone: &[Point3]) -> Option<String> {
    let ring: Vec<Point3> = paths
        .iter()
        .filter_map(|p| p.iter().flatten().next().copied())
        .collect();
    if ring.len() < 3 {
        return None;
    }
    let centre = ring.iter().map(|p| p.coords).sum::<crate::Vector3>() / ring.len() as f64;
    let normal: crate::Vector3 = (0..ring.len())
        .map(|i| (ring[i].coords - centre).cross(&(ring[(i + 1) % ring.len()].coords - centre)))
        .sum();
    let axis = backbone
        .windows(2)
        .map(|w| w[1] - w[0])
        .find(|c| c.norm() > 0.0)?
        .normalize();
    let radius = ring
        .iter()
        .map(|p| (p.coords - centre).norm())
        .fold(0.0, f64::max);
    // The Newell normal's length is twice the ring's area: a ring seen edge-on has none.
    let along = normal.dot(&axis);
    (along < -0.1 * radius * radius).then(|| {
        "the surface paths go clockwise about the body's axis seen from the tip; softkin \
         numbers them counter-clockwise (path 0 opposite chamber 0; docs/formats.md), and the \
         normal and binormal of the reference frame come out mirrored: reorder the paths"
            .to_owned()
    })
}

pub(crate) fn polyline_length(points: &[Point3]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Fit `model` to a backbone with its reference frame. Returns the configuration, the
/// optimiser's iteration count and whether it converged.
///
/// - pcc: the closed-form arc through the backbone tip ([`CcArc::through_tip`]);
/// - epcc: the conventional arc's φ and θ kept, the straight-end length s minimising the mean
///   deviation ([`ExtendedArc::fit`]; the iteration count is its number of mean evaluations);
/// - hermite: [`HermiteSpline::fit`] with the reference tip tangent.
pub fn fit_backbone(
    backbone: &Backbone,
    reference: &ReferenceFrame,
    model: Model,
    options: &FitOptions,
) -> Result<(Configuration, usize, bool), FitError> {
    let tip = backbone
        .tip()
        .ok_or_else(|| FitError::Degenerate("the backbone has no points".into()))?;
    let accuracy = options.relative_accuracy * backbone.length();
    match model {
        Model::Pcc => Ok((Configuration::Pcc(CcArc::through_tip(&tip)?), 0, true)),
        Model::Epcc => {
            let pcc = CcArc::through_tip(&tip)?;
            let (e, evaluations) = ExtendedArc::fit(&pcc, &backbone.points);
            Ok((Configuration::Epcc(e), evaluations, true))
        }
        Model::Hermite => {
            let (h, report) =
                HermiteSpline::fit(&backbone.points, reference.t, accuracy, options.objective)?;
            Ok((
                Configuration::Hermite(h),
                report.iterations,
                report.converged,
            ))
        }
    }
}
