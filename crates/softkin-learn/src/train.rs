//! Training: hyper-parameters, the training loop on candle (CPU, f32), early stopping.

use crate::network::{mean_std, min_max, Activation, Architecture, LayerWeights, Normalisation};
use crate::{LearnError, ModelMetadata, TrainedModel, TrainingSet, MODEL_FORMAT, MODEL_VERSION};
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use softkin_sim::Rng;

/// Hyper-parameters of [`fit`], checked once by [`TrainParams::check`].
///
/// The defaults suit the pressure → configuration maps of softkin's datasets (a few hundred to a
/// few thousand samples, 3–6 inputs, 3–8 outputs).
/// In model files a missing field takes its default.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TrainParams {
    /// Width of each hidden layer, input side first; 0 to 16 layers of 1 to 4096 units.
    /// Default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Activation of the hidden layers. Default tanh.
    pub activation: Activation,
    /// Most epochs (passes over the training rows), ≥ 1. Default 2000; early stopping usually
    /// ends training before.
    pub epochs: usize,
    /// Rows per mini-batch, ≥ 1 (the last batch of an epoch may be smaller). Default 32.
    pub batch_size: usize,
    /// Adam step size, in (0, 1]. Default 3e-3.
    pub learning_rate: f64,
    /// The learning rate is multiplied by this factor, in (0, 1], whenever the monitored loss
    /// has not improved for `patience / 4` epochs (reduce-on-plateau; 1 disables it).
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
    /// Mean squared error on the standardised targets over the epoch's mini-batches
    /// (dimensionless; 1 is the error of predicting the mean).
    pub train_loss: f64,
    /// Mean squared error on the standardised targets of the validation rows after the epoch;
    /// `None` without a validation split.
    pub validation_loss: Option<f64>,
    /// The learning rate of the epoch.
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
    /// Ids of the training rows' samples (empty in models written before they were recorded):
    /// with `validation_ids`, what an evaluation checks its test samples against.
    #[serde(default)]
    pub train_ids: Vec<String>,
    /// Epochs run.
    pub epochs_run: usize,
    /// The epoch whose weights were kept (the best monitored loss).
    pub best_epoch: usize,
    /// The best monitored loss (validation loss if there is a validation split).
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

fn mse(pred: &Tensor, y: &Tensor) -> candle_core::Result<Tensor> {
    (pred - y)?.sqr()?.mean_all()
}

/// Standardised rows `which` of a row-major table, as an f32 tensor.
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
            v.push(((x - mean[j]) / std[j]) as f32);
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
    /// Shuffle the `n` (≥ 1) rows with `rng` and hold out `validation_fraction` of them, at
    /// most `n − 1`.
    fn new(n: usize, validation_fraction: f64, rng: &mut Rng) -> Split {
        let mut order: Vec<usize> = (0..n).collect();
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
/// over all rows, validation included (every input the network was shown).
fn normalisation(set: &TrainingSet, train_rows: &[usize]) -> Normalisation {
    let (n_in, n_out) = (set.input_len(), set.output_len());
    let (input_mean, input_std) = mean_std(set.inputs(), n_in, train_rows);
    let (output_mean, output_std) = mean_std(set.targets(), n_out, train_rows);
    let all_rows: Vec<usize> = (0..set.len()).collect();
    let (input_min, input_max) = min_max(set.inputs(), n_in, &all_rows);
    Normalisation {
        input_mean,
        input_std,
        output_mean,
        output_std,
        input_min,
        input_max,
    }
}

/// The standardised training set on candle: every row, and the validation rows.
struct Tables {
    /// Standardised inputs of all rows, indexed by row.
    x_all: Tensor,
    /// Standardised targets of all rows, indexed by row.
    y_all: Tensor,
    /// Standardised inputs and targets of the validation rows; `None` without a split.
    validation: Option<(Tensor, Tensor)>,
}

impl Tables {
    /// Standardise every row of `set` with `norm` and gather the `validation` rows.
    fn new(
        set: &TrainingSet,
        norm: &Normalisation,
        validation: &[usize],
    ) -> candle_core::Result<Tables> {
        let all: Vec<usize> = (0..set.len()).collect();
        let x_all = table(
            set.inputs(),
            set.input_len(),
            &all,
            &norm.input_mean,
            &norm.input_std,
        )?;
        let y_all = table(
            set.targets(),
            set.output_len(),
            &all,
            &norm.output_mean,
            &norm.output_std,
        )?;
        let validation = if validation.is_empty() {
            None
        } else {
            let idx = to_index(validation)?;
            Some((x_all.index_select(&idx, 0)?, y_all.index_select(&idx, 0)?))
        };
        Ok(Tables {
            x_all,
            y_all,
            validation,
        })
    }
}

/// A copy of each layer's weight and bias, as training left them.
type Snapshot = Vec<(Tensor, Tensor)>;

/// The network in training: its layers as candle variables and the Adam(W) optimiser.
struct Network {
    /// `(weight [outputs, inputs], bias [outputs])` of each layer, input side first.
    layers: Vec<(Var, Var)>,
    /// Activation of the hidden layers.
    activation: Activation,
    /// The optimiser over all layers' variables.
    opt: AdamW,
}

impl Network {
    /// Initialise the layers of `arch` from `rng` (Glorot/He uniform) and the optimiser from
    /// `params`.
    fn new(arch: &Architecture, params: &TrainParams, rng: &mut Rng) -> candle_core::Result<Self> {
        let mut layers = Vec::new();
        for (fan_in, fan_out) in arch.layer_shapes() {
            let l = init_layer(rng, fan_in, fan_out, params.activation);
            let w = Var::from_tensor(&Tensor::from_vec(
                l.weight,
                (fan_out, fan_in),
                &Device::Cpu,
            )?)?;
            let b = Var::from_tensor(&Tensor::from_vec(l.bias, fan_out, &Device::Cpu)?)?;
            layers.push((w, b));
        }
        let vars: Vec<Var> = layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect();
        let opt = AdamW::new(
            vars,
            ParamsAdamW {
                lr: params.learning_rate,
                beta1: params.beta1,
                beta2: params.beta2,
                eps: 1e-8,
                weight_decay: params.weight_decay,
            },
        )?;
        Ok(Network {
            layers,
            activation: params.activation,
            opt,
        })
    }

    /// One Adam step per mini-batch of `rows` (in their order); the mean training loss over
    /// the epoch, each batch weighted by its rows.
    fn epoch(
        &mut self,
        tables: &Tables,
        rows: &[usize],
        batch_size: usize,
    ) -> candle_core::Result<f64> {
        let mut sum = 0.0;
        for chunk in rows.chunks(batch_size) {
            let idx = to_index(chunk)?;
            let xb = tables.x_all.index_select(&idx, 0)?;
            let yb = tables.y_all.index_select(&idx, 0)?;
            let loss = mse(&forward(&self.layers, self.activation, &xb)?, &yb)?;
            self.opt.backward_step(&loss)?;
            sum += loss.to_scalar::<f32>()? as f64 * chunk.len() as f64;
        }
        Ok(sum / rows.len() as f64)
    }

    /// The loss on the validation rows; `None` without a split.
    fn validation_loss(&self, tables: &Tables) -> candle_core::Result<Option<f64>> {
        let Some((x, y)) = &tables.validation else {
            return Ok(None);
        };
        let loss = mse(&forward(&self.layers, self.activation, x)?, y)?;
        Ok(Some(loss.to_dtype(DType::F64)?.to_scalar::<f64>()?))
    }

    /// A copy of the current weights.
    fn snapshot(&self) -> candle_core::Result<Snapshot> {
        self.layers
            .iter()
            .map(|(w, b)| Ok((w.as_tensor().copy()?, b.as_tensor().copy()?)))
            .collect()
    }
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
    /// The current learning rate.
    learning_rate: f64,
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
    /// epoch on the plateau and decay the learning rate of `net` every `decay_every` plateau
    /// epochs. Whether to stop (`patience` epochs without a new best).
    fn record(
        &mut self,
        epoch: usize,
        monitored: f64,
        net: &mut Network,
        params: &TrainParams,
    ) -> candle_core::Result<bool> {
        if self.improves(monitored) {
            self.best_loss = monitored;
            self.best_epoch = epoch;
            self.best = net.snapshot()?;
            self.since_best = 0;
            self.since_decay = 0;
            return Ok(false);
        }
        self.since_best += 1;
        self.since_decay += 1;
        if self.since_best >= params.patience {
            return Ok(true);
        }
        if params.lr_decay < 1.0 && self.since_decay >= self.decay_every {
            self.learning_rate *= params.lr_decay;
            net.opt.set_learning_rate(self.learning_rate);
            self.since_decay = 0;
        }
        Ok(false)
    }
}

/// The kept weights as plain layers.
fn layer_weights(best: &Snapshot) -> candle_core::Result<Vec<LayerWeights>> {
    best.iter()
        .map(|(w, b)| {
            let (outputs, inputs) = w.dims2()?;
            Ok(LayerWeights {
                inputs,
                outputs,
                weight: w.flatten_all()?.to_vec1::<f32>()?,
                bias: b.to_vec1::<f32>()?,
            })
        })
        .collect()
}

/// The trained model: the best weights with the metadata of `set`, `params` and the run.
fn assemble(
    set: &TrainingSet,
    params: &TrainParams,
    arch: Architecture,
    norm: Normalisation,
    split: &Split,
    stopping: EarlyStopping,
    history: Vec<EpochReport>,
) -> Result<TrainedModel, LearnError> {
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
    let metadata = ModelMetadata {
        format: MODEL_FORMAT.to_string(),
        version: MODEL_VERSION,
        representation: set.model(),
        inputs: set.input_spec().clone(),
        output_names: set.output_names().to_vec(),
        architecture: arch,
        normalisation: norm,
        train_params: params.clone(),
        training: TrainingSummary {
            train_rows: split.train.len(),
            validation_rows: split.validation.len(),
            validation_ids: split
                .validation
                .iter()
                .map(|&r| set.ids()[r].clone())
                .collect(),
            train_ids: split.train.iter().map(|&r| set.ids()[r].clone()).collect(),
            epochs_run,
            best_epoch: stopping.best_epoch,
            best_loss: stopping.best_loss,
            stopped_early: epochs_run < params.epochs,
            history,
        },
        rejected: set.rejected().to_vec(),
        source: set.source().clone(),
        weights_checksum: None,
        dropped_inputs: dropped
            .iter()
            .map(|&i| set.input_spec().names[i].clone())
            .collect(),
    };
    TrainedModel::from_parts(metadata, weights)
}

/// Train a multi-layer perceptron on `set`: check `params`; split off the validation rows
/// (seeded shuffle); standardise inputs and targets from the training rows; initialise the
/// weights from the seed (Glorot/He uniform, by softkin's own PRNG, not candle's); run Adam
/// (candle's AdamW, decoupled weight decay) on mean squared error of the standardised targets in
/// seeded-shuffled mini-batches, halving the step on plateaus; stop early after `patience`
/// epochs without improvement and keep the best weights. `on_epoch` is called after every
/// epoch (e.g. for a progress bar); the library prints nothing.
///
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
    // One stream, drawn in this order: the split, the initial weights, the batch orders.
    let mut rng = Rng::new(params.seed);
    let mut split = Split::new(set.len(), params.validation_fraction, &mut rng);
    let norm = normalisation(set, &split.train);
    refuse_constant_inputs(set, &norm, params)?;
    let arch = Architecture {
        inputs: set.input_len(),
        hidden: params.hidden.clone(),
        outputs: set.output_len(),
        activation: params.activation,
    };
    let tables = Tables::new(set, &norm, &split.validation)?;
    let mut net = Network::new(&arch, params, &mut rng)?;
    let mut stopping = EarlyStopping::new(&net, params)?;
    let mut history = Vec::new();
    for epoch in 1..=params.epochs {
        rng.shuffle(&mut split.train);
        let train_loss = net.epoch(&tables, &split.train, params.batch_size)?;
        let validation_loss = net.validation_loss(&tables)?;
        let monitored = validation_loss.unwrap_or(train_loss);
        let lr = stopping.learning_rate;
        if let Some(e) = divergence(epoch, train_loss, monitored, lr, params) {
            return Err(e);
        }
        let report = EpochReport {
            epoch,
            train_loss,
            validation_loss,
            learning_rate: lr,
            best: stopping.improves(monitored),
        };
        history.push(report);
        on_epoch(&report);
        if stopping.record(epoch, monitored, &mut net, params)? {
            break;
        }
    }
    assemble(set, params, arch, norm, &split, stopping, history)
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
