//! Evaluating a configuration against a backbone: deviations and tip angle errors (paper Sec. IV).

use crate::{Backbone, Curve, Frame, ReferenceFrame, Vector3};

/// Tip angle errors `[deg]` between a model's tip frame and the reference frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TipErrors {
    /// Angle between the model's tip tangent t and t_ref `[deg]`.
    pub tangent: f64,
    /// Angle between n and n_ref `[deg]`; `None` (JSON `null`) when the data defines no n_ref.
    pub normal: Option<f64>,
    /// Angle between b and b_ref `[deg]`; `None` when the data defines no b_ref.
    pub binormal: Option<f64>,
}

/// How well a configuration represents one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Distance of each backbone point to the model curve `[m]`.
    pub deviations: Vec<f64>,
    /// Mean of [`Evaluation::deviations`] `[m]`.
    pub mean_deviation: f64,
    /// Max of [`Evaluation::deviations`] `[m]`.
    pub max_deviation: f64,
    /// Distance between the model's tip and the backbone's tip `[m]`.
    pub tip_position_error: f64,
    /// Tip angle errors.
    pub tip_error_deg: TipErrors,
    /// The model tip frame's origin `[m]`.
    pub tip_translation: Vector3,
    /// The model tip frame's rotation.
    pub tip_rotation: nalgebra::UnitQuaternion<f64>,
}

/// The angle between two vectors `[rad]`, accurate for small and near-π angles
/// (`atan2(|a × b|, a · b)`).
pub fn angle_between(a: &Vector3, b: &Vector3) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Evaluate `curve` (with its tip frame `tip`) against `backbone` and `reference`: for each
/// backbone point the distance to the curve itself, accurate to `accuracy` `[m]`, and the angles
/// between the model's tip t, n, b and the reference's.
pub fn evaluate<C: Curve + ?Sized>(
    curve: &C,
    tip: &Frame,
    backbone: &Backbone,
    reference: &ReferenceFrame,
    accuracy: f64,
) -> Evaluation {
    let deviations: Vec<f64> = backbone
        .points
        .iter()
        .map(|p| curve.nearest(p, accuracy).distance)
        .collect();
    Evaluation::from_deviations(deviations, tip, backbone, reference)
}

impl Evaluation {
    /// The evaluation from already computed `deviations` (one per backbone point `[m]`) and the
    /// model's tip frame.
    pub fn from_deviations(
        deviations: Vec<f64>,
        tip: &Frame,
        backbone: &Backbone,
        reference: &ReferenceFrame,
    ) -> Evaluation {
        let n = deviations.len().max(1) as f64;
        let r = tip.rotation.to_rotation_matrix();
        let col = |j: usize| r.matrix().column(j).into_owned();
        let deg = |a: &Vector3, b: &Vector3| angle_between(a, b).to_degrees();
        let tip_point = backbone
            .points
            .last()
            .map_or(Vector3::zeros(), |p| p.coords);
        Evaluation {
            mean_deviation: deviations.iter().sum::<f64>() / n,
            max_deviation: deviations.iter().copied().fold(0.0, f64::max),
            tip_position_error: (tip.translation.vector - tip_point).norm(),
            tip_translation: tip.translation.vector,
            tip_rotation: tip.rotation,
            tip_error_deg: TipErrors {
                tangent: deg(&col(2), &reference.t),
                normal: reference.n.map(|n| deg(&col(0), &n)),
                binormal: reference.b.map(|b| deg(&col(1), &b)),
            },
            deviations,
        }
    }
}

/// Mean, median, 95th percentile and max of a set of values.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Number of values summarised.
    pub count: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// 95th percentile (linear interpolation between order statistics).
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// The summary of `values`; `None` when there are none. Non-finite values are ignored.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Summary> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let count = v.len();
        let quantile = |q: f64| {
            let pos = q * (count - 1) as f64;
            let (lo, frac) = (pos.floor() as usize, pos - pos.floor());
            let hi = (lo + 1).min(count - 1);
            v[lo] * (1.0 - frac) + v[hi] * frac
        };
        Some(Summary {
            count,
            mean: v.iter().sum::<f64>() / count as f64,
            median: quantile(0.5),
            p95: quantile(0.95),
            max: v[count - 1],
        })
    }
}
