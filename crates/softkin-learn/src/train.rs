//! Training: hyper-parameters, the training loop on candle (CPU, f64), early stopping.

use crate::lbfgs::{Lbfgs, Step};
use crate::network::{mean_std, min_max, Activation, Architecture, LayerWeights, Normalisation};
use crate::shape_loss::{Loss, ShapeLoss};
use crate::{LearnError, ModelMetadata, TrainedModel, TrainingSet, MODEL_FORMAT, MODEL_VERSION};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer as _, ParamsAdamW};
use softkin_sim::Rng;

/// How the weights are optimised.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Optimizer {
    /// Full-batch L-BFGS (one epoch is one iteration over all training rows): the default, for
    /// the 10²–10⁴ samples of softkin's datasets it reaches a lower loss in less time than Adam
    /// (BENCHMARKS.md).
    #[default]
    Lbfgs,
    /// Adam (AdamW with [`TrainParams::weight_decay`]) on shuffled mini-batches of
    /// [`TrainParams::batch_size`] rows at [`TrainParams::learning_rate`], halved on plateaus by
    /// [`TrainParams::lr_decay`].
    Adam,
}

impl Optimizer {
    /// The name in model files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Optimizer::Lbfgs => "lbfgs",
            Optimizer::Adam => "adam",
        }
    }

    /// The optimiser of models whose metadata does not record one.
    fn unrecorded() -> Optimizer {
        Optimizer::Adam
    }
}

impl std::str::FromStr for Optimizer {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "lbfgs" | "l-bfgs" => Ok(Optimizer::Lbfgs),
            "adam" => Ok(Optimizer::Adam),
            _ => Err(format!("unknown optimizer {s:?}: use lbfgs or adam")),
        }
    }
}

/// `keep_unconverged` of a model file that does not record it: such models kept unconverged fits.
fn kept_unrecorded() -> bool {
    true
}

/// Hyper-parameters of [`fit`], checked once by [`TrainParams::check`].
///
/// The defaults suit the pressure → configuration maps of softkin's datasets (a few hundred to a
/// few thousand samples, 3–6 inputs, 3–8 outputs).
/// In model files a missing field takes its default, except `loss`, `optimizer` and
/// `keep_unconverged`, which take the regime that made the model files without them
/// (`parameters`, `adam`, true): a model's metadata says which regime made it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TrainParams {
    /// Width of each hidden layer, input side first; 0 to 16 layers of 1 to 4096 units.
    /// Default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Activation of the hidden layers. Default tanh.
    pub activation: Activation,
    /// What training minimises: the shape loss in metres (default) or the standardised
    /// parameter error ([`Loss`], [`crate::shape_loss`]).
    #[serde(default = "Loss::unrecorded")]
    pub loss: Loss,
    /// The optimiser: full-batch L-BFGS (default) or mini-batch Adam ([`Optimizer`]).
    #[serde(default = "Optimizer::unrecorded")]
    pub optimizer: Optimizer,
    /// Train on the samples whose fit did not converge too (a Hermite scale at its bound, an
    /// exhausted budget): such a fit is not the shape's optimum, and one of them can be far
    /// from every neighbour. Default false: they are left out, and named in the model's
    /// `training.unconverged_ids`.
    #[serde(default = "kept_unrecorded")]
    pub keep_unconverged: bool,
    /// The weight of the tip position in the shape loss, ≥ 0, relative to the mean squared
    /// distance of the curve's points (1: the tip counts as much as the whole curve).
    /// Default [`crate::shape_loss::DEFAULT_TIP_WEIGHT`] (8).
    pub tip_weight: f64,
    /// Most epochs (passes over the training rows; for L-BFGS, iterations), ≥ 1. Default 2000;
    /// early stopping usually ends training before.
    pub epochs: usize,
    /// Rows per mini-batch of Adam, ≥ 1 (the last batch of an epoch may be smaller).
    /// Default 32.
    pub batch_size: usize,
    /// Adam step size, in (0, 1]. Default 3e-3.
    pub learning_rate: f64,
    /// Adam's learning rate is multiplied by this factor, in (0, 1], whenever the monitored
    /// loss has not improved for `patience / 4` epochs (reduce-on-plateau; 1 disables it).
    /// Default 0.5.
    pub lr_decay: f64,
    /// Decoupled weight decay (AdamW), in [0, 1). Default 0 (plain Adam).
    pub weight_decay: f64,
    /// Adam's first-moment decay β₁, in [0, 1). Default 0.9.
    pub beta1: f64,
    /// Adam's second-moment decay β₂, in [0, 1). Default 0.999.
    pub beta2: f64,
    /// Share of the rows held out for validation and early stopping, in [0, 0.5]. Default 0.15.
    /// With 0 (or too few rows to hold one out) the training loss is monitored instead.
    pub validation_fraction: f64,
    /// Stop after this many epochs (≥ 1) without a new best monitored loss; the best weights
    /// are kept. Default 200.
    pub patience: usize,
    /// Seed of the weight initialisation, the validation split and the batch order. The same
    /// seed and the same training set give a bit-identical model. Default 0.
    pub seed: u64,
    /// Train without the inputs that have no spread over the training set (a chamber never
    /// pressurised, one motor held still): the network ignores them (their first-layer
    /// weights are zero) and the model holds at their training value only, which `predict`
    /// and `evaluate` warn outside of. Without it such a set is refused, naming the inputs.
    /// (Gravity components without spread — gravity varied along y only — are dropped either
    /// way: they are not inputs the user chose.) Default false.
    pub drop_constant_inputs: bool,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            hidden: vec![64, 64],
            activation: Activation::Tanh,
            loss: Loss::Shape,
            optimizer: Optimizer::Lbfgs,
            keep_unconverged: false,
            tip_weight: crate::shape_loss::DEFAULT_TIP_WEIGHT,
            epochs: 2000,
            batch_size: 32,
            learning_rate: 3e-3,
            lr_decay: 0.5,
            weight_decay: 0.0,
            beta1: 0.9,
            beta2: 0.999,
            validation_fraction: 0.15,
            patience: 200,
            seed: 0,
            drop_constant_inputs: false,
        }
    }
}

impl TrainParams {
    /// Check every hyper-parameter; the error says which is out of range and what is valid.
    pub fn check(&self) -> Result<(), LearnError> {
        let bad = |m: String| Err(LearnError::InvalidParams(m));
        if self.hidden.len() > 16 {
            return bad(format!(
                "hidden may have at most 16 layers: got {}",
                self.hidden.len()
            ));
        }
        if let Some(w) = self.hidden.iter().find(|&&w| !(1..=4096).contains(&w)) {
            return bad(format!(
                "each hidden layer must have 1 to 4096 units: got {w}"
            ));
        }
        if self.epochs == 0 {
            return bad("epochs must be at least 1: got 0".into());
        }
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1: got 0".into());
        }
        let in_range = |v: f64, lo: f64, hi: f64, lo_open: bool, hi_open: bool| {
            v.is_finite()
                && if lo_open { v > lo } else { v >= lo }
                && if hi_open { v < hi } else { v <= hi }
        };
        let checks = [
            (
                "learning_rate",
                self.learning_rate,
                0.0,
                1.0,
                true,
                false,
                "(0, 1]",
            ),
            ("lr_decay", self.lr_decay, 0.0, 1.0, true, false, "(0, 1]"),
            (
                "weight_decay",
                self.weight_decay,
                0.0,
                1.0,
                false,
                true,
                "[0, 1)",
            ),
            ("beta1", self.beta1, 0.0, 1.0, false, true, "[0, 1)"),
            ("beta2", self.beta2, 0.0, 1.0, false, true, "[0, 1)"),
            (
                "tip_weight",
                self.tip_weight,
                0.0,
                1e6,
                false,
                false,
                "[0, 1e6]",
            ),
            (
                "validation_fraction",
                self.validation_fraction,
                0.0,
                0.5,
                false,
                false,
                "[0, 0.5]",
            ),
        ];
        for (name, v, lo, hi, lo_open, hi_open, range) in checks {
            if !in_range(v, lo, hi, lo_open, hi_open) {
                let v = if format!("{v}").len() > 12 {
                    format!("{v:e}")
                } else {
                    format!("{v}")
                };
                return bad(format!("{name} must be in {range}: got {v}"));
            }
        }
        if self.patience == 0 {
            return bad("patience must be at least 1: got 0".into());
        }
        Ok(())
    }
}

/// What one epoch of training reports (to the callback of [`fit_with`], and in the history).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpochReport {
    /// The epoch, from 1.
    pub epoch: usize,
    /// The training rows' loss in the epoch. Shape loss: the mean over rows of √L, L in its
    /// Gauss–Newton form (the mean RMS shape error `[m]`); parameter loss: the mean squared
    /// error of the standardised targets (dimensionless; 1 is the error of predicting the mean).
    pub train_loss: f64,
    /// The validation rows' loss after the epoch, the exact loss of the decoded predictions
    /// summarised as `train_loss`; `None` without a validation split.
    pub validation_loss: Option<f64>,
    /// The learning rate of the epoch (Adam's; L-BFGS records the initial one).
    pub learning_rate: f64,
    /// Whether the monitored loss (validation, else training) reached a new best.
    pub best: bool,
}

/// How training went, stored in the model's metadata.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainingSummary {
    /// Rows trained on.
    pub train_rows: usize,
    /// Rows held out for validation.
    pub validation_rows: usize,
    /// Ids of the validation rows' samples.
    pub validation_ids: Vec<String>,
    /// Ids of the training rows' samples (empty in model files that do not record them):
    /// with `validation_ids`, what an evaluation checks its test samples against.
    #[serde(default)]
    pub train_ids: Vec<String>,
    /// Ids of the samples left out because their fit did not converge
    /// ([`TrainParams::keep_unconverged`]).
    #[serde(default)]
    pub unconverged_ids: Vec<String>,
    /// Epochs run.
    pub epochs_run: usize,
    /// The epoch whose weights were kept (the best monitored loss).
    pub best_epoch: usize,
    /// The best monitored loss (validation loss if there is a validation split; units as
    /// [`EpochReport::validation_loss`]).
    pub best_loss: f64,
    /// Whether early stopping ended training before `epochs`.
    pub stopped_early: bool,
    /// One report per epoch.
    pub history: Vec<EpochReport>,
}

/// Train a network on `set` with `params` (see [`fit_with`]).
pub fn fit(set: &TrainingSet, params: &TrainParams) -> Result<TrainedModel, LearnError> {
    fit_with(set, params, |_| {})
}

/// Glorot (Xavier) uniform for tanh, He uniform for the ReLU family: U(−a, a) with
/// a = √(6 / (fan_in + fan_out)), resp. √(6 / fan_in). Biases 0.
fn init_layer(rng: &mut Rng, fan_in: usize, fan_out: usize, act: Activation) -> LayerWeights {
    let a = match act {
        Activation::Tanh => (6.0 / (fan_in + fan_out) as f64).sqrt(),
        _ => (6.0 / fan_in as f64).sqrt(),
    };
    LayerWeights {
        inputs: fan_in,
        outputs: fan_out,
        weight: (0..fan_in * fan_out)
            .map(|_| (a * (2.0 * rng.uniform() - 1.0)) as f32)
            .collect(),
        bias: vec![0.0; fan_out],
    }
}

fn forward(layers: &[(Var, Var)], act: Activation, x: &Tensor) -> candle_core::Result<Tensor> {
    let mut h = x.clone();
    for (i, (w, b)) in layers.iter().enumerate() {
        h = h.matmul(&w.t()?)?.broadcast_add(b)?;
        if i + 1 < layers.len() {
            h = act.tensor(&h)?;
        }
    }
    Ok(h)
}

/// The per-row loss Δᵀ G Δ of standardised predictions `pred` against `y` (both N×K) with the
/// rows' metrics `g` (N×K×K): a vector of N.
fn row_losses(pred: &Tensor, y: &Tensor, g: &Tensor) -> candle_core::Result<Tensor> {
    let delta = (pred - y)?;
    // Σ_ab Δa G_ab Δb as elementwise products: K is small (≤ 8 per segment), where a batch of
    // N tiny matrix products costs far more than N·K² multiplications.
    let outer = delta.unsqueeze(2)?.broadcast_mul(&delta.unsqueeze(1)?)?;
    (outer * g)?.sum((1, 2))
}

/// Standardised rows `which` of a row-major table, as an f64 tensor.
fn table(
    rows: &[f64],
    width: usize,
    which: &[usize],
    mean: &[f64],
    std: &[f64],
) -> candle_core::Result<Tensor> {
    let mut v = Vec::with_capacity(which.len() * width);
    for &r in which {
        for (j, x) in rows[r * width..(r + 1) * width].iter().enumerate() {
            v.push((x - mean[j]) / std[j]);
        }
    }
    Tensor::from_vec(v, (which.len(), width), &Device::Cpu)
}

/// Row positions as a u32 index tensor for `index_select`.
fn to_index(rows: &[usize]) -> candle_core::Result<Tensor> {
    let idx: Vec<u32> = rows.iter().map(|&r| r as u32).collect();
    Tensor::from_vec(idx, rows.len(), &Device::Cpu)
}

/// The rows of a training set, split by a seeded shuffle into training and validation rows.
struct Split {
    /// Rows trained on, reshuffled every epoch.
    train: Vec<usize>,
    /// Rows held out for validation (the first `validation_fraction` of the shuffle).
    validation: Vec<usize>,
}

impl Split {
    /// Shuffle the (≥ 1) `rows` with `rng` and hold out `validation_fraction` of them, at most
    /// all but one.
    fn new(mut order: Vec<usize>, validation_fraction: f64, rng: &mut Rng) -> Split {
        let n = order.len();
        rng.shuffle(&mut order);
        let n_val = ((validation_fraction * n as f64).round() as usize).min(n - 1);
        let (validation, train) = order.split_at(n_val);
        Split {
            train: train.to_vec(),
            validation: validation.to_vec(),
        }
    }
}

/// Mean and standard deviation of inputs and targets over the training rows; the input range
/// over the `shown` rows, validation included (every input the network was shown).
fn normalisation(set: &TrainingSet, train_rows: &[usize], shown: &[usize]) -> Normalisation {
    let (n_in, n_out) = (set.input_len(), set.output_len());
    let (input_mean, input_std) = mean_std(set.inputs(), n_in, train_rows);
    let (output_mean, mut output_std) = mean_std(set.targets(), n_out, train_rows);
    // An output without spread (a tip that never leaves the xz-plane) is its mean: a spread
    // of a millionth of it (of 1e-6 at 0) makes the network's output there negligible, where
    // the unit spread of an input would let an untrained network miss it by 1 (a metre).
    let (out_min, out_max) = min_max(set.targets(), n_out, train_rows);
    for k in 0..n_out {
        let (lo, hi) = (out_min[k], out_max[k]);
        if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
            output_std[k] = 1e-6 * output_mean[k].abs().max(1e-6);
        }
    }
    let (input_min, input_max) = min_max(set.inputs(), n_in, shown);
    Normalisation {
        input_mean,
        input_std,
        output_mean,
        output_std,
        input_min,
        input_max,
    }
}

/// Standardised inputs, targets and loss metrics of one group of rows, on candle.
struct Rows {
    /// The rows' positions in the training set.
    rows: Vec<usize>,
    /// Inputs, N×inputs.
    x: Tensor,
    /// Targets, N×K.
    y: Tensor,
    /// The loss metrics G, N×K×K.
    g: Tensor,
    /// Targets as numbers, row-major (for the exact loss).
    y_std: Vec<f64>,
}

impl Rows {
    /// The rows `rows` of `set` under `norm` with the metrics of `loss`.
    fn new(
        set: &TrainingSet,
        norm: &Normalisation,
        loss: &ShapeLoss,
        rows: &[usize],
    ) -> candle_core::Result<Rows> {
        let k = set.output_len();
        let x = table(
            set.inputs(),
            set.input_len(),
            rows,
            &norm.input_mean,
            &norm.input_std,
        )?;
        let y = table(set.targets(), k, rows, &norm.output_mean, &norm.output_std)?;
        let mut g = Vec::with_capacity(rows.len() * k * k);
        for &r in rows {
            g.extend_from_slice(&loss.metric()[r * k * k..(r + 1) * k * k]);
        }
        let g = Tensor::from_vec(g, (rows.len(), k, k), &Device::Cpu)?;
        let y_std = y.flatten_all()?.to_vec1::<f64>()?;
        Ok(Rows {
            rows: rows.to_vec(),
            x,
            y,
            g,
            y_std,
        })
    }

    /// The rows at positions `at` of this group (a mini-batch).
    fn select(&self, at: &[usize]) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let idx = to_index(at)?;
        Ok((
            self.x.index_select(&idx, 0)?,
            self.y.index_select(&idx, 0)?,
            self.g.index_select(&idx, 0)?,
        ))
    }
}

/// A copy of each layer's weight and bias, as training left them.
type Snapshot = Vec<(Tensor, Tensor)>;

/// The network in training: its layers as candle variables (f64).
struct Network {
    /// `(weight [outputs, inputs], bias [outputs])` of each layer, input side first.
    layers: Vec<(Var, Var)>,
    /// Activation of the hidden layers.
    activation: Activation,
}

impl Network {
    /// Initialise the layers of `arch` from `rng` (Glorot/He uniform).
    fn new(arch: &Architecture, params: &TrainParams, rng: &mut Rng) -> candle_core::Result<Self> {
        let mut layers = Vec::new();
        for (fan_in, fan_out) in arch.layer_shapes() {
            let l = init_layer(rng, fan_in, fan_out, params.activation);
            let weight: Vec<f64> = l.weight.iter().map(|&w| w as f64).collect();
            let w = Var::from_tensor(&Tensor::from_vec(weight, (fan_out, fan_in), &Device::Cpu)?)?;
            let b = Var::from_tensor(&Tensor::zeros(fan_out, DType::F64, &Device::Cpu)?)?;
            layers.push((w, b));
        }
        Ok(Network {
            layers,
            activation: params.activation,
        })
    }

    /// Every variable, layer by layer (weight, bias).
    fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    /// The standardised outputs for the standardised inputs `x`.
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        forward(&self.layers, self.activation, x)
    }

    /// A copy of the current weights.
    fn snapshot(&self) -> candle_core::Result<Snapshot> {
        self.layers
            .iter()
            .map(|(w, b)| Ok((w.as_tensor().copy()?, b.as_tensor().copy()?)))
            .collect()
    }
}

/// The figure a loss report gives for per-row losses: for the shape loss the mean over rows of
/// √L (the mean RMS shape error `[m]`), for the parameter loss the mean of L (the mean squared
/// standardised error).
fn summarise(losses: &[f64], shape: bool) -> f64 {
    let n = losses.len().max(1) as f64;
    if shape {
        losses.iter().map(|l| l.max(0.0).sqrt()).sum::<f64>() / n
    } else {
        losses.iter().sum::<f64>() / n
    }
}

/// The monitored loss of `rows` under the current weights: the exact loss of the decoded
/// predictions ([`ShapeLoss::exact`]), summarised ([`summarise`]).
fn exact_loss(
    net: &Network,
    rows: &Rows,
    loss: &ShapeLoss,
    norm: &Normalisation,
) -> candle_core::Result<f64> {
    let pred = net.forward(&rows.x)?.flatten_all()?.to_vec1::<f64>()?;
    let k = norm.output_mean.len();
    let losses: Vec<f64> = rows
        .rows
        .iter()
        .enumerate()
        .map(|(i, &r)| {
            loss.exact(
                r,
                &pred[i * k..(i + 1) * k],
                &rows.y_std[i * k..(i + 1) * k],
                norm,
            )
        })
        .collect();
    Ok(summarise(&losses, loss.is_shape()))
}

/// The error for a non-finite loss in `epoch`: the training loss if it is the non-finite
/// one, else the monitored loss; `None` while both are finite.
fn divergence(
    epoch: usize,
    train_loss: f64,
    monitored: f64,
    learning_rate: f64,
    params: &TrainParams,
) -> Option<LearnError> {
    if monitored.is_finite() && train_loss.is_finite() {
        return None;
    }
    Some(LearnError::Diverged {
        epoch,
        loss: if train_loss.is_finite() {
            monitored
        } else {
            train_loss
        },
        learning_rate,
        initial_learning_rate: params.learning_rate,
    })
}

/// Early stopping and reduce-on-plateau: the best weights so far, the epochs since, and the
/// learning rate.
struct EarlyStopping {
    /// The weights of the best epoch (the initial weights before the first).
    best: Snapshot,
    /// The best monitored loss so far.
    best_loss: f64,
    /// The epoch of `best` (0 before the first).
    best_epoch: usize,
    /// Epochs since the best one.
    since_best: usize,
    /// Epochs since the best one or the last decay, whichever is later.
    since_decay: usize,
    /// Plateau epochs between decays: `patience / 4`, at least 1.
    decay_every: usize,
    /// The current learning rate (Adam's).
    learning_rate: f64,
}

/// What [`EarlyStopping::record`] decided.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Verdict {
    /// Go on.
    Continue,
    /// Go on with this lower learning rate (a plateau).
    Decay(f64),
    /// `patience` epochs without a new best: stop.
    Stop,
}

impl EarlyStopping {
    /// Nothing seen yet: the network's initial weights, an infinite best loss, the initial
    /// learning rate of `params`.
    fn new(net: &Network, params: &TrainParams) -> candle_core::Result<Self> {
        Ok(EarlyStopping {
            best: net.snapshot()?,
            best_loss: f64::INFINITY,
            best_epoch: 0,
            since_best: 0,
            since_decay: 0,
            decay_every: (params.patience / 4).max(1),
            learning_rate: params.learning_rate,
        })
    }

    /// Whether `monitored` is a new best loss.
    fn improves(&self, monitored: f64) -> bool {
        monitored < self.best_loss
    }

    /// Record the monitored loss of `epoch`: keep the weights of a new best, else count the
    /// epoch on the plateau and decay the learning rate every `decay_every` plateau epochs
    /// (with `decay`).
    fn record(
        &mut self,
        epoch: usize,
        monitored: f64,
        net: &Network,
        params: &TrainParams,
        decay: bool,
    ) -> candle_core::Result<Verdict> {
        if self.improves(monitored) {
            self.best_loss = monitored;
            self.best_epoch = epoch;
            self.best = net.snapshot()?;
            self.since_best = 0;
            self.since_decay = 0;
            return Ok(Verdict::Continue);
        }
        self.since_best += 1;
        self.since_decay += 1;
        if self.since_best >= params.patience {
            return Ok(Verdict::Stop);
        }
        if decay && params.lr_decay < 1.0 && self.since_decay >= self.decay_every {
            self.learning_rate *= params.lr_decay;
            self.since_decay = 0;
            return Ok(Verdict::Decay(self.learning_rate));
        }
        Ok(Verdict::Continue)
    }
}

/// The kept weights as plain layers (f32, as stored).
fn layer_weights(best: &Snapshot) -> candle_core::Result<Vec<LayerWeights>> {
    best.iter()
        .map(|(w, b)| {
            let (outputs, inputs) = w.dims2()?;
            let to_f32 = |t: &Tensor| -> candle_core::Result<Vec<f32>> {
                Ok(t.flatten_all()?
                    .to_vec1::<f64>()?
                    .into_iter()
                    .map(|v| v as f32)
                    .collect())
            };
            Ok(LayerWeights {
                inputs,
                outputs,
                weight: to_f32(w)?,
                bias: to_f32(b)?,
            })
        })
        .collect()
}

/// What a run leaves besides the weights: the split, the rows left out, the history.
struct Run {
    split: Split,
    left_out: Vec<usize>,
    stopping: EarlyStopping,
    history: Vec<EpochReport>,
}

/// The trained model: the best weights with the metadata of `set`, `params` and the run.
fn assemble(
    set: &TrainingSet,
    params: &TrainParams,
    arch: Architecture,
    norm: Normalisation,
    loss: Loss,
    run: Run,
) -> Result<TrainedModel, LearnError> {
    let Run {
        split,
        left_out,
        stopping,
        history,
    } = run;
    let mut weights = layer_weights(&stopping.best)?;
    let dropped = constant_inputs(&norm);
    // A dropped input is 0 after standardisation in every row, so its weights never changed
    // the training loss: zero, the network ignores it wherever it is evaluated.
    if let Some(first) = weights.first_mut() {
        for o in 0..first.outputs {
            for &i in &dropped {
                first.weight[o * first.inputs + i] = 0.0;
            }
        }
    }
    let epochs_run = history.len();
    let ids =
        |rows: &[usize]| -> Vec<String> { rows.iter().map(|&r| set.ids()[r].clone()).collect() };
    let metadata = ModelMetadata {
        format: MODEL_FORMAT.to_string(),
        version: MODEL_VERSION,
        representation: set.model(),
        inputs: set.input_spec().clone(),
        output_names: set.output_names().to_vec(),
        architecture: arch,
        normalisation: norm,
        train_params: TrainParams {
            loss,
            ..params.clone()
        },
        training: TrainingSummary {
            train_rows: split.train.len(),
            validation_rows: split.validation.len(),
            validation_ids: ids(&split.validation),
            train_ids: ids(&split.train),
            unconverged_ids: ids(&left_out),
            epochs_run,
            best_epoch: stopping.best_epoch,
            best_loss: stopping.best_loss,
            stopped_early: epochs_run < params.epochs,
            history,
        },
        rejected: set.rejected().to_vec(),
        source: set.source().clone(),
        weights_checksum: None,
        metadata_checksum: None,
        dropped_inputs: dropped
            .iter()
            .map(|&i| set.input_spec().names[i].clone())
            .collect(),
    };
    TrainedModel::from_parts(metadata, weights)
}

/// The rows training uses and the rows it leaves out: a row whose fit did not converge is left
/// out unless [`TrainParams::keep_unconverged`]. Errors when none is left.
fn usable_rows(
    set: &TrainingSet,
    params: &TrainParams,
) -> Result<(Vec<usize>, Vec<usize>), LearnError> {
    let (usable, left_out): (Vec<usize>, Vec<usize>) =
        (0..set.len()).partition(|&r| params.keep_unconverged || set.converged()[r]);
    if usable.is_empty() {
        return Err(LearnError::Dataset(format!(
            "no fit of the {} samples converged (first: {:?}), so there is nothing to learn \
             from; keep them with --keep-unconverged (TrainParams::keep_unconverged) if they \
             are still the shapes you want",
            set.len(),
            set.ids().first().map(String::as_str).unwrap_or("")
        )));
    }
    Ok((usable, left_out))
}

/// Train a multi-layer perceptron on `set`.
///
/// 1. Check `params`; leave out the rows whose fit did not converge (unless
///    [`TrainParams::keep_unconverged`]); split off the validation rows (seeded shuffle);
///    standardise inputs and targets from the training rows.
/// 2. The loss ([`TrainParams::loss`]): the shape loss in metres of [`crate::shape_loss`] (the
///    predicted curve's points and tip pose against the fitted ones, in its Gauss–Newton
///    form), or the mean squared standardised parameter error. A plain regression set has no
///    shape and always uses the latter.
/// 3. Initialise the weights from the seed (Glorot/He uniform, by softkin's own PRNG) and
///    minimise the loss with [`TrainParams::optimizer`]: full-batch L-BFGS (one epoch is one
///    iteration) or Adam on seeded-shuffled mini-batches, halving the step on plateaus.
/// 4. After every epoch, the monitored loss — the exact loss of the decoded predictions on the
///    validation rows (or the training rows without a split), as the mean over rows of √L in
///    metres for the shape loss — decides early stopping: after `patience` epochs without a new
///    best, the best weights are kept.
///
/// `on_epoch` is called after every epoch (e.g. for a progress bar); the library prints nothing.
/// Deterministic: candle's CPU kernels do not depend on thread scheduling, so the same seed
/// and set give a bit-identical model.
pub fn fit_with(
    set: &TrainingSet,
    params: &TrainParams,
    mut on_epoch: impl FnMut(&EpochReport),
) -> Result<TrainedModel, LearnError> {
    params.check()?;
    if set.is_empty() {
        return Err(LearnError::Dataset("the training set has no rows".into()));
    }
    let (usable, left_out) = usable_rows(set, params)?;
    // One stream, drawn in this order: the split, the initial weights, the batch orders.
    let mut rng = Rng::new(params.seed);
    let split = Split::new(usable.clone(), params.validation_fraction, &mut rng);
    let norm = normalisation(set, &split.train, &usable);
    refuse_constant_inputs(set, &norm, params)?;
    refuse_constant_targets(set, &split.train)?;
    let shape = ShapeLoss::new(
        set.shape_model(),
        params.loss,
        params.tip_weight,
        set.targets(),
        set.output_len(),
        &norm,
    )?;
    let loss = if shape.is_shape() {
        Loss::Shape
    } else {
        Loss::Parameters
    };
    let arch = Architecture {
        inputs: set.input_len(),
        hidden: params.hidden.clone(),
        outputs: set.output_len(),
        activation: params.activation,
    };
    let train = Rows::new(set, &norm, &shape, &split.train)?;
    let validation = if split.validation.is_empty() {
        None
    } else {
        Some(Rows::new(set, &norm, &shape, &split.validation)?)
    };
    let net = Network::new(&arch, params, &mut rng)?;
    let mut stopping = EarlyStopping::new(&net, params)?;
    let mut history = Vec::new();
    on_one_thread(
        |send| {
            let mut epochs = Epochs {
                net: &net,
                train: &train,
                validation: validation.as_ref(),
                shape: &shape,
                norm: &norm,
                params,
                stopping: &mut stopping,
                history: &mut history,
                on_epoch: send,
            };
            match params.optimizer {
                Optimizer::Lbfgs => epochs.lbfgs(),
                Optimizer::Adam => epochs.adam(&mut rng),
            }
        },
        &mut on_epoch,
    )?;
    let run = Run {
        split,
        left_out,
        stopping,
        history,
    };
    assemble(set, params, arch, norm, loss, run)
}

/// Run the training loop `work` on a pool of one thread, joined before this returns, and hand
/// the epoch reports it sends to `on_epoch` here (which need not be `Send`). One thread: the
/// tensors are small (hundreds of rows, tens of columns), where handing candle's kernels to
/// several threads costs more in waking and waiting than it saves.
fn on_one_thread(
    work: impl FnOnce(&mut dyn FnMut(&EpochReport)) -> Result<(), LearnError> + Send,
    on_epoch: &mut impl FnMut(&EpochReport),
) -> Result<(), LearnError> {
    let (reports, received) = std::sync::mpsc::channel::<EpochReport>();
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|_| "softkin-train".into())
        .build_scoped(
            |thread| thread.run(),
            |pool| {
                std::thread::scope(|scope| {
                    let worker = scope.spawn(move || {
                        // The receiver lives until the worker has ended.
                        let mut send = |r: &EpochReport| {
                            let _ = reports.send(*r);
                        };
                        pool.install(|| work(&mut send))
                    });
                    for report in received {
                        on_epoch(&report);
                    }
                    worker
                        .join()
                        .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
                })
            },
        )
        .map_err(|e| LearnError::Dataset(format!("cannot start the training thread: {e}")))?
}

/// The training loop's state, shared by both optimisers: the network, its rows, the loss, and
/// what each epoch records.
struct Epochs<'a, F: FnMut(&EpochReport) + ?Sized> {
    net: &'a Network,
    train: &'a Rows,
    validation: Option<&'a Rows>,
    shape: &'a ShapeLoss,
    norm: &'a Normalisation,
    params: &'a TrainParams,
    stopping: &'a mut EarlyStopping,
    history: &'a mut Vec<EpochReport>,
    on_epoch: &'a mut F,
}

impl<F: FnMut(&EpochReport) + ?Sized> Epochs<'_, F> {
    /// Record `epoch` with its training loss: the monitored loss, the report, early stopping.
    fn finish_epoch(
        &mut self,
        epoch: usize,
        train_loss: f64,
        decay: bool,
    ) -> Result<Verdict, LearnError> {
        let validation_loss = match self.validation {
            Some(v) => Some(exact_loss(self.net, v, self.shape, self.norm)?),
            None => None,
        };
        let monitored = match validation_loss {
            Some(v) => v,
            None => exact_loss(self.net, self.train, self.shape, self.norm)?,
        };
        let lr = self.stopping.learning_rate;
        if let Some(e) = divergence(epoch, train_loss, monitored, lr, self.params) {
            return Err(e);
        }
        let report = EpochReport {
            epoch,
            train_loss,
            validation_loss,
            learning_rate: lr,
            best: self.stopping.improves(monitored),
        };
        self.history.push(report);
        (self.on_epoch)(&report);
        Ok(self
            .stopping
            .record(epoch, monitored, self.net, self.params, decay)?)
    }

    /// Full-batch L-BFGS, one iteration an epoch, until early stopping, the epoch budget, or a
    /// minimum to rounding.
    fn lbfgs(&mut self) -> Result<(), LearnError> {
        let vars = self.net.vars();
        let last_rows = std::cell::RefCell::new(None::<Tensor>);
        let (net, train) = (self.net, self.train);
        let mut objective = || -> candle_core::Result<Tensor> {
            let rows = row_losses(&net.forward(&train.x)?, &train.y, &train.g)?;
            let mean = rows.mean_all()?;
            *last_rows.borrow_mut() = Some(rows);
            Ok(mean)
        };
        let mut opt = Lbfgs::new(&vars, &mut objective)?;
        for epoch in 1..=self.params.epochs {
            let step = opt.iterate(&vars, &mut objective)?;
            let rows = last_rows
                .borrow()
                .as_ref()
                .map(|t| t.to_vec1::<f64>())
                .transpose()?;
            let train_loss = summarise(&rows.unwrap_or_default(), self.shape.is_shape());
            let verdict = self.finish_epoch(epoch, train_loss, false)?;
            if verdict == Verdict::Stop || step == Step::Stalled {
                break;
            }
        }
        Ok(())
    }

    /// Adam (candle's AdamW) on seeded-shuffled mini-batches, the step halved on plateaus.
    fn adam(&mut self, rng: &mut Rng) -> Result<(), LearnError> {
        let mut opt = AdamW::new(
            self.net.vars(),
            ParamsAdamW {
                lr: self.params.learning_rate,
                beta1: self.params.beta1,
                beta2: self.params.beta2,
                eps: 1e-8,
                weight_decay: self.params.weight_decay,
            },
        )?;
        let mut order: Vec<usize> = (0..self.train.rows.len()).collect();
        for epoch in 1..=self.params.epochs {
            rng.shuffle(&mut order);
            let mut losses = Vec::with_capacity(order.len());
            for chunk in order.chunks(self.params.batch_size) {
                let (x, y, g) = self.train.select(chunk)?;
                let rows = row_losses(&self.net.forward(&x)?, &y, &g)?;
                opt.backward_step(&rows.mean_all()?)?;
                losses.extend(rows.to_vec1::<f64>()?);
            }
            let train_loss = summarise(&losses, self.shape.is_shape());
            match self.finish_epoch(epoch, train_loss, true)? {
                Verdict::Stop => break,
                Verdict::Decay(lr) => opt.set_learning_rate(lr),
                Verdict::Continue => {}
            }
        }
        Ok(())
    }
}

/// The inputs without spread over all rows: their range within rounding of their value.
fn constant_inputs(norm: &Normalisation) -> Vec<usize> {
    (0..norm.input_min.len())
        .filter(|&i| {
            let (lo, hi) = (norm.input_min[i], norm.input_max[i]);
            hi - lo <= 1e-12 * lo.abs().max(hi.abs())
        })
        .collect()
}

/// Refuse a set whose every target has the same value in every training row: whatever the
/// inputs, the shape does not change, and there is no map to learn.
fn refuse_constant_targets(set: &TrainingSet, train_rows: &[usize]) -> Result<(), LearnError> {
    let n = set.output_len();
    let (lo, hi) = min_max(set.targets(), n, train_rows);
    let constant = (0..n).all(|k| hi[k] - lo[k] <= 1e-12 * lo[k].abs().max(hi[k].abs()));
    if constant && train_rows.len() > 1 {
        return Err(LearnError::Dataset(format!(
            "every one of the {n} targets ({}) has the same value in all {} training samples: \
             the shape does not change with the inputs, so there is nothing to learn (are the \
             samples copies of one shape?)",
            set.output_names().join(", "),
            train_rows.len()
        )));
    }
    Ok(())
}

/// Refuse actuation inputs without spread unless [`TrainParams::drop_constant_inputs`], naming
/// them. Gravity components without spread (gravity varied along y only, say) are not refused:
/// the user did not choose them; they are dropped like the others.
fn refuse_constant_inputs(
    set: &TrainingSet,
    norm: &Normalisation,
    params: &TrainParams,
) -> Result<(), LearnError> {
    let actuation = set.input_spec().actuation;
    let constant: Vec<usize> = constant_inputs(norm)
        .into_iter()
        .filter(|&i| i < actuation)
        .collect();
    if constant.is_empty() || params.drop_constant_inputs {
        return Ok(());
    }
    let names = &set.input_spec().names;
    let listed: Vec<String> = constant
        .iter()
        .map(|&i| format!("{} = {}", names[i], norm.input_min[i]))
        .collect();
    Err(LearnError::Dataset(format!(
        "{} of the {} inputs {} the same value in every training sample ({}): the network \
         cannot learn {} effect. Vary {} in the data, or train without {} (--drop-constant-inputs, \
         TrainParams::drop_constant_inputs; the model then holds at that value only)",
        constant.len(),
        set.input_len(),
        if constant.len() == 1 { "has" } else { "have" },
        listed.join(", "),
        if constant.len() == 1 { "its" } else { "their" },
        if constant.len() == 1 { "it" } else { "them" },
        if constant.len() == 1 { "it" } else { "them" },
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{InputKind, InputSpec};
    use softkin::Model;

    /// A Hermite training set of 40 rows, one input x ∈ [0, 1] bending the spline toward +x;
    /// the rows `unconverged` are marked as fits that did not converge.
    fn hermite_set(unconverged: &[usize]) -> TrainingSet {
        let n = 40;
        let mut inputs = Vec::new();
        let mut targets = Vec::new();
        for i in 0..n {
            let x = i as f64 / (n - 1) as f64;
            inputs.push(x);
            let t = nalgebra::Vector3::new(0.6 * x, 0.0, 1.0).normalize();
            targets.extend([
                0.03 * x,
                0.0,
                0.1 - 0.01 * x,
                t.x,
                t.y,
                t.z,
                (0.1f64).ln(),
                (0.1 + 0.02 * x).ln(),
            ]);
        }
        TrainingSet::from_parts(
            Some(Model::Hermite),
            Some(Model::Hermite),
            InputSpec {
                kind: InputKind::Raw,
                actuation: 1,
                gravity_input: false,
                gravity: None,
                names: vec!["x".into()],
            },
            crate::encoding::output_names(Model::Hermite)
                .iter()
                .map(|s| s.to_string())
                .collect(),
            (0..n).map(|i| format!("row-{i}")).collect(),
            inputs,
            targets,
            (0..n).map(|i| !unconverged.contains(&i)).collect(),
            serde_json::Value::Null,
            Vec::new(),
        )
    }

    fn params() -> TrainParams {
        TrainParams {
            hidden: vec![8],
            epochs: 60,
            ..TrainParams::default()
        }
    }

    #[test]
    fn unconverged_fits_are_left_out_and_named_unless_kept() {
        let set = hermite_set(&[3, 17]);
        let model = fit(&set, &params()).unwrap();
        let t = &model.metadata().training;
        assert_eq!(
            t.unconverged_ids,
            vec!["row-3".to_string(), "row-17".to_string()]
        );
        assert_eq!(t.train_rows + t.validation_rows, 38);
        assert!(!t
            .train_ids
            .iter()
            .chain(&t.validation_ids)
            .any(|id| id == "row-3" || id == "row-17"));
        assert_eq!(model.metadata().train_params.loss, Loss::Shape);
        let kept = fit(
            &set,
            &TrainParams {
                keep_unconverged: true,
                ..params()
            },
        )
        .unwrap();
        let t = &kept.metadata().training;
        assert!(t.unconverged_ids.is_empty());
        assert_eq!(t.train_rows + t.validation_rows, 40);
    }

    #[test]
    fn a_set_of_only_unconverged_fits_is_refused() {
        let all: Vec<usize> = (0..40).collect();
        let err = fit(&hermite_set(&all), &params()).unwrap_err().to_string();
        assert!(
            err.contains("no fit of the 40 samples converged")
                && err.contains("--keep-unconverged"),
            "{err}"
        );
    }

    /// The shape loss is in metres: on this set (tips 3 cm apart) the trained network's
    /// validation shape error is far below a millimetre, and the history records it.
    #[test]
    fn the_shape_loss_reports_metres() {
        let model = fit(
            &hermite_set(&[]),
            &TrainParams {
                epochs: 300,
                ..params()
            },
        )
        .unwrap();
        let t = &model.metadata().training;
        assert!(
            t.best_loss < 1e-4,
            "best validation shape error {:e} m",
            t.best_loss
        );
        assert!(t.history.iter().all(|e| e.validation_loss.is_some()));
    }

    /// A model file without the regime's fields reads as the regime that made such files (the
    /// parameter loss, Adam, unconverged fits kept); a new parameter set defaults to the shape
    /// loss and L-BFGS.
    #[test]
    fn an_unrecorded_regime_reads_as_the_old_one() {
        let old: TrainParams = serde_json::from_str("{\"epochs\": 10}").unwrap();
        assert_eq!(
            (old.loss, old.optimizer, old.keep_unconverged),
            (Loss::Parameters, Optimizer::Adam, true)
        );
        let new = TrainParams::default();
        assert_eq!(
            (new.loss, new.optimizer, new.keep_unconverged),
            (Loss::Shape, Optimizer::Lbfgs, false)
        );
        let back: TrainParams =
            serde_json::from_value(serde_json::to_value(&new).unwrap()).unwrap();
        assert_eq!(back, new);
    }

    /// Targets that never change (every sample the same shape) are refused by name.
    #[test]
    fn a_set_of_one_shape_is_refused() {
        let mut set = hermite_set(&[]);
        let first = set.target(0).to_vec();
        let n = set.len();
        set = TrainingSet::from_parts(
            set.model(),
            set.shape_model(),
            set.input_spec().clone(),
            set.output_names().to_vec(),
            set.ids().to_vec(),
            set.inputs().to_vec(),
            first.repeat(n),
            set.converged().to_vec(),
            serde_json::Value::Null,
            Vec::new(),
        );
        let err = fit(&set, &params()).unwrap_err().to_string();
        assert!(
            err.contains("every one of the 8 targets (tip_x, tip_y")
                && err.contains("nothing to learn"),
            "{err}"
        );
    }
}
