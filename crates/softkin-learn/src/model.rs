//! A trained model: weights and metadata.

use crate::network::{Architecture, LayerWeights, Normalisation};
use crate::train::{TrainParams, TrainingSummary};
use crate::{InputSpec, LearnError, Predictor};
use softkin::{Configuration, Model, Params, RejectedSample};

/// The `format` tag of a model's `model.json`.
pub const MODEL_FORMAT: &str = "softkin-model";
/// The model format version this crate reads and writes.
pub const MODEL_VERSION: u32 = 4;

/// Everything about a trained model except its weights: stored as `model.json`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelMetadata {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Format version, [`MODEL_VERSION`].
    pub version: u32,
    /// The kinematic representation the outputs encode (`"pcc"`, `"epcc"`, `"hermite"`), `null`
    /// for a plain regression.
    pub representation: Option<Model>,
    /// The inputs: kind, names, whether gravity is one, the training gravity.
    pub inputs: InputSpec,
    /// Names of the encoded outputs ([`crate::encoding::output_names`]).
    pub output_names: Vec<String>,
    /// Layer sizes and activation.
    pub architecture: Architecture,
    /// Input and output standardisation.
    pub normalisation: Normalisation,
    /// The hyper-parameters trained with, seed included.
    pub train_params: TrainParams,
    /// Rows, epochs, best epoch and the loss history.
    pub training: TrainingSummary,
    /// Samples of the dataset that could not be fitted, with the reason.
    pub rejected: Vec<RejectedSample>,
    /// The training dataset's `source` provenance.
    pub source: serde_json::Value,
    /// The FNV-1a 64 checksum of `model.safetensors` as written (`fnv1a64:…`), verified on
    /// load: weights changed on disk, or weights and metadata from different trainings, are
    /// refused. Only in the file: `None` in memory (a loaded model drops it once checked) and in
    /// version 1 models (not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_checksum: Option<String>,
    /// The FNV-1a 64 checksum of the rest of `model.json` (its JSON value with this key left
    /// out, written compactly), verified on load: an edit of the metadata (a normalisation, the
    /// activation, an input range, a deleted `weights_checksum`) is refused. Only in the file,
    /// as `weights_checksum`; required from version 4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metadata_checksum: Option<String>,
    /// The inputs trained without (no spread in the training set,
    /// [`crate::TrainParams::drop_constant_inputs`]): the network ignores them, and the model
    /// holds at their training value (`normalisation.input_min`) only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dropped_inputs: Vec<String>,
}

/// A trained network with its metadata. Saved by [`TrainedModel::save`] as `model.safetensors`
/// (weights) and `model.json` ([`ModelMetadata`]); turned into a fast forward function by
/// [`TrainedModel::predictor`].
#[derive(Clone, Debug, PartialEq)]
pub struct TrainedModel {
    metadata: ModelMetadata,
    layers: Vec<LayerWeights>,
}

impl TrainedModel {
    /// A model from its metadata and weights; errors when they do not match (layer count or
    /// shapes against the architecture, normalisation or names against the sizes, non-finite
    /// weights).
    pub fn from_parts(
        metadata: ModelMetadata,
        layers: Vec<LayerWeights>,
    ) -> Result<TrainedModel, LearnError> {
        let bad = |m: String| Err(LearnError::ModelFile(m));
        let arch = &metadata.architecture;
        let shapes = arch.layer_shapes();
        if shapes.len() != layers.len() {
            return bad(format!(
                "the weights have {} layers but the architecture {} → {:?} → {} has {}",
                layers.len(),
                arch.inputs,
                arch.hidden,
                arch.outputs,
                shapes.len()
            ));
        }
        for (i, ((fan_in, fan_out), l)) in shapes.iter().zip(&layers).enumerate() {
            if (l.inputs, l.outputs) != (*fan_in, *fan_out)
                || l.weight.len() != fan_in * fan_out
                || l.bias.len() != *fan_out
            {
                return bad(format!(
                    "layer {i} has weights {}×{} and bias {} but the architecture needs {fan_out}×{fan_in} and {fan_out}",
                    l.outputs, l.inputs, l.bias.len()
                ));
            }
            if !l.weight.iter().chain(&l.bias).all(|w| w.is_finite()) {
                return bad(format!("layer {i} has a weight that is not finite"));
            }
        }
        if metadata.inputs.len() != arch.inputs || metadata.inputs.names.len() != arch.inputs {
            return bad(format!(
                "the inputs ({} named: {}) do not match the architecture's {} inputs",
                metadata.inputs.names.len(),
                metadata.inputs.names.join(", "),
                arch.inputs
            ));
        }
        if metadata.output_names.len() != arch.outputs {
            return bad(format!(
                "{} output names for the architecture's {} outputs",
                metadata.output_names.len(),
                arch.outputs
            ));
        }
        if let Some(m) = metadata.representation {
            let n = crate::encoding::encoded_len(m);
            if n != arch.outputs {
                return bad(format!(
                    "a {m} model has {n} outputs, but the architecture has {}",
                    arch.outputs
                ));
            }
        }
        metadata.normalisation.check(arch)?;
        Ok(TrainedModel { metadata, layers })
    }

    /// The metadata.
    pub fn metadata(&self) -> &ModelMetadata {
        &self.metadata
    }

    /// The weights, input layer first (f32).
    pub fn layers(&self) -> &[LayerWeights] {
        &self.layers
    }

    /// The representation the model predicts; `None` for a plain regression.
    pub fn representation(&self) -> Option<Model> {
        self.metadata.representation
    }

    /// Ok when the model predicts `model`, else an error naming both representations (e.g. for
    /// a model folder given to a command that expects another representation).
    pub fn require_representation(&self, model: Model) -> Result<(), LearnError> {
        match self.metadata.representation {
            Some(m) if m == model => Ok(()),
            other => Err(LearnError::WrongRepresentation {
                wanted: model,
                found: other.map_or("plain regression (none)".into(), |m| m.to_string()),
            }),
        }
    }

    /// The inputs the model takes.
    pub fn input_spec(&self) -> &InputSpec {
        &self.metadata.inputs
    }

    /// The training history, one report per epoch.
    pub fn history(&self) -> &[crate::EpochReport] {
        &self.metadata.training.history
    }

    /// The forward function in f64 with preallocated buffers (see [`Predictor`]).
    pub fn predictor(&self) -> Predictor {
        Predictor::new(self)
    }

    /// The configuration predicted for `inputs` (length [`InputSpec::len`]). A convenience that
    /// builds a [`Predictor`] each call; control loops should keep one.
    pub fn predict(&self, inputs: &[f64]) -> Result<Configuration, LearnError> {
        self.predictor().predict(inputs)
    }

    /// The decoded configuration parameters predicted for `inputs`.
    pub fn predict_params(&self, inputs: &[f64]) -> Result<Params, LearnError> {
        self.predictor().predict_params(inputs)
    }

    /// The raw network outputs for `inputs`, de-standardised (encoded targets, or the
    /// regression's outputs).
    pub fn predict_raw(&self, inputs: &[f64]) -> Result<Vec<f64>, LearnError> {
        Ok(self.predictor().predict_raw(inputs)?.to_vec())
    }
}
