//! The error type of the learning stage.

use softkin::Model;

/// Why a learning-stage operation failed. Every message says what was wrong and what would be
/// valid.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A hyper-parameter is out of range ([`crate::TrainParams::check`]).
    #[error("invalid training parameter: {0}")]
    InvalidParams(String),
    /// The dataset cannot be turned into a training set (no inputs, inconsistent input
    /// lengths, no usable sample…).
    #[error("{0}")]
    Dataset(String),
    /// An input vector has the wrong length.
    #[error("the model takes {expected} inputs ({names}), got {got}")]
    InputLength {
        /// Inputs the model takes.
        expected: usize,
        /// The inputs' names, comma-separated.
        names: String,
        /// Inputs given.
        got: usize,
    },
    /// An input value is NaN or infinite.
    #[error("input {index} ({name}) is not a finite number: {value}")]
    NonFiniteInput {
        /// 0-based position of the input.
        index: usize,
        /// Its name.
        name: String,
        /// The value given.
        value: f64,
    },
    /// An inverse-kinematics target or option that cannot be solved for (not finite, a tangent
    /// without direction, bounds outside the training range…).
    #[error("{0}")]
    InvalidTarget(String),
    /// A caller's buffer has the wrong length.
    #[error("the {what} buffer holds {got} numbers; {expected} are needed")]
    BufferLength {
        /// Which buffer.
        what: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// The model was trained for another representation than the one asked for.
    #[error("the model was trained for the {found} representation, not {wanted}")]
    WrongRepresentation {
        /// The representation asked for.
        wanted: Model,
        /// The model's representation.
        found: String,
    },
    /// The model is a plain regression (trained with [`crate::TrainingSet::new`]) and has no
    /// configuration to decode its outputs to.
    #[error("the model is a plain regression without a kinematic representation: use predict_raw")]
    NoRepresentation,
    /// Network outputs that do not decode to a valid configuration.
    #[error("the network's outputs do not decode to a valid {model} configuration: {reason}")]
    Decode {
        /// The representation.
        model: Model,
        /// What is wrong.
        reason: String,
    },
    /// The loss became NaN or infinite.
    #[error("training diverged at epoch {epoch} (loss {loss}, learning rate {learning_rate} after decay); lower learning_rate (now {initial_learning_rate})")]
    Diverged {
        /// The epoch (from 1).
        epoch: usize,
        /// The loss reached.
        loss: f64,
        /// The learning rate of that epoch (after any decay).
        learning_rate: f64,
        /// The `learning_rate` training started from (the parameter to lower).
        initial_learning_rate: f64,
    },
    /// Training failed inside candle (should not happen on the CPU with checked inputs).
    #[error("training failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// A predicted robot does not chain (a pose off its segments).
    #[error("{0}")]
    Chain(#[from] softkin::ChainError),
    /// A model folder or file is missing, unreadable, corrupt or inconsistent.
    #[error("{0}")]
    ModelFile(String),
}
