//! The cubic Hermite spline configuration (paper Section III.A, eqs. 2–8) and its fit.
//!
//! [`HermiteSpline::fit`] takes the tip and the tip tangent from the backbone and finds the
//! tangent scales m = (m0, m1) that minimise the mean deviation from the backbone (paper eq. 8)
//! — or, with [`Objective::LeastSquares`], the sum of squared deviations — by Newton's method
//! with the exact Hessian. The module is split as argmin splits problems and solvers:
//!
//! - `spline`: the spline and its basis (eqs. 2–7);
//! - `objective`: the minimisation problem (eq. 8) with its gradient and Hessian;
//! - `lanes`: the projection of every backbone point onto the spline, point-parallel in SIMD
//!   lanes, with each point's terms of the derivatives;
//! - `kink`: the exact first-order model of the distances near their kinks;
//! - `solver`: the trust-region Newton solver and its stopping rule.
//!
//! # Deviations
//!
//! dᵢ(m) = min_u |x(u, m) − qᵢ| is the distance of backbone point qᵢ to the spline itself. Its
//! nearest parameter uᵢ* is found by Newton's method on ψ_u = (x − qᵢ)·x_u = 0
//! (ψ = ½|x − qᵢ|²), warm-started from the previous iterate's uᵢ* moved by the first-order
//! prediction ∂uᵢ*/∂μ·Δμ: two Halley steps (Newton's method with the second derivative of ψ_u,
//! cubically convergent) for all points at once (SIMD lanes, AVX2/AVX-512 code where the CPU has
//! it, bit-identical to the generic code), settled when the error after the last step, estimated
//! from the last two, is below `accuracy` `[m]`; a point that has not settled so (or lies on the
//! spline) gets the safeguarded Newton iteration with the full search of [`Curve::nearest`] as
//! its fallback. The very first guesses are the points' chord-length positions mapped onto the
//! starting spline's length.
//!
//! # Derivatives
//!
//! The scales are optimised as `m = ℓ·exp(μ)`, ℓ the backbone's polyline length, which keeps
//! them positive. The spline (eqs. 2–7) is linear in m: x_μ0 = m0·h2(u)·ẑ, x_μ1 = m1·h3(u)·v̂1,
//! x_μu = (m0·h2'(u)·ẑ, m1·h3'(u)·v̂1), x_μkμk = x_μk, x_μ0μ1 = 0. For the minimum over u the
//! envelope theorem gives ∇ψ* = r·x_μ (r = x(u*) − qᵢ), and the Hessian of a min-function is
//! ∇²ψ* = ψ_μμ − ψ_μu ψ_μuᵀ / ψ_uu, with ψ_μμ = x_μᵀx_μ + diag(r·x_μ), ψ_μu = x_μᵀx_u + r·x_μu,
//! ψ_uu = x_u·x_u + r·x_uu (and ∂u*/∂μ = −ψ_μu / ψ_uu). The least-squares objective
//! Σ dᵢ² = Σ 2ψᵢ* is smooth. For the mean, ∇dᵢ = e·x_μ (e = r/dᵢ) and
//! ∇²dᵢ = (∇²ψ* − ∇dᵢ∇dᵢᵀ)/dᵢ (the φ_μμ − φ_μu φ_uu⁻¹ φ_uμ of φ = |x − qᵢ|) is evaluated without
//! cancellation as (b·x_μ)(b·x_μ)ᵀ/dᵢ plus bounded terms, b = e × x̂_u the binormal of the
//! normal plane: only the cone of dᵢ about its kink (where the spline passes through qᵢ) has a
//! 1/dᵢ. A point whose nearest point is an end of the spline (the base, the tip) has a distance
//! independent of m.
//!
//! # Kinks
//!
//! A planar shape (an exact arc) has its mean minimum on such kinks, as an L1 fit does, and a
//! quadratic model cannot find it. So points whose offset a step changes by more than half their
//! distance are modelled exactly to first order, dᵢ ≈ |wᵢ + Jᵢ·Δμ| with wᵢ = (dᵢ, 0) and
//! Jᵢ = [∇dᵢᵀ; (b·x_μ)ᵀ] in the normal plane, the rest by its quadratic model; this small convex
//! model is minimised by Newton on √(|v|² + η²) with η lowered to 1e-3·`accuracy`, or exactly at
//! a kink's vertex when that meets the optimality condition.
//!
//! # Solver
//!
//! From `m0 = m1 = ℓ` (exact for a straight actuator and close for arcs: the classic cubic arc of
//! angle θ has m = 4r·tan(θ/4) ≈ ℓ), Newton steps on Σ dᵢ² until the predicted decrease is below
//! 1 % (the mean's minimum is near: its mean is within about 1 %), then on the mean itself.
//! Steps are Newton steps (Hessian shifted where not positive definite), no longer than a radius
//! that is cut by quadratic backtracking after a failed step and doubled (up to a factor e in the
//! scales) after a well-predicted one, so every accepted step lowers the objective and the last
//! steps converge quadratically. Each iteration evaluates the objective with its gradient and
//! Hessian, one projection of every point (typically 5–10 evaluations for the mean, 4–8 for
//! least squares; more on near-planar shapes whose mean minimum lies on many kinks); nothing is
//! allocated per iteration.
//!
//! # Stopping rule
//!
//! The solver says why it stopped ([`TerminationReason`], in [`ScaleFitReport::termination`]):
//!
//! - [`Converged`](TerminationReason::Converged): the predicted remaining decrease (the Newton
//!   decrement ½∇FᵀH⁻¹∇F, or the kink model's decrease) is below 1e-13 of the objective (the
//!   objective is then within about 1e-13 relative of its local minimum: a pattern search around
//!   converged results on twisted and planar shapes lowers the mean by at most 1e-13 relative),
//!   or a step inside the radius gained less than 1e-10 of the objective as predicted to 10 %
//!   (Newton's quadratic regime, or the kink model at its vertex: what remains is far less);
//! - [`NoiseFloor`](TerminationReason::NoiseFloor): a step failed although it was predicted to
//!   gain less than 1e-10 of the objective, the noise of its evaluation;
//! - [`AtScaleBound`](TerminationReason::AtScaleBound): a scale reached its bound e^±8 (planar
//!   shapes bent past 90° toward a fixed direction, L-shapes best fitted by m1 → 0, end there);
//!   the other scale is still minimised with the first held at its bound, so the result is the
//!   minimum over the bounded scales (and as reproducible as a converged one);
//! - [`TooLong`](TerminationReason::TooLong): the fitted spline is more than 3ℓ long, running
//!   away between the points. Such a fit is first redone with the scales bounded by 3ℓ, where a
//!   cubic on a straight chord cannot fold back on itself ([`ScaleFitReport::fold_free`]; on a
//!   nearly straight backbone the deviation hardly depends on the scales, and the unbounded fit
//!   can wander off to m = 300ℓ); only if that refit is too long as well does the fit end so;
//! - [`MaxIterations`](TerminationReason::MaxIterations) after 100 evaluations, and
//!   [`SingularHessian`](TerminationReason::SingularHessian).
//!
//! The first two count as converged ([`TerminationReason::is_converged`]).

mod kink;
mod lanes;
mod objective;
mod solver;
mod spline;

pub use objective::Objective;
pub use spline::HermiteSpline;

use crate::fit::TerminationReason;
use crate::{Curve, FitError, Nearest, Point3, UnitVector3};
use objective::ScaleProblem;
use solver::MU_BOUND;

/// What a fit of the tangent scales reports.
#[derive(Clone, Debug, PartialEq)]
pub struct ScaleFitReport {
    /// Evaluations of the objective with its gradient and Hessian (projections of all the
    /// points), both phases.
    pub iterations: usize,
    /// Whether the solver met its convergence test ([`TerminationReason::is_converged`]).
    pub converged: bool,
    /// Why the solver stopped.
    pub termination: TerminationReason,
    /// The nearest point of the fitted spline to each backbone point, accurate to the fit's
    /// accuracy: the deviations of the result.
    pub nearest: Vec<Nearest>,
    /// Whether the scales were refitted within the fold-free box m0, m1 ≤ 3ℓ because the
    /// unbounded fit ran away ([`TerminationReason::TooLong`]); a scale at 3ℓ then ends
    /// [`TerminationReason::AtScaleBound`].
    pub fold_free: bool,
}

/// The upper bound of the log-scales in the fold-free refit: m ≤ 3ℓ.
const FOLD_FREE_MU: f64 = 1.098_612_288_668_109_8; // ln 3

impl HermiteSpline {
    /// The spline through the backbone's tip with tip tangent `tip_tangent` whose scales
    /// minimise the mean deviation from `backbone` (paper eq. 8) — or, with
    /// [`Objective::LeastSquares`], the sum of squared deviations — by a trust-region Newton
    /// method with the exact Hessian, from `m0 = m1 = ℓ` (ℓ the backbone's polyline length).
    ///
    /// `backbone` runs from the base to the tip `[m]`; `accuracy` `[m]` is that of the nearest
    /// points (the projections of the backbone points onto the spline). Returns the spline and
    /// a [`ScaleFitReport`] with the solver's [`TerminationReason`] and the nearest points; a
    /// fit that stops without converging is reported there, not as an error.
    ///
    /// # Errors
    /// [`FitError::Degenerate`] if the backbone has no points or its tip lies at the base;
    /// [`FitError::NotConverged`] if the tangent scales end not finite.
    ///
    /// ```
    /// use softkin::{CcArc, Curve, HermiteSpline, Objective, Point3};
    /// // The backbone of a 90° arc of 0.1 m, and its tip tangent.
    /// let arc = CcArc { kappa: std::f64::consts::FRAC_PI_2 / 0.1, phi: 0.0, length: 0.1 };
    /// let backbone: Vec<Point3> = (0..50).map(|i| arc.eval(i as f64 / 49.0)).collect();
    /// let t1 = arc.tip_frame().rotation * softkin::Vector3::z_axis();
    /// let (spline, report) =
    ///     HermiteSpline::fit(&backbone, t1, 1e-10, Objective::MeanDeviation)?;
    /// assert!(report.converged);
    /// let mean = report.nearest.iter().map(|n| n.distance).sum::<f64>() / 50.0;
    /// assert!(mean < 1e-5); // a cubic is within ~7 µm of a 90° arc of 100 mm
    /// assert_eq!(spline.tip(), backbone[49]);
    /// # Ok::<(), softkin::FitError>(())
    /// ```
    pub fn fit(
        backbone: &[Point3],
        tip_tangent: UnitVector3,
        accuracy: f64,
        objective: Objective,
    ) -> Result<(HermiteSpline, ScaleFitReport), FitError> {
        let tip = *backbone
            .last()
            .ok_or_else(|| FitError::Degenerate("the backbone has no points".into()))?;
        let length = crate::fit::polyline_length(backbone);
        if length <= 0.0 || tip.coords.norm() == 0.0 {
            return Err(FitError::Degenerate(
                "the backbone's tip lies at the base".into(),
            ));
        }
        let solve = |mu_max: f64| {
            let mut problem = ScaleProblem::new(backbone, tip, tip_tangent, length, accuracy);
            problem.mu_max = mu_max;
            let mut termination = problem.minimise(objective);
            // A scale at its bound (e^±8 of the length, or the fold-free 3ℓ): the optimum lies
            // beyond any sane actuator (an L-shaped backbone wants m1 → 0, say).
            if problem.at_bound() {
                termination = TerminationReason::AtScaleBound;
            }
            let spline = problem.spline(&problem.mu);
            // The distances only see the curve near the backbone points; a spline that runs
            // far away between them (a backbone that does not start at the clamped base, say)
            // is not a converged fit of this actuator.
            if spline.arclen(1e-9 * length) > 3.0 * length {
                termination = TerminationReason::TooLong;
            }
            (problem, spline, termination)
        };
        let (mut problem, mut spline, mut termination) = solve(MU_BOUND);
        let mut fold_free = false;
        if termination == TerminationReason::TooLong {
            // On a nearly straight backbone the deviation hardly depends on the scales, and the
            // solver can wander to a spline that runs out past the tip and folds back onto the
            // line (the points still on it). Within m0, m1 ≤ 3ℓ a cubic on a straight chord
            // cannot fold (its speed at u is ≥ 3ℓ(1 − u)² or alike): the fit is redone there.
            let (again, s, t) = solve(FOLD_FREE_MU);
            if t != TerminationReason::TooLong {
                let spent = problem.evaluations;
                (problem, spline, termination) = (again, s, t);
                problem.evaluations += spent;
                fold_free = true;
            }
        }
        let converged = termination.is_converged();
        if !spline.m0().is_finite() || !spline.m1().is_finite() {
            return Err(FitError::NotConverged {
                iterations: problem.evaluations,
                reason: "the tangent scales are not finite".into(),
            });
        }
        let columns = problem.current.columns();
        let nearest = (0..problem.current.n)
            .map(|i| {
                let s = columns.state(i);
                Nearest {
                    u: s.u,
                    distance: s.distance,
                }
            })
            .collect();
        Ok((
            spline,
            ScaleFitReport {
                iterations: problem.evaluations,
                converged,
                termination,
                nearest,
                fold_free,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    /// A bent, twisted centre line of length 0.1 m (curvature κ0 falling to 0.2 κ0, bending
    /// plane turning by `twist`), as backbone points.
    pub(super) fn backbone(
        kappa0: f64,
        phi: f64,
        twist: f64,
        points: usize,
    ) -> (Vec<Point3>, UnitVector3) {
        let (pts, tans) = crate::integrate_profile(0.1, points, |s| {
            (kappa0 * (1.0 - 8.0 * s), phi + twist * s / 0.1)
        });
        let t = UnitVector3::new_normalize(*tans.last().unwrap());
        (pts, t)
    }

    /// The problem with its accepted state at `mu` (nearest points found from scratch).
    pub(super) fn problem_at(points: &[Point3], t: UnitVector3, mu: &Vector2<f64>) -> ScaleProblem {
        let length = crate::fit::polyline_length(points);
        let tip = *points.last().unwrap();
        let mut p = ScaleProblem::new(points, tip, t, length, 1e-14 * length);
        p.reparameterise(mu);
        p.mu = *mu;
        p.evaluate(mu, &Vector2::zeros());
        std::mem::swap(&mut p.current, &mut p.trial);
        p
    }

    /// The fit's optimum is a minimum: a pattern search around it does not lower the mean, and
    /// the least-squares optimum has a vanishing gradient.
    #[test]
    fn fit_is_a_minimum_on_twisted_shapes() {
        for &(kappa0, phi, twist) in &[
            (15.0, 0.5, 0.6),
            (5.0, -1.0, 1.5),
            (22.0, 2.0, 0.3),
            // Planar and nearly planar: the mean's minimum lies on kinks (with the kink model's
            // smooth part shifted instead of its eigenvalues clipped, the first two crawl along
            // a valley of kinks for 38 and 100 evaluations).
            (12.0, 3.0, 0.0),
            (20.0, 0.0, 0.0),
            (12.0, 1.0, 0.0),
            (3.0, 0.0, 0.02),
        ] {
            let (points, t) = backbone(kappa0, phi, twist, 50);
            let length = crate::fit::polyline_length(&points);
            let accuracy = 1e-9 * length;
            for objective in [Objective::MeanDeviation, Objective::LeastSquares] {
                let (h, report) = HermiteSpline::fit(&points, t, accuracy, objective).unwrap();
                assert!(report.converged, "{objective:?} on {kappa0}/{phi}/{twist}");
                assert!(
                    report.iterations <= 30,
                    "{objective:?} on {kappa0}/{phi}/{twist}: {} evaluations",
                    report.iterations
                );
                let f = |m0: f64, m1: f64| {
                    let s = HermiteSpline::new(h.tip(), h.tip_tangent(), m0, m1);
                    points
                        .iter()
                        .map(|p| {
                            let d = s.nearest(p, 1e-3 * accuracy).distance;
                            match objective {
                                Objective::MeanDeviation => d,
                                Objective::LeastSquares => d * d,
                            }
                        })
                        .sum::<f64>()
                };
                let best = f(h.m0(), h.m1());
                let mut step = 1e-2 * length;
                while step > 1e-8 * length {
                    for (a, b) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                        let v = f(h.m0() + a * step, h.m1() + b * step);
                        assert!(
                            v >= best * (1.0 - 1e-9),
                            "{objective:?} on {kappa0}/{phi}/{twist}: step {step:e} lowers {best:e} to {v:e}"
                        );
                    }
                    step *= 0.5;
                }
            }
        }
    }
    /// An S-shaped backbone whose mean wants m1 → 0: m1 ends at its bound and m0 is still the
    /// minimum along it (the held scale drops out of the step; left in, it would stop m0 5e-5
    /// relative short of the minimum, and the same shape turned about z would fit another m0).
    #[test]
    fn a_scale_at_its_bound_leaves_the_other_minimised() {
        let (pts, tans) = crate::integrate_profile(0.1, 30, |s| {
            (23.857_601_649_560_99 * (1.0 - 5.0 * s), -1.558 - 0.415 * s)
        });
        let t = UnitVector3::new_normalize(*tans.last().unwrap());
        let length = crate::fit::polyline_length(&pts);
        let accuracy = 1e-9 * length;
        let (h, report) = HermiteSpline::fit(&pts, t, accuracy, Objective::MeanDeviation).unwrap();
        assert_eq!(report.termination, TerminationReason::AtScaleBound);
        assert!(!report.converged);
        assert!(
            (h.m1() / length - (-MU_BOUND).exp()).abs() < 1e-12,
            "m1 {:e}",
            h.m1()
        );
        let f = |m0: f64| {
            let s = HermiteSpline::new(h.tip(), h.tip_tangent(), m0, h.m1());
            pts.iter()
                .map(|p| s.nearest(p, 1e-3 * accuracy).distance)
                .sum::<f64>()
        };
        let best = f(h.m0());
        let mut step = 1e-2 * h.m0();
        while step > 1e-9 * h.m0() {
            for v in [f(h.m0() + step), f(h.m0() - step)] {
                assert!(
                    v >= best * (1.0 - 1e-12),
                    "step {step:e} lowers {best:e} to {v:e}"
                );
            }
            step *= 0.5;
        }
    }
}
