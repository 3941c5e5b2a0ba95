//! Condensing, fitting and frames: `backbone`, `reference_frame`, `fit`, `fit_batch`,
//! `double_reflection`, and the `Fit` and `Configuration` classes.

use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use softkin::{
    Configuration, Curve, FitOptions, Frame, Model, Objective, Params, Sample, SampleFit, Vector3,
};

use crate::{c_order, error, float_array, frame_rows, shape_text, to_array};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(backbone, m)?)?;
    m.add_function(wrap_pyfunction!(reference_frame, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(fit_batch_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(double_reflection, m)?)?;
    m.add_class::<PyFit>()?;
    m.add_class::<PyConfiguration>()?;
    m.add_function(wrap_pyfunction!(fit_robot, m)?)?;
    m.add_class::<PyRobotFit>()?;
    Ok(())
}

/// A one-actuator sample from an array: `(k, n, 3)` surface paths (NaN in all three
/// coordinates: a missing marker) or an `(n, 3)` backbone; `prefix` starts the error messages
/// ("sample 12: ").
pub(crate) fn sample_from_block(
    shape: &[usize],
    data: &[f64],
    prefix: &str,
) -> Result<Sample, String> {
    match *shape {
        [k, n, 3] => {
            if k < 3 {
                return Err(format!(
                    "{prefix}paths has {k} path(s) on axis 0 (shape {}); a sample has at least 3 \
                     surface paths (k, n, 3), or give its backbone (n, 3)",
                    shape_text(shape)
                ));
            }
            if n < 2 {
                return Err(format!(
                    "{prefix}paths has {n} point(s) per path on axis 1 (shape {}); at least 2 are \
                     needed",
                    shape_text(shape)
                ));
            }
            let paths =
                softkin::paths_from_array(k, n, data, |k, j| format!("{prefix}paths[{k}, {j}]"))?;
            Ok(Sample {
                paths,
                ..Sample::from_paths("", Vec::new())
            })
        }
        [n, 3] => {
            if n < 2 {
                return Err(format!(
                    "{prefix}the backbone has {n} point(s) on axis 0; at least 2 are needed"
                ));
            }
            let points = softkin::backbone_from_array(data, |j| format!("{prefix}backbone[{j}]"))?;
            Ok(Sample::from_backbone("", points))
        }
        _ => Err(format!(
            "{prefix}expected surface paths (k, n, 3) or a backbone (n, 3) of x, y, z in metres; \
             found shape {}",
            shape_text(shape)
        )),
    }
}

/// The sample that `data` describes: a `softkin.Sample`, or an array of paths or a backbone.
pub(crate) fn sample_from_py(data: &Bound<'_, PyAny>) -> PyResult<Sample> {
    if let Ok(s) = data.cast::<crate::data::PySample>() {
        return Ok(s.get().sample.clone());
    }
    let a = float_array(data, "the paths or backbone")?;
    sample_from_block(a.shape(), &c_order(&a), "").map_err(error)
}

/// Fit options from keyword arguments; unknown names are refused, naming the valid ones.
pub(crate) fn options_from(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<FitOptions> {
    let mut o = FitOptions::default();
    if let Some(kw) = kwargs {
        for (key, value) in kw.iter() {
            let key: String = key.extract()?;
            match key.as_str() {
                "relative_accuracy" => {
                    o.relative_accuracy = value.extract().map_err(|_| {
                        error(format!(
                            "relative_accuracy must be a number in (0, 1e-3], found {value}"
                        ))
                    })?
                }
                "frame_steps" => {
                    o.frame_steps = value.extract().map_err(|_| {
                        error(format!(
                            "frame_steps must be a positive integer, found {value}"
                        ))
                    })?
                }
                "objective" => {
                    let s: String = value.extract().map_err(|_| {
                        error(format!(
                            "objective must be \"mean_deviation\" or \"least_squares\", found {value}"
                        ))
                    })?;
                    o.objective = Objective::from_name(&s).ok_or_else(|| {
                        error(format!(
                            "objective {s:?} is unknown; give \"mean_deviation\" (the \
                             default) or \"least_squares\""
                        ))
                    })?
                }
                other => {
                    return Err(error(format!(
                        "unknown fit option {other:?}; the options are relative_accuracy, \
                         frame_steps and objective"
                    )))
                }
            }
        }
    }
    o.check().map_err(|e| error(e.to_string()))?;
    Ok(o)
}

/// The model named `model`, or by its alias `representation` (the two must agree).
pub(crate) fn model_from(model: Option<&str>, representation: Option<&str>) -> PyResult<Model> {
    let name = match (model, representation) {
        (Some(a), Some(b)) if a != b => {
            return Err(error(format!(
                "model={a:?} and representation={b:?} disagree; give one of them"
            )))
        }
        (Some(a), _) | (None, Some(a)) => a,
        (None, None) => "hermite",
    };
    name.parse().map_err(error)
}

/// The backbone of surface paths `(k, n, 3)` (paper eq. 1): the mean of the paths' points at
/// each index `[m]`, shape `(n', 3)`; indices where every marker is missing (NaN) are left out.
#[pyfunction]
fn backbone<'py>(py: Python<'py>, paths: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let sample = sample_from_py(paths)?;
    let (b, _) = sample.condense().map_err(|e| error(e.to_string()))?;
    let data = b.points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    Ok(to_array(py, &[b.points.len(), 3], data).into_any())
}

/// The reference frame at the tip of surface paths `(k, n, 3)` (paper eqs. 14–16) as a 4×4
/// homogeneous matrix `[[n b t, x], [0, 1]]`: the tangent normal to the plane of the paths' tip
/// points, the normal toward path 0's tip point, the origin at the backbone's tip `[m]`. For a
/// backbone `(n, 3)` only the tangent is known: n and b are NaN then.
#[pyfunction]
fn reference_frame<'py>(py: Python<'py>, paths: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let sample = sample_from_py(paths)?;
    let (b, r) = sample.condense().map_err(|e| error(e.to_string()))?;
    let tip = b.tip().expect("a condensed backbone has points");
    let nan = Vector3::repeat(f64::NAN);
    let n = r.n.map_or(nan, |v| v.into_inner());
    let bn = r.b.map_or(nan, |v| v.into_inner());
    let t = r.t.into_inner();
    let mut m = vec![0.0; 16];
    for i in 0..3 {
        m[4 * i] = n[i];
        m[4 * i + 1] = bn[i];
        m[4 * i + 2] = t[i];
        m[4 * i + 3] = tip[i];
    }
    m[15] = 1.0;
    Ok(to_array(py, &[4, 4], m).into_any())
}

/// Fit a kinematic representation to one sample.
#[pyfunction]
#[pyo3(signature = (data, model=None, *, representation=None, tip_frame=None, **options))]
fn fit(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    model: Option<&str>,
    representation: Option<&str>,
    tip_frame: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyFit> {
    let model = model_from(model, representation)?;
    let options = options_from(options)?;
    let mut sample = sample_from_py(data)?;
    if let Some(t) = tip_frame.filter(|t| !t.is_none()) {
        sample.tip_frame = Some(crate::frame_from_py(t, "tip_frame")?);
    }
    let one = |s: &Sample| softkin::fit_sample(s, model, &options);
    // A long fit (many points) lets other Python threads run.
    let fit = if sample.paths.iter().map(Vec::len).sum::<usize>() > 2_000 {
        py.detach(|| one(&sample))
    } else {
        one(&sample)
    }
    .map_err(|e| match e {
        softkin::FitError::Backbone(softkin::BackboneError::RobotSample(_)) => {
            error(format!("{e}: softkin.fit_robot fits it"))
        }
        e => error(format!("{model} fit failed: {e}")),
    })?;
    PyFit::new(fit, options.frame_steps)
}

/// The per-sample columns of a batch, filled on all cores (the Python layer builds its
/// `BatchFit` from them).
#[pyfunction]
#[pyo3(signature = (data, model=None, *, representation=None, threads=None, **options))]
fn fit_batch_arrays<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    model: Option<&str>,
    representation: Option<&str>,
    threads: Option<usize>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let model = model_from(model, representation)?;
    let options = options_from(options)?;
    let pool = match threads {
        Some(t) if !(1..=1024).contains(&t) => {
            return Err(error(format!(
                "threads is {t}; give 1 to 1024 (or None: all cores)"
            )))
        }
        Some(t) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| error(format!("cannot start {t} threads: {e}")))?,
        ),
        None => None,
    };
    // On all cores (or the pool's), with the GIL released.
    let run = |n: usize, one: &(dyn Fn(usize) -> Result<SampleFit, String> + Sync)| {
        py.detach(|| match &pool {
            Some(pool) => pool.install(|| (0..n).into_par_iter().map(one).collect()),
            None => (0..n).into_par_iter().map(one).collect(),
        })
    };
    // A dataset's samples are fitted as they are (their own backbone and tip frame included).
    if let Ok(d) = data.cast::<crate::data::PyDataset>() {
        let d = d.borrow();
        let samples = d.samples();
        let results: Vec<Result<SampleFit, String>> = run(samples.len(), &|i| {
            softkin::fit_sample(&samples[i], model, &options)
                .map_err(|e| format!("sample {i} ({:?}): {model} fit failed: {e}", samples[i].id))
        });
        return columns(py, model, &results);
    }
    let a = float_array(data, "the batch")?;
    let shape = a.shape().to_vec();
    if !matches!(shape.as_slice(), [_, _, _, 3] | [_, _, 3]) {
        return Err(error(format!(
            "a batch is an array of surface paths (N, k, n, 3) or of backbones (N, n, 3); found \
             shape {}",
            shape_text(&shape)
        )));
    }
    let n = shape[0];
    let block: usize = shape[1..].iter().product();
    let values = c_order(&a);
    let values: &[f64] = &values;
    let results: Vec<Result<SampleFit, String>> = run(n, &|i| {
        let s = sample_from_block(&shape[1..], &values[i * block..(i + 1) * block], "")
            .map_err(|e| format!("sample {i}: {e}"))?;
        softkin::fit_sample(&s, model, &options)
            .map_err(|e| format!("sample {i}: {model} fit failed: {e}"))
    });
    columns(py, model, &results)
}

/// The columns of a batch's results: NaN (and `converged` false) where a sample failed.
fn columns<'py>(
    py: Python<'py>,
    model: Model,
    results: &[Result<SampleFit, String>],
) -> PyResult<Bound<'py, PyDict>> {
    let n = results.len();
    let out = PyDict::new(py);
    let scalar = |f: &dyn Fn(&SampleFit) -> f64| -> Vec<f64> {
        results
            .iter()
            .map(|r| r.as_ref().map_or(f64::NAN, f))
            .collect()
    };
    out.set_item(
        "mean_deviation",
        to_array(py, &[n], scalar(&|f| f.mean_deviation)),
    )?;
    out.set_item(
        "max_deviation",
        to_array(py, &[n], scalar(&|f| f.max_deviation)),
    )?;
    out.set_item(
        "tip_position_error",
        to_array(py, &[n], scalar(&|f| f.tip_position_error)),
    )?;
    out.set_item(
        "tip_tangent_error_deg",
        to_array(py, &[n], scalar(&|f| f.tip_error_deg.tangent)),
    )?;
    out.set_item(
        "tip_normal_error_deg",
        to_array(
            py,
            &[n],
            scalar(&|f| f.tip_error_deg.normal.unwrap_or(f64::NAN)),
        ),
    )?;
    out.set_item(
        "tip_binormal_error_deg",
        to_array(
            py,
            &[n],
            scalar(&|f| f.tip_error_deg.binormal.unwrap_or(f64::NAN)),
        ),
    )?;
    out.set_item(
        "iterations",
        to_array(py, &[n], scalar(&|f| f.iterations as f64)),
    )?;
    let converged: Vec<bool> = results
        .iter()
        .map(|r| r.as_ref().is_ok_and(|f| f.converged))
        .collect();
    out.set_item("converged", converged)?;
    let mut frames = Vec::with_capacity(16 * n);
    for r in results {
        match r {
            Ok(f) => frames.extend_from_slice(&crate::column_major_rows(&f.tip_frame)),
            Err(_) => frames.extend_from_slice(&[f64::NAN; 16]),
        }
    }
    out.set_item("tip_frame", to_array(py, &[n, 4, 4], frames))?;
    out.set_item("params", param_columns(py, model, results)?)?;
    let (errors, warnings) = messages(py, results)?;
    out.set_item("errors", errors)?;
    out.set_item("warnings", warnings)?;
    out.set_item("model", model.name())?;
    Ok(out)
}

/// The parameter columns of a batch: one per name (the Python layer packs them into a
/// structured array), NaN where a sample failed.
fn param_columns<'py>(
    py: Python<'py>,
    model: Model,
    results: &[Result<SampleFit, String>],
) -> PyResult<Bound<'py, PyDict>> {
    let n = results.len();
    let params = PyDict::new(py);
    for &(name, width) in param_fields(model) {
        let mut col = Vec::with_capacity(n * width);
        for r in results {
            match r {
                Ok(f) => col.extend(param_values(&f.params, name)),
                Err(_) => col.extend(std::iter::repeat_n(f64::NAN, width)),
            }
        }
        let shape: &[usize] = if width == 1 { &[n] } else { &[n, width] };
        params.set_item(name, to_array(py, shape, col))?;
    }
    Ok(params)
}

/// Per sample of a batch: its error (None when it was fitted) and its fit's warnings.
fn messages<'py>(
    py: Python<'py>,
    results: &[Result<SampleFit, String>],
) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyList>)> {
    let errors = PyList::empty(py);
    let warnings = PyList::empty(py);
    for r in results {
        match r {
            Ok(f) => {
                errors.append(py.None())?;
                warnings.append(&f.warnings)?;
            }
            Err(e) => {
                errors.append(e)?;
                warnings.append(PyList::empty(py))?;
            }
        }
    }
    Ok((errors, warnings))
}

/// The parameter names of a model and their widths, in the files' order.
pub(crate) fn param_fields(model: Model) -> &'static [(&'static str, usize)] {
    match model {
        Model::Pcc => &[("kappa", 1), ("phi", 1), ("length", 1)],
        Model::Epcc => &[
            ("kappa", 1),
            ("phi", 1),
            ("arc_length", 1),
            ("base_length", 1),
            ("tip_length", 1),
        ],
        Model::Hermite => &[("tip", 3), ("tip_tangent", 3), ("m0", 1), ("m1", 1)],
    }
}

/// The values of parameter `name`.
fn param_values(p: &Params, name: &str) -> Vec<f64> {
    match (*p, name) {
        (Params::Pcc { kappa, .. } | Params::Epcc { kappa, .. }, "kappa") => vec![kappa],
        (Params::Pcc { phi, .. } | Params::Epcc { phi, .. }, "phi") => vec![phi],
        (Params::Pcc { length, .. }, "length") => vec![length],
        (Params::Epcc { arc_length, .. }, "arc_length") => vec![arc_length],
        (Params::Epcc { base_length, .. }, "base_length") => vec![base_length],
        (Params::Epcc { tip_length, .. }, "tip_length") => vec![tip_length],
        (Params::Hermite { tip, .. }, "tip") => tip.to_vec(),
        (Params::Hermite { tip_tangent, .. }, "tip_tangent") => tip_tangent.to_vec(),
        (Params::Hermite { m0, .. }, "m0") => vec![m0],
        (Params::Hermite { m1, .. }, "m1") => vec![m1],
        _ => unreachable!("param_fields names the model's parameters"),
    }
}

/// Parameters as a dict: floats, and lists of 3 for the spline's tip and tip tangent.
pub(crate) fn params_dict<'py>(py: Python<'py>, p: &Params) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let model = match p {
        Params::Pcc { .. } => Model::Pcc,
        Params::Epcc { .. } => Model::Epcc,
        Params::Hermite { .. } => Model::Hermite,
    };
    for (name, width) in param_fields(model) {
        let v = param_values(p, name);
        if *width == 1 {
            d.set_item(name, v[0])?;
        } else {
            d.set_item(name, v)?;
        }
    }
    Ok(d)
}

/// Curve parameters (or arc-length fractions) from a number or a 1-d array, each in [0, 1].
fn parameters(u: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, bool)> {
    let a = float_array(u, what)?;
    let scalar = a.ndim() == 0;
    if a.ndim() > 1 {
        return Err(error(format!(
            "{what} must be a number or a 1-d array, found shape {}",
            shape_text(a.shape())
        )));
    }
    let v = c_order(&a).into_owned();
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !(0.0..=1.0).contains(*x))
    {
        return Err(error(format!(
            "{what}{} is {x}; it must lie in [0, 1] (0 at the base, 1 at the tip)",
            if scalar {
                String::new()
            } else {
                format!("[{i}]")
            }
        )));
    }
    Ok((v, scalar))
}

/// Points on a configuration at parameters `us`: `(3,)` for a number, `(m, 3)` for an array.
fn points_at<'py>(
    py: Python<'py>,
    c: &Configuration,
    us: &[f64],
    scalar: bool,
) -> Bound<'py, PyAny> {
    let data: Vec<f64> = us
        .iter()
        .flat_map(|&u| {
            let p = c.eval(u);
            [p.x, p.y, p.z]
        })
        .collect();
    if scalar {
        to_array(py, &[3], data).into_any()
    } else {
        to_array(py, &[us.len(), 3], data).into_any()
    }
}

/// Frames at parameters `us` as 4×4 matrices: `(4, 4)` for a number, `(m, 4, 4)` for an array.
fn frames_at<'py>(
    py: Python<'py>,
    c: &Configuration,
    us: &[f64],
    scalar: bool,
    steps: usize,
) -> Bound<'py, PyAny> {
    let frames = c.frames(us, steps);
    let data: Vec<f64> = frames.iter().flat_map(frame_rows).collect();
    if scalar {
        to_array(py, &[4, 4], data).into_any()
    } else {
        to_array(py, &[us.len(), 4, 4], data).into_any()
    }
}

/// A configuration of one of the three representations, with its curve and frames.
///
/// `Configuration(model, params)` builds one from its parameters (SI units, as in fits files:
/// pcc `kappa` [1/m], `phi` [rad], `length` [m]; epcc `kappa`, `phi`, `arc_length`,
/// `base_length`, `tip_length`; hermite `tip` [m] (3), `tip_tangent` (3), `m0`, `m1` [m]).
#[pyclass(name = "Configuration", module = "softkin", frozen)]
#[derive(Clone)]
pub(crate) struct PyConfiguration {
    pub(crate) config: Configuration,
    pub(crate) frame_steps: usize,
}

impl PyConfiguration {
    /// The curve parameters at arc-length fractions `f` (a number or a 1-d array in [0, 1]),
    /// and whether `f` was a number.
    fn at_length(&self, f: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, bool)> {
        let (fs, scalar) = parameters(f, "f")?;
        let us = fs
            .iter()
            .map(|&f| softkin::parameter_at_length(&self.config, f))
            .collect();
        Ok((us, scalar))
    }
}

#[pymethods]
impl PyConfiguration {
    #[new]
    #[pyo3(signature = (model, params, *, frame_steps=softkin::DEFAULT_FRAME_STEPS))]
    fn new(
        py: Python<'_>,
        model: &str,
        params: &Bound<'_, PyDict>,
        frame_steps: usize,
    ) -> PyResult<Self> {
        let model: Model = model.parse().map_err(error)?;
        let json: String = py
            .import("json")?
            .call_method1("dumps", (params,))?
            .extract()?;
        let p: Params = serde_json::from_str(&json).map_err(|e| {
            error(format!(
                "params are not {model} parameters ({}): {e}",
                param_fields(model)
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })?;
        let config = p
            .configuration()
            .filter(|c| c.model() == model)
            .ok_or_else(|| {
                error(format!(
                    "params are not valid {model} parameters: give {} (finite; lengths, curvature \
                 and tangent scales ≥ 0, a non-zero tip tangent)",
                    param_fields(model)
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
        if !(1..=1_000_000).contains(&frame_steps) {
            return Err(error(format!(
                "frame_steps is {frame_steps}; it must be 1 to 1000000"
            )));
        }
        Ok(PyConfiguration {
            config,
            frame_steps,
        })
    }

    /// The representation: "pcc", "epcc" or "hermite".
    #[getter]
    fn model(&self) -> &'static str {
        self.config.model().name()
    }

    /// The parameters (SI units), as in fits files.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.config.params())
    }

    /// The curve's length `[m]`.
    #[getter]
    fn length(&self) -> f64 {
        self.config
            .arclen(1e-12 * self.config.eval(1.0).coords.norm().max(1e-300))
    }

    /// The tip frame, 4×4 `[[n b t, x], [0, 1]]` (the spline's by double reflection).
    #[getter]
    fn tip_frame<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        frames_at(py, &self.config, &[1.0], true, self.frame_steps)
    }

    /// Points at curve parameters `u` in [0, 1] `[m]`: `(3,)` for a number, `(m, 3)` for an
    /// array. The arcs' parameter is uniform in arc length; the spline's is not (see
    /// `curve_at_length`).
    fn curve<'py>(&self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (us, scalar) = parameters(u, "u")?;
        Ok(points_at(py, &self.config, &us, scalar))
    }

    /// Frames at curve parameters `u` in [0, 1], 4×4 `[[n b t, x], [0, 1]]`: `(4, 4)` for a
    /// number, `(m, 4, 4)` for an array. Closed form for the arcs; rotation-minimising frames by
    /// double reflection for the spline (`frame_steps` steps per unit parameter).
    fn frames<'py>(&self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (us, scalar) = parameters(u, "u")?;
        Ok(frames_at(py, &self.config, &us, scalar, self.frame_steps))
    }

    /// The curve parameter at arc-length fractions `f` in [0, 1].
    fn parameter_at_length<'py>(
        &self,
        py: Python<'py>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (us, scalar) = self.at_length(f)?;
        Ok(if scalar {
            us[0].into_pyobject(py)?.into_any()
        } else {
            to_array(py, &[us.len()], us).into_any()
        })
    }

    /// Points at arc-length fractions `f` in [0, 1] of the curve `[m]`: `(3,)` or `(m, 3)`.
    fn curve_at_length<'py>(
        &self,
        py: Python<'py>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (us, scalar) = self.at_length(f)?;
        Ok(points_at(py, &self.config, &us, scalar))
    }

    /// Frames at arc-length fractions `f` in [0, 1]: `(4, 4)` or `(m, 4, 4)`.
    fn frames_at_length<'py>(
        &self,
        py: Python<'py>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (us, scalar) = self.at_length(f)?;
        Ok(frames_at(py, &self.config, &us, scalar, self.frame_steps))
    }

    fn __repr__(&self) -> String {
        format!(
            "Configuration({:?}, {})",
            self.config.model().name(),
            serde_json::to_string(&self.config.params()).unwrap_or_default()
        )
    }
}

/// The fit of one sample: its configuration, the mean and max deviation from the backbone, the
/// tip errors (paper Sec. V), and how the optimiser ended.
#[pyclass(name = "Fit", module = "softkin", frozen)]
pub(crate) struct PyFit {
    fit: SampleFit,
    config: PyConfiguration,
}

impl PyFit {
    /// The fitted configuration.
    pub(crate) fn configuration_value(&self) -> Configuration {
        self.config.config
    }

    pub(crate) fn new(fit: SampleFit, frame_steps: usize) -> PyResult<PyFit> {
        let config = fit
            .params
            .configuration()
            .ok_or_else(|| error("the fit gave parameters out of range"))?;
        Ok(PyFit {
            fit,
            config: PyConfiguration {
                config,
                frame_steps,
            },
        })
    }
}

#[pymethods]
impl PyFit {
    /// The representation: "pcc", "epcc" or "hermite".
    #[getter]
    fn model(&self) -> &'static str {
        self.config.config.model().name()
    }
    /// The fitted parameters (SI units), as in fits files.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.fit.params)
    }
    /// The fitted configuration (curve and frames).
    #[getter]
    fn configuration(&self) -> PyConfiguration {
        self.config.clone()
    }
    /// Mean distance of the backbone points to the curve `[m]`.
    #[getter]
    fn mean_deviation(&self) -> f64 {
        self.fit.mean_deviation
    }
    /// Largest distance of a backbone point to the curve `[m]`.
    #[getter]
    fn max_deviation(&self) -> f64 {
        self.fit.max_deviation
    }
    /// Distance between the curve's tip and the backbone's tip `[m]`.
    #[getter]
    fn tip_position_error(&self) -> f64 {
        self.fit.tip_position_error
    }
    /// Angle between the model's and the reference tip tangent `[deg]`.
    #[getter]
    fn tip_tangent_error_deg(&self) -> f64 {
        self.fit.tip_error_deg.tangent
    }
    /// Angle between the tip normals `[deg]`; None when the data give no reference normal
    /// (a backbone without tip frame).
    #[getter]
    fn tip_normal_error_deg(&self) -> Option<f64> {
        self.fit.tip_error_deg.normal
    }
    /// Angle between the tip binormals `[deg]`; None when the data give no reference normal.
    #[getter]
    fn tip_binormal_error_deg(&self) -> Option<f64> {
        self.fit.tip_error_deg.binormal
    }
    /// The three tip angle errors `[deg]`: {"tangent", "normal", "binormal"}.
    #[getter]
    fn tip_error_deg<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("tangent", self.fit.tip_error_deg.tangent)?;
        d.set_item("normal", self.fit.tip_error_deg.normal)?;
        d.set_item("binormal", self.fit.tip_error_deg.binormal)?;
        Ok(d)
    }
    /// The model's tip frame, 4×4 `[[n b t, x], [0, 1]]` (the files' 16 numbers are this matrix
    /// column-major).
    #[getter]
    fn tip_frame<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(
            py,
            &[4, 4],
            crate::column_major_rows(&self.fit.tip_frame).to_vec(),
        )
        .into_any()
    }
    /// Whether the optimiser converged and the data keep the conventions.
    #[getter]
    fn converged(&self) -> bool {
        self.fit.converged
    }
    /// How the optimiser stopped (as in fits files).
    #[getter]
    fn termination(&self) -> String {
        serde_json::to_value(self.fit.termination)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }
    /// Optimiser iterations (objective evaluations for epcc; 0 for the closed-form pcc).
    #[getter]
    fn iterations(&self) -> usize {
        self.fit.iterations
    }
    /// What to know about this fit (data against the conventions, a scale at its bound, …).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.fit.warnings.clone()
    }
    /// The fit as the record of a fits file (a dict).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_string(&self.fit).map_err(|e| error(e.to_string()))?;
        py.import("json")?.call_method1("loads", (json,))
    }
    /// See `Configuration.curve`.
    fn curve<'py>(&self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        self.config.curve(py, u)
    }
    /// See `Configuration.frames`.
    fn frames<'py>(&self, py: Python<'py>, u: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        self.config.frames(py, u)
    }
    /// See `Configuration.curve_at_length`.
    fn curve_at_length<'py>(
        &self,
        py: Python<'py>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.config.curve_at_length(py, f)
    }
    /// See `Configuration.frames_at_length`.
    fn frames_at_length<'py>(
        &self,
        py: Python<'py>,
        f: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.config.frames_at_length(py, f)
    }
    fn __repr__(&self) -> String {
        format!(
            "Fit({:?}, mean_deviation={:.3e} m, max_deviation={:.3e} m, tip_tangent_error_deg={:.3}, \
             converged={})",
            self.model(),
            self.fit.mean_deviation,
            self.fit.max_deviation,
            self.fit.tip_error_deg.tangent,
            if self.fit.converged { "True" } else { "False" }
        )
    }
}

/// Rotation-minimising frames along a curve by the double reflection method (paper eqs. 9–13):
/// points `(n, 3)` `[m]`, unit tangents `(n, 3)` (normalised here), the first frame `frame0`
/// (4×4, or a 3×3 rotation `[n b t]`; its origin is replaced by the first point). Returns
/// `(n, 4, 4)`.
#[pyfunction]
#[pyo3(signature = (points, tangents, frame0=None))]
fn double_reflection<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    tangents: &Bound<'py, PyAny>,
    frame0: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let p = float_array(points, "points")?;
    let t = float_array(tangents, "tangents")?;
    let (ps, ts) = (p.shape().to_vec(), t.shape().to_vec());
    if ps.len() != 2 || ps[1] != 3 {
        return Err(error(format!(
            "points must be (n, 3), found shape {}",
            shape_text(&ps)
        )));
    }
    if ts != ps {
        return Err(error(format!(
            "tangents must have the shape of points {}, found {}",
            shape_text(&ps),
            shape_text(&ts)
        )));
    }
    let pts =
        softkin::backbone_from_array(&c_order(&p), |j| format!("points[{j}]")).map_err(error)?;
    let tv = c_order(&t);
    let mut tangents = Vec::with_capacity(pts.len());
    for (j, c) in tv.chunks_exact(3).enumerate() {
        let v = Vector3::new(c[0], c[1], c[2]);
        let norm = v.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(error(format!(
                "tangents[{j}] must be a finite non-zero vector, found [{}, {}, {}]",
                c[0], c[1], c[2]
            )));
        }
        tangents.push(v / norm);
    }
    let mut initial = match frame0.filter(|f| !f.is_none()) {
        Some(f) => crate::frame_from_py(f, "frame0")?,
        None => Frame::identity(),
    };
    if let (Some(first), Some(t0)) = (pts.first(), tangents.first()) {
        initial.translation.vector = first.coords;
        let r = initial.rotation.to_rotation_matrix();
        let tcol: Vector3 = r.matrix().column(2).into();
        if (tcol - t0).norm() > 1e-6 {
            return Err(error(format!(
                "frame0's tangent (its third column) is [{:.6}, {:.6}, {:.6}] but tangents[0] is \
                 [{:.6}, {:.6}, {:.6}]; the first frame must have the first tangent",
                tcol.x, tcol.y, tcol.z, t0.x, t0.y, t0.z
            )));
        }
    }
    let frames = softkin::double_reflection(&pts, &tangents, &initial);
    let data: Vec<f64> = frames.iter().flat_map(frame_rows).collect();
    Ok(to_array(py, &[frames.len(), 4, 4], data).into_any())
}

/// Fit `model` to every segment of a robot sample in its own base frame, and judge the chain
/// rebuilt from the fits (docs/robot.md).
#[pyfunction]
#[pyo3(signature = (sample, model=None, *, representation=None, **options))]
fn fit_robot(
    py: Python<'_>,
    sample: &Bound<'_, crate::data::PySample>,
    model: Option<&str>,
    representation: Option<&str>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyRobotFit> {
    let model = model_from(model, representation)?;
    let options = options_from(options)?;
    let s = &sample.get().sample;
    if !s.is_robot() {
        return Err(error(format!(
            "sample {:?} is one actuator's (it has no segments): softkin.fit fits it",
            s.id
        )));
    }
    let r = py
        .detach(|| softkin::fit_robot_sample(s, model, &options))
        .map_err(|e| {
            error(format!(
                "{model} fit of robot sample {:?} failed: {e}",
                s.id
            ))
        })?;
    let fit = softkin::RobotSampleFit {
        id: s.id.clone(),
        segments: r.segments,
        chain: r.chain,
    };
    let chained = fit.chained_frames().map_err(error)?;
    let segments = fit
        .segments
        .iter()
        .map(|seg| PyFit::new(seg.fit.clone(), options.frame_steps))
        .collect::<PyResult<_>>()?;
    Ok(PyRobotFit {
        fit,
        segments,
        chained,
    })
}

/// A robot sample's fits: per segment (each in its own base frame) and the chain rebuilt from
/// them.
#[pyclass(name = "RobotFit", module = "softkin", frozen)]
pub(crate) struct PyRobotFit {
    fit: softkin::RobotSampleFit,
    segments: Vec<PyFit>,
    chained: Vec<Frame>,
}

#[pymethods]
impl PyRobotFit {
    /// Per segment, base first, its `Fit` in its own base frame.
    #[getter]
    fn segments<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for f in &self.segments {
            out.append(PyFit {
                fit: f.fit.clone(),
                config: f.config.clone(),
            })?;
        }
        Ok(out)
    }
    /// The segments' measured base frames in the robot's base frame `(S, 4, 4)`.
    #[getter]
    fn base_frames<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let data: Vec<f64> = self
            .fit
            .segments
            .iter()
            .flat_map(|s| crate::column_major_rows(&s.base_frame))
            .collect();
        to_array(py, &[self.fit.segments.len(), 4, 4], data).into_any()
    }
    /// The measured mountings `M_k` (4×4) below each segment, `None` for segment 0: segment k's
    /// chained base = segment k − 1's chained base · its fitted tip frame · `M_k`.
    #[getter]
    fn mountings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for s in &self.fit.segments {
            match &s.mounting {
                Some(m) => {
                    out.append(to_array(py, &[4, 4], crate::column_major_rows(m).to_vec()))?
                }
                None => out.append(py.None())?,
            }
        }
        Ok(out)
    }
    /// The chain rebuilt from the fits: each segment's chained base frame, then the robot's
    /// end frame `(S + 1, 4, 4)`.
    #[getter]
    fn chained_frames<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let data: Vec<f64> = self.chained.iter().flat_map(frame_rows).collect();
        to_array(py, &[self.chained.len(), 4, 4], data).into_any()
    }
    /// The chained judgement: `tip_position_error`, `mean_deviation`, `max_deviation` [m] and
    /// `tip_tangent_error_deg`, `tip_normal_error_deg`, `tip_binormal_error_deg` at the
    /// robot's end.
    #[getter]
    fn chain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.fit.chain;
        let d = PyDict::new(py);
        d.set_item("tip_position_error", c.tip_position_error)?;
        d.set_item("mean_deviation", c.mean_deviation)?;
        d.set_item("max_deviation", c.max_deviation)?;
        d.set_item("tip_tangent_error_deg", c.tip_error_deg.tangent)?;
        d.set_item("tip_normal_error_deg", c.tip_error_deg.normal)?;
        d.set_item("tip_binormal_error_deg", c.tip_error_deg.binormal)?;
        Ok(d)
    }
    /// The fits file's record of this robot sample.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_string(&self.fit).map_err(|e| error(e.to_string()))?;
        py.import("json")?.call_method1("loads", (json,))
    }
    fn __repr__(&self) -> String {
        format!(
            "RobotFit({} segments, chained tip position error {:.3e} m)",
            self.fit.segments.len(),
            self.fit.chain.tip_position_error
        )
    }
}
