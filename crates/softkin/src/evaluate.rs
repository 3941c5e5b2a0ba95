//! Evaluating a configuration against a backbone: deviations and tip angle errors (paper Sec. IV).

use crate::{Backbone, Curve, Frame, Point3, ReferenceFrame, Vector3};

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

/// The distance from `p` to the polyline through `line` `[m]` (infinite for an empty line, the
/// distance to the point for a single one): how far a backbone point lies from a curve known
/// only by its points, such as a rod solution's centre line.
pub fn distance_to_polyline(p: &Point3, line: &[Point3]) -> f64 {
    if let [only] = line {
        return (p - only).norm();
    }
    line.windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            let t = ((p - w[0]).dot(&d) / d.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
            (p - (w[0] + d * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_a_polyline_is_to_its_nearest_segment() {
        let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
        // An L: (0,0,0) → (1,0,0) → (1,1,0).
        let line = [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(1.0, 1.0, 0.0)];
        // Above the first leg's interior: the perpendicular.
        assert!((distance_to_polyline(&p(0.3, -0.5, 0.0), &line) - 0.5).abs() < 1e-15);
        // Beyond the first vertex: the distance to it.
        let d = distance_to_polyline(&p(-3.0, -4.0, 0.0), &line);
        assert!((d - 5.0).abs() < 1e-15, "{d}");
        // Inside the corner, nearer the second leg.
        let d = distance_to_polyline(&p(0.8, 0.5, 0.0), &line);
        assert!((d - 0.2).abs() < 1e-15, "{d}");
        // Out of the plane, over the second leg.
        let d = distance_to_polyline(&p(1.0, 0.5, 2.0), &line);
        assert!((d - 2.0).abs() < 1e-15, "{d}");
        // On it, a single point, none.
        assert_eq!(distance_to_polyline(&p(1.0, 0.25, 0.0), &line), 0.0);
        assert_eq!(distance_to_polyline(&p(0.0, 3.0, 4.0), &line[..1]), 5.0);
        assert_eq!(distance_to_polyline(&p(0.0, 0.0, 0.0), &[]), f64::INFINITY);
    }
}
