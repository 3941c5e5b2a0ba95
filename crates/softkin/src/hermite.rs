//! The cubic Hermite spline configuration (paper Section III.A, eqs. 2–8).

use crate::curve::nearest_by_newton;
use crate::{Curve, FitError, Nearest, Point3, UnitVector3, Vector3};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DVector, Dyn, OMatrix, Vector2, U2};
use std::cell::Cell;

/// A cubic Hermite spline from the base to the tip (paper eqs. 2–7):
///
/// `x(u) = h0(u)·x0 + h1(u)·x1 + h2(u)·v0 + h3(u)·v1`, `u ∈ [0, 1]`, with
/// `h0 = 1 − 3u² + 2u³`, `h1 = 3u² − 2u³`, `h2 = u − 2u² + u³`, `h3 = −u² + u³` (eq. 3),
/// the base `x0 = 0` (eq. 4), the tip `x1` (eq. 5), the base tangent `v0 = m0·ẑ` (eq. 6) and the
/// tip tangent `v1 = m1·v̂1` (eq. 7). Its eight configuration parameters are the tip (3), the unit
/// tip tangent (3) and the tangent scales `m = (m0, m1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HermiteSpline {
    tip: Point3,
    tip_tangent: UnitVector3,
    m0: f64,
    m1: f64,
    // Power basis x(u) = c1 u + c2 u² + c3 u³ (x0 = 0), cached for fast evaluation.
    c1: Vector3,
    c2: Vector3,
    c3: Vector3,
}

/// What a fit of the tangent scales reports.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleFitReport {
    /// Levenberg–Marquardt iterations (Jacobian evaluations), both stages.
    pub iterations: usize,
    /// Whether the solver met its convergence test.
    pub converged: bool,
    /// The nearest point of the fitted spline to each backbone point, accurate to the fit's
    /// accuracy: the deviations of the result.
    pub nearest: Vec<Nearest>,
}

impl HermiteSpline {
    /// The spline with tip `tip` `[m]`, unit tip tangent `tip_tangent` and tangent scales `m0`,
    /// `m1` `[m]` (both > 0 for a spline that leaves the base along +z and arrives along the
    /// tangent).
    pub fn new(tip: Point3, tip_tangent: UnitVector3, m0: f64, m1: f64) -> HermiteSpline {
        let x1 = tip.coords;
        let v0 = Vector3::z() * m0;
        let v1 = tip_tangent.into_inner() * m1;
        HermiteSpline {
            tip,
            tip_tangent,
            m0,
            m1,
            c1: v0,
            c2: x1 * 3.0 - v0 * 2.0 - v1,
            c3: x1 * -2.0 + v0 + v1,
        }
    }

    /// The tip position x1 `[m]`.
    pub fn tip(&self) -> Point3 {
        self.tip
    }

    /// The unit tip tangent v̂1.
    pub fn tip_tangent(&self) -> UnitVector3 {
        self.tip_tangent
    }

    /// The base tangent scale m0 `[m]`.
    pub fn m0(&self) -> f64 {
        self.m0
    }

    /// The tip tangent scale m1 `[m]`.
    pub fn m1(&self) -> f64 {
        self.m1
    }

    /// The spline through the backbone's tip with tip tangent `tip_tangent` whose scales
    /// minimise the mean deviation from `backbone` (paper eq. 8), by Levenberg–Marquardt.
    ///
    /// The deviations dᵢ are the distances of the backbone points to the spline itself (nearest
    /// points to `accuracy` `[m]`). Levenberg–Marquardt minimises a sum of squares, so the fit
    /// runs in two stages: first Σ dᵢ² (residuals dᵢ, smooth and quickly convergent — what the
    /// paper's MATLAB solver does with the vector of distances), then, from that optimum, the
    /// mean itself with residuals √dᵢ (Σ rᵢ² = Σ dᵢ). The second stage lowers the mean by up to
    /// about 1 % (0.3 % on a 30° arc, 0.7 % on a 180° arc) and its result is a true minimum of
    /// the mean (a pattern search does not improve it); it is kept only if it does lower the mean.
    /// The Jacobians are analytic (envelope theorem: ∂dᵢ/∂m0 = e·h2(u*)·ẑ,
    /// ∂dᵢ/∂m1 = e·h3(u*)·v̂1, e the unit vector from the point to its nearest curve point u*).
    /// The scales are optimised as `m = ℓ·exp(μ)`, ℓ the backbone's polyline length, which keeps
    /// them positive; the start `m0 = m1 = ℓ` is exact for a straight actuator and close for arcs
    /// (the classic cubic arc of angle θ has m = 4r·tan(θ/4) ≈ ℓ).
    pub fn fit(
        backbone: &[Point3],
        tip_tangent: UnitVector3,
        accuracy: f64,
        objective: Objective,
    ) -> Result<(HermiteSpline, ScaleFitReport), FitError> {
        let tip = *backbone
            .last()
            .ok_or_else(|| FitError::Degenerate("the backbone has no points".into()))?;
        let length: f64 = backbone.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        if length <= 0.0 || tip.coords.norm() == 0.0 {
            return Err(FitError::Degenerate(
                "the backbone's tip lies at the base".into(),
            ));
        }
        let mut problem = ScaleProblem {
            points: backbone,
            tip,
            tip_tangent,
            length,
            accuracy,
            mu: Vector2::zeros(),
            spline: HermiteSpline::new(tip, tip_tangent, length, length),
            // First guesses: the points' chord-length positions along the backbone.
            nearest: backbone
                .iter()
                .scan((0.0, backbone[0]), |(acc, prev), p| {
                    *acc += (p - *prev).norm();
                    *prev = *p;
                    Some(Nearest {
                        u: *acc / length,
                        distance: 0.0,
                    })
                })
                .collect(),
            jacobians: Cell::new(0),
            objective: Stage::SumOfSquares,
        };
        problem.set_params(&Vector2::zeros());
        let solver = LevenbergMarquardt::new()
            .with_ftol(1e-10)
            .with_xtol(1e-8)
            .with_gtol(1e-10)
            .with_patience(50);
        // Stage 1: least squares of the distances (smooth, fast). Stage 2: from there, the mean
        // of the distances itself, as residuals √dᵢ (Σ rᵢ² = Σ dᵢ).
        let (mut problem, report) = solver.minimize(problem);
        let mut converged = report.termination.was_successful();
        let mut termination = format!("{:?}", report.termination);
        if objective == Objective::MeanDeviation {
            let ls_mean = problem.mean();
            let ls_mu = problem.mu;
            problem.objective = Stage::Mean;
            problem.set_params(&ls_mu);
            let (polished, report) = solver.with_ftol(1e-5).with_xtol(1e-5).minimize(problem);
            problem = polished;
            if problem.mean() > ls_mean {
                problem.objective = Stage::SumOfSquares;
                problem.set_params(&ls_mu);
            } else {
                converged &= report.termination.was_successful();
                termination = format!("{:?}", report.termination);
            }
        }
        if !problem.spline.m0.is_finite() || !problem.spline.m1.is_finite() {
            return Err(FitError::NotConverged {
                iterations: problem.jacobians.get(),
                reason: termination,
            });
        }
        Ok((
            problem.spline,
            ScaleFitReport {
                iterations: problem.jacobians.get(),
                converged,
                nearest: problem.nearest,
            },
        ))
    }

    /// The Hermite basis functions (h0, h1, h2, h3) at `u` (paper eq. 3).
    pub fn basis(u: f64) -> [f64; 4] {
        let (u2, u3) = (u * u, u * u * u);
        [
            1.0 - 3.0 * u2 + 2.0 * u3,
            3.0 * u2 - 2.0 * u3,
            u - 2.0 * u2 + u3,
            -u2 + u3,
        ]
    }
}

impl Curve for HermiteSpline {
    #[inline]
    fn eval(&self, u: f64) -> Point3 {
        Point3::from(((self.c3 * u + self.c2) * u + self.c1) * u)
    }

    #[inline]
    fn deriv(&self, u: f64) -> Vector3 {
        (self.c3 * (3.0 * u) + self.c2 * 2.0) * u + self.c1
    }

    #[inline]
    fn deriv2(&self, u: f64) -> Vector3 {
        self.c3 * (6.0 * u) + self.c2 * 2.0
    }
}

/// What the scale fit minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The mean deviation, Σ dᵢ / N (DESIGN.md's definition; the default). Two stages: least
    /// squares, then the mean from there.
    #[default]
    MeanDeviation,
    /// The sum of squared deviations, Σ dᵢ² (what a least-squares solver does with the vector of
    /// distances, as the paper's MATLAB fit did); about twice as fast, with a mean deviation up to
    /// about 1 % higher.
    LeastSquares,
}

/// The residual form in use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    /// Residuals dᵢ.
    SumOfSquares,
    /// Residuals √dᵢ.
    Mean,
}

/// The least-squares problem of eq. 8 in the log-scales μ = ln(m/ℓ).
struct ScaleProblem<'a> {
    objective: Stage,
    points: &'a [Point3],
    tip: Point3,
    tip_tangent: UnitVector3,
    length: f64,
    accuracy: f64,
    mu: Vector2<f64>,
    spline: HermiteSpline,
    nearest: Vec<Nearest>,
    jacobians: Cell<usize>,
}

/// The nearest point by Newton's method from a guess `u_guess` (the previous nearest
/// parameter, or the point's chord-length position on the first call). Between
/// Levenberg–Marquardt steps the nearest points move little, so a few Newton steps suffice; if
/// Newton wanders more than 0.1 from the guess, does not converge in 8 steps, or ends where the
/// distance is not a local minimum, the full search of [`Curve::nearest`] decides.
fn nearest_warm(spline: &HermiteSpline, p: &Point3, u_guess: f64, accuracy: f64) -> Nearest {
    let mut u = u_guess;
    for _ in 0..8 {
        let x = spline.eval(u);
        let d1 = spline.deriv(u);
        let e = x - p;
        let g = e.dot(&d1);
        let dg = d1.norm_squared() + e.dot(&spline.deriv2(u));
        if dg.is_nan() || dg <= 0.0 {
            break;
        }
        let next = (u - g / dg).clamp(0.0, 1.0);
        let step = (next - u).abs() * d1.norm();
        u = next;
        if (u - u_guess).abs() > 0.1 {
            break;
        }
        if step < accuracy || ((u == 0.0 || u == 1.0) && step == 0.0) {
            let interior_or_outward = if u == 0.0 {
                g >= 0.0
            } else if u == 1.0 {
                g <= 0.0
            } else {
                true
            };
            if interior_or_outward {
                return Nearest {
                    u,
                    distance: (spline.eval(u) - p).norm(),
                };
            }
            break;
        }
    }
    nearest_by_newton(spline, p, accuracy)
}

impl ScaleProblem<'_> {
    fn mean(&self) -> f64 {
        self.nearest.iter().map(|n| n.distance).sum::<f64>() / self.nearest.len() as f64
    }
}

impl LeastSquaresProblem<f64, Dyn, U2> for ScaleProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U2>;
    type ParameterStorage = Owned<f64, U2>;

    fn set_params(&mut self, mu: &Vector2<f64>) {
        // Scales beyond e^±8 of the length are never a sane actuator; clamping keeps exp finite.
        self.mu = mu.map(|v| v.clamp(-8.0, 8.0));
        self.spline = HermiteSpline::new(
            self.tip,
            self.tip_tangent,
            self.length * self.mu.x.exp(),
            self.length * self.mu.y.exp(),
        );
        for (near, p) in self.nearest.iter_mut().zip(self.points) {
            *near = nearest_warm(&self.spline, p, near.u, self.accuracy);
        }
    }

    fn params(&self) -> Vector2<f64> {
        self.mu
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let objective = self.objective;
        Some(DVector::from_iterator(
            self.nearest.len(),
            self.nearest.iter().map(move |n| match objective {
                Stage::SumOfSquares => n.distance,
                Stage::Mean => n.distance.sqrt(),
            }),
        ))
    }

    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U2>> {
        self.jacobians.set(self.jacobians.get() + 1);
        let mut j = OMatrix::<f64, Dyn, U2>::zeros(self.nearest.len());
        let z = Vector3::z();
        let t1 = self.tip_tangent.into_inner();
        for (i, (near, p)) in self.nearest.iter().zip(self.points).enumerate() {
            if near.distance <= 0.0 {
                continue;
            }
            let e = (self.spline.eval(near.u) - p) / near.distance;
            let h = HermiteSpline::basis(near.u);
            let chain = match self.objective {
                Stage::SumOfSquares => 1.0,
                Stage::Mean => 0.5 / near.distance.sqrt(),
            };
            j[(i, 0)] = e.dot(&z) * h[2] * self.spline.m0 * chain;
            j[(i, 1)] = e.dot(&t1) * h[3] * self.spline.m1 * chain;
        }
        Some(j)
    }
}
