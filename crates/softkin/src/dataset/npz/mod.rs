//! The NumPy form of a dataset (`.npz`, docs/formats.md): a zip of `.npy` arrays, no pickled objects.
//!
//! | array | dtype | shape | |
//! |---|---|---|---|
//! | `ids` | unicode | (N,) | |
//! | `paths` | float64 | (N, k, n, 3) | NaN (all three coordinates) for a missing marker |
//! | `backbone` | float64 | (N, n, 3) | optional; a row of NaN: the sample has none |
//! | `tip_frame` | float64 | (N, 16) | optional, column-major; a row of NaN: none |
//! | `pressure`, `inputs` | float64 | (N, c) | optional |
//! | `input_names` | unicode | (c,) | with `inputs` |
//! | `gravity` | float64 | (N, 3) | optional (zero) |
//! | `source` | unicode | () | JSON text |
//! | `failed` | unicode | () | JSON text, the unsolved cases; optional |
//!
//! `np.savez` and `np.savez_compressed` files are both read. Each sample is checked as in the
//! JSON form, and a bad one is rejected with a reason naming the array, sample and point.

use super::arrays::{backbone_from_array, paths_block, point};
use super::{
    check_geometry, dedup, Dataset, DatasetError, FailedCase, LoadedDataset, RejectedSample, Sample,
};
use crate::frames::{frame_from_column_major, frame_to_column_major};
use crate::{Frame, Point3, Vector3};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{Cursor, Read, Write};

mod npy;

use npy::{err, npy_f64, npy_str, read_arrays, Array};

/// A float64 array's shape and data.
type Floats<'a> = (&'a [usize], &'a [f64]);

/// A float64 array's data, after checking its shape against `want` (`None`: any extent).
fn floats<'a>(
    arrays: &'a BTreeMap<String, Array>,
    key: &str,
    want: &[Option<usize>],
    meaning: &str,
) -> Result<Option<Floats<'a>>, DatasetError> {
    let Some(a) = arrays.get(key) else {
        return Ok(None);
    };
    let Array::F64 { shape, data } = a else {
        return Err(err(format!(
            "{key} is a unicode array; it must be float64 of shape {meaning}"
        )));
    };
    let fits = shape.len() == want.len()
        && shape
            .iter()
            .zip(want)
            .all(|(s, w)| w.is_none_or(|w| w == *s));
    if !fits {
        return Err(err(format!(
            "{key} has shape {shape:?}; it must be {meaning}"
        )));
    }
    // Points and frames: an empty dimension holds nothing (and a huge empty one would still be
    // looped over).
    if want.len() > 2 && shape[1..].contains(&0) {
        return Err(err(format!(
            "{key} has shape {shape:?}, with an empty dimension; it must be {meaning}, every \
             dimension at least 1"
        )));
    }
    Ok(Some((shape, data)))
}

fn json_string(arrays: &BTreeMap<String, Array>, key: &str) -> Result<Option<Value>, DatasetError> {
    match arrays.get(key) {
        None => Ok(None),
        Some(Array::Str { shape, data }) if shape.is_empty() => serde_json::from_str(&data[0])
            .map(Some)
            .map_err(|e| err(format!("{key} is not valid JSON text: {e}"))),
        Some(a) => Err(err(format!(
            "{key} must be a 0-d unicode array holding JSON text (np.array(json.dumps(...))), found shape {:?}",
            a.shape()
        ))),
    }
}

/// The `ids` array: 1-d unicode, named among the file's arrays when it is missing.
fn ids(arrays: &BTreeMap<String, Array>) -> Result<&[String], DatasetError> {
    match arrays.get("ids") {
        Some(Array::Str { shape, data }) if shape.len() == 1 => Ok(data),
        Some(a) => Err(err(format!(
            "ids must be a 1-d unicode array (N,), found shape {:?}{}",
            a.shape(),
            if matches!(a, Array::F64 { .. }) { " of numbers" } else { "" }
        ))),
        None => Err(err(format!(
            "the NPZ file has no array ids (found: {}); a dataset has ids (N,) and paths (N, k, n, 3) or backbone (N, n, 3)",
            arrays.keys().cloned().collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// The `source` record (JSON text), with `input_names` from its own array when the record has
/// none.
fn source(arrays: &BTreeMap<String, Array>) -> Result<Value, DatasetError> {
    let mut source = json_string(arrays, "source")?.unwrap_or_else(|| json!({}));
    if let Some(a) = arrays.get("input_names") {
        let Array::Str { shape, data } = a else {
            return Err(err("input_names must be a unicode array (c,)".into()));
        };
        if shape.len() != 1 {
            return Err(err(format!(
                "input_names must be 1-d (c,), found shape {shape:?}"
            )));
        }
        if let Value::Object(o) = &mut source {
            o.entry("input_names").or_insert_with(|| json!(data));
        }
    }
    Ok(source)
}

/// The `failed` records (JSON text), none when the array is absent.
fn failed(arrays: &BTreeMap<String, Array>) -> Result<Vec<FailedCase>, DatasetError> {
    match json_string(arrays, "failed")? {
        None => Ok(Vec::new()),
        Some(v) => serde_json::from_value(v).map_err(|e| {
            err(format!("failed must hold a JSON list of {{\"id\", \"pressure\", \"gravity\", \"reason\"}} records: {e}"))
        }),
    }
}

/// Row `i` of a per-sample array: the shape of one sample's block and its data.
fn row<'a>(a: Option<Floats<'a>>, i: usize) -> Option<Floats<'a>> {
    a.map(|(shape, data)| {
        let w: usize = shape[1..].iter().product();
        (&shape[1..], &data[i * w..(i + 1) * w])
    })
}

/// The per-sample float64 arrays, their shapes checked against the `N` of `ids`.
struct Columns<'a> {
    paths: Option<Floats<'a>>,
    backbone: Option<Floats<'a>>,
    tip_frame: Option<Floats<'a>>,
    pressure: Option<Floats<'a>>,
    inputs: Option<Floats<'a>>,
    gravity: Option<Floats<'a>>,
    /// Robot samples: `segment_paths` (N, S, k, n, 3), `segment_backbone` (N, S, n, 3),
    /// `segment_tip_frame` and `segment_base_frame` (N, S, 16).
    segment_paths: Option<Floats<'a>>,
    segment_backbone: Option<Floats<'a>>,
    segment_tip_frame: Option<Floats<'a>>,
    segment_base_frame: Option<Floats<'a>>,
}

/// A backbone block `(n, 3)`; `None` when it is all NaN (none given).
fn backbone_block(
    data: &[f64],
    name: impl Fn(usize) -> String,
) -> Result<Option<Vec<Point3>>, String> {
    if data.iter().all(|x| x.is_nan()) {
        return Ok(None);
    }
    backbone_from_array(data, name).map(Some)
}

/// A frame block (16 numbers, column-major); `None` when it is all NaN.
fn frame_block(m: &[f64], name: &str) -> Result<Option<Frame>, String> {
    if m.iter().all(|x| x.is_nan()) {
        return Ok(None);
    }
    let m: [f64; 16] = m.try_into().expect("16 numbers");
    frame_from_column_major(&m).map(Some).ok_or_else(|| {
        format!("{name} is not a rigid transform: its rotation block must be orthonormal with determinant +1 (to 1e-6) and its last row 0 0 0 1 (column-major order)")
    })
}

impl<'a> Columns<'a> {
    fn new(arrays: &'a BTreeMap<String, Array>, n_samples: usize) -> Result<Self, DatasetError> {
        let nn = Some(n_samples);
        let columns = Columns {
            paths: floats(
                arrays,
                "paths",
                &[nn, None, None, Some(3)],
                "(N, k, n, 3) with N the length of ids",
            )?,
            backbone: floats(
                arrays,
                "backbone",
                &[nn, None, Some(3)],
                "(N, n, 3) with N the length of ids",
            )?,
            tip_frame: floats(
                arrays,
                "tip_frame",
                &[nn, Some(16)],
                "(N, 16), column-major 4×4 frames",
            )?,
            pressure: floats(
                arrays,
                "pressure",
                &[nn, None],
                "(N, c): one pressure per chamber, Pa",
            )?,
            inputs: floats(arrays, "inputs", &[nn, None], "(N, c): one value per input")?,
            gravity: floats(arrays, "gravity", &[nn, Some(3)], "(N, 3), m/s²")?,
            segment_paths: floats(
                arrays,
                "segment_paths",
                &[nn, None, None, None, Some(3)],
                "(N, S, k, n, 3): S segments' k paths of n points",
            )?,
            segment_backbone: floats(
                arrays,
                "segment_backbone",
                &[nn, None, None, Some(3)],
                "(N, S, n, 3): S segments' backbones",
            )?,
            segment_tip_frame: floats(
                arrays,
                "segment_tip_frame",
                &[nn, None, Some(16)],
                "(N, S, 16), column-major 4×4 frames",
            )?,
            segment_base_frame: floats(
                arrays,
                "segment_base_frame",
                &[nn, None, Some(16)],
                "(N, S, 16), column-major 4×4 frames",
            )?,
        };
        columns.check_layout()?;
        Ok(columns)
    }

    /// One kind per file and the segment count: the `segment_*` arrays all of one S in 1 to
    /// [`super::MAX_SEGMENTS`] and no one-actuator array beside them; paths or a backbone in
    /// either kind.
    fn check_layout(&self) -> Result<(), DatasetError> {
        let columns = self;
        let robot = [
            ("segment_paths", columns.segment_paths),
            ("segment_backbone", columns.segment_backbone),
            ("segment_tip_frame", columns.segment_tip_frame),
            ("segment_base_frame", columns.segment_base_frame),
        ];
        let segments: Vec<(&str, usize)> = robot
            .iter()
            .filter_map(|(name, a)| a.map(|(shape, _)| (*name, shape[1])))
            .collect();
        if let Some((name, count)) = segments.iter().find(|(_, s)| *s != segments[0].1) {
            return Err(err(format!(
                "{name} has {count} segments but {} has {}; every segment_* array needs the same S",
                segments[0].0, segments[0].1
            )));
        }
        if segments
            .iter()
            .any(|(_, s)| *s == 0 || *s > super::MAX_SEGMENTS)
        {
            return Err(err(format!(
                "the segment_* arrays have {} segments; a robot has 1 to {}",
                segments[0].1,
                super::MAX_SEGMENTS
            )));
        }
        if !segments.is_empty() {
            if let Some(one) = [
                ("paths", columns.paths.is_some()),
                ("backbone", columns.backbone.is_some()),
                ("tip_frame", columns.tip_frame.is_some()),
            ]
            .iter()
            .find(|(_, present)| *present)
            {
                return Err(err(format!(
                    "the file has both segment_* arrays (robot samples) and {} (one actuator's); \
                     one file holds one kind",
                    one.0
                )));
            }
            if columns.segment_paths.is_none() && columns.segment_backbone.is_none() {
                return Err(err(
                    "the robot's file has neither segment_paths (N, S, k, n, 3) nor \
                     segment_backbone (N, S, n, 3)"
                        .into(),
                ));
            }
        } else if columns.paths.is_none() && columns.backbone.is_none() {
            return Err(err(
                "the NPZ file has neither paths (N, k, n, 3) nor backbone (N, n, 3)".into(),
            ));
        }
        Ok(())
    }

    /// Sample `i`'s segments (robot files), each checked, naming `segment_…[i][g]`.
    fn segments(&self, i: usize) -> Result<Vec<super::Segment>, String> {
        let count = [
            self.segment_paths,
            self.segment_backbone,
            self.segment_tip_frame,
            self.segment_base_frame,
        ]
        .iter()
        .find_map(|a| a.map(|(shape, _)| shape[1]))
        .unwrap_or(0);
        // Block g of row i of a per-segment array.
        let block = |a: Option<Floats<'a>>, g: usize| {
            row(a, i).map(|(shape, data)| {
                let w: usize = shape[1..].iter().product();
                (&shape[1..], &data[g * w..(g + 1) * w])
            })
        };
        (0..count)
            .map(|g| {
                let paths = match block(self.segment_paths, g) {
                    Some((shape, data)) => paths_block(shape, data, |k, j| {
                        format!("segment_paths[{i}][{g}][{k}][{j}]")
                    })?,
                    None => Vec::new(),
                };
                let backbone = match block(self.segment_backbone, g) {
                    Some((_, data)) => {
                        backbone_block(data, |j| format!("segment_backbone[{i}][{g}][{j}]"))?
                    }
                    None => None,
                };
                let frame = |a, name: &str| match block(a, g) {
                    Some((_, m)) => frame_block(m, &format!("{name}[{i}][{g}]")),
                    None => Ok(None),
                };
                let segment = super::Segment {
                    tip_frame: frame(self.segment_tip_frame, "segment_tip_frame")?,
                    base_frame: frame(self.segment_base_frame, "segment_base_frame")?,
                    paths,
                    backbone,
                };
                check_geometry(&segment.paths, &segment.backbone).map_err(|e| {
                    format!(
                        "segment_*[{i}][{g}]: {}",
                        e.replacen("the sample has", "the segment has", 1)
                    )
                })?;
                Ok(segment)
            })
            .collect()
    }

    /// Sample `i`'s surface paths (a point NaN in all three coordinates is a missing marker).
    fn paths(&self, i: usize) -> Result<Vec<Vec<Option<Point3>>>, String> {
        match row(self.paths, i) {
            Some((shape, data)) => paths_block(shape, data, |k, j| format!("paths[{i}][{k}][{j}]")),
            None => Ok(Vec::new()),
        }
    }

    /// Sample `i`'s own backbone; `None` when its row is all NaN (the sample has none).
    fn backbone(&self, i: usize) -> Result<Option<Vec<Point3>>, String> {
        match row(self.backbone, i) {
            Some((_, data)) => backbone_block(data, |j| format!("backbone[{i}][{j}]")),
            None => Ok(None),
        }
    }

    /// Sample `i`'s measured tip frame; `None` when its row is all NaN.
    fn tip_frame(&self, i: usize) -> Result<Option<Frame>, String> {
        match row(self.tip_frame, i) {
            Some((_, m)) => frame_block(m, &format!("tip_frame[{i}]")),
            None => Ok(None),
        }
    }

    /// Row `i` of `pressure` or `inputs` (`key`), each value finite; empty when absent.
    fn numbers(a: Option<Floats<'_>>, key: &str, i: usize) -> Result<Vec<f64>, String> {
        let Some((_, v)) = row(a, i) else {
            return Ok(Vec::new());
        };
        match v.iter().position(|x| !x.is_finite()) {
            Some(j) => Err(format!(
                "{key}[{i}][{j}] must be a finite number, found {}",
                v[j]
            )),
            None => Ok(v.to_vec()),
        }
    }

    /// Sample `i` with id `id`, or why it is rejected.
    fn sample(&self, i: usize, id: &str) -> Result<Sample, String> {
        if id.is_empty() {
            return Err(format!("ids[{i}] is empty; ids must be non-empty strings"));
        }
        let mut s = Sample::from_paths(id, Vec::new());
        s.paths = self.paths(i)?;
        s.backbone = self.backbone(i)?;
        s.tip_frame = self.tip_frame(i)?;
        s.segments = self.segments(i)?;
        s.pressure = Self::numbers(self.pressure, "pressure", i)?;
        s.inputs = Self::numbers(self.inputs, "inputs", i)?;
        if let Some((_, g)) = row(self.gravity, i) {
            s.gravity = Vector3::from(
                point(g, || format!("gravity[{i}]"), false)?
                    .expect("no missing points")
                    .coords,
            );
        }
        if !s.is_robot() {
            check_geometry(&s.paths, &s.backbone)?;
        }
        Ok(s)
    }
}

impl Dataset {
    /// Parse the NumPy form (`.npz` bytes; see the table in docs/formats.md).
    ///
    /// Whole-file problems (not a zip of `.npy` arrays, a missing `ids`, a wrong dtype or shape,
    /// a truncated array, no samples) are errors naming the array; a sample with a bad value (a
    /// non-finite number, a coordinate beyond 10 m, a point NaN in some coordinates only, a
    /// `tip_frame` that is not rigid, an empty or repeated id) is rejected with a reason, and
    /// the rest are kept, as for JSON.
    pub fn from_npz_bytes(bytes: &[u8]) -> Result<LoadedDataset, DatasetError> {
        Dataset::from_npz_reader(Cursor::new(bytes))
    }

    /// [`Dataset::from_npz_bytes`] from a reader — an open `.npz` file, say — so that the file
    /// is never held in memory whole: each array is read into its numbers as it is
    /// decompressed (the front ends read NPZ datasets this way).
    pub fn from_npz_reader<R: Read + std::io::Seek>(
        reader: R,
    ) -> Result<LoadedDataset, DatasetError> {
        let mut arrays = read_arrays(reader)?;
        let ids: Vec<String> = ids(&arrays)?.to_vec();
        let n_samples = ids.len();
        if n_samples == 0 {
            return Err(DatasetError::Empty);
        }
        Columns::new(&arrays, n_samples)?;
        let source = super::read_source(Some(source(&arrays)?))?;
        let failed = failed(&arrays)?;
        // Samples are made in blocks from the last row back, and after each block the rows it
        // read are cut off the per-sample arrays: the numbers are never held twice whole (as
        // arrays and as samples), so reading peaks near the samples' own size.
        const BLOCK: usize = 2048;
        let mut blocks: Vec<Vec<Result<Sample, String>>> = Vec::new();
        let mut end = n_samples;
        while end > 0 {
            let start = end.saturating_sub(BLOCK);
            let columns = Columns::new(&arrays, n_samples)?;
            let block: Vec<Result<Sample, String>> = if end - start < 256 {
                (start..end).map(|i| columns.sample(i, &ids[i])).collect()
            } else {
                use rayon::prelude::*;
                (start..end)
                    .into_par_iter()
                    .map(|i| columns.sample(i, &ids[i]))
                    .collect()
            };
            blocks.push(block);
            for array in arrays.values_mut() {
                if let Array::F64 { shape, data } = array {
                    if shape.len() > 1 && shape[0] == n_samples {
                        let width: usize = shape[1..].iter().product();
                        data.truncate(start * width);
                        data.shrink_to_fit();
                    }
                }
            }
            end = start;
        }
        let read = blocks.into_iter().rev().flatten();
        let mut rejected = Vec::new();
        let mut good = Vec::with_capacity(n_samples);
        for ((i, id), sample) in ids.iter().enumerate().zip(read) {
            match sample {
                Ok(s) => good.push((i, s)),
                Err(reason) => rejected.push(RejectedSample {
                    index: i,
                    id: (!id.is_empty()).then(|| id.clone()),
                    reason,
                }),
            }
        }
        Ok(LoadedDataset {
            dataset: Dataset {
                source,
                samples: dedup(good, &mut rejected),
                failed,
            },
            rejected,
        }
        .reject_implausible())
    }

    /// The dataset in the NumPy form (`.npz`, uncompressed as `np.savez` writes it).
    ///
    /// One file holds samples of one shape only: every sample needs the same number of paths
    /// and points, and a backbone, `tip_frame`, pressures or inputs in all samples or in none;
    /// robot samples (all or none) the same segment count, and every segment the same paths,
    /// points and backbone (`segment_paths` (N, S, k, n, 3), `segment_backbone` (N, S, n, 3),
    /// `segment_tip_frame` and `segment_base_frame` (N, S, 16), NaN rows where absent).
    /// Otherwise the error names the first sample that differs (such datasets stay in JSON).
    pub fn to_npz_bytes(&self) -> Result<Vec<u8>, String> {
        let shape = NpzShape::of(self)?;
        let mut files = shape.sample_arrays(&self.samples);
        files.extend(shape.segment_arrays(&self.samples));
        files.extend(shape.input_arrays(self));
        write_zip(files)
    }
}

/// The common extents of a dataset's samples, as its NPZ arrays lay them out (0: the array is
/// not written); backbone extents are the point count + 1 (0: none).
struct NpzShape {
    /// Segments per robot sample.
    segs: usize,
    /// Paths and points per path of every segment.
    sk: usize,
    sn: usize,
    /// Backbone points of a segment + 1.
    snb: usize,
    /// Whether some segment has a tip frame, a base frame.
    seg_tip: bool,
    seg_base: bool,
    /// Paths and points per path of a one-actuator sample.
    k: usize,
    n: usize,
    /// Backbone points + 1.
    nb: usize,
    has_tip: bool,
    /// Pressures, inputs per sample.
    c: usize,
    ci: usize,
}

/// The value of `f` shared by every sample of `s` (that of the first; 0 for none), or the
/// first sample that differs in `what`.
fn same_in_all(s: &[Sample], what: &str, f: &dyn Fn(&Sample) -> usize) -> Result<usize, String> {
    let want = s.first().map_or(0, f);
    match s.iter().position(|x| f(x) != want) {
        Some(i) => Err(format!(
            "sample {i} ({:?}) differs from sample 0 in {what}; an NPZ file holds samples of one shape only (use JSON)",
            s[i].id
        )),
        None => Ok(want),
    }
}

/// The value of `f` shared by every segment of every sample of `s` (that of sample 0's
/// segment 0; 0 for none), or the first segment that differs in `what`.
fn same_in_segments(
    s: &[Sample],
    what: &str,
    f: &dyn Fn(&super::Segment) -> usize,
) -> Result<usize, String> {
    let want = s.first().and_then(|x| x.segments.first()).map_or(0, f);
    for (i, x) in s.iter().enumerate() {
        if let Some(g) = x.segments.iter().position(|g| f(g) != want) {
            return Err(format!(
                "sample {i} ({:?}), segment {g} differs from sample 0's segment 0 in \
                 {what}; an NPZ file holds segments of one shape only (use JSON)",
                x.id
            ));
        }
    }
    Ok(want)
}

impl NpzShape {
    /// The extents of `dataset`, or why its samples do not fit one NPZ file: samples of two
    /// kinds, or of different extents (naming the first that differs).
    fn of(dataset: &Dataset) -> Result<NpzShape, String> {
        let s = &dataset.samples;
        dataset.check_kinds()?;
        let robot = s.first().is_some_and(Sample::is_robot);
        if let Some(i) = s.iter().position(|x| x.is_robot() != robot) {
            return Err(format!(
                "sample {i} ({:?}) is {} where sample 0 is {}; an NPZ file holds one kind (use JSON)",
                s[i].id,
                if robot { "one actuator's" } else { "a robot's" },
                if robot { "a robot's" } else { "one actuator's" },
            ));
        }
        // Robot samples: every segment of every sample of one shape.
        let segs = same_in_all(s, "its number of segments", &|x| x.segments.len())?;
        let sk = same_in_segments(s, "its number of paths", &|g| g.paths.len())?;
        let sn = same_in_segments(s, "its points per path", &|g| {
            g.paths.first().map_or(0, Vec::len)
        })?;
        let snb = segment_backbone_points(s)?;
        let snb = if snb > 0 { snb + 1 } else { 0 };
        let segments = || s.iter().flat_map(|x| &x.segments);
        Ok(NpzShape {
            segs,
            sk,
            sn,
            snb,
            seg_tip: segments().any(|g| g.tip_frame.is_some()),
            seg_base: segments().any(|g| g.base_frame.is_some()),
            k: same_in_all(s, "its number of paths", &|x| x.paths.len())?,
            n: same_in_all(s, "its points per path", &|x| {
                x.paths.first().map_or(0, Vec::len)
            })?,
            nb: same_in_all(s, "its backbone (present, and its points)", &|x| {
                x.backbone.as_ref().map_or(0, |b| b.len() + 1)
            })?,
            has_tip: same_in_all(s, "having a tip_frame", &|x| {
                usize::from(x.tip_frame.is_some())
            })? == 1,
            c: same_in_all(s, "its number of pressures", &|x| x.pressure.len())?,
            ci: same_in_all(s, "its number of inputs", &|x| x.inputs.len())?,
        })
    }

    /// The one-actuator arrays: `ids`, and `paths`, `backbone`, `tip_frame` where given.
    fn sample_arrays(&self, s: &[Sample]) -> Vec<(&'static str, Vec<u8>)> {
        let (k, n, nb) = (self.k, self.n, self.nb);
        let mut files: Vec<(&str, Vec<u8>)> = Vec::new();
        let big = s.len();
        files.push(("ids", npy_str(&[big], s.iter().map(|x| x.id.as_str()))));
        if k > 0 {
            let data = s.iter().flat_map(|x| {
                x.paths.iter().flatten().flat_map(|p| match p {
                    Some(p) => [p.x, p.y, p.z],
                    None => [f64::NAN; 3],
                })
            });
            files.push(("paths", npy_f64(&[big, k, n, 3], data)));
        }
        if nb > 0 {
            let data = s
                .iter()
                .flat_map(|x| x.backbone.iter().flatten().flat_map(|p| [p.x, p.y, p.z]));
            files.push(("backbone", npy_f64(&[big, nb - 1, 3], data)));
        }
        if self.has_tip {
            let data = s
                .iter()
                .flat_map(|x| frame_to_column_major(&x.tip_frame.expect("checked")));
            files.push(("tip_frame", npy_f64(&[big, 16], data)));
        }
        files
    }

    /// The robot arrays, where given: `segment_paths`, `segment_backbone` (a row of NaN for a
    /// segment without one), `segment_tip_frame`, `segment_base_frame` (likewise).
    fn segment_arrays(&self, s: &[Sample]) -> Vec<(&'static str, Vec<u8>)> {
        let (segs, sk, sn, snb) = (self.segs, self.sk, self.sn, self.snb);
        let mut files: Vec<(&str, Vec<u8>)> = Vec::new();
        let big = s.len();
        let all_segments = || s.iter().flat_map(|x| &x.segments);
        if sk > 0 {
            let data = all_segments().flat_map(|g| {
                g.paths.iter().flatten().flat_map(|p| match p {
                    Some(p) => [p.x, p.y, p.z],
                    None => [f64::NAN; 3],
                })
            });
            files.push(("segment_paths", npy_f64(&[big, segs, sk, sn, 3], data)));
        }
        if snb > 0 {
            let data = all_segments().flat_map(|g| match &g.backbone {
                Some(b) => b.iter().flat_map(|p| [p.x, p.y, p.z]).collect::<Vec<f64>>(),
                None => vec![f64::NAN; 3 * (snb - 1)],
            });
            files.push(("segment_backbone", npy_f64(&[big, segs, snb - 1, 3], data)));
        }
        let frames = |f: fn(&super::Segment) -> Option<Frame>| {
            all_segments()
                .flat_map(move |g| f(g).map_or([f64::NAN; 16], |t| frame_to_column_major(&t)))
        };
        if self.seg_tip {
            files.push((
                "segment_tip_frame",
                npy_f64(&[big, segs, 16], frames(|g| g.tip_frame)),
            ));
        }
        if self.seg_base {
            files.push((
                "segment_base_frame",
                npy_f64(&[big, segs, 16], frames(|g| g.base_frame)),
            ));
        }
        files
    }

    /// The inputs and records: `pressure`, `inputs` with `input_names`, `gravity`, `source`
    /// and `failed` (when there are failed cases).
    fn input_arrays(&self, dataset: &Dataset) -> Vec<(&'static str, Vec<u8>)> {
        let s = &dataset.samples;
        let (c, ci) = (self.c, self.ci);
        let mut files: Vec<(&str, Vec<u8>)> = Vec::new();
        let big = s.len();
        if c > 0 {
            let data = s.iter().flat_map(|x| x.pressure.iter().copied());
            files.push(("pressure", npy_f64(&[big, c], data)));
        }
        if ci > 0 {
            let data = s.iter().flat_map(|x| x.inputs.iter().copied());
            files.push(("inputs", npy_f64(&[big, ci], data)));
            if let Some(names) = dataset.source.input_names() {
                files.push((
                    "input_names",
                    npy_str(&[names.len()], names.iter().map(String::as_str)),
                ));
            }
        }
        let data = s
            .iter()
            .flat_map(|x| [x.gravity.x, x.gravity.y, x.gravity.z]);
        files.push(("gravity", npy_f64(&[big, 3], data)));
        let source = dataset.source.to_value().to_string();
        files.push(("source", npy_str(&[], std::iter::once(source.as_str()))));
        if !dataset.failed.is_empty() {
            let failed = serde_json::to_string(&dataset.failed)
                .expect("failed cases (strings and numbers) serialise to JSON");
            files.push(("failed", npy_str(&[], std::iter::once(failed.as_str()))));
        }
        files
    }
}

/// The backbone point count of every segment that has a backbone (0 for none), or the first
/// sample with a segment backbone of another count.
fn segment_backbone_points(s: &[Sample]) -> Result<usize, String> {
    let snb = s
        .iter()
        .flat_map(|x| &x.segments)
        .filter_map(|g| g.backbone.as_ref().map(Vec::len))
        .max()
        .unwrap_or(0);
    if let Some((i, x)) = s.iter().enumerate().find(|(_, x)| {
        x.segments
            .iter()
            .any(|g| g.backbone.as_ref().is_some_and(|b| b.len() != snb))
    }) {
        return Err(format!(
            "sample {i} ({:?}) has a segment backbone of another point count than {snb}; an \
             NPZ file holds backbones of one length only (use JSON)",
            x.id
        ));
    }
    Ok(snb)
}

/// The NPZ file of `files` (name without `.npy`, the entry's bytes), stored uncompressed.
fn write_zip(files: Vec<(&str, Vec<u8>)>) -> Result<Vec<u8>, String> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    for (name, bytes) in files {
        zip.start_file(format!("{name}.npy"), options)
            .and_then(|()| zip.write_all(&bytes).map_err(Into::into))
            .map_err(|e| format!("cannot write {name}.npy into the NPZ file: {e}"))?;
    }
    let out = zip
        .finish()
        .map_err(|e| format!("cannot finish the NPZ file: {e}"))?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::npy::npy_header;
    use super::*;

    /// An NPZ of `ids` = ["a"] and one float64 array `name` whose header says `shape`, with
    /// `values` as its body.
    fn npz_with(name: &str, shape: &[usize], values: &[f64]) -> Vec<u8> {
        let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        let mut array = npy_header("<f8", shape);
        for v in values {
            array.extend_from_slice(&v.to_le_bytes());
        }
        let files = [("ids", npy_str(&[1], std::iter::once("a"))), (name, array)];
        for (n, bytes) in files {
            zip.start_file(format!("{n}.npy"), options).unwrap();
            zip.write_all(&bytes).unwrap();
        }
        zip.finish().unwrap().into_inner()
    }

    #[test]
    fn hostile_shapes_are_refused_before_anything_is_allocated() {
        let huge = 1usize << 32;
        for (name, shape) in [
            ("segment_paths", vec![1, 1, huge, huge, 3]),
            ("paths", vec![1, huge, huge, 3]),
        ] {
            let e = Dataset::from_npz_bytes(&npz_with(name, &shape, &[])).unwrap_err();
            assert!(e.to_string().contains("is too large for any file"), "{e}");
        }
        // Empty, but with a dimension of two thousand million paths to loop over.
        for (name, shape) in [
            ("segment_paths", vec![1, 1, 1 << 31, 0, 3]),
            ("paths", vec![1, 1 << 31, 0, 3]),
            ("segment_backbone", vec![1, 0, 2, 3]),
        ] {
            let e = Dataset::from_npz_bytes(&npz_with(name, &shape, &[])).unwrap_err();
            assert!(
                e.to_string().contains("with an empty dimension"),
                "{name}: {e}"
            );
        }
        // A sound robot file of one segment reads.
        let mut pts = vec![0.0; 3 * 2 * 3];
        // Three paths around the axis, 2 points each.
        for (k, angle) in [180f64, 300.0, 60.0].iter().enumerate() {
            for j in 0..2 {
                let at = 3 * (k * 2 + j);
                pts[at] = 0.01 * angle.to_radians().cos();
                pts[at + 1] = 0.01 * angle.to_radians().sin();
                pts[at + 2] = 0.05 * j as f64;
            }
        }
        let loaded =
            Dataset::from_npz_bytes(&npz_with("segment_paths", &[1, 1, 3, 2, 3], &pts)).unwrap();
        assert!(loaded.rejected.is_empty(), "{:?}", loaded.rejected);
        assert_eq!(loaded.dataset.samples[0].segments.len(), 1);
    }
}
