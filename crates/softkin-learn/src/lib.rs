//! # softkin-learn
//!
//! The learning stage of softkin (paper Section VI): a small multi-layer perceptron learns the
//! actuator-specific map from chamber pressures (and gravity, when it varies) to the parameters
//! of a kinematic representation — conventional PCC, extended PCC or the cubic Hermite spline —
//! so that a controller gets the shape in about 1 µs (see BENCHMARKS.md) instead of running a simulation.
//!
//! 1. [`TrainingSet::from_dataset`] fits every sample of a [`softkin::Dataset`]
//!    ([`softkin::fit_sample`]) and encodes the fitted parameters as network targets
//!    ([`encoding`]: the curvature vector `(κ cos φ, κ sin φ)` instead of the angle φ, the
//!    Hermite tangent as a vector normalised on decoding, log tangent scales);
//! 2. [`fit`] trains the network on candle (CPU, f32) with standardised inputs and targets,
//!    Adam, mini-batches, a validation split with early stopping and an explicit seed
//!    ([`TrainParams`], checked once by [`TrainParams::check`]); the same seed and data give a
//!    bit-identical model;
//! 3. [`TrainedModel::save`] / [`TrainedModel::load`] write and read a model folder
//!    (`model.safetensors` + `model.json`);
//! 4. [`Predictor`] is the plain forward function in f64 (SIMD, about 1 µs) that allocates
//!    nothing per call: pressures `[Pa]` → [`softkin::Configuration`];
//! 5. [`evaluate_model`] judges a model by the shape error of its predictions against a test
//!    dataset's true backbones;
//! 6. [`InverseKinematics`] inverts a model: the pressures (inside the training range) that put
//!    the predicted tip at a target position, optionally with a tip tangent, by a bounded
//!    Levenberg–Marquardt method on the exact derivatives of the network
//!    ([`Predictor::predict_raw_with_jacobian`]) and of the representation's tip pose
//!    ([`tip_pose`]); one target cold, or a trajectory warm-started.
//!
//! Units are SI throughout (Pa, m/s², m, 1/m, rad). The library prints nothing; file I/O is
//! confined to saving and loading models (module `io`).
//!
//! ```
//! use softkin_learn::{fit, TrainParams, TrainingSet};
//! // y = x², learned on 64 points.
//! let x: Vec<Vec<f64>> = (0..64).map(|i| vec![i as f64 / 32.0 - 1.0]).collect();
//! let y: Vec<Vec<f64>> = x.iter().map(|x| vec![x[0] * x[0]]).collect();
//! let set = TrainingSet::new(&x, &y)?;
//! let params = TrainParams { hidden: vec![16], epochs: 500, batch_size: 8, seed: 1, ..Default::default() };
//! let model = fit(&set, &params)?;
//! let y = model.predict_raw(&[0.5])?[0];
//! assert!((y - 0.25).abs() < 0.05, "{y}");
//! # Ok::<(), softkin_learn::LearnError>(())
//! ```

#![warn(missing_docs)]

pub use softkin;

mod data;
mod dual;
pub mod encoding;
mod error;
mod evaluate;
mod ik;
mod ik_csv;
mod ik_forward;
mod ik_report;
mod io;
mod lbfgs;
mod model;
mod network;
mod prediction;
mod predictor;
mod robot;
pub mod shape_loss;
mod tip;
mod tip_frame;
mod train;

pub use data::{input_spec, InputKind, InputSpec, TrainingSet};
pub use error::LearnError;
pub use evaluate::{
    evaluate_model, shape_spread, EvaluationSummary, ModelEvaluation, SampleEvaluation,
};
pub use ik::{
    IkOptions, IkSolution, IkTarget, InverseKinematics, DEFAULT_NORMAL_WEIGHT,
    DEFAULT_TANGENT_WEIGHT, NORMAL_SLACK_DEG,
};
pub use ik_csv::{csv_text, csv_text_with, targets_from_csv, targets_from_csv_weighted};
pub use ik_report::{
    segment_shares, solve_targets, IkOutcome, IkReport, IkRequest, IkResult, IkSettings, IkSummary,
    IkVerified, IkVerifyRecord, RodCheck, VerifiedTip, IK_FORMAT,
};
pub use io::{METADATA_FILE, WEIGHTS_FILE};
pub use model::{ModelMetadata, TrainedModel, MODEL_FORMAT, MODEL_VERSION};
pub use network::{Activation, Architecture, LayerWeights, Normalisation};
pub use prediction::{PredictedRobot, PredictedSegment, Prediction, PREDICTION_FORMAT};
pub use predictor::Predictor;
pub use robot::{
    evaluate_robot_model, MountingSpread, Networks, RobotEvaluation, RobotModel,
    RobotModelMetadata, RobotSampleEvaluation, RobotTrainingSet, ROBOT_FILE, ROBOT_MODEL_FORMAT,
    ROBOT_MODEL_VERSION,
};
pub use shape_loss::Loss;
pub use tip::{tip_pose, TipPose};
pub use tip_frame::{tip_frame, TipFrame};
pub use train::{fit, fit_with, EpochReport, Optimizer, TrainParams, TrainingSummary};
