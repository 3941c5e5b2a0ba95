//! The shape loss: a predicted configuration judged by the points of its curve and its tip pose
//! in metres, against the sample's own fitted configuration.
//!
//! For one representation with encoded parameters y ([`crate::encoding`]), the *shape vector*
//! r(y) stacks
//!
//! - the curve's points x(uⱼ) at uⱼ = j/P, j = 1 … P ([`SHAPE_POINTS`] = P), each scaled by
//!   1/√P, so that ‖Δr‖² over them is the mean squared point error;
//! - the tip position x(1) once more, scaled by √w, w the tip weight
//!   ([`crate::TrainParams::tip_weight`], default [`DEFAULT_TIP_WEIGHT`]);
//! - the unit tip tangent scaled by λ = [`TANGENT_LENGTH`] × the target curve's polyline length
//!   through those points (a tip tangent error of ε rad weighs as λε metres).
//!
//! The loss of a sample is L = ‖P(r(ŷ) − r(y))‖² `[m²]` (summed over a robot's segments), where
//! P removes from each curve point's offset (not the tip's) its part along the target curve's
//! unit tangent tⱼ there: (I − tⱼtⱼᵀ)Δxⱼ, to first order the distance of the target's point from
//! the predicted curve. Two curves of the same shape traced at different paces (tangent scales
//! that trade against each other, as fits of near-equal mean deviation do) then cost nothing,
//! so the network is not asked to follow a jump of the fitted scales that the shape does not
//! make. The network is trained on the Gauss–Newton form L ≈ Δᵀ G Δ, with Δ the error of the
//! standardised outputs and G = JᵀJ, J = ∂(P r)/∂y_std at the target (central differences, step
//! 1e-5 of an output's spread): a quadratic form per sample, exact to second order in the error,
//! which weighs every output by what it does to the shape. The parameters that barely move the shape
//! (Hermite's log tangent scales on a nearly straight actuator) get little weight, the tip gets
//! its own. Early stopping and the reports use the exact L of the decoded prediction.
//!
//! A plain regression (no representation), or [`Loss::Parameters`], uses G = I/K on the K
//! standardised outputs: the mean squared standardised error.

use crate::encoding::{decode, encoded_len};
use crate::network::Normalisation;
use crate::LearnError;
use softkin::{Curve, Model};

/// Points of each curve in the shape vector (at u = 1/P … 1).
pub const SHAPE_POINTS: usize = 16;

/// The default weight of the tip position in the shape loss, relative to the mean squared point
/// error of the curve (1: the tip counts as much as the whole curve).
pub const DEFAULT_TIP_WEIGHT: f64 = 8.0;

/// The length, as a fraction of the curve's length, that turns a tip tangent error (rad) into
/// metres in the shape loss.
pub const TANGENT_LENGTH: f64 = 0.1;

/// Relative central-difference step of the metric, in standardised output units.
const STEP: f64 = 1e-5;

/// What training minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// The shape loss in metres (this module): the predicted curve's points and tip pose against
    /// the sample's fitted configuration. The default.
    #[default]
    Shape,
    /// The mean squared error of the standardised encoded parameters (each parameter weighs
    /// the same, whatever it does to the shape).
    Parameters,
}

impl Loss {
    /// The name in model files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Loss::Shape => "shape",
            Loss::Parameters => "parameters",
        }
    }

    /// The loss of models whose metadata does not record one: the parameter loss made them.
    pub(crate) fn unrecorded() -> Loss {
        Loss::Parameters
    }
}

impl std::str::FromStr for Loss {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "shape" => Ok(Loss::Shape),
            "parameters" | "params" => Ok(Loss::Parameters),
            _ => Err(format!("unknown loss {s:?}: use shape or parameters")),
        }
    }
}

/// The length of one representation's shape vector: P points, the tip, the tangent.
const fn shape_len() -> usize {
    3 * SHAPE_POINTS + 6
}

/// The configuration of the encoded parameters `y` of `model`; errors when they do not decode
/// to one.
fn configuration(model: Model, y: &[f64]) -> Result<softkin::Configuration, LearnError> {
    decode(model, y)?
        .configuration()
        .ok_or_else(|| LearnError::Decode {
            model,
            reason: format!("the parameters {y:?} give no configuration"),
        })
}

/// The shape vector of the encoded parameters `y` of `model` into `out` (length
/// [`shape_len`]); `lambda` scales the tangent `[m]`. Errors when `y` does not decode.
fn shape_vector(
    model: Model,
    y: &[f64],
    lambda: f64,
    tip_weight: f64,
    out: &mut [f64],
) -> Result<(), LearnError> {
    let config = configuration(model, y)?;
    let w = 1.0 / (SHAPE_POINTS as f64).sqrt();
    for j in 1..=SHAPE_POINTS {
        let x = config.eval(j as f64 / SHAPE_POINTS as f64);
        out[3 * (j - 1)..3 * j].copy_from_slice(&(x.coords * w).data.0[0]);
    }
    let tip = config.eval(1.0).coords * tip_weight.sqrt();
    let t = config.deriv(1.0);
    let t = t / t.norm() * lambda;
    let base = 3 * SHAPE_POINTS;
    out[base..base + 3].copy_from_slice(&tip.data.0[0]);
    out[base + 3..base + 6].copy_from_slice(&t.data.0[0]);
    Ok(())
}

/// The unit tangents of the curve of `y` at the shape points uⱼ = j/P, j = 1 … P (3P numbers).
fn point_tangents(model: Model, y: &[f64]) -> Result<Vec<f64>, LearnError> {
    let config = configuration(model, y)?;
    let mut out = Vec::with_capacity(3 * SHAPE_POINTS);
    for j in 1..=SHAPE_POINTS {
        let t = config.deriv(j as f64 / SHAPE_POINTS as f64);
        let n = t.norm();
        out.extend([t.x / n, t.y / n, t.z / n]);
    }
    Ok(out)
}

/// The shape vector difference `d` (predicted − target) with each curve point's offset made
/// normal to the target curve there (`tangents`): the first-order distance of the target's
/// point from the predicted curve, which does not change when the curve is only traced at
/// another pace. The tip (a point of its own) and the tangent stay whole.
fn project_points(d: &mut [f64], tangents: &[f64]) {
    for (p, t) in d[..3 * SHAPE_POINTS - 3]
        .chunks_exact_mut(3)
        .zip(tangents.chunks_exact(3))
    {
        let along = p[0] * t[0] + p[1] * t[1] + p[2] * t[2];
        p.iter_mut().zip(t).for_each(|(p, t)| *p -= along * t);
    }
}

/// The tangent length λ of a target: [`TANGENT_LENGTH`] × the polyline length of its shape
/// points (from the origin).
fn tangent_length(r: &[f64]) -> f64 {
    let w = (SHAPE_POINTS as f64).sqrt();
    let mut prev = [0.0; 3];
    let mut length = 0.0;
    for p in r[..3 * SHAPE_POINTS].chunks(3) {
        let p = [p[0] * w, p[1] * w, p[2] * w];
        length +=
            ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2) + (p[2] - prev[2]).powi(2)).sqrt();
        prev = p;
    }
    TANGENT_LENGTH * length
}

/// The loss of a training set's rows: per row the metric G of the standardised outputs (K×K,
/// row-major) for training, and what the exact loss of a prediction needs.
pub(crate) struct ShapeLoss {
    /// The representation of each chunk of `chunk` outputs; `None`: the parameter loss.
    model: Option<Model>,
    /// Outputs per row (K).
    width: usize,
    /// Outputs per representation (a robot row holds several).
    chunk: usize,
    /// Per row, per chunk: the target's shape vector.
    target_shapes: Vec<Vec<f64>>,
    /// Per row, per chunk: the tangent length λ `[m]`.
    lambdas: Vec<Vec<f64>>,
    /// Per row, per chunk: the target curve's unit tangents at its shape points.
    tangents: Vec<Vec<f64>>,
    /// Per row: G, K×K row-major.
    metric: Vec<f64>,
    /// The weight of the tip position.
    tip_weight: f64,
}

/// Buffers of the shape Jacobian of one segment's outputs: the shape vectors at ±h, the
/// perturbed outputs, one column, and the Jacobian (shape length × outputs, row-major).
struct JacobianScratch {
    plus: Vec<f64>,
    minus: Vec<f64>,
    jac: Vec<f64>,
    y: Vec<f64>,
    column: Vec<f64>,
}

impl JacobianScratch {
    /// J[:, k] = ∂r/∂y_std,k of the shape vector r of outputs `part` (representation `m`, the
    /// tangent length and tip weight `(lambda, tip_weight)`) by central differences of steps
    /// `STEP·std[k]`, each column projected off the point tangents `t`; into `self.jac`.
    fn jacobian(
        &mut self,
        m: Model,
        part: &[f64],
        (lambda, tip_weight): (f64, f64),
        t: &[f64],
        std: &[f64],
    ) -> Result<(), LearnError> {
        let chunk = part.len();
        let n_shape = self.column.len();
        let JacobianScratch {
            plus,
            minus,
            jac,
            y,
            column,
        } = self;
        for k in 0..chunk {
            let h = STEP * std[k];
            y.copy_from_slice(part);
            y[k] = part[k] + h;
            shape_vector(m, y, lambda, tip_weight, plus)?;
            y[k] = part[k] - h;
            shape_vector(m, y, lambda, tip_weight, minus)?;
            for i in 0..n_shape {
                column[i] = (plus[i] - minus[i]) / (2.0 * STEP);
            }
            project_points(column, t);
            for i in 0..n_shape {
                jac[i * chunk + k] = column[i];
            }
        }
        Ok(())
    }
}

impl ShapeLoss {
    /// The loss `loss` for every row of `targets` (raw encoded outputs, row-major, `width` per
    /// row) of representation `model` under the standardisation `norm`, the tip weighing
    /// `tip_weight`. A plain regression (`model` `None`) gets the parameter loss whatever
    /// `loss` says.
    pub(crate) fn new(
        model: Option<Model>,
        loss: Loss,
        tip_weight: f64,
        targets: &[f64],
        width: usize,
        norm: &Normalisation,
    ) -> Result<ShapeLoss, LearnError> {
        let rows = targets.len() / width.max(1);
        let model = model.filter(|_| loss == Loss::Shape);
        let Some(m) = model else {
            return Ok(ShapeLoss::parameter_loss(rows, width, tip_weight));
        };
        let chunk = encoded_len(m);
        let n_shape = shape_len();
        let mut out = ShapeLoss {
            model,
            width,
            chunk,
            target_shapes: Vec::with_capacity(rows),
            lambdas: Vec::with_capacity(rows),
            tangents: Vec::with_capacity(rows),
            metric: vec![0.0; rows * width * width],
            tip_weight,
        };
        let mut scratch = JacobianScratch {
            plus: vec![0.0; n_shape],
            minus: vec![0.0; n_shape],
            jac: vec![0.0; n_shape * chunk],
            y: vec![0.0; chunk],
            column: vec![0.0; n_shape],
        };
        for (row, target) in targets.chunks(width).enumerate() {
            let mut shapes = Vec::with_capacity(width);
            let mut lambdas = Vec::with_capacity(width / chunk);
            let mut tangents = Vec::with_capacity(3 * SHAPE_POINTS * width / chunk);
            let g = &mut out.metric[row * width * width..(row + 1) * width * width];
            for (c, part) in target.chunks(chunk).enumerate() {
                let mut r = vec![0.0; n_shape];
                shape_vector(m, part, 0.0, tip_weight, &mut r)?;
                let lambda = tangent_length(&r);
                shape_vector(m, part, lambda, tip_weight, &mut r)?;
                let t = point_tangents(m, part)?;
                let std = &norm.output_std[c * chunk..(c + 1) * chunk];
                scratch.jacobian(m, part, (lambda, tip_weight), &t, std)?;
                let jac = &scratch.jac;
                let offset = c * chunk;
                for a in 0..chunk {
                    for b in 0..chunk {
                        let s: f64 = (0..n_shape)
                            .map(|i| jac[i * chunk + a] * jac[i * chunk + b])
                            .sum();
                        g[(offset + a) * width + offset + b] = s;
                    }
                }
                shapes.extend(r);
                lambdas.push(lambda);
                tangents.extend(t);
            }
            out.target_shapes.push(shapes);
            out.lambdas.push(lambdas);
            out.tangents.push(tangents);
        }
        Ok(out)
    }

    /// The parameter loss for `rows` rows of `width` outputs: the metric the identity over
    /// `width` (the mean squared standardised error).
    fn parameter_loss(rows: usize, width: usize, tip_weight: f64) -> ShapeLoss {
        let mut metric = vec![0.0; rows * width * width];
        for g in metric.chunks_mut(width * width) {
            for k in 0..width {
                g[k * width + k] = 1.0 / width as f64;
            }
        }
        ShapeLoss {
            model: None,
            width,
            chunk: width,
            target_shapes: Vec::new(),
            lambdas: Vec::new(),
            tangents: Vec::new(),
            metric,
            tip_weight,
        }
    }

    /// Whether this is the shape loss (in metres), not the parameter loss.
    pub(crate) fn is_shape(&self) -> bool {
        self.model.is_some()
    }

    /// The metric G of every row, K×K row-major each, row after row.
    pub(crate) fn metric(&self) -> &[f64] {
        &self.metric
    }

    /// The exact loss L of row `row` for the standardised prediction `y_std` (`[m²]`, or the
    /// mean squared standardised error for the parameter loss). A prediction that does not
    /// decode counts as infinitely wrong.
    pub(crate) fn exact(
        &self,
        row: usize,
        y_std: &[f64],
        target_std: &[f64],
        norm: &Normalisation,
    ) -> f64 {
        let Some(m) = self.model else {
            let d2: f64 = y_std
                .iter()
                .zip(target_std)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            return d2 / self.width as f64;
        };
        let n_shape = shape_len();
        let mut r = vec![0.0; n_shape];
        let mut total = 0.0;
        let y: Vec<f64> = y_std
            .iter()
            .enumerate()
            .map(|(k, v)| norm.output_mean[k] + norm.output_std[k] * v)
            .collect();
        for (c, part) in y.chunks(self.chunk).enumerate() {
            if shape_vector(m, part, self.lambdas[row][c], self.tip_weight, &mut r).is_err() {
                return f64::INFINITY;
            }
            let target = &self.target_shapes[row][c * n_shape..(c + 1) * n_shape];
            r.iter_mut().zip(target).for_each(|(a, b)| *a -= b);
            let tangents = &self.tangents[row][c * 3 * SHAPE_POINTS..(c + 1) * 3 * SHAPE_POINTS];
            project_points(&mut r, tangents);
            total += r.iter().map(|d| d * d).sum::<f64>();
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoding::encode;
    use softkin::{Configuration, HermiteSpline, Point3, UnitVector3, Vector3};

    fn norm(width: usize, std: f64) -> Normalisation {
        Normalisation {
            input_mean: vec![0.0],
            input_std: vec![1.0],
            output_mean: vec![0.0; width],
            output_std: vec![std; width],
            input_min: vec![0.0],
            input_max: vec![1.0],
        }
    }

    /// The encoded spline `h`, outputs of spread `std`, and its shape loss.
    fn hermite_loss(h: HermiteSpline, std: f64) -> (Vec<f64>, Normalisation, ShapeLoss) {
        let y = encode(&Configuration::Hermite(h).params()).unwrap();
        let n = norm(8, std);
        let loss = ShapeLoss::new(
            Some(Model::Hermite),
            Loss::Shape,
            DEFAULT_TIP_WEIGHT,
            &y,
            8,
            &n,
        )
        .unwrap();
        (y, n, loss)
    }

    /// A curve traced at another pace is the same shape: a straight spline with other tangent
    /// scales covers the same segment, and costs nothing (its points move along the curve
    /// only), where another bend costs its offset.
    #[test]
    fn the_pace_along_the_curve_costs_nothing() {
        let straight = |m0: f64, m1: f64| {
            HermiteSpline::new(
                Point3::new(0.0, 0.0, 0.1),
                UnitVector3::new_normalize(Vector3::z()),
                m0,
                m1,
            )
        };
        let (y, n, loss) = hermite_loss(straight(0.1, 0.1), 1.0);
        let paced = encode(&Configuration::Hermite(straight(0.12, 0.08)).params()).unwrap();
        let l = loss.exact(0, &paced, &y, &n);
        assert!(l < 1e-30, "another pace costs {l:e} m²");
        // The same scales bent: the tip tangent tilted by 0.1 rad costs more than the
        // tangent's own share of it.
        let t = Vector3::new(0.1f64.sin(), 0.0, 0.1f64.cos());
        let bent = HermiteSpline::new(
            Point3::new(0.0, 0.0, 0.1),
            UnitVector3::new_normalize(t),
            0.1,
            0.1,
        );
        let bent = encode(&Configuration::Hermite(bent).params()).unwrap();
        let tangent_share = (TANGENT_LENGTH * 0.1 * (t - Vector3::z()).norm()).powi(2);
        assert!(loss.exact(0, &bent, &y, &n) > 1.01 * tangent_share);
    }

    /// For a small error the quadratic form equals the exact loss to second order: their ratio
    /// tends to 1 linearly in the error's size.
    #[test]
    fn the_metric_is_the_exact_loss_to_second_order() {
        let h = HermiteSpline::new(
            Point3::new(0.03, -0.01, 0.08),
            UnitVector3::new_normalize(Vector3::new(0.6, -0.2, 0.7)),
            0.09,
            0.07,
        );
        let (y, n, loss) = hermite_loss(h, 0.05);
        let target_std: Vec<f64> = y.iter().map(|v| v / 0.05).collect();
        let dir = [0.3, -0.5, 0.2, 0.4, -0.1, 0.6, -0.7, 0.5];
        let mut previous = f64::INFINITY;
        for e in [1e-2, 1e-3, 1e-4] {
            let pred: Vec<f64> = target_std.iter().zip(dir).map(|(t, d)| t + e * d).collect();
            let exact = loss.exact(0, &pred, &target_std, &n);
            let g = loss.metric();
            let quad: f64 = (0..8)
                .flat_map(|a| (0..8).map(move |b| (a, b)))
                .map(|(a, b)| e * dir[a] * g[a * 8 + b] * e * dir[b])
                .sum();
            let rel = (quad / exact - 1.0).abs();
            assert!(
                rel < 20.0 * e,
                "error {e}: quadratic {quad:e}, exact {exact:e}"
            );
            assert!(rel < previous, "error {e}: {rel:e} after {previous:e}");
            previous = rel;
        }
        // The exact loss of the target itself is zero.
        assert!(loss.exact(0, &target_std, &target_std, &n) < 1e-30);
    }

    /// The shape loss is in metres: a tip moved by δ along x (all else equal) costs at least
    /// w δ² (w the tip weight), and the curve's points add their normal offsets.
    #[test]
    fn a_moved_tip_costs_its_distance_squared() {
        let h = HermiteSpline::new(
            Point3::new(0.0, 0.0, 0.1),
            UnitVector3::new_normalize(Vector3::z()),
            0.1,
            0.1,
        );
        let (y, n, loss) = hermite_loss(h, 1.0);
        let mut moved = y.clone();
        let delta = 1e-3;
        moved[0] += delta;
        let l = loss.exact(0, &moved, &y, &n);
        // x(u) moves by h1(u)·δ: Σ h1(uⱼ)²/P + 1 of δ².
        let p = SHAPE_POINTS as f64;
        let h1 = |u: f64| -2.0 * u * u * u + 3.0 * u * u;
        let want = delta
            * delta
            * ((1..=SHAPE_POINTS)
                .map(|j| h1(j as f64 / p).powi(2))
                .sum::<f64>()
                / p
                + DEFAULT_TIP_WEIGHT);
        assert!(
            (l - want).abs() < 1e-12 * want,
            "wanted {want:e}, got {l:e}"
        );
    }

    /// The parameter loss is the mean squared standardised error, with G = I/K.
    #[test]
    fn the_parameter_loss_is_the_standardised_mse() {
        let y = vec![1.0, 2.0, 3.0];
        let n = norm(3, 1.0);
        let loss = ShapeLoss::new(
            Some(Model::Pcc),
            Loss::Parameters,
            DEFAULT_TIP_WEIGHT,
            &y,
            3,
            &n,
        )
        .unwrap();
        assert!(!loss.is_shape());
        assert_eq!(
            loss.metric(),
            &[
                1.0 / 3.0,
                0.0,
                0.0,
                0.0,
                1.0 / 3.0,
                0.0,
                0.0,
                0.0,
                1.0 / 3.0
            ]
        );
        let l = loss.exact(0, &[1.0, 2.0, 4.0], &y, &n);
        assert!((l - 1.0 / 3.0).abs() < 1e-15);
    }
}
