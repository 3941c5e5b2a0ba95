//! The `softkin-dataset` file format (JSON, and the CSV pair for spreadsheets and motion capture).
//!
//! Parsing is done once, here: every sample becomes a checked [`Sample`] or a [`RejectedSample`]
//! that says what is wrong with it, so one bad sample does not cost the others.

use crate::backbone::{Backbone, BackboneError, ReferenceFrame};
use crate::frames::{frame_from_column_major, frame_to_column_major};
use crate::{Frame, Point3, Vector3};
use serde_json::{json, Map, Value};
use std::collections::HashSet;

mod arrays;
pub use arrays::{backbone_from_array, paths_from_array};
#[cfg(feature = "io")]
mod csv_pair;
mod source;
pub use source::{
    Fea as FeaSource, FeaCase, FeaCorrupt, FeaCounts, FeaLimit, FeaMesh,
    Measured as MeasuredSource, Simulated as SimulatedSource, SimulatedSegment, Source,
    SourceError,
};
#[cfg(feature = "io")]
mod npz;
mod typed;

/// The `format` tag of dataset files.
pub const DATASET_FORMAT: &str = "softkin-dataset";
/// The dataset format version this crate reads and writes.
pub const DATASET_VERSION: u64 = 1;

/// A whole-file problem: nothing in the file can be used.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The text is not valid JSON.
    #[error("not valid JSON at line {line}, column {column}: {message}")]
    Json {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the JSON parser says.
        message: String,
    },
    /// The JSON is not a softkin dataset (wrong or missing top-level field).
    #[error("{0}")]
    Format(String),
    /// The dataset has no samples.
    #[error("the dataset has no samples (the field `samples` is an empty list); a dataset needs at least one sample")]
    Empty,
    /// A CSV file is malformed (or unreadable: `line` is then 0 and not shown).
    #[error("{file}: {}{message}", line_prefix(*.line))]
    Csv {
        /// `samples.csv` or `points.csv`.
        file: &'static str,
        /// 1-based line; 0 when the CSV reader cannot say where (an I/O or UTF-8 error).
        line: u64,
        /// What is wrong.
        message: String,
    },
}

/// `line N: ` for a 1-based line, nothing for 0 (no line known).
fn line_prefix(line: u64) -> String {
    if line == 0 {
        String::new()
    } else {
        format!("line {line}: ")
    }
}

/// One deformation sample, checked: every number finite, paths of equal length.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Identifier, unique in its dataset.
    pub id: String,
    /// Chamber pressures `[Pa]`, one per chamber; empty for measured data without them.
    pub pressure: Vec<f64>,
    /// Other actuation inputs (tendon forces, motor angles…), named in the dataset's
    /// `source.input_names`; empty for pressure-driven samples.
    pub inputs: Vec<f64>,
    /// Gravity in the base frame `[m/s²]`; zero when not given.
    pub gravity: Vector3,
    /// Surface paths (k ≥ 3, or none), each base → tip with the same number of points;
    /// `None` is a missing marker.
    pub paths: Vec<Vec<Option<Point3>>>,
    /// A backbone given by the sample itself (≥ 2 points, base → tip); it takes precedence over
    /// the mean of the paths.
    pub backbone: Option<Vec<Point3>>,
    /// A measured tip pose.
    pub tip_frame: Option<Frame>,
    /// A robot sample's segments, base first (`docs/robot.md`, "Robot samples in a dataset"); empty
    /// for one actuator. A robot sample gives its geometry here only: its own `paths`, `backbone`
    /// and `tip_frame` are then empty.
    pub segments: Vec<Segment>,
}

/// One segment of a robot sample: the geometry of a one-actuator sample, every coordinate in the
/// robot's base frame, and optionally the segment's base frame (for backbone-only data, where it
/// cannot be measured from the paths).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segment {
    /// Surface paths (k ≥ 3, or none), base → tip, the same number of points each.
    pub paths: Vec<Vec<Option<Point3>>>,
    /// The segment's own backbone (≥ 2 points).
    pub backbone: Option<Vec<Point3>>,
    /// A measured tip pose of the segment.
    pub tip_frame: Option<Frame>,
    /// The segment's base frame in the robot's base frame (the `base_frame` key); `None`: measured
    /// from the first point of each path (identity for segment 0).
    pub base_frame: Option<Frame>,
}

/// The most segments a robot sample may have (a chain of a few actuators; more is a mistake).
pub const MAX_SEGMENTS: usize = 64;

/// A case that a simulator or FEA run could not solve, recorded in the dataset instead of a sample.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FailedCase {
    /// Identifier of the case.
    pub id: String,
    /// Chamber pressures of the case `[Pa]`.
    #[serde(default)]
    pub pressure: Vec<f64>,
    /// Gravity of the case `[m/s²]`.
    #[serde(default)]
    pub gravity: [f64; 3],
    /// Why it failed (e.g. "not converged: residual 3.2e-4 after 50 iterations").
    pub reason: String,
}

/// A sample that could not be used, and why.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RejectedSample {
    /// 0-based position of the sample in the file (`samples[index]`, or the order of first
    /// appearance in `samples.csv`).
    pub index: usize,
    /// Its id, when it has one.
    pub id: Option<String>,
    /// What is wrong, naming the field (and line, for CSV) and what would be valid.
    pub reason: String,
}

impl std::fmt::Display for RejectedSample {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.id {
            Some(id) => write!(f, "sample {} ({id:?}): {}", self.index, self.reason),
            None => write!(f, "sample {}: {}", self.index, self.reason),
        }
    }
}

/// A set of samples with its provenance.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    /// Where the samples came from (`kind`: simulate | fea | measured, design, solver, …).
    pub source: Source,
    /// The samples.
    pub samples: Vec<Sample>,
    /// Cases that could not be solved.
    pub failed: Vec<FailedCase>,
}

/// A parsed dataset: the usable samples and the rejected ones.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedDataset {
    /// The dataset of valid samples.
    pub dataset: Dataset,
    /// Samples that were left out, with the reason.
    pub rejected: Vec<RejectedSample>,
}

impl LoadedDataset {
    /// The position in the file (`samples[i]`, or the row order of `samples.csv`) of each usable
    /// sample of [`LoadedDataset::dataset`], in order: for messages that name a sample by its
    /// place in the file.
    pub fn file_indices(&self) -> Vec<usize> {
        let skipped: HashSet<usize> = self.rejected.iter().map(|r| r.index).collect();
        (0..)
            .filter(|i| !skipped.contains(i))
            .take(self.dataset.samples.len())
            .collect()
    }

    /// Move the samples whose pressures are implausible ([`implausible_pressure`]) to
    /// [`LoadedDataset::rejected`], in file order with the others.
    fn reject_implausible(mut self) -> LoadedDataset {
        let positions = self.file_indices();
        let mut kept = Vec::with_capacity(self.dataset.samples.len());
        for (s, index) in std::mem::take(&mut self.dataset.samples)
            .into_iter()
            .zip(positions)
        {
            match implausible_pressure(&s.pressure).or_else(|| tip_frame_apart(&s)) {
                Some(reason) => self.rejected.push(RejectedSample {
                    index,
                    id: Some(s.id.clone()),
                    reason,
                }),
                None => kept.push(s),
            }
        }
        self.dataset.samples = kept;
        self.rejected.sort_by_key(|r| r.index);
        self
    }
}

/// Why a sample's `tip_frame` cannot be its tip: its origin lies farther from the tip of its
/// geometry (the backbone's last point, or the mean of the paths' last points) than the
/// geometry's whole length, and at least 10 mm — a frame in another unit or another frame (a
/// measured backbone that stops short of the tip stays well inside that).
fn tip_frame_apart(s: &Sample) -> Option<String> {
    let frame = s.tip_frame.as_ref()?;
    let (tip, length) = if let Some(b) = s.backbone.as_ref().filter(|b| b.len() >= 2) {
        let length: f64 = b.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        (*b.last()?, length)
    } else {
        let ends: Vec<Point3> = s.paths.iter().filter_map(|p| *p.last()?).collect();
        if ends.is_empty() {
            return None;
        }
        let mean = ends.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / ends.len() as f64;
        let first = s.paths[0]
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<Point3>>();
        let length: f64 = first.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        (Point3::from(mean), length)
    };
    let origin = Point3::from(frame.translation.vector);
    let apart = (origin - tip).norm();
    let allowed = length.max(1e-2);
    (apart > allowed).then(|| {
        format!(
            "tip_frame's origin ({:.4}, {:.4}, {:.4}) m lies {apart:.4} m from the tip of the \
             sample's geometry, more than {allowed:.4} m: is it in another unit or frame? (the \
             tip frame is the tip's pose in the base frame, in metres)",
            origin.x, origin.y, origin.z
        )
    })
}

/// The largest chamber pressure a dataset may hold `[Pa]`: 1000 bar, far beyond any soft
/// actuator (a larger number is in other units, or garbage).
pub const MAX_PRESSURE: f64 = 1e8;

/// Why chamber pressures (gauge, Pa) are implausible, naming the field: below vacuum, or
/// beyond [`MAX_PRESSURE`].
pub fn implausible_pressure(pressure: &[f64]) -> Option<String> {
    let (i, p) = pressure
        .iter()
        .enumerate()
        .find(|(_, p)| !(-ATMOSPHERE..=MAX_PRESSURE).contains(*p))?;
    Some(if *p < -ATMOSPHERE {
        format!(
            "pressure[{i}] is {p} Pa, below vacuum ({} Pa gauge): pressures are gauge pressures \
             in Pa",
            -ATMOSPHERE
        )
    } else {
        format!(
            "pressure[{i}] is {p:e} Pa, beyond a plausible {MAX_PRESSURE:e} Pa (1000 bar): \
             pressures are in Pa (23000 for 230 mbar)"
        )
    })
}

/// The atmosphere's pressure `[Pa]`: the lowest gauge pressure (vacuum) is minus it.
pub const ATMOSPHERE: f64 = 101_325.0;

impl Sample {
    /// A sample that gives only a backbone (measured data: markers or disks along the body).
    pub fn from_backbone(id: impl Into<String>, backbone: Vec<Point3>) -> Sample {
        Sample {
            id: id.into(),
            pressure: Vec::new(),
            inputs: Vec::new(),
            gravity: Vector3::zeros(),
            paths: Vec::new(),
            backbone: Some(backbone),
            tip_frame: None,
            segments: Vec::new(),
        }
    }

    /// A sample of complete surface paths.
    pub fn from_paths(id: impl Into<String>, paths: Vec<Vec<Point3>>) -> Sample {
        Sample {
            id: id.into(),
            pressure: Vec::new(),
            inputs: Vec::new(),
            gravity: Vector3::zeros(),
            paths: paths
                .into_iter()
                .map(|p| p.into_iter().map(Some).collect())
                .collect(),
            backbone: None,
            tip_frame: None,
            segments: Vec::new(),
        }
    }

    /// A robot sample of `segments`, base first, in the robot's base frame.
    pub fn from_segments(id: impl Into<String>, segments: Vec<Segment>) -> Sample {
        Sample {
            segments,
            ..Sample::from_paths(id, Vec::new())
        }
    }

    /// Whether this is a robot sample (it has `segments`).
    pub fn is_robot(&self) -> bool {
        !self.segments.is_empty()
    }

    /// For the writers: a robot sample with top-level geometry as well is neither kind (no
    /// reader would take it back); `Err` names the sample (`index` its place).
    pub(crate) fn check_kind(&self, index: usize) -> Result<(), String> {
        if self.is_robot()
            && (!self.paths.is_empty() || self.backbone.is_some() || self.tip_frame.is_some())
        {
            return Err(format!(
                "sample {index} ({:?}) has both segments (a robot) and top-level paths, backbone \
                 or tip_frame (one actuator); give a robot's geometry in its segments only",
                self.id
            ));
        }
        Ok(())
    }

    /// Segment `k` of a robot sample as a one-actuator sample (still in the robot's base frame),
    /// with this sample's id, gravity and no pressures; `None` when there is no segment `k`.
    pub fn segment_sample(&self, k: usize) -> Option<Sample> {
        let seg = self.segments.get(k)?;
        Some(Sample {
            id: self.id.clone(),
            pressure: Vec::new(),
            inputs: Vec::new(),
            gravity: self.gravity,
            paths: seg.paths.clone(),
            backbone: seg.backbone.clone(),
            tip_frame: seg.tip_frame,
            segments: Vec::new(),
        })
    }

    /// The sample's backbone and reference tip frame.
    ///
    /// The backbone is the sample's own, or else the mean of its paths ([`Backbone::from_paths`]).
    /// The reference frame comes from the paths' tip points when there are paths, else from
    /// `tip_frame`, else the tangent is estimated from the backbone and n_ref, b_ref are absent.
    /// With paths and a `tip_frame` both given, the measured `tip_frame` wins.
    pub fn condense(&self) -> Result<(Backbone, ReferenceFrame), BackboneError> {
        if self.is_robot() {
            return Err(BackboneError::RobotSample(self.segments.len()));
        }
        let backbone = match &self.backbone {
            Some(points) => Backbone {
                points: points.clone(),
            },
            None => Backbone::from_paths(&self.paths),
        };
        if backbone.points.len() < 2 {
            return Err(BackboneError::TooFewPoints(backbone.points.len()));
        }
        let reference = if let Some(frame) = &self.tip_frame {
            ReferenceFrame::from_tip_frame(frame)
        } else if !self.paths.is_empty() {
            let mut tips = Vec::with_capacity(self.paths.len());
            for (k, path) in self.paths.iter().enumerate() {
                match path.last().copied().flatten() {
                    Some(p) => tips.push(p),
                    None => {
                        return Err(BackboneError::MissingTip {
                            path: k,
                            point: path.len().saturating_sub(1),
                        })
                    }
                }
            }
            let tip = backbone.points[backbone.points.len() - 1];
            ReferenceFrame::from_tip_points(&tips, &tip)?
        } else {
            ReferenceFrame::from_backbone(&backbone.points)?
        };
        // With paths, the backbone's last point must be the tip index.
        if self.backbone.is_none() && !self.paths.is_empty() {
            let n = self.paths[0].len();
            let last_present = (0..self.paths.len()).any(|k| self.paths[k][n - 1].is_some());
            if !last_present {
                return Err(BackboneError::MissingTip {
                    path: 0,
                    point: n - 1,
                });
            }
        }
        Ok((backbone, reference))
    }
}

/// The largest gravity accepted `[m/s²]`: 100 g, what the simulators accept.
pub const MAX_GRAVITY: f64 = 100.0 * 9.80665;

/// Read a sample's gravity `[gx, gy, gz]` (finite numbers in m/s², each at most 100 g).
fn gravity_vector(v: &Value) -> Result<Vector3, String> {
    let a = v.as_array().ok_or_else(|| {
        format!(
            "gravity must be a vector [x, y, z] of numbers in m/s², found {}",
            kind(v)
        )
    })?;
    if a.len() != 3 {
        return Err(format!(
            "gravity must have 3 coordinates [x, y, z], found {}",
            a.len()
        ));
    }
    let mut g = [0.0; 3];
    for (j, x) in a.iter().enumerate() {
        let field = format!("gravity[{j}]");
        g[j] = finite(x, &field)?;
        if g[j].abs() > MAX_GRAVITY {
            return Err(format!(
                "{field} is {:e} m/s²; gravity is in m/s² and at most 100 g ({MAX_GRAVITY} m/s²) \
                 in magnitude",
                g[j]
            ));
        }
    }
    Ok(Vector3::new(g[0], g[1], g[2]))
}

/// Read a JSON point `[x, y, z]` (finite numbers).
fn point(v: &Value, field: &str) -> Result<Point3, String> {
    let a = v.as_array().ok_or_else(|| {
        format!(
            "{field} must be a point [x, y, z] of numbers in metres, found {}",
            kind(v)
        )
    })?;
    if a.len() != 3 {
        return Err(format!(
            "{field} must have 3 coordinates [x, y, z], found {}",
            a.len()
        ));
    }
    let mut c = [0.0; 3];
    for (j, x) in a.iter().enumerate() {
        c[j] = coordinate(x, &format!("{field}[{j}]"))?;
    }
    Ok(Point3::new(c[0], c[1], c[2]))
}

/// A sample's (or segment's) paths and backbone, borrowed.
type GeometryRef<'a> = (&'a [Vec<Option<Point3>>], Option<&'a [Point3]>);

/// The largest coordinate magnitude accepted `[m]`: no soft actuator or robot reaches 10 m, and
/// a dataset in millimetres (a 100 mm actuator written as 100) does.
pub const MAX_COORDINATE: f64 = 10.0;

/// The largest point or path index accepted in `points.csv`.
#[cfg(feature = "io")]
const MAX_INDEX: usize = 1_000_000;

fn coordinate(v: &Value, field: &str) -> Result<f64, String> {
    let x = finite(v, field)?;
    if x.abs() > MAX_COORDINATE {
        return Err(format!(
            "{field} is {x:e} m; coordinates are in metres and at most {MAX_COORDINATE} m in magnitude (is the dataset in millimetres? divide by 1000)"
        ));
    }
    Ok(x)
}

fn finite(v: &Value, field: &str) -> Result<f64, String> {
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(format!(
            "{field} must be a finite number, found {}",
            kind(v)
        )),
    }
}

fn numbers(v: &Value, field: &str) -> Result<Vec<f64>, String> {
    let a = v
        .as_array()
        .ok_or_else(|| format!("{field} must be a list of numbers, found {}", kind(v)))?;
    a.iter()
        .enumerate()
        .map(|(j, x)| finite(x, &format!("{field}[{j}]")))
        .collect()
}

fn kind(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("{b}"),
        Value::Number(n) => format!("the number {n}"),
        Value::String(s) => format!("the string {s:?}"),
        Value::Array(a) => format!("a list of {} item(s)", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

/// Check a sample's parts that do not depend on the file format.
fn check_geometry(
    paths: &[Vec<Option<Point3>>],
    backbone: &Option<Vec<Point3>>,
) -> Result<(), String> {
    if !paths.is_empty() {
        if paths.len() < 3 {
            return Err(if backbone.is_some() {
                format!(
                    "paths: {} path(s) given beside the backbone; the tip's reference frame (and \
                     a segment's base frame) takes at least 3 surface paths: give 3 or more, or \
                     leave `paths` out to use the backbone alone",
                    paths.len()
                )
            } else {
                format!(
                    "paths: {} path(s) given; a backbone needs at least 3 surface paths (or give \
                     `backbone` instead)",
                    paths.len()
                )
            });
        }
        let n = paths[0].len();
        for (k, p) in paths.iter().enumerate() {
            if p.len() != n {
                return Err(format!(
                    "paths[{k}] has {} points but paths[0] has {n}: all paths of a sample must have the same number of points",
                    p.len()
                ));
            }
        }
        if n < 2 {
            return Err(format!(
                "paths have {n} point(s) each; at least 2 (base and tip) are needed"
            ));
        }
    }
    match backbone {
        Some(b) if b.len() < 2 => Err(format!(
            "backbone has {} point(s); at least 2 (base and tip) are needed",
            b.len()
        )),
        None if paths.is_empty() => {
            Err("the sample has neither `paths` (k ≥ 3 surface paths) nor a `backbone`".into())
        }
        _ => Ok(()),
    }
}

/// The `paths` of a sample object: lists of points, `null` a missing marker.
fn json_paths(pv: &Value) -> Result<Vec<Vec<Option<Point3>>>, String> {
    let list = pv
        .as_array()
        .ok_or_else(|| format!("paths must be a list of paths, found {}", kind(pv)))?;
    let mut paths = Vec::with_capacity(list.len());
    for (k, path) in list.iter().enumerate() {
        let pts = path
            .as_array()
            .ok_or_else(|| format!("paths[{k}] must be a list of points, found {}", kind(path)))?;
        let mut out = Vec::with_capacity(pts.len());
        for (i, p) in pts.iter().enumerate() {
            out.push(if p.is_null() {
                None
            } else {
                Some(point(p, &format!("paths[{k}][{i}]"))?)
            });
        }
        paths.push(out);
    }
    Ok(paths)
}

/// The `backbone` of a sample object: a list of points, none missing.
fn json_backbone(bv: &Value) -> Result<Vec<Point3>, String> {
    let pts = bv
        .as_array()
        .ok_or_else(|| format!("backbone must be a list of points, found {}", kind(bv)))?;
    pts.iter()
        .enumerate()
        .map(|(i, p)| point(p, &format!("backbone[{i}]")))
        .collect()
}

/// The `tip_frame` of a sample object: 16 numbers, column-major, a rigid transform.
fn json_tip_frame(tv: &Value) -> Result<Frame, String> {
    json_frame(tv, "tip_frame")
}

/// A frame key (`tip_frame`, `base_frame`): 16 numbers, column-major, a rigid transform.
fn json_frame(tv: &Value, name: &str) -> Result<Frame, String> {
    let m = numbers(tv, name)?;
    let m: [f64; 16] = m.try_into().map_err(|m: Vec<f64>| {
        format!(
            "{name} must be a 4×4 matrix as 16 numbers, column-major; found {}",
            m.len()
        )
    })?;
    frame_from_column_major(&m).ok_or_else(|| {
        format!(
            "{name} is not a rigid transform: its rotation block must be orthonormal \
             with determinant +1 (to 1e-6) and its last row 0 0 0 1 (column-major order)"
        )
    })
}

/// The id of a sample object: the string given, or `sample-0001`… by position when absent.
fn json_id(obj: &Map<String, Value>, index: usize) -> Result<String, String> {
    match obj.get("id") {
        None | Some(Value::Null) => Ok(format!("sample-{:04}", index + 1)),
        Some(Value::String(s)) if !s.is_empty() => Ok(s.clone()),
        Some(other) => Err(format!(
            "id must be a non-empty string, found {}",
            kind(other)
        )),
    }
}

/// Sample `index` of a dataset's `samples` list (the tree reader: it words every rejection).
fn sample_from_json(v: &Value, index: usize) -> Result<Sample, RejectedSample> {
    let reject = |id: Option<String>, reason: String| RejectedSample { index, id, reason };
    let obj = v.as_object().ok_or_else(|| {
        reject(
            None,
            format!("a sample must be an object, found {}", kind(v)),
        )
    })?;
    let id = json_id(obj, index).map_err(|e| reject(None, e))?;
    let r = |reason: String| reject(Some(id.clone()), reason);
    let field = |name: &str| obj.get(name).filter(|v| !v.is_null());
    let opt_numbers = |name: &str| -> Result<Vec<f64>, RejectedSample> {
        field(name).map_or(Ok(Vec::new()), |v| numbers(v, name).map_err(r))
    };
    let pressure = opt_numbers("pressure")?;
    let inputs = opt_numbers("inputs")?;
    let gravity = match field("gravity") {
        None => Vector3::zeros(),
        Some(v) => gravity_vector(v).map_err(r)?,
    };
    let paths = field("paths")
        .map_or(Ok(Vec::new()), json_paths)
        .map_err(r)?;
    let backbone = field("backbone")
        .map(json_backbone)
        .transpose()
        .map_err(r)?;
    let tip_frame = field("tip_frame")
        .map(json_tip_frame)
        .transpose()
        .map_err(r)?;
    let segments = match field("segments") {
        None => Vec::new(),
        Some(v) => {
            if let Some(key) = ["paths", "backbone", "tip_frame"]
                .into_iter()
                .find(|k| field(k).is_some())
            {
                return Err(r(format!(
                    "the sample has both `segments` (a robot) and a top-level `{key}` (one \
                     actuator); a robot sample gives every segment's geometry in its entry of \
                     `segments`"
                )));
            }
            json_segments(v).map_err(r)?
        }
    };
    if segments.is_empty() {
        check_geometry(&paths, &backbone).map_err(r)?;
    }
    Ok(Sample {
        id,
        pressure,
        inputs,
        gravity,
        paths,
        backbone,
        tip_frame,
        segments,
    })
}

/// The `segments` of a robot sample: a non-empty list of objects with `paths` and/or `backbone`,
/// optional `tip_frame` and `base_frame`; every message names `segments[k]`.
fn json_segments(v: &Value) -> Result<Vec<Segment>, String> {
    let list = v.as_array().ok_or_else(|| {
        format!(
            "segments must be a list of segment objects (base first), found {}",
            kind(v)
        )
    })?;
    if list.is_empty() {
        return Err(
            "segments is an empty list; a robot sample needs at least one segment \
                    (or leave the key out for one actuator)"
                .into(),
        );
    }
    if list.len() > MAX_SEGMENTS {
        return Err(format!(
            "segments has {} entries; at most {MAX_SEGMENTS} are accepted",
            list.len()
        ));
    }
    let mut out = Vec::with_capacity(list.len());
    for (k, sv) in list.iter().enumerate() {
        let at = |e: String| {
            let field = ["paths", "backbone", "tip_frame", "base_frame"]
                .iter()
                .any(|f| e.starts_with(f));
            let e = e.replacen("the sample has", "the segment has", 1);
            format!("segments[{k}]{}{e}", if field { "." } else { ": " })
        };
        let obj = sv.as_object().ok_or_else(|| {
            format!(
                "segments[{k}] must be an object with paths and/or backbone, found {}",
                kind(sv)
            )
        })?;
        if let Some(key) = obj
            .keys()
            .find(|key| !["paths", "backbone", "tip_frame", "base_frame"].contains(&key.as_str()))
        {
            return Err(format!(
                "segments[{k}] has the key {key:?}; a segment has paths, backbone, tip_frame and \
                 base_frame (pressures and gravity belong to the robot sample)"
            ));
        }
        let field = |name: &str| obj.get(name).filter(|v| !v.is_null());
        let paths = field("paths")
            .map_or(Ok(Vec::new()), json_paths)
            .map_err(at)?;
        let backbone = field("backbone")
            .map(json_backbone)
            .transpose()
            .map_err(at)?;
        let tip_frame = field("tip_frame")
            .map(|v| json_frame(v, "tip_frame"))
            .transpose()
            .map_err(at)?;
        let base_frame = field("base_frame")
            .map(|v| json_frame(v, "base_frame"))
            .transpose()
            .map_err(at)?;
        check_geometry(&paths, &backbone).map_err(at)?;
        out.push(Segment {
            paths,
            backbone,
            tip_frame,
            base_frame,
        });
    }
    Ok(out)
}

/// Keep the first sample of each id; reject later duplicates.
fn dedup(samples: Vec<(usize, Sample)>, rejected: &mut Vec<RejectedSample>) -> Vec<Sample> {
    let mut seen = HashSet::new();
    let mut out = Vec::with_capacity(samples.len());
    for (index, s) in samples {
        if seen.insert(s.id.clone()) {
            out.push(s);
        } else {
            rejected.push(RejectedSample {
                index,
                id: Some(s.id.clone()),
                reason: "id is used by an earlier sample; ids must be unique".into(),
            });
        }
    }
    out
}

fn point_json(p: &Point3) -> Value {
    json!([p.x, p.y, p.z])
}

fn paths_json(paths: &[Vec<Option<Point3>>]) -> Value {
    paths
        .iter()
        .map(|p| {
            Value::Array(
                p.iter()
                    .map(|q| q.as_ref().map_or(Value::Null, point_json))
                    .collect(),
            )
        })
        .collect()
}

/// One entry of a robot sample's `segments`.
fn segment_json(seg: &Segment) -> Value {
    let mut o = Map::new();
    if !seg.paths.is_empty() {
        o.insert("paths".into(), paths_json(&seg.paths));
    }
    if let Some(b) = &seg.backbone {
        o.insert(
            "backbone".into(),
            Value::Array(b.iter().map(point_json).collect()),
        );
    }
    if let Some(f) = &seg.tip_frame {
        o.insert("tip_frame".into(), json!(frame_to_column_major(f)));
    }
    if let Some(f) = &seg.base_frame {
        o.insert("base_frame".into(), json!(frame_to_column_major(f)));
    }
    Value::Object(o)
}

/// The top-level `format` and `version` of a dataset.
fn check_header(obj: &Map<String, Value>) -> Result<(), DatasetError> {
    match obj.get("format") {
        Some(Value::String(f)) if f == DATASET_FORMAT => {}
        Some(other) => {
            return Err(DatasetError::Format(format!(
                "format is {}, but a dataset must say \"format\": \"{DATASET_FORMAT}\" (a softkin-fits file is not a dataset)",
                kind(other)
            )))
        }
        None => {
            return Err(DatasetError::Format(format!(
                "the top-level field format is missing; a dataset says \"format\": \"{DATASET_FORMAT}\""
            )))
        }
    }
    match obj.get("version") {
        None => Ok(()),
        Some(v) if v.as_u64() == Some(DATASET_VERSION) => Ok(()),
        Some(v) => Err(DatasetError::Format(format!(
            "version is {}, but this softkin reads dataset version {DATASET_VERSION}",
            kind(v)
        ))),
    }
}

/// The top-level `samples`: a non-empty list.
fn samples_list(v: Option<&Value>) -> Result<&Vec<Value>, DatasetError> {
    match v {
        Some(Value::Array(a)) if a.is_empty() => Err(DatasetError::Empty),
        Some(Value::Array(a)) => Ok(a),
        Some(other) => Err(DatasetError::Format(format!(
            "samples must be a list of samples, found {}",
            kind(other)
        ))),
        None => Err(DatasetError::Format(
            "the top-level field samples is missing".into(),
        )),
    }
}

/// The top-level `failed`: the cases a solver could not solve.
fn failed_cases(v: Option<&Value>) -> Result<Vec<FailedCase>, DatasetError> {
    match v {
        None | Some(Value::Null) => Ok(Vec::new()),
        Some(v) => serde_json::from_value(v.clone()).map_err(|e| {
            DatasetError::Format(format!(
                "failed must be a list of {{\"id\", \"pressure\", \"gravity\", \"reason\"}} records: {e}"
            ))
        }),
    }
}

impl Dataset {
    /// Parse a `softkin-dataset` JSON text.
    ///
    /// Whole-file problems (not JSON, wrong `format` or `version`, no `samples` list, no samples
    /// at all) are errors; a sample that is malformed (a missing or non-finite coordinate, fewer
    /// than 3 paths, paths of unequal length, neither paths nor backbone, a bad `tip_frame`, a
    /// duplicate id) is rejected with a reason and the rest are kept. A point may be `null`: a
    /// missing marker.
    ///
    /// Samples are read on all cores, straight into typed fields; the messages are those of a
    /// reading through a `serde_json::Value` tree, which takes over for any sample (or file) that
    /// is not well-formed.
    ///
    /// ```
    /// use softkin::Dataset;
    /// let text = r#"{"format": "softkin-dataset", "version": 1, "samples": [
    ///     {"id": "s1", "backbone": [[0, 0, 0], [0, 0.01, 0.1]]},
    ///     {"id": "s2", "backbone": [[0, 0, 0]]}
    /// ]}"#;
    /// let loaded = Dataset::from_json_str(text)?;
    /// assert_eq!(loaded.dataset.samples[0].id, "s1");
    /// assert_eq!(loaded.rejected[0].id.as_deref(), Some("s2"));
    /// assert!(loaded.rejected[0].reason.contains("backbone has 1 point(s)"));
    /// # Ok::<(), softkin::DatasetError>(())
    /// ```
    pub fn from_json_str(text: &str) -> Result<LoadedDataset, DatasetError> {
        // A UTF-8 byte-order mark (what some Windows editors write) is not part of the JSON.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        // Typed, in parallel, without a `Value` tree; anything unusual about the file as a
        // whole is left to the tree reader, whose messages are the reference.
        match typed::read(text) {
            Some(loaded) => loaded,
            None => Self::from_json_tree(text),
        }
        .map(LoadedDataset::reject_implausible)
    }

    /// [`Dataset::from_json_str`] through a `serde_json::Value` tree: slower, and the reference
    /// for every message; the typed reader defers to it for any whole-file problem.
    fn from_json_tree(text: &str) -> Result<LoadedDataset, DatasetError> {
        let root: Value = serde_json::from_str(text).map_err(|e| json_error(text, &e))?;
        let obj = root.as_object().ok_or_else(|| {
            DatasetError::Format(format!(
                "a dataset must be a JSON object with \"format\": \"{DATASET_FORMAT}\", found {}",
                kind(&root)
            ))
        })?;
        check_header(obj)?;
        let samples = samples_list(obj.get("samples"))?;
        let mut rejected = Vec::new();
        let mut good = Vec::with_capacity(samples.len());
        for (index, v) in samples.iter().enumerate() {
            match sample_from_json(v, index) {
                Ok(s) => good.push((index, s)),
                Err(e) => rejected.push(e),
            }
        }
        Ok(LoadedDataset {
            dataset: Dataset {
                source: read_source(obj.get("source").cloned())?,
                samples: dedup(good, &mut rejected),
                failed: failed_cases(obj.get("failed"))?,
            },
            rejected,
        })
    }

    /// The dataset as `softkin-dataset` JSON text (one sample per line, for diffable files).
    ///
    /// A sample with both `segments` and top-level geometry (which no reader takes back) is
    /// written with its segments only; [`Dataset::check_kinds`] says which such sample there is.
    pub fn to_json_string(&self) -> String {
        let mut out = String::with_capacity(256 + self.samples.len() * 4096);
        let mut head = Map::new();
        head.insert("format".into(), json!(DATASET_FORMAT));
        head.insert("version".into(), json!(DATASET_VERSION));
        head.insert("source".into(), self.source.to_value());
        out.push_str("{\n");
        for (key, value) in &head {
            out.push_str(&format!("  {}: {},\n", json!(key), value));
        }
        out.push_str("  \"samples\": [");
        for (j, s) in self.samples.iter().enumerate() {
            let mut o = Map::new();
            o.insert("id".into(), json!(s.id));
            if !s.pressure.is_empty() || s.inputs.is_empty() {
                o.insert("pressure".into(), json!(s.pressure));
            }
            if !s.inputs.is_empty() {
                o.insert("inputs".into(), json!(s.inputs));
            }
            o.insert(
                "gravity".into(),
                json!([s.gravity.x, s.gravity.y, s.gravity.z]),
            );
            if !s.paths.is_empty() && !s.is_robot() {
                o.insert("paths".into(), paths_json(&s.paths));
            }
            if let Some(b) = s.backbone.as_ref().filter(|_| !s.is_robot()) {
                o.insert(
                    "backbone".into(),
                    Value::Array(b.iter().map(point_json).collect()),
                );
            }
            if let Some(f) = s.tip_frame.as_ref().filter(|_| !s.is_robot()) {
                o.insert("tip_frame".into(), json!(frame_to_column_major(f)));
            }
            if s.is_robot() {
                let segments = s.segments.iter().map(segment_json).collect();
                o.insert("segments".into(), Value::Array(segments));
            }
            out.push_str(if j == 0 { "\n    " } else { ",\n    " });
            out.push_str(&Value::Object(o).to_string());
        }
        out.push_str("\n  ],\n  \"failed\": [");
        for (j, f) in self.failed.iter().enumerate() {
            out.push_str(if j == 0 { "\n    " } else { ",\n    " });
            out.push_str(
                &serde_json::to_string(f)
                    .expect("a failed case (strings and numbers) serialises to JSON"),
            );
        }
        out.push_str(if self.failed.is_empty() {
            "]\n}\n"
        } else {
            "\n  ]\n}\n"
        });
        out
    }

    /// The first sample that is neither kind: a robot's `segments` and one actuator's top-level
    /// geometry together (see [`Dataset::to_json_string`]).
    pub fn check_kinds(&self) -> Result<(), String> {
        self.samples
            .iter()
            .enumerate()
            .try_for_each(|(i, s)| s.check_kind(i))
    }

    /// The dataset as the CSV pair (`samples.csv`, `points.csv`) that
    /// [`Dataset::from_csv_str`] reads: numbers in their shortest exact form, a missing marker
    /// as empty x, y, z; robot samples with a `segment` column (`id,segment,path,point,x,y,z`). The CSV form has no place for `inputs`, `tip_frame`, the provenance or
    /// the failed cases: a dataset with inputs or tip frames is refused, naming the sample.
    pub fn to_csv_strings(&self) -> Result<(String, String), String> {
        use std::fmt::Write as _;
        let chambers = self
            .samples
            .iter()
            .map(|s| s.pressure.len())
            .max()
            .unwrap_or(0);
        let mut samples = String::from("id");
        for k in 0..chambers {
            let _ = write!(samples, ",p{k}");
        }
        samples.push_str(",gx,gy,gz\n");
        // Robot samples give their segment in a column of its own; one file holds either kind.
        self.check_kinds()?;
        let robot = self.samples.iter().any(Sample::is_robot);
        if let Some(i) = self.samples.iter().position(|s| s.is_robot() != robot) {
            return Err(format!(
                "sample {i} ({:?}) is {} where others are {}; the CSV form holds one kind (use JSON)",
                self.samples[i].id,
                if robot { "one actuator's" } else { "a robot's" },
                if robot { "robots'" } else { "one actuator's" },
            ));
        }
        let mut points = String::from(if robot {
            "id,segment,path,point,x,y,z\n"
        } else {
            "id,path,point,x,y,z\n"
        });
        for (i, s) in self.samples.iter().enumerate() {
            check_csv_sample(i, s, chambers)?;
            let id = csv_quote(&s.id);
            samples.push_str(&id);
            for p in &s.pressure {
                let _ = write!(samples, ",{p}");
            }
            let g = s.gravity;
            let _ = writeln!(samples, ",{},{},{}", g.x, g.y, g.z);
            let one = [(s.paths.as_slice(), s.backbone.as_deref())];
            let parts: Vec<GeometryRef> = if robot {
                s.segments
                    .iter()
                    .map(|g| (g.paths.as_slice(), g.backbone.as_deref()))
                    .collect()
            } else {
                one.to_vec()
            };
            for (g, (paths, backbone)) in parts.into_iter().enumerate() {
                // `id,` or `id,segment,` before each row's path.
                let head = if robot {
                    format!("{id},{g}")
                } else {
                    id.clone()
                };
                write_csv_points(&mut points, &head, paths, backbone);
            }
        }
        Ok((samples, points))
    }

    /// Parse the CSV pair: `samples.csv` (`id,p0,p1,…,gx,gy,gz`; pressures `p<k>` `[Pa]` and
    /// gravity `[m/s²]` optional) and `points.csv` (`id,path,point,x,y,z`).
    ///
    /// In `points.csv`, an optional `segment` column (0, 1, … base first) makes every sample a
    /// robot sample, its rows grouped into segments (robot base frame); `path` is the path number (0, 1, 2, …) or `backbone` for a sample's own
    /// backbone, `point` the 0-based index base → tip, and an empty x, y, z is a missing marker; a
    /// row that is absent is a missing marker too. Every sample of `samples.csv` must have
    /// points. Errors in a row reject that row's sample, naming the file and line.
    #[cfg(feature = "io")]
    pub fn from_csv_str(
        samples_csv: &str,
        points_csv: &str,
    ) -> Result<LoadedDataset, DatasetError> {
        Self::from_csv_readers(samples_csv.as_bytes(), points_csv.as_bytes())
    }

    /// [`Dataset::from_csv_str`] on the pair as it is read: the files' text is never held whole
    /// (a path's points take about half the bytes of their rows). The readers should be buffered
    /// and check UTF-8 as they go — [`crate::files::Utf8Reader`] does both and names the first
    /// byte that is not UTF-8; bytes that are not UTF-8 are refused either way.
    #[cfg(feature = "io")]
    pub fn from_csv_readers(
        samples_csv: impl std::io::Read,
        points_csv: impl std::io::Read,
    ) -> Result<LoadedDataset, DatasetError> {
        csv_pair::read(samples_csv, points_csv).map(LoadedDataset::reject_implausible)
    }
}

/// An id as a CSV field: quoted (quotes doubled) when it holds a comma, a quote, a line break
/// or surrounding blanks.
fn csv_quote(id: &str) -> String {
    if id.contains([',', '"', '\n', '\r']) || id.trim() != id {
        format!("\"{}\"", id.replace('"', "\"\""))
    } else {
        id.to_string()
    }
}

/// Why sample `i` (`s`) has no place in the CSV form: frames, inputs, or another number of
/// pressures than `chambers`.
fn check_csv_sample(i: usize, s: &Sample, chambers: usize) -> Result<(), String> {
    if let Some(k) = s
        .segments
        .iter()
        .position(|g| g.tip_frame.is_some() || g.base_frame.is_some())
    {
        return Err(format!(
            "sample {i} ({:?}), segment {k} has a tip_frame or base_frame; the CSV form \
             holds pressures, gravity, paths and backbones only (use JSON or NPZ)",
            s.id
        ));
    }
    if !s.inputs.is_empty() || s.tip_frame.is_some() {
        return Err(format!(
            "sample {i} ({:?}) has {}; the CSV form holds pressures, gravity, paths and backbones only (use JSON or NPZ)",
            s.id,
            if s.inputs.is_empty() { "a tip_frame" } else { "inputs" }
        ));
    }
    if s.pressure.len() != chambers {
        return Err(format!(
            "sample {i} ({:?}) has {} pressure(s) where others have {chambers}; the CSV form needs one count (use JSON)",
            s.id,
            s.pressure.len()
        ));
    }
    Ok(())
}

/// The `points.csv` rows of one actuator's (or segment's) `paths` and `backbone`, each row
/// after `head` (`id` or `id,segment`); a missing marker as empty x, y, z.
fn write_csv_points(
    points: &mut String,
    head: &str,
    paths: &[Vec<Option<Point3>>],
    backbone: Option<&[Point3]>,
) {
    use std::fmt::Write as _;
    for (k, path) in paths.iter().enumerate() {
        for (j, q) in path.iter().enumerate() {
            match q {
                Some(q) => {
                    let _ = writeln!(points, "{head},{k},{j},{},{},{}", q.x, q.y, q.z);
                }
                None => {
                    let _ = writeln!(points, "{head},{k},{j},,,");
                }
            }
        }
    }
    for (j, q) in backbone.into_iter().flatten().enumerate() {
        let _ = writeln!(points, "{head},backbone,{j},{},{},{}", q.x, q.y, q.z);
    }
}

/// A JSON syntax error, with the tokens Python's `json.dumps` writes for non-finite floats
/// (`NaN`, `Infinity`, `-Infinity`) named: JSON has no such numbers.
fn json_error(text: &str, e: &serde_json::Error) -> DatasetError {
    let (line, column) = (e.line(), e.column());
    let at = text
        .lines()
        .nth(line.saturating_sub(1))
        .map(|l| {
            let start = l
                .char_indices()
                .nth(column.saturating_sub(1))
                .map_or(l.len(), |(i, _)| i);
            // The parser stops at the token's first character, or one past it.
            let from = l[..start].rfind(|c: char| !c.is_ascii_alphanumeric() && c != '-');
            l[from.map_or(0, |i| i + 1)..].to_owned()
        })
        .unwrap_or_default();
    let token = ["-Infinity", "Infinity", "NaN"]
        .into_iter()
        .find(|t| at.starts_with(t));
    let message = match token {
        Some(t) => format!(
            "{t} is not a JSON number (JSON has no NaN or Infinity; Python's json.dumps writes \
             them unless allow_nan=False): write a finite number, or null for a missing marker"
        ),
        None => e.to_string(),
    };
    DatasetError::Json {
        line,
        column,
        message,
    }
}

/// The `source` record of a dataset file (`{}` when it has none), typed by its kind.
pub(crate) fn read_source(value: Option<Value>) -> Result<Source, DatasetError> {
    Source::from_value(value.unwrap_or_else(|| json!({})))
        .map_err(|e| DatasetError::Format(e.to_string()))
}
