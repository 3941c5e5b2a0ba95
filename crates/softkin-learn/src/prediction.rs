//! A trained model's prediction at one set of inputs: the `softkin-prediction` record of the
//! configuration, its backbone and tip frame (for a robot model, every segment chained).

use serde::{Deserialize, Serialize};
use softkin::{frame_to_column_major, Configuration, Curve, FitOptions, Params};

use crate::{LearnError, Networks, RobotModel, TrainedModel};

/// The `format` of prediction files.
pub const PREDICTION_FORMAT: &str = "softkin-prediction";

/// One segment of a robot prediction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictedSegment {
    /// The segment's configuration parameters.
    pub params: Params,
    /// Its base frame in the robot's base frame (column-major).
    pub base_frame: [f64; 16],
    /// Its tip frame (column-major).
    pub tip_frame: [f64; 16],
    /// Its backbone points `[m]`.
    pub backbone: Vec<[f64; 3]>,
    /// Its mounting on the segment before (column-major; none for the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mounting: Option<[f64; 16]>,
}

/// The robot a robot model predicts for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictedRobot {
    /// Its segments.
    pub segments: usize,
    /// How its networks are arranged.
    pub networks: Networks,
}

/// A `softkin-prediction` record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// `softkin-prediction`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The model's folder.
    pub model: String,
    /// The model's representation.
    pub representation: softkin::Model,
    /// A robot model's robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot: Option<PredictedRobot>,
    /// The names of the model's inputs.
    pub input_names: Vec<String>,
    /// The inputs predicted at.
    pub inputs: Vec<f64>,
    /// One actuator's configuration parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub params: Option<Params>,
    /// A robot's segments.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<Vec<PredictedSegment>>,
    /// The backbone points `[m]` (a robot's segments one after the other).
    pub backbone: Vec<[f64; 3]>,
    /// The tip (a robot's end) frame (column-major).
    pub tip_frame: [f64; 16],
}

impl Prediction {
    /// The prediction of `model` (named `name`) at `inputs`, its backbone at `points` (≥ 2)
    /// equal steps of the curve parameter; and the configuration.
    pub fn of_model(
        model: &TrainedModel,
        name: &str,
        inputs: &[f64],
        points: usize,
    ) -> Result<(Prediction, Configuration), LearnError> {
        let config = model.predictor().predict(inputs)?;
        let n = points.max(2);
        let backbone = (0..n)
            .map(|i| config.eval(i as f64 / (n - 1) as f64).coords.into())
            .collect();
        let tip = match &config {
            Configuration::Hermite(h) => {
                softkin::rmf(h, &[1.0], FitOptions::default().frame_steps)[0]
            }
            other => other.frame(1.0),
        };
        let prediction = Prediction {
            format: PREDICTION_FORMAT.into(),
            version: 1,
            model: name.to_owned(),
            representation: config.model(),
            robot: None,
            input_names: model.input_spec().names.clone(),
            inputs: inputs.to_vec(),
            params: Some(config.params()),
            segments: None,
            backbone,
            tip_frame: frame_to_column_major(&tip),
        };
        Ok((prediction, config))
    }

    /// The prediction of the robot model `model` (named `name`) at `inputs`: every segment
    /// chained on the model's mountings (base at the identity), `points` (≥ 2) backbone points
    /// per segment at equal fractions of its length.
    pub fn of_robot(
        model: &RobotModel,
        name: &str,
        inputs: &[f64],
        points: usize,
    ) -> Result<Prediction, LearnError> {
        let n = points.max(2);
        let params = model.predict_params(inputs)?;
        let chain = model.chain(inputs)?;
        let meta = model.metadata();
        let mut segments = Vec::with_capacity(meta.segments);
        let mut backbone = Vec::new();
        for (k, p) in params.iter().enumerate() {
            let points: Vec<[f64; 3]> = (0..n)
                .map(|i| {
                    let x = i as f64 / (n - 1) as f64;
                    let t = chain.pose(k, softkin::Station::LengthFraction(x))?;
                    Ok(t.translation.vector.into())
                })
                .collect::<Result<_, softkin::ChainError>>()?;
            backbone.extend(points.iter().copied());
            let tip = chain.pose(k, softkin::Station::Parameter(1.0))?;
            segments.push(PredictedSegment {
                params: *p,
                base_frame: frame_to_column_major(&chain.base_frame(k)?),
                tip_frame: frame_to_column_major(&tip),
                backbone: points,
                mounting: (k > 0).then(|| frame_to_column_major(&model.mountings()[k - 1])),
            });
        }
        Ok(Prediction {
            format: PREDICTION_FORMAT.into(),
            version: 1,
            model: name.to_owned(),
            representation: meta.representation,
            robot: Some(PredictedRobot {
                segments: meta.segments,
                networks: meta.networks,
            }),
            input_names: meta.inputs.names.clone(),
            inputs: inputs.to_vec(),
            params: None,
            segments: Some(segments),
            backbone,
            tip_frame: frame_to_column_major(&chain.end_pose()),
        })
    }

    /// The prediction as pretty JSON with sorted keys, ending in a newline.
    pub fn to_json_string(&self) -> String {
        let value = serde_json::to_value(self).expect("a prediction serialises to JSON");
        serde_json::to_string_pretty(&value).expect("JSON values print") + "\n"
    }
}
