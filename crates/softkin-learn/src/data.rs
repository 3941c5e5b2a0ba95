//! Training sets: network inputs (pressures or other actuation inputs, and gravity when it
//! varies) and encoded configuration targets, built by fitting a dataset's samples.

use crate::encoding::{encode, output_names};
use crate::LearnError;
use softkin::{fit_sample, Dataset, FitOptions, Model, RejectedSample, Sample};

/// What the actuation inputs of a model are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputKind {
    /// Chamber pressures `[Pa]` (the samples' `pressure`).
    Pressure,
    /// Other actuation inputs (the samples' `inputs`, named in the dataset's
    /// `source.input_names`).
    Inputs,
    /// Plain regression inputs given to [`TrainingSet::new`].
    Raw,
}

/// The network's inputs: which numbers, in which order.
///
/// The input vector is the actuation (`actuation` numbers: pressures `[Pa]` or inputs) followed,
/// when [`InputSpec::gravity_input`] is set, by gravity in the base frame `[m/s²]` (3 numbers).
/// Gravity is an input only when it varies across the training set; otherwise the constant
/// training gravity is recorded in [`InputSpec::gravity`] and the model is only valid for it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InputSpec {
    /// What the actuation inputs are.
    pub kind: InputKind,
    /// Number of actuation inputs (chambers, for pressures).
    pub actuation: usize,
    /// Whether gravity (3 numbers, `[m/s²]`) follows the actuation in the input vector.
    pub gravity_input: bool,
    /// The training set's gravity `[m/s²]` when it was the same for all samples (and so not an
    /// input); `None` when gravity is an input or for raw regression.
    pub gravity: Option<[f64; 3]>,
    /// The names of all inputs, in order: `p0, p1, …` for pressures (Pa), the dataset's
    /// `source.input_names` (or `u0, u1, …`) for other inputs, then `gx, gy, gz` when gravity is
    /// an input.
    pub names: Vec<String>,
}

impl InputSpec {
    /// The length of the input vector.
    pub fn len(&self) -> usize {
        self.actuation + if self.gravity_input { 3 } else { 0 }
    }

    /// Whether the model takes no inputs (never true for a trained model).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The input vector of an actuation (pressures `[Pa]` or inputs) and gravity `[m/s²]`:
    /// the actuation, then the gravity if it is an input. Errors when the actuation has the
    /// wrong length. When gravity is not an input, `gravity` is ignored (compare it with
    /// [`InputSpec::gravity`] to warn about a model used outside its training conditions).
    pub fn assemble(&self, actuation: &[f64], gravity: [f64; 3]) -> Result<Vec<f64>, LearnError> {
        if actuation.len() != self.actuation {
            return Err(LearnError::InputLength {
                expected: self.actuation,
                names: self.names[..self.actuation.min(self.names.len())].join(", "),
                got: actuation.len(),
            });
        }
        let mut v = actuation.to_vec();
        if self.gravity_input {
            v.extend_from_slice(&gravity);
        }
        Ok(v)
    }

    /// The input vector of a dataset sample: its pressures or inputs, and its gravity if gravity
    /// is an input. Errors (naming the sample) when it lacks them or has the wrong number.
    pub fn sample_inputs(&self, sample: &Sample) -> Result<Vec<f64>, LearnError> {
        let (actuation, what) = match self.kind {
            InputKind::Pressure => (&sample.pressure, "pressures"),
            InputKind::Inputs | InputKind::Raw => (&sample.inputs, "inputs"),
        };
        if actuation.len() != self.actuation {
            return Err(LearnError::Dataset(format!(
                "sample {:?} has {} {what}; the model takes {} ({})",
                sample.id,
                actuation.len(),
                self.actuation,
                self.names[..self.actuation.min(self.names.len())].join(", ")
            )));
        }
        self.assemble(actuation, sample.gravity.into())
    }
}

/// Inputs and encoded targets to train a network on, with their provenance.
///
/// Built from a dataset by [`TrainingSet::from_dataset`] (targets: the encoded fitted
/// configurations, see [`crate::encoding`]) or from plain numbers by [`TrainingSet::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingSet {
    model: Option<Model>,
    /// The representation of each group of outputs for the shape loss (a robot's segments lie
    /// side by side); `None` for a plain regression.
    shape_model: Option<Model>,
    spec: InputSpec,
    output_names: Vec<String>,
    ids: Vec<String>,
    inputs: Vec<f64>,
    targets: Vec<f64>,
    /// Whether each row's fit converged.
    converged: Vec<bool>,
    source: serde_json::Value,
    rejected: Vec<RejectedSample>,
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl TrainingSet {
    /// A plain regression set (no kinematic representation): `inputs[i]` → `targets[i]`.
    /// Errors when there are no rows, rows differ in length, a row is empty, or a number is not
    /// finite. Inputs are named `x0, x1, …`, outputs `y0, y1, …`, rows' ids are their indices
    /// (`"0"`, `"1"`, …).
    pub fn new(inputs: &[Vec<f64>], targets: &[Vec<f64>]) -> Result<TrainingSet, LearnError> {
        let bad = |m: String| Err(LearnError::Dataset(m));
        if inputs.is_empty() || inputs.len() != targets.len() {
            return bad(format!(
                "a training set needs as many input rows as target rows, at least one: got {} and {}",
                inputs.len(),
                targets.len()
            ));
        }
        let (n_in, n_out) = (inputs[0].len(), targets[0].len());
        if n_in == 0 || n_out == 0 {
            return bad("input and target rows must not be empty".into());
        }
        for (i, (x, y)) in inputs.iter().zip(targets).enumerate() {
            if x.len() != n_in || y.len() != n_out {
                return bad(format!(
                    "row {i} has {} inputs and {} targets; row 0 has {n_in} and {n_out}",
                    x.len(),
                    y.len()
                ));
            }
            if !all_finite(x) || !all_finite(y) {
                return bad(format!("row {i} has a number that is not finite"));
            }
        }
        Ok(TrainingSet {
            model: None,
            shape_model: None,
            converged: vec![true; inputs.len()],
            spec: InputSpec {
                kind: InputKind::Raw,
                actuation: n_in,
                gravity_input: false,
                gravity: None,
                names: (0..n_in).map(|i| format!("x{i}")).collect(),
            },
            output_names: (0..n_out).map(|i| format!("y{i}")).collect(),
            ids: (0..inputs.len()).map(|i| i.to_string()).collect(),
            inputs: inputs.concat(),
            targets: targets.concat(),
            source: serde_json::Value::Null,
            rejected: Vec::new(),
        })
    }

    /// Fit `model` to every sample of `dataset` ([`softkin::fit_sample`] with `options`) and
    /// build the training set: inputs per [`InputSpec`], targets the encoded fitted parameters.
    ///
    /// The actuation is the samples' `pressure` when every sample has one, else their `inputs`
    /// when every sample has them; a dataset with neither is an error, as are samples that
    /// disagree on the number of pressures or inputs. Gravity becomes an input only if it
    /// differs between samples. Samples that cannot be fitted are listed in
    /// [`TrainingSet::rejected`] with the reason (not dropped silently); if none can be fitted,
    /// that is an error too.
    pub fn from_dataset(
        dataset: &Dataset,
        model: Model,
        options: &FitOptions,
    ) -> Result<TrainingSet, LearnError> {
        let spec = input_spec(dataset)?;
        let mut set = TrainingSet {
            model: Some(model),
            shape_model: Some(model),
            converged: Vec::new(),
            output_names: output_names(model).iter().map(|s| s.to_string()).collect(),
            ids: Vec::new(),
            inputs: Vec::new(),
            targets: Vec::new(),
            source: dataset.source.to_value(),
            rejected: Vec::new(),
            spec,
        };
        for (index, sample) in dataset.samples.iter().enumerate() {
            let reject = |reason: String| RejectedSample {
                index,
                id: Some(sample.id.clone()),
                reason,
            };
            let x = set.spec.sample_inputs(sample)?;
            if !all_finite(&x) {
                set.rejected.push(reject(
                    "an input (pressure, input or gravity) is not finite".into(),
                ));
                continue;
            }
            let (y, converged) = match fit_sample(sample, model, options) {
                Ok(fit) => match encode(&fit.params) {
                    Ok(y) => (y, fit.converged),
                    Err(e) => {
                        set.rejected
                            .push(reject(format!("the {model} fit cannot be encoded: {e}")));
                        continue;
                    }
                },
                Err(e) => {
                    set.rejected
                        .push(reject(format!("the {model} fit failed: {e}")));
                    continue;
                }
            };
            set.ids.push(sample.id.clone());
            set.inputs.extend_from_slice(&x);
            set.targets.extend_from_slice(&y);
            set.converged.push(converged);
        }
        if set.ids.is_empty() {
            let first = set
                .rejected
                .first()
                .map(|r| format!(" (first: {r})"))
                .unwrap_or_default();
            return Err(LearnError::Dataset(format!(
                "no sample of the dataset could be fitted with {model}{first}"
            )));
        }
        Ok(set)
    }

    /// A set from its parts (the robot learner builds its own targets: `shape_model` is the
    /// representation of each group of outputs, `converged` whether each row's fits converged).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts(
        model: Option<Model>,
        shape_model: Option<Model>,
        spec: InputSpec,
        output_names: Vec<String>,
        ids: Vec<String>,
        inputs: Vec<f64>,
        targets: Vec<f64>,
        converged: Vec<bool>,
        source: serde_json::Value,
        rejected: Vec<RejectedSample>,
    ) -> TrainingSet {
        TrainingSet {
            model,
            shape_model,
            converged,
            spec,
            output_names,
            ids,
            inputs,
            targets,
            source,
            rejected,
        }
    }

    /// The same rows with only the target columns `columns` (a robot segment's outputs).
    pub(crate) fn with_columns(&self, columns: std::ops::Range<usize>) -> TrainingSet {
        let n = self.output_len();
        let targets = self
            .targets
            .chunks(n)
            .flat_map(|row| row[columns.clone()].iter().copied())
            .collect();
        TrainingSet {
            output_names: self.output_names[columns].to_vec(),
            targets,
            ..self.clone()
        }
    }

    /// The representation the targets encode; `None` for a plain regression set.
    pub fn model(&self) -> Option<Model> {
        self.model
    }

    /// The representation of each group of outputs that the shape loss decodes (the
    /// representation of a one-actuator set, every segment's for a robot's); `None` for a
    /// plain regression.
    pub fn shape_model(&self) -> Option<Model> {
        self.shape_model
    }

    /// Whether each row's fit converged (all of a robot's segments), in row order.
    pub fn converged(&self) -> &[bool] {
        &self.converged
    }

    /// The inputs: kind, order, names, gravity.
    pub fn input_spec(&self) -> &InputSpec {
        &self.spec
    }

    /// Names of the targets ([`crate::encoding::output_names`] for a representation).
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// Number of rows (usable samples).
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether the set has no rows (never true for a constructed set).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Input vector length.
    pub fn input_len(&self) -> usize {
        self.spec.len()
    }

    /// Target vector length.
    pub fn output_len(&self) -> usize {
        self.output_names.len()
    }

    /// The ids of the rows' samples.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }

    /// The input vector of row `i` (units per [`InputSpec`]); panics if `i >= len()`.
    pub fn input(&self, i: usize) -> &[f64] {
        let n = self.input_len();
        &self.inputs[i * n..(i + 1) * n]
    }

    /// The encoded target vector of row `i`; panics if `i >= len()`.
    pub fn target(&self, i: usize) -> &[f64] {
        let n = self.output_len();
        &self.targets[i * n..(i + 1) * n]
    }

    /// All inputs, row-major (`len() × input_len()`).
    pub fn inputs(&self) -> &[f64] {
        &self.inputs
    }

    /// All targets, row-major (`len() × output_len()`).
    pub fn targets(&self) -> &[f64] {
        &self.targets
    }

    /// The dataset's `source` provenance (`null` for [`TrainingSet::new`]).
    pub fn source(&self) -> &serde_json::Value {
        &self.source
    }

    /// Samples of the dataset that could not be fitted, with the reason.
    pub fn rejected(&self) -> &[RejectedSample] {
        &self.rejected
    }
}

/// The network inputs a dataset provides (see [`TrainingSet::from_dataset`]).
pub fn input_spec(dataset: &Dataset) -> Result<InputSpec, LearnError> {
    let samples = &dataset.samples;
    let first = samples.first().ok_or_else(|| {
        LearnError::Dataset("the dataset has no samples; training needs at least one".into())
    })?;
    let (kind, what) = if samples.iter().all(|s| !s.pressure.is_empty()) {
        (InputKind::Pressure, "pressures")
    } else if samples.iter().all(|s| !s.inputs.is_empty()) {
        (InputKind::Inputs, "inputs")
    } else {
        let with_p = samples.iter().filter(|s| !s.pressure.is_empty()).count();
        let with_u = samples.iter().filter(|s| !s.inputs.is_empty()).count();
        let culprit = samples
            .iter()
            .find(|s| s.pressure.is_empty() && s.inputs.is_empty())
            .or_else(|| samples.iter().find(|s| s.pressure.is_empty()))
            .map_or(String::new(), |s| format!(" (e.g. sample {:?})", s.id));
        return Err(LearnError::Dataset(if with_p == 0 && with_u == 0 {
            "the dataset has no pressures and no inputs, so there is nothing to learn a map from: \
             every sample needs `pressure` (Pa, one per chamber) or `inputs`"
                .to_string()
        } else {
            format!(
                "only {with_p} of {} samples give `pressure` and {with_u} give `inputs`{culprit}; \
                 every sample needs the same kind of actuation input",
                samples.len()
            )
        }));
    };
    let actuation_of = |s: &Sample| match kind {
        InputKind::Pressure => s.pressure.len(),
        _ => s.inputs.len(),
    };
    let n = actuation_of(first);
    if let Some(s) = samples.iter().find(|s| actuation_of(s) != n) {
        return Err(LearnError::Dataset(format!(
            "sample {:?} has {} {what} but sample {:?} has {n}; all samples need the same number",
            s.id,
            actuation_of(s),
            first.id
        )));
    }
    let mut names: Vec<String> = match kind {
        InputKind::Pressure => (0..n).map(|i| format!("p{i}")).collect(),
        _ => dataset
            .source
            .input_names()
            .filter(|a| a.len() == n)
            .unwrap_or_else(|| (0..n).map(|i| format!("u{i}")).collect()),
    };
    let g0 = first.gravity;
    let gravity_input = samples.iter().any(|s| s.gravity != g0);
    if gravity_input {
        names.extend(["gx", "gy", "gz"].map(String::from));
    }
    Ok(InputSpec {
        kind,
        actuation: n,
        gravity_input,
        gravity: (!gravity_input).then(|| g0.into()),
        names,
    })
}
