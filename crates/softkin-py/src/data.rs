//! Datasets (`softkin-dataset` JSON, the NPZ form, the CSV pair) and their samples.

use std::path::PathBuf;

use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use softkin::{Dataset, LoadedDataset, Point3, Sample, Vector3};

use crate::{c_order, error, float_array, frame_array, shape_text, to_array};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDataset>()?;
    m.add_class::<PySample>()?;
    Ok(())
}

/// Paths `(k, n, 3)` as an array, NaN for a missing marker (paths of unequal length are padded
/// with NaN).
fn paths_array<'py>(py: Python<'py>, paths: &[Vec<Option<Point3>>]) -> Bound<'py, PyAny> {
    let n = paths.iter().map(Vec::len).max().unwrap_or(0);
    let mut data = vec![f64::NAN; paths.len() * n * 3];
    for (k, path) in paths.iter().enumerate() {
        for (j, p) in path.iter().enumerate() {
            if let Some(p) = p {
                let at = 3 * (k * n + j);
                data[at..at + 3].copy_from_slice(&[p.x, p.y, p.z]);
            }
        }
    }
    to_array(py, &[paths.len(), n, 3], data).into_any()
}

fn points_array<'py>(py: Python<'py>, points: &[Point3]) -> Bound<'py, PyAny> {
    let data = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    to_array(py, &[points.len(), 3], data).into_any()
}

/// One sample of a dataset: its geometry as arrays and its load.
#[pyclass(name = "Sample", module = "softkin", frozen)]
#[derive(Clone)]
pub(crate) struct PySample {
    pub(crate) sample: Sample,
}

#[pymethods]
impl PySample {
    /// A sample from arrays: surface paths `(k, n, 3)` (NaN for a missing marker) and/or a
    /// backbone `(n, 3)` `[m]`, an optional measured tip frame (4×4), chamber pressures `[Pa]`
    /// or other actuation `inputs`, gravity `[m/s²]`.
    #[new]
    #[pyo3(signature = (id, *, paths=None, backbone=None, tip_frame=None, pressure=None, inputs=None, gravity=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        id: String,
        paths: Option<&Bound<'_, PyAny>>,
        backbone: Option<&Bound<'_, PyAny>>,
        tip_frame: Option<&Bound<'_, PyAny>>,
        pressure: Option<&Bound<'_, PyAny>>,
        inputs: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySample> {
        let mut sample = Sample::from_paths(id, Vec::new());
        if let Some(p) = paths.filter(|p| !p.is_none()) {
            let a = float_array(p, "paths")?;
            let s = crate::fit::sample_from_block(a.shape(), &c_order(&a), "").map_err(error)?;
            if s.paths.is_empty() {
                return Err(error(format!(
                    "paths must be (k, n, 3), found shape {}",
                    shape_text(a.shape())
                )));
            }
            sample.paths = s.paths;
        }
        if let Some(b) = backbone.filter(|b| !b.is_none()) {
            let a = float_array(b, "backbone")?;
            if a.ndim() != 2 || a.shape()[1] != 3 {
                return Err(error(format!(
                    "backbone must be (n, 3), found shape {}",
                    shape_text(a.shape())
                )));
            }
            sample.backbone = Some(
                softkin::backbone_from_array(&c_order(&a), |j| format!("backbone[{j}]"))
                    .map_err(error)?,
            );
        }
        if sample.paths.is_empty() && sample.backbone.is_none() {
            return Err(error("a sample needs paths (k, n, 3) or a backbone (n, 3)"));
        }
        if let Some(t) = tip_frame.filter(|t| !t.is_none()) {
            sample.tip_frame = Some(crate::frame_from_py(t, "tip_frame")?);
        }
        let numbers = |o: Option<&Bound<'_, PyAny>>, what: &str| -> PyResult<Vec<f64>> {
            let Some(o) = o.filter(|o| !o.is_none()) else {
                return Ok(Vec::new());
            };
            let a = float_array(o, what)?;
            if a.ndim() != 1 {
                return Err(error(format!(
                    "{what} must be 1-d, found shape {}",
                    shape_text(a.shape())
                )));
            }
            let v = c_order(&a).into_owned();
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(error(format!(
                    "{what}[{i}] must be a finite number, found {x}"
                )));
            }
            Ok(v)
        };
        sample.pressure = numbers(pressure, "pressure")?;
        sample.inputs = numbers(inputs, "inputs")?;
        if !sample.pressure.is_empty() && !sample.inputs.is_empty() {
            return Err(error("give pressure or inputs, not both"));
        }
        sample.gravity = Vector3::from(crate::vec3(gravity, "gravity")?);
        Ok(PySample { sample })
    }

    /// The sample's id.
    #[getter]
    fn id(&self) -> String {
        self.sample.id.clone()
    }
    /// Surface paths `(k, n, 3)` `[m]`, NaN for a missing marker; None when there are none.
    #[getter]
    fn paths<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        (!self.sample.paths.is_empty()).then(|| paths_array(py, &self.sample.paths))
    }
    /// The backbone `(n, 3)` `[m]` when the sample has one of its own (None otherwise:
    /// `softkin.backbone(sample.paths)` computes it).
    #[getter]
    fn backbone<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.sample.backbone.as_ref().map(|b| points_array(py, b))
    }
    /// The measured tip frame (4×4) when the sample has one.
    #[getter]
    fn tip_frame<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.sample
            .tip_frame
            .map(|f| frame_array(py, &f).into_any())
    }
    /// Chamber pressures `(c,)` `[Pa]` (empty when the sample has other inputs).
    #[getter]
    fn pressure<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(
            py,
            &[self.sample.pressure.len()],
            self.sample.pressure.clone(),
        )
        .into_any()
    }
    /// Other actuation inputs `(c,)` (named in the dataset's `source["input_names"]`).
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &[self.sample.inputs.len()], self.sample.inputs.clone()).into_any()
    }
    /// Gravity `(3,)` `[m/s²]` in the base frame.
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &[3], self.sample.gravity.as_slice().to_vec()).into_any()
    }
    /// Whether this is a robot sample (its geometry is in `segments`).
    #[getter]
    fn is_robot(&self) -> bool {
        self.sample.is_robot()
    }
    /// A robot sample's segments, base first: dicts with `paths` `(k, n, 3)`, `backbone`,
    /// `tip_frame` and `base_frame` (None where absent), in the robot's base frame.
    #[getter]
    fn segments<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for seg in &self.sample.segments {
            let d = PyDict::new(py);
            d.set_item(
                "paths",
                (!seg.paths.is_empty()).then(|| paths_array(py, &seg.paths)),
            )?;
            d.set_item(
                "backbone",
                seg.backbone.as_ref().map(|b| points_array(py, b)),
            )?;
            d.set_item("tip_frame", seg.tip_frame.map(|f| frame_array(py, &f)))?;
            d.set_item("base_frame", seg.base_frame.map(|f| frame_array(py, &f)))?;
            out.append(d)?;
        }
        Ok(out)
    }
    fn __repr__(&self) -> String {
        let s = &self.sample;
        if s.is_robot() {
            format!("Sample({:?}, robot of {} segments)", s.id, s.segments.len())
        } else {
            format!(
                "Sample({:?}, {} paths, backbone={}, pressure={:?})",
                s.id,
                s.paths.len(),
                s.backbone.is_some(),
                s.pressure
            )
        }
    }
}

/// A dataset: samples, provenance (`source`), the cases that failed to simulate, and the
/// samples the reader rejected (with their reasons).
#[pyclass(name = "Dataset", module = "softkin")]
pub(crate) struct PyDataset {
    loaded: LoadedDataset,
}

impl PyDataset {
    /// The samples, in file order.
    pub(crate) fn samples(&self) -> &[Sample] {
        &self.loaded.dataset.samples
    }
}

#[pymethods]
impl PyDataset {
    /// A dataset of `samples` (a list of `softkin.Sample`), with an optional provenance record
    /// `source` (a dict, stored as JSON).
    #[new]
    #[pyo3(signature = (samples, *, source=None))]
    fn new(
        py: Python<'_>,
        samples: Vec<PyRef<'_, PySample>>,
        source: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyDataset> {
        let source = match source.filter(|s| !s.is_none()) {
            None => softkin::Source::default(),
            Some(s) => {
                let text: String = py.import("json")?.call_method1("dumps", (s,))?.extract()?;
                let value =
                    serde_json::from_str(&text).map_err(|e| error(format!("source: {e}")))?;
                softkin::Source::from_value(value).map_err(|e| error(e.to_string()))?
            }
        };
        let samples: Vec<Sample> = samples.iter().map(|s| s.sample.clone()).collect();
        let mut seen = std::collections::HashSet::new();
        if let Some(s) = samples.iter().find(|s| !seen.insert(s.id.as_str())) {
            return Err(error(format!(
                "two samples have the id {:?}; ids must be unique",
                s.id
            )));
        }
        Ok(PyDataset {
            loaded: LoadedDataset {
                dataset: Dataset {
                    source,
                    samples,
                    failed: Vec::new(),
                },
                rejected: Vec::new(),
            },
        })
    }

    /// Read a dataset as `softkin fit --input` does: a `.npz` path the NumPy form, a folder or a
    /// `.csv` path the CSV pair, anything else softkin-dataset JSON. Samples the reader rejects
    /// are listed in `rejected`, not raised.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyDataset> {
        let loaded = py
            .detach(|| softkin::io::read_dataset(&path))
            .map_err(|e| error(e.to_string()))?;
        Ok(PyDataset { loaded })
    }

    /// Write the dataset in the form `path` names (as `load` reads it); each file is replaced
    /// atomically (a failed write leaves the old one), the CSV pair under its write lock.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| softkin::io::write_dataset(&path, &self.loaded.dataset))
            .map_err(|e| error(e.to_string()))
    }

    fn __len__(&self) -> usize {
        self.loaded.dataset.samples.len()
    }

    fn __getitem__(&self, index: isize) -> PyResult<PySample> {
        let n = self.loaded.dataset.samples.len() as isize;
        let i = if index < 0 { index + n } else { index };
        if !(0..n).contains(&i) {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!(
                "sample index {index} out of range for a dataset of {n} samples"
            )));
        }
        Ok(PySample {
            sample: self.loaded.dataset.samples[i as usize].clone(),
        })
    }

    fn __iter__<'py>(slf: PyRef<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let list = PyList::empty(py);
        for s in &slf.loaded.dataset.samples {
            list.append(PySample { sample: s.clone() })?;
        }
        Ok(list.try_iter()?.into_any())
    }

    /// The samples' ids, in file order.
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.loaded
            .dataset
            .samples
            .iter()
            .map(|s| s.id.clone())
            .collect()
    }

    /// The provenance record (a dict).
    #[getter]
    fn source<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text =
            serde_json::to_string(&self.loaded.dataset.source).map_err(|e| error(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The samples the reader rejected: dicts of `index` (position in the file), `id` and
    /// `reason`.
    #[getter]
    fn rejected<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for r in &self.loaded.rejected {
            let d = PyDict::new(py);
            d.set_item("index", r.index)?;
            d.set_item("id", r.id.clone())?;
            d.set_item("reason", r.reason.clone())?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// The cases that failed to simulate: dicts of `id`, `pressure`, `gravity`, `reason`.
    #[getter]
    fn failed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text =
            serde_json::to_string(&self.loaded.dataset.failed).map_err(|e| error(e.to_string()))?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// All samples' paths as one array `(N, k, n, 3)` (NaN for a missing marker), for
    /// `fit_batch`; an error names the first sample whose paths differ in shape.
    #[getter]
    fn paths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let samples = &self.loaded.dataset.samples;
        let shape = |s: &Sample| (s.paths.len(), s.paths.first().map_or(0, Vec::len));
        let Some(first) = samples.first() else {
            return Ok(to_array(py, &[0, 0, 0, 3], Vec::new()).into_any());
        };
        let (k, n) = shape(first);
        for s in samples {
            if s.is_robot() || shape(s) != (k, n) || s.paths.iter().any(|p| p.len() != n) {
                return Err(error(format!(
                    "sample {:?} has {}; the first has {k} paths × {n} points (one array needs \
                     the same shape for all)",
                    s.id,
                    if s.is_robot() {
                        "segments (a robot sample)".to_string()
                    } else {
                        format!("{} paths × {} points", s.paths.len(), shape(s).1)
                    }
                )));
            }
        }
        let mut data = vec![f64::NAN; samples.len() * k * n * 3];
        for (i, s) in samples.iter().enumerate() {
            for (kk, path) in s.paths.iter().enumerate() {
                for (j, p) in path.iter().enumerate() {
                    if let Some(p) = p {
                        let at = 3 * ((i * k + kk) * n + j);
                        data[at..at + 3].copy_from_slice(&[p.x, p.y, p.z]);
                    }
                }
            }
        }
        Ok(to_array(py, &[samples.len(), k, n, 3], data).into_any())
    }

    /// All samples' pressures `(N, c)` `[Pa]`; an error names a sample with another count.
    #[getter]
    fn pressure<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let samples = &self.loaded.dataset.samples;
        let c = samples.first().map_or(0, |s| s.pressure.len());
        if let Some(s) = samples.iter().find(|s| s.pressure.len() != c) {
            return Err(error(format!(
                "sample {:?} has {} pressure(s), the first {c}",
                s.id,
                s.pressure.len()
            )));
        }
        let data = samples
            .iter()
            .flat_map(|s| s.pressure.iter().copied())
            .collect();
        Ok(to_array(py, &[samples.len(), c], data).into_any())
    }

    /// All samples' gravity `(N, 3)` `[m/s²]`.
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let samples = &self.loaded.dataset.samples;
        let data = samples
            .iter()
            .flat_map(|s| s.gravity.as_slice().to_vec())
            .collect();
        to_array(py, &[samples.len(), 3], data).into_any()
    }

    fn __repr__(&self) -> String {
        format!(
            "Dataset({} samples, {} rejected, {} failed cases)",
            self.loaded.dataset.samples.len(),
            self.loaded.rejected.len(),
            self.loaded.dataset.failed.len()
        )
    }
}
