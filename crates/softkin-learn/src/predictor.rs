//! The plain forward function for control loops: f64 nalgebra weights, no allocation per call.

use crate::encoding::decode;
use crate::{Activation, LearnError, TrainedModel};
use nalgebra::{DMatrix, DVector};
use softkin::{Configuration, Model, Params};

/// A trained network as plain f64 nalgebra matrices with preallocated scratch buffers: the
/// forward function for control loops.
///
/// [`Predictor::predict`] standardises the inputs, runs the layers (`h ← act(W h + b)`, the last
/// layer linear), de-standardises the outputs and decodes them to a configuration
/// ([`crate::encoding::decode`]). It allocates nothing per call (a test counts allocations), and
/// takes about 2 µs for a 3→64→64→8 network (see `BENCHMARKS.md`). Its outputs differ
/// from candle's f32 forward pass by f32 rounding only; two predictors of the same model give
/// identical outputs.
///
/// ```
/// # use softkin_learn::{fit, TrainParams, TrainingSet};
/// let x: Vec<Vec<f64>> = (0..40).map(|i| vec![i as f64 / 40.0]).collect();
/// let y: Vec<Vec<f64>> = x.iter().map(|x| vec![2.0 * x[0] + 1.0]).collect();
/// let set = TrainingSet::new(&x, &y)?;
/// let params = TrainParams { hidden: vec![8], epochs: 300, batch_size: 8, ..TrainParams::default() };
/// let model = fit(&set, &params)?;
/// let mut p = model.predictor();
/// let y = p.predict_raw(&[0.5])?[0];
/// assert!((y - 2.0).abs() < 0.05, "{y}");
/// assert!(p.predict_raw(&[0.5, 1.0]).is_err()); // wrong input length: an error, not a panic
/// # Ok::<(), softkin_learn::LearnError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Predictor {
    model: Option<Model>,
    names: Vec<String>,
    activation: Activation,
    /// Wᵀ of each layer (`inputs × outputs`, column-major): column j is row j of W, contiguous,
    /// so each output is one dot product.
    weights: Vec<DMatrix<f64>>,
    biases: Vec<DVector<f64>>,
    input_mean: Vec<f64>,
    input_std: Vec<f64>,
    output_mean: Vec<f64>,
    output_std: Vec<f64>,
    /// `buffers[0]` the standardised input, `buffers[i + 1]` the output of layer i.
    buffers: Vec<DVector<f64>>,
    output: Vec<f64>,
}

/// The dot product of two equally long slices, with four independent accumulators (so the
/// compiler can vectorise and pipeline it).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in a4.zip(b4) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

impl Predictor {
    /// The predictor of a trained model (weights converted f32 → f64 exactly).
    pub fn new(model: &TrainedModel) -> Predictor {
        let meta = model.metadata();
        let norm = &meta.normalisation;
        let weights: Vec<DMatrix<f64>> = model
            .layers()
            .iter()
            .map(|l| {
                DMatrix::from_fn(l.inputs, l.outputs, |r, c| {
                    l.weight[c * l.inputs + r] as f64
                })
            })
            .collect();
        let biases = model
            .layers()
            .iter()
            .map(|l| DVector::from_iterator(l.outputs, l.bias.iter().map(|&b| b as f64)))
            .collect();
        let mut buffers = vec![DVector::zeros(meta.architecture.inputs)];
        buffers.extend(weights.iter().map(|w| DVector::zeros(w.ncols())));
        Predictor {
            model: meta.representation,
            names: meta.inputs.names.clone(),
            activation: meta.architecture.activation,
            weights,
            biases,
            input_mean: norm.input_mean.clone(),
            input_std: norm.input_std.clone(),
            output_mean: norm.output_mean.clone(),
            output_std: norm.output_std.clone(),
            buffers,
            output: vec![0.0; meta.architecture.outputs],
        }
    }

    /// Number of inputs the predictor takes.
    pub fn input_len(&self) -> usize {
        self.input_mean.len()
    }

    /// Number of (encoded) outputs.
    pub fn output_len(&self) -> usize {
        self.output.len()
    }

    /// The representation predicted; `None` for a plain regression.
    pub fn representation(&self) -> Option<Model> {
        self.model
    }

    /// The raw network outputs for `inputs`, de-standardised (encoded targets for a
    /// representation, see [`crate::encoding`]). Errors when `inputs` has the wrong length or a
    /// value that is not finite. Allocates nothing.
    pub fn predict_raw(&mut self, inputs: &[f64]) -> Result<&[f64], LearnError> {
        if inputs.len() != self.input_len() {
            return Err(LearnError::InputLength {
                expected: self.input_len(),
                names: self.names.join(", "),
                got: inputs.len(),
            });
        }
        if let Some((index, &value)) = inputs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(LearnError::NonFiniteInput {
                index,
                name: self.names[index].clone(),
                value,
            });
        }
        for (j, x) in self.buffers[0].iter_mut().enumerate() {
            *x = (inputs[j] - self.input_mean[j]) / self.input_std[j];
        }
        let last = self.weights.len() - 1;
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            let (done, rest) = self.buffers.split_at_mut(i + 1);
            let (h, out) = (done[i].as_slice(), rest[0].as_mut_slice());
            for ((o, col), bias) in out.iter_mut().zip(w.column_iter()).zip(b.iter()) {
                *o = bias + dot(col.as_slice(), h);
            }
            if i < last {
                let act = self.activation;
                out.iter_mut().for_each(|v| *v = act.apply(*v));
            }
        }
        let y = &self.buffers[last + 1];
        for (j, o) in self.output.iter_mut().enumerate() {
            *o = y[j] * self.output_std[j] + self.output_mean[j];
        }
        Ok(&self.output)
    }

    /// The decoded configuration parameters for `inputs` (see [`Predictor::predict_raw`]).
    /// Allocates nothing on success.
    pub fn predict_params(&mut self, inputs: &[f64]) -> Result<Params, LearnError> {
        let model = self.model.ok_or(LearnError::NoRepresentation)?;
        let y = self.predict_raw(inputs)?;
        decode(model, y)
    }

    /// The configuration predicted for `inputs` — pressures `[Pa]` (or the actuation inputs),
    /// then gravity `[m/s²]` if the model takes it (see [`crate::InputSpec`]). Errors for a
    /// wrong input length, non-finite inputs or a plain-regression model. Allocates nothing on
    /// success.
    pub fn predict(&mut self, inputs: &[f64]) -> Result<Configuration, LearnError> {
        let model = self.model.ok_or(LearnError::NoRepresentation)?;
        let params = self.predict_params(inputs)?;
        params.configuration().ok_or_else(|| LearnError::Decode {
            model,
            reason: format!("{params:?} is not a valid configuration"),
        })
    }

    /// The forward function as a closure borrowing the predictor: `inputs ↦ configuration`.
    pub fn as_fn(&mut self) -> impl FnMut(&[f64]) -> Result<Configuration, LearnError> + '_ {
        move |inputs| self.predict(inputs)
    }

    /// The forward function as an owning closure (`'static`, `Send`), for a control loop's
    /// thread.
    pub fn into_fn(mut self) -> impl FnMut(&[f64]) -> Result<Configuration, LearnError> + Send {
        move |inputs| self.predict(inputs)
    }
}
