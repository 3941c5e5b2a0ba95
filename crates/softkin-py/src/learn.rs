//! Learned models: `TrainedModel.load` and `TrainedModel.predict` (the allocation-free predictor underneath).

use std::path::PathBuf;

use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::PyList;
use softkin::Curve;
use softkin_learn::{InputKind, Predictor, TrainedModel};

use crate::fit::{params_dict, PyConfiguration};
use crate::{c_order, error, float_array, frame_rows, shape_text, to_array};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    m.add_class::<PyPrediction>()?;
    m.add_class::<PyRobotModel>()?;
    Ok(())
}

/// A model trained by `softkin train`: actuation (and gravity, when it varied in training) →
/// a configuration of its representation (`softkin.Model` is its older name).
#[pyclass(name = "TrainedModel", module = "softkin")]
pub(crate) struct PyModel {
    model: TrainedModel,
    predictor: Predictor,
    folder: PathBuf,
}

/// Rows of numbers from a number, a 1-d `(c,)` or a 2-d `(N, c)` array: the rows and whether the
/// input was one row.
fn rows(obj: &Bound<'_, PyAny>, what: &str, width: usize) -> PyResult<(Vec<Vec<f64>>, bool)> {
    let a = float_array(obj, what)?;
    let shape = a.shape().to_vec();
    let data = c_order(&a);
    let (n, c, one) = match shape.as_slice() {
        [] => (1, 1, true),
        [c] => (1, *c, true),
        [n, c] => (*n, *c, false),
        _ => {
            return Err(error(format!(
                "{what} must be (c,) or (N, c), found shape {}",
                shape_text(&shape)
            )))
        }
    };
    if c != width {
        return Err(error(format!(
            "{what} has {c} value(s) per row (shape {}); the model takes {width}",
            shape_text(&shape)
        )));
    }
    if let Some((i, x)) = data.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(error(format!(
            "{what}[{}] must be a finite number, found {x}",
            if one {
                (i % width.max(1)).to_string()
            } else {
                format!("{}, {}", i / width.max(1), i % width.max(1))
            }
        )));
    }
    Ok((
        (0..n).map(|i| data[i * c..(i + 1) * c].to_vec()).collect(),
        one,
    ))
}

/// The actuation argument a model takes — `pressure` for a pressure model, `inputs=` for one of
/// other actuation — and its name, or why the call gave the wrong one.
fn actuation_of<'a, 'py>(
    spec: &softkin_learn::InputSpec,
    pressure: Option<&'a Bound<'py, PyAny>>,
    inputs: Option<&'a Bound<'py, PyAny>>,
) -> PyResult<(&'a Bound<'py, PyAny>, &'static str)> {
    let pressure_model = spec.kind == InputKind::Pressure;
    let names = spec.names[..spec.actuation].join(", ");
    match (pressure.filter(|p| !p.is_none()), inputs) {
        (Some(_), Some(_)) => Err(error("give pressure or inputs, not both")),
        (Some(_), None) if !pressure_model => Err(error(format!(
            "this model was trained on inputs ({names}), not pressures: give inputs="
        ))),
        (None, Some(_)) if pressure_model => Err(error(format!(
            "this model was trained on chamber pressures ({names}) [Pa]: give pressure, not \
             inputs"
        ))),
        (Some(p), None) => Ok((p, "pressure")),
        (None, Some(u)) => Ok((u, "inputs")),
        (None, None) => Err(error(format!(
            "give the {} ({names})",
            if pressure_model {
                "pressure [Pa]"
            } else {
                "inputs"
            }
        ))),
    }
}

fn warn(py: Python<'_>, message: String) -> PyResult<()> {
    let warnings = py.import("warnings")?;
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    warnings.call_method1("warn", (message, category, 2))?;
    Ok(())
}

#[pymethods]
impl PyModel {
    /// Load a model folder (`model.json` + `model.safetensors`, as `softkin train` writes it);
    /// the weights are checked against the checksum in `model.json`.
    #[staticmethod]
    fn load(py: Python<'_>, folder: PathBuf) -> PyResult<PyModel> {
        let model = py
            .detach(|| TrainedModel::load(&folder))
            .map_err(|e| error(format!("cannot load the model {}: {e}", folder.display())))?;
        if model.representation().is_none() {
            return Err(error(format!(
                "the model {} is a plain regression, not a kinematic representation",
                folder.display()
            )));
        }
        let predictor = model.predictor();
        Ok(PyModel {
            model,
            predictor,
            folder,
        })
    }

    /// The representation it predicts: "pcc", "epcc" or "hermite".
    #[getter]
    fn representation(&self) -> &'static str {
        self.model.representation().map_or("", |m| m.name())
    }
    /// The names of the network's inputs, in order (`p0, p1, …` in Pa, then `gx, gy, gz` when
    /// gravity is an input).
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.model.input_spec().names.clone()
    }
    /// Whether the model takes chamber pressures (`True`) or other actuation inputs.
    #[getter]
    fn takes_pressure(&self) -> bool {
        self.model.input_spec().kind == InputKind::Pressure
    }
    /// Whether gravity is an input (it varied in training).
    #[getter]
    fn gravity_input(&self) -> bool {
        self.model.input_spec().gravity_input
    }
    /// The training gravity `[m/s²]` when it was the same for every sample (else None).
    #[getter]
    fn training_gravity(&self) -> Option<[f64; 3]> {
        self.model.input_spec().gravity
    }
    /// Per input, the training range `(min, max)`.
    #[getter]
    fn training_range(&self) -> Vec<(f64, f64)> {
        let n = &self.model.metadata().normalisation;
        n.input_min
            .iter()
            .zip(&n.input_max)
            .map(|(a, b)| (*a, *b))
            .collect()
    }
    /// The inputs trained without (constant in training; `--drop-constant-inputs`).
    #[getter]
    fn dropped_inputs(&self) -> Vec<String> {
        self.model.metadata().dropped_inputs.clone()
    }

    /// Predict configurations for chamber pressures `[Pa]` (`(c,)` or `(N, c)`) — or, for a
    /// model trained on other actuation, `inputs=` — and gravity `[m/s²]` when the model takes
    /// it. Inputs outside the training range are reported as a `UserWarning` (the prediction
    /// extrapolates), once per call.
    #[pyo3(signature = (pressure=None, gravity=None, *, inputs=None, points=50))]
    fn predict(
        &mut self,
        py: Python<'_>,
        pressure: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
        inputs: Option<&Bound<'_, PyAny>>,
        points: usize,
    ) -> PyResult<PyPrediction> {
        let spec = self.model.input_spec().clone();
        let (actuation, what) = actuation_of(&spec, pressure, inputs)?;
        let (rows_in, one) = rows(actuation, what, spec.actuation)?;
        let gravity_rows = per_row(gravity, "gravity", rows_in.len(), |g| {
            format!(
                "gravity has {g} rows, the {what} {}; give one gravity or one per row",
                rows_in.len()
            )
        })?;
        if spec.gravity_input && gravity_rows.is_none() {
            return Err(error(
                "this model takes gravity as an input: give gravity=[gx, gy, gz] [m/s²]",
            ));
        }
        if let (Some(trained), Some(g)) = (spec.gravity, &gravity_rows) {
            if let Some(other) = g.iter().find(|g| g.as_slice() != trained) {
                warn(
                    py,
                    format!(
                        "the model was trained under gravity {trained:?} m/s² only; gravity \
                         {other:?} is ignored"
                    ),
                )?;
            }
        }
        if points < 2 {
            return Err(error("points must be at least 2"));
        }
        let steps = softkin::DEFAULT_FRAME_STEPS;
        let mut outside = 0usize;
        let mut first_outside = None;
        let mut configs = Vec::with_capacity(rows_in.len());
        let mut inputs_all = Vec::new();
        for (i, a) in rows_in.iter().enumerate() {
            let g = gravity_rows
                .as_ref()
                .map_or([0.0; 3], |g| [g[i][0], g[i][1], g[i][2]]);
            let x = spec.assemble(a, g).map_err(|e| error(e.to_string()))?;
            let out = self.model.metadata().normalisation.out_of_range(&x);
            if let Some(&(j, v, lo, hi)) = out.first() {
                outside += 1;
                first_outside.get_or_insert((i, spec.names[j].clone(), v, lo, hi));
            }
            let c = self
                .predictor
                .predict(&x)
                .map_err(|e| error(format!("row {i}: {e}")))?;
            inputs_all.extend_from_slice(&x);
            configs.push(c);
        }
        if let Some((i, name, v, lo, hi)) = first_outside {
            warn(
                py,
                format!(
                    "{outside} of {} input row(s) lie outside the training range (first: row \
                     {i}, {name} = {v} outside [{lo}, {hi}]); the predictions extrapolate and may \
                     be far off",
                    rows_in.len()
                ),
            )?;
        }
        Ok(PyPrediction {
            configs,
            inputs: inputs_all,
            width: spec.len(),
            one,
            points,
            steps,
        })
    }

    /// Inverse kinematics on the model: the actuation (inside the training range, or
    /// `bounds`) that puts the predicted tip at `position` `[m]` — `(3,)` for one target, or
    /// `(N, 3)` for a trajectory solved warm-started point to point — optionally with a tip
    /// `tangent` (`(3,)` or `(N, 3)`) weighted by `tangent_weight` `[m/rad]`, and with a tangent
    /// a tip `normal` (the whole tip frame) weighted by `normal_weight`. A redundant solve
    /// stays closest to `rest` (`(c,)`, default the previous solution, zero for the first).
    /// Returns a dict (a list of dicts for a trajectory): `actuation` [Pa for pressures],
    /// `position`, `tangent`, `normal`, `position_error` [m], `tangent_error` and
    /// `normal_error` [rad] (None without such a target), `error`, `reached`, `at_bound`,
    /// `iterations`, `starts`.
    #[pyo3(signature = (position, tangent=None, *, normal=None, tangent_weight=softkin_learn::DEFAULT_TANGENT_WEIGHT, normal_weight=softkin_learn::DEFAULT_NORMAL_WEIGHT, rest=None, gravity=None, bounds=None, tolerance=1e-6, starts=8, max_iterations=100))]
    #[allow(clippy::too_many_arguments)]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        position: &Bound<'py, PyAny>,
        tangent: Option<&Bound<'py, PyAny>>,
        normal: Option<&Bound<'py, PyAny>>,
        tangent_weight: f64,
        normal_weight: f64,
        rest: Option<Vec<f64>>,
        gravity: Option<&Bound<'py, PyAny>>,
        bounds: Option<Vec<(f64, f64)>>,
        tolerance: f64,
        starts: usize,
        max_iterations: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let request = IkCall {
            position,
            tangent,
            normal,
            weights: (tangent_weight, normal_weight),
            rest,
            gravity,
            bounds,
            solver: (tolerance, starts, max_iterations),
        };
        let model = &self.model;
        inverse_with(py, request, None, |o| {
            softkin_learn::InverseKinematics::new(model, o)
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "TrainedModel({:?}, {}, inputs {})",
            self.folder.display().to_string(),
            self.representation(),
            self.model.input_spec().names.join(", ")
        )
    }
}

/// Predicted configurations with their tip frames and backbones.
#[pyclass(name = "Prediction", module = "softkin", frozen)]
pub(crate) struct PyPrediction {
    configs: Vec<softkin::Configuration>,
    inputs: Vec<f64>,
    width: usize,
    one: bool,
    points: usize,
    steps: usize,
}

impl PyPrediction {
    /// The leading shape: `[]` for one row given as `(c,)`, `[N]` otherwise.
    fn lead(&self) -> Vec<usize> {
        if self.one {
            Vec::new()
        } else {
            vec![self.configs.len()]
        }
    }
    fn shaped(&self, tail: &[usize]) -> Vec<usize> {
        let mut s = self.lead();
        s.extend_from_slice(tail);
        s
    }
}

#[pymethods]
impl PyPrediction {
    /// The configurations (one `Configuration`, or a list for `(N, c)` inputs).
    #[getter]
    fn configuration<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let make = |c: &softkin::Configuration| PyConfiguration {
            config: *c,
            frame_steps: self.steps,
        };
        if self.one {
            Ok(Bound::new(py, make(&self.configs[0]))?.into_any())
        } else {
            let list = PyList::empty(py);
            for c in &self.configs {
                list.append(make(c))?;
            }
            Ok(list.into_any())
        }
    }
    /// The parameters (a dict, or a list of dicts).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if self.one {
            Ok(params_dict(py, &self.configs[0].params())?.into_any())
        } else {
            let list = PyList::empty(py);
            for c in &self.configs {
                list.append(params_dict(py, &c.params())?)?;
            }
            Ok(list.into_any())
        }
    }
    /// The network's input vectors `(N, inputs)` (or `(inputs,)`), as assembled.
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        to_array(py, &self.shaped(&[self.width]), self.inputs.clone()).into_any()
    }
    /// Tip frames `(N, 4, 4)` (or `(4, 4)`) `[[n b t, x], [0, 1]]`.
    #[getter]
    fn tip_frame<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let data: Vec<f64> = self
            .configs
            .iter()
            .flat_map(|c| frame_rows(&c.frames(&[1.0], self.steps)[0]))
            .collect();
        to_array(py, &self.shaped(&[4, 4]), data).into_any()
    }
    /// Tip positions `(N, 3)` (or `(3,)`) `[m]`.
    #[getter]
    fn tip_position<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let data: Vec<f64> = self
            .configs
            .iter()
            .flat_map(|c| {
                let p = c.eval(1.0);
                [p.x, p.y, p.z]
            })
            .collect();
        to_array(py, &self.shaped(&[3]), data).into_any()
    }
    /// Backbones `(N, points, 3)` (or `(points, 3)`) at uniform curve parameter `[m]`.
    #[getter]
    fn backbone<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let m = self.points;
        let data: Vec<f64> = self
            .configs
            .iter()
            .flat_map(|c| {
                (0..m).flat_map(move |i| {
                    let p = c.eval(i as f64 / (m - 1) as f64);
                    [p.x, p.y, p.z]
                })
            })
            .collect();
        to_array(py, &self.shaped(&[m, 3]), data).into_any()
    }
    fn __len__(&self) -> usize {
        self.configs.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "Prediction({} configuration(s) of {})",
            self.configs.len(),
            self.configs.first().map_or("", |c| c.model().name())
        )
    }
}

/// A robot model trained by `softkin train` on a robot dataset: all chambers (and gravity, when
/// it varied in training) → every segment's configuration, chained on the mountings measured in
/// the training data (docs/robot.md, "Learning a robot").
#[pyclass(name = "RobotModel", module = "softkin", frozen)]
pub(crate) struct PyRobotModel {
    model: softkin_learn::RobotModel,
}

#[pymethods]
impl PyRobotModel {
    /// Load a robot model folder (`robot.json` beside its networks' folders).
    #[staticmethod]
    fn load(py: Python<'_>, folder: PathBuf) -> PyResult<PyRobotModel> {
        let model = py
            .detach(|| softkin_learn::RobotModel::load(&folder))
            .map_err(|e| {
                error(format!(
                    "cannot load the robot model {}: {e}",
                    folder.display()
                ))
            })?;
        Ok(PyRobotModel { model })
    }

    /// The representation of every segment: "pcc", "epcc" or "hermite".
    #[getter]
    fn representation(&self) -> &'static str {
        self.model.metadata().representation.name()
    }
    /// The number of segments.
    #[getter]
    fn segments(&self) -> usize {
        self.model.metadata().segments
    }
    /// "one" (one network for every segment) or "per_segment".
    #[getter]
    fn networks(&self) -> &'static str {
        self.model.metadata().networks.name()
    }
    /// The names of the inputs, in order (`p0, p1, …` in Pa over every segment's chambers, then
    /// `gx, gy, gz` when gravity is an input).
    #[getter]
    fn input_names(&self) -> Vec<String> {
        self.model.input_spec().names.clone()
    }
    /// The mean measured mounting of each joint (segment k's base in segment k − 1's tip
    /// frame), `(S − 1, 4, 4)`.
    #[getter]
    fn mountings<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let m = self.model.mountings();
        let data: Vec<f64> = m.iter().flat_map(frame_rows).collect();
        to_array(py, &[m.len(), 4, 4], data).into_any()
    }

    /// The predicted robot for chamber pressures `[Pa]` (`(c,)`, every segment's chambers in
    /// turn) and gravity `[m/s²]` when the model takes it: a `Chain` of the predicted
    /// configurations on the model's mountings, base at the identity. Inputs outside the
    /// training range are reported as a `UserWarning`.
    #[pyo3(signature = (pressure=None, gravity=None, *, inputs=None))]
    fn predict(
        &self,
        py: Python<'_>,
        pressure: Option<&Bound<'_, PyAny>>,
        gravity: Option<&Bound<'_, PyAny>>,
        inputs: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<crate::kin::PyChain> {
        let spec = self.model.input_spec();
        let (actuation, what) = actuation_of(spec, pressure, inputs)?;
        let (p, one) = rows(actuation, what, spec.actuation)?;
        if !one {
            return Err(error(format!(
                "{what} must be one row (c,) here; predict each robot in turn"
            )));
        }
        let g = match gravity.filter(|g| !g.is_none()) {
            Some(g) => {
                let (g, g_one) = rows(g, "gravity", 3)?;
                if !g_one {
                    return Err(error("gravity must be (3,)"));
                }
                Some([g[0][0], g[0][1], g[0][2]])
            }
            None => None,
        };
        if spec.gravity_input && g.is_none() {
            return Err(error(
                "this model takes gravity as an input: give gravity=[gx, gy, gz] [m/s²]",
            ));
        }
        if let (Some(trained), Some(g)) = (spec.gravity, g) {
            if g != trained {
                warn(
                    py,
                    format!(
                        "the model was trained under gravity {trained:?} m/s² only; gravity \
                         {g:?} is ignored"
                    ),
                )?;
            }
        }
        let x = spec
            .assemble(&p[0], g.unwrap_or_default())
            .map_err(|e| error(e.to_string()))?;
        let norm = &self.model.networks()[0].metadata().normalisation;
        if let Some(&(j, v, lo, hi)) = norm.out_of_range(&x).first() {
            warn(
                py,
                format!(
                    "{} = {v} lies outside the training range [{lo}, {hi}]; the prediction \
                     extrapolates and may be far off",
                    spec.names[j]
                ),
            )?;
        }
        let chain = self.model.chain(&x).map_err(|e| error(e.to_string()))?;
        Ok(crate::kin::PyChain { chain })
    }

    /// Inverse kinematics of the robot: every chamber of every segment at once (inside the
    /// training range, or `bounds`), the end of the predicted chain placed at `position` `[m]`
    /// (`(3,)`, or `(N, 3)` for a trajectory), optionally with the end's `tangent` and, with a
    /// tangent, its `normal`; options as `TrainedModel.inverse`. A robot has more chambers than
    /// a pose has coordinates: the solution is the one closest to `rest` (default the previous
    /// solution, zero for the first; docs/robot.md, "Robot inverse kinematics"). Returns the
    /// dicts of `TrainedModel.inverse`, with `segments`: each segment's pressures.
    #[pyo3(signature = (position, tangent=None, *, normal=None, tangent_weight=softkin_learn::DEFAULT_TANGENT_WEIGHT, normal_weight=softkin_learn::DEFAULT_NORMAL_WEIGHT, rest=None, gravity=None, bounds=None, tolerance=1e-6, starts=8, max_iterations=100))]
    #[allow(clippy::too_many_arguments)]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        position: &Bound<'py, PyAny>,
        tangent: Option<&Bound<'py, PyAny>>,
        normal: Option<&Bound<'py, PyAny>>,
        tangent_weight: f64,
        normal_weight: f64,
        rest: Option<Vec<f64>>,
        gravity: Option<&Bound<'py, PyAny>>,
        bounds: Option<Vec<(f64, f64)>>,
        tolerance: f64,
        starts: usize,
        max_iterations: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let request = IkCall {
            position,
            tangent,
            normal,
            weights: (tangent_weight, normal_weight),
            rest,
            gravity,
            bounds,
            solver: (tolerance, starts, max_iterations),
        };
        let model = &self.model;
        let first = model.segment_inputs();
        inverse_with(py, request, first, |o| {
            softkin_learn::InverseKinematics::of_robot(model, o)
        })
    }
}

/// The arguments of an `inverse` call, as Python gave them.
struct IkCall<'a, 'py> {
    position: &'a Bound<'py, PyAny>,
    tangent: Option<&'a Bound<'py, PyAny>>,
    normal: Option<&'a Bound<'py, PyAny>>,
    /// Tangent and normal weights `[m/rad]`.
    weights: (f64, f64),
    rest: Option<Vec<f64>>,
    gravity: Option<&'a Bound<'py, PyAny>>,
    bounds: Option<Vec<(f64, f64)>>,
    /// Tolerance, starts, iterations.
    solver: (f64, usize, usize),
}

/// The targets of `call` (one row, or a trajectory: `one` says which) and the solver options.
fn ik_request(
    call: IkCall<'_, '_>,
) -> PyResult<(Vec<softkin_learn::IkTarget>, bool, softkin_learn::IkOptions)> {
    let (positions, one) = rows(call.position, "position", 3)?;
    let n = positions.len();
    let mismatch = |name: &'static str| {
        move |t: usize| {
            format!("{name} has {t} rows, position {n}; give one {name} or one per target")
        }
    };
    let tangents = per_row(call.tangent, "tangent", n, mismatch("tangent"))?;
    let normals = per_row(call.normal, "normal", n, mismatch("normal"))?;
    if normals.is_some() && tangents.is_none() {
        return Err(error(
            "a normal needs a tangent (the two give the tip frame): give tangent=[tx, ty, tz]",
        ));
    }
    let gravity = match call.gravity.filter(|g| !g.is_none()) {
        None => None,
        Some(g) => Some(crate::vec3(Some(g), "gravity")?),
    };
    let (tolerance, starts, max_iterations) = call.solver;
    let options = softkin_learn::IkOptions {
        tolerance,
        starts,
        max_iterations,
        bounds: call.bounds,
        gravity,
        rest: call.rest,
    };
    let (tw, nw) = call.weights;
    let targets: Vec<softkin_learn::IkTarget> = positions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut t = softkin_learn::IkTarget::position([p[0], p[1], p[2]]);
            if let Some(ts) = &tangents {
                t = t.with_tangent([ts[i][0], ts[i][1], ts[i][2]], tw);
            }
            if let Some(ns) = &normals {
                t = t.with_normal([ns[i][0], ns[i][1], ns[i][2]], nw);
            }
            t
        })
        .collect();
    Ok((targets, one, options))
}

/// Solve `call` with the solver `build` makes from its options: one target, or a trajectory;
/// dicts of the solutions, with each segment's share of the actuation under `segments` when
/// `segment_inputs` (a robot) gives where each starts.
fn inverse_with<'py>(
    py: Python<'py>,
    call: IkCall<'_, 'py>,
    segment_inputs: Option<Vec<usize>>,
    build: impl FnOnce(
            &softkin_learn::IkOptions,
        ) -> Result<softkin_learn::InverseKinematics, softkin_learn::LearnError>
        + Send,
) -> PyResult<Bound<'py, PyAny>> {
    let (targets, one, options) = ik_request(call)?;
    let solved = py.detach(|| -> Result<_, softkin_learn::LearnError> {
        let mut ik = build(&options)?;
        Ok(if one {
            vec![ik.solve(&targets[0], None)]
        } else {
            ik.solve_path(&targets)
        })
    });
    let solved = solved.map_err(|e| error(e.to_string()))?;
    let json = py.import("json")?;
    let mut out = Vec::with_capacity(solved.len());
    for (i, s) in solved.into_iter().enumerate() {
        let s = s.map_err(|e| {
            error(if one {
                e.to_string()
            } else {
                format!("target {i}: {e}")
            })
        })?;
        let mut value = serde_json::to_value(&s).map_err(|e| error(e.to_string()))?;
        if let Some(first) = &segment_inputs {
            value["segments"] =
                serde_json::json!(softkin_learn::segment_shares(&s.actuation, first));
        }
        out.push(json.call_method1("loads", (value.to_string(),))?);
    }
    if one {
        Ok(out.swap_remove(0))
    } else {
        Ok(PyList::new(py, out)?.into_any())
    }
}

/// A vector argument given once or once per row (`(3,)` or `(n, 3)`), as `n` rows; none when
/// not given; `mismatch` says what is wrong with another number of rows.
fn per_row(
    v: Option<&Bound<'_, PyAny>>,
    name: &str,
    n: usize,
    mismatch: impl Fn(usize) -> String,
) -> PyResult<Option<Vec<Vec<f64>>>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    let (v, one) = rows(v, name, 3)?;
    if one {
        Ok(Some(vec![v[0].clone(); n]))
    } else if v.len() == n {
        Ok(Some(v))
    } else {
        Err(error(mismatch(v.len())))
    }
}
