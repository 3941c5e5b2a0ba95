//! Judging a trained model by what matters to a user: the shape error of the predicted
//! configuration against each test sample's true backbone.

use crate::{LearnError, TrainedModel};
use softkin::{
    evaluate, fit_sample, Dataset, FitOptions, Model, Params, RejectedSample, Summary, TipErrors,
};

/// How well the configuration predicted for one sample matches its true shape.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SampleEvaluation {
    /// The sample's id.
    pub id: String,
    /// The predicted configuration parameters.
    pub params: Params,
    /// Mean distance of the sample's backbone points to the predicted curve `[m]`.
    pub mean_deviation: f64,
    /// Largest distance of a backbone point to the predicted curve `[m]`.
    pub max_deviation: f64,
    /// Distance between the predicted tip and the backbone's tip `[m]`.
    pub tip_position_error: f64,
    /// Angles between the predicted tip frame's t, n, b and the sample's reference frame
    /// `[deg]` (n, b `null` where the data defines no reference normal).
    pub tip_error_deg: TipErrors,
    /// The fit floor: the mean deviation of the model's representation fitted to this sample
    /// itself `[m]`, what a perfect network could reach; `None` where the fit failed.
    #[serde(default)]
    pub fit_mean_deviation: Option<f64>,
}

/// Mean, median, p95 and max of each error over the evaluated samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvaluationSummary {
    /// Of [`SampleEvaluation::mean_deviation`] `[m]`.
    pub mean_deviation: Summary,
    /// Of [`SampleEvaluation::max_deviation`] `[m]`.
    pub max_deviation: Summary,
    /// Of [`SampleEvaluation::tip_position_error`] `[m]`.
    pub tip_position_error: Summary,
    /// Of the tip tangent error `[deg]`.
    pub tip_tangent_deg: Summary,
    /// Of the tip normal error `[deg]`; `None` when no sample defines a reference normal.
    pub tip_normal_deg: Option<Summary>,
    /// Of the tip binormal error `[deg]`; `None` when no sample defines a reference binormal.
    pub tip_binormal_deg: Option<Summary>,
    /// Of [`SampleEvaluation::fit_mean_deviation`] `[m]`: the fit floor of the same samples;
    /// `None` when no sample could be fitted.
    #[serde(default)]
    pub fit_mean_deviation: Option<Summary>,
}

impl EvaluationSummary {
    /// The learned model's mean deviation over its fit floor (both means over the samples):
    /// 1 is as good as the representation allows. `None` without a floor.
    pub fn floor_ratio(&self) -> Option<f64> {
        self.fit_mean_deviation
            .as_ref()
            .filter(|f| f.mean > 0.0)
            .map(|f| self.mean_deviation.mean / f.mean)
    }
}

/// The evaluation of a model on a test dataset (serialisable for JSON output).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelEvaluation {
    /// The model's representation.
    pub model: Model,
    /// One entry per evaluated sample, in dataset order.
    pub samples: Vec<SampleEvaluation>,
    /// Summaries over [`ModelEvaluation::samples`].
    pub summary: EvaluationSummary,
    /// Samples that could not be evaluated (no backbone or reference frame, or a prediction
    /// that failed), with the reason.
    pub rejected: Vec<RejectedSample>,
}

/// Evaluate `model` on `dataset`: for every sample, predict the configuration from its
/// pressures (or inputs) and gravity, condense the sample to its backbone and reference frame
/// ([`softkin::Sample::condense`]), and measure with [`softkin::evaluate`] the distance of each
/// backbone point to the predicted curve (to `options.relative_accuracy` of the backbone's
/// length), the tip position error and the tip angle errors (the spline's tip frame by double
/// reflection with `options.frame_steps`). Each sample is also fitted with the model's
/// representation ([`softkin::fit_sample`]): its mean deviation is the fit floor the prediction
/// is compared with.
///
/// Errors when the model is a plain regression, a sample lacks the model's inputs (naming it),
/// or no sample can be evaluated; samples without a usable backbone are listed as rejected.
pub fn evaluate_model(
    model: &TrainedModel,
    dataset: &Dataset,
    options: &FitOptions,
) -> Result<ModelEvaluation, LearnError> {
    let representation = model.representation().ok_or(LearnError::NoRepresentation)?;
    let spec = model.input_spec();
    let mut predictor = model.predictor();
    let mut samples = Vec::new();
    let mut rejected = Vec::new();
    for (index, sample) in dataset.samples.iter().enumerate() {
        let reject = |reason: String| RejectedSample {
            index,
            id: Some(sample.id.clone()),
            reason,
        };
        let inputs = spec.sample_inputs(sample)?;
        let config = match predictor.predict(&inputs) {
            Ok(c) => c,
            Err(e) => {
                rejected.push(reject(format!("prediction failed: {e}")));
                continue;
            }
        };
        let (backbone, reference) = match sample.condense() {
            Ok(b) => b,
            Err(e) => {
                rejected.push(reject(e.to_string()));
                continue;
            }
        };
        let length = backbone.length();
        let tip = config.frames(&[1.0], options.frame_steps)[0];
        let e = evaluate(
            &config,
            &tip,
            &backbone,
            &reference,
            options.relative_accuracy * length,
        );
        let floor = fit_sample(sample, representation, options)
            .ok()
            .map(|f| f.mean_deviation);
        samples.push(SampleEvaluation {
            id: sample.id.clone(),
            params: config.params(),
            mean_deviation: e.mean_deviation,
            max_deviation: e.max_deviation,
            tip_position_error: e.tip_position_error,
            tip_error_deg: e.tip_error_deg,
            fit_mean_deviation: floor,
        });
    }
    let Some(summary) = summarise(&samples) else {
        let first = rejected
            .first()
            .map(|r| format!(" (first: {r})"))
            .unwrap_or_default();
        return Err(LearnError::Dataset(format!(
            "no sample of the dataset could be evaluated{first}"
        )));
    };
    Ok(ModelEvaluation {
        model: representation,
        samples,
        summary,
        rejected,
    })
}

/// The summary of the evaluated `samples`; `None` when there are none.
fn summarise(samples: &[SampleEvaluation]) -> Option<EvaluationSummary> {
    let of = |f: &dyn Fn(&SampleEvaluation) -> f64| Summary::of(samples.iter().map(f));
    let of_opt =
        |f: &dyn Fn(&SampleEvaluation) -> Option<f64>| Summary::of(samples.iter().filter_map(f));
    let (
        Some(mean_deviation),
        Some(max_deviation),
        Some(tip_position_error),
        Some(tip_tangent_deg),
    ) = (
        of(&|s| s.mean_deviation),
        of(&|s| s.max_deviation),
        of(&|s| s.tip_position_error),
        of(&|s| s.tip_error_deg.tangent),
    )
    else {
        return None;
    };
    Some(EvaluationSummary {
        mean_deviation,
        max_deviation,
        tip_position_error,
        tip_tangent_deg,
        tip_normal_deg: of_opt(&|s| s.tip_error_deg.normal),
        tip_binormal_deg: of_opt(&|s| s.tip_error_deg.binormal),
        fit_mean_deviation: of_opt(&|s| s.fit_mean_deviation),
    })
}

/// The spread of a dataset's shapes: the mean over samples of the mean distance of each
/// backbone point from the mean backbone (point by point) `[m]`. The scale that a shape error
/// should be compared with: predicting the mean shape for every sample errs by about this much.
/// `None` when there are no samples, one cannot be condensed, or the backbones differ in point
/// count.
pub fn shape_spread(dataset: &Dataset) -> Option<f64> {
    let backbones: Vec<Vec<softkin::Point3>> = dataset
        .samples
        .iter()
        .map(|s| s.condense().ok().map(|(b, _)| b.points))
        .collect::<Option<_>>()?;
    let n = backbones.first()?.len();
    if n == 0 || backbones.iter().any(|b| b.len() != n) {
        return None;
    }
    let count = backbones.len() as f64;
    let mean: Vec<softkin::Vector3> = (0..n)
        .map(|i| {
            backbones
                .iter()
                .map(|b| b[i].coords)
                .sum::<softkin::Vector3>()
                / count
        })
        .collect();
    Some(
        backbones
            .iter()
            .map(|b| {
                b.iter()
                    .zip(&mean)
                    .map(|(p, m)| (p.coords - m).norm())
                    .sum::<f64>()
                    / n as f64
            })
            .sum::<f64>()
            / count,
    )
}
