//! The trust-region Newton solver of eq. 8 in the log-scales μ: Newton steps (or the kink
//! model's) no longer than a radius, accepted when they lower the objective; it says why it
//! stopped ([`TerminationReason`]).

use super::kink::{collect_kinks, solve_kink_model};
use super::objective::{Objective, ScaleProblem, Taylor};
use crate::fit::TerminationReason;
use nalgebra::{Matrix2, Vector2};

/// Scales beyond e^±8 of the length are never a sane actuator; clamping keeps exp finite.
pub(super) const MU_BOUND: f64 = 8.0;
/// Most objective evaluations per minimisation.
const MAX_EVALUATIONS: usize = 100;
/// Stop when the predicted remaining decrease is below this fraction of the objective.
const DECREMENT_TOL: f64 = 1e-13;
/// A failed step whose predicted decrease is below this fraction of the objective ends the
/// minimisation: the objective is not evaluated more accurately than that.
const NOISE_TOL: f64 = 1e-10;
/// The least-squares phase that starts the mean's stops at this relative decrement.
const LEAST_SQUARES_START_TOL: f64 = 1e-2;

impl ScaleProblem {
    /// Minimises `objective` from the current iterate; returns why it stopped. The mean starts
    /// from the least-squares optimum, which is near it: its kinks then lie within reach of a
    /// few steps.
    pub(super) fn minimise(&mut self, objective: Objective) -> TerminationReason {
        self.reparameterise(&self.mu.clone());
        let mut at = self.evaluate(&self.mu.clone(), &Vector2::zeros());
        std::mem::swap(&mut self.current, &mut self.trial);
        match objective {
            Objective::LeastSquares => self.newton(Objective::LeastSquares, &mut at, DECREMENT_TOL),
            Objective::MeanDeviation => {
                self.newton(Objective::LeastSquares, &mut at, LEAST_SQUARES_START_TOL);
                self.newton(Objective::MeanDeviation, &mut at, DECREMENT_TOL)
            }
        }
    }

    /// The step from the expansion `here` within `radius`: the (shifted) Newton step, or with
    /// `use_kinks` the kink model's step where a capped Newton step would cross kinks; with its
    /// predicted decrease and whether that is already below `tol` of the objective.
    fn propose(
        &mut self,
        here: &Taylor,
        radius: f64,
        tol: f64,
        use_kinks: bool,
    ) -> Result<Proposal, TerminationReason> {
        let scale = here.h[(0, 0)]
            .abs()
            .max(here.h[(1, 1)].abs())
            .max(f64::MIN_POSITIVE);
        // A scale at its bound whose gradient points outward stays there: the step and its
        // convergence test are those of the other scale alone.
        let held = held_at_bound(&self.mu, &here.g, self.mu_max);
        let (g, h) = reduce(&here.g, &here.h, held, scale);
        // Levenberg–Marquardt damping only where H is not positive definite.
        let shift = definite_shift(&h, scale);
        let Some(inv) = (h + Matrix2::identity() * shift).try_inverse() else {
            return Err(TerminationReason::SingularHessian);
        };
        let mut step = -(inv * g);
        self.kinks.clear();
        if use_kinks {
            let capped = if step.amax() > radius {
                step * (radius / step.amax())
            } else {
                step
            };
            collect_kinks(&self.current, &capped, &mut self.kinks);
        }
        if !self.kinks.is_empty() {
            return Ok(self.kink_step(here, held, scale, radius, tol));
        }
        // The Newton decrement ½gᵀH⁻¹g (H positive definite).
        let converged = shift == 0.0 && -0.5 * g.dot(&step) <= tol * here.f;
        if step.amax() > radius {
            step *= radius / step.amax();
        }
        let predicted = -(g.dot(&step) + 0.5 * step.dot(&(h * step)));
        Ok(Proposal {
            step,
            predicted,
            converged,
        })
    }

    /// The step of the kink model: the kinks' distances modelled exactly to first order, the
    /// rest by its quadratic model, within `radius`.
    fn kink_step(
        &mut self,
        here: &Taylor,
        held: [bool; 2],
        scale: f64,
        radius: f64,
        tol: f64,
    ) -> Proposal {
        // The smooth part: everything but the kinks' distance models (their remaining
        // curvature stays in H).
        let mut g = here.g;
        let mut h = here.h;
        let columns = self.current.columns();
        for (i, _) in &self.kinks {
            let s = columns.state(*i);
            g -= s.grad;
            if s.distance > 0.0 {
                h -= s.cone * s.cone.transpose() / s.distance;
            }
        }
        // A held scale drops out of the model: no gradient, no coupling, no kink moves with it.
        let (g, h) = reduce(&g, &h, held, scale);
        for (_, k) in &mut self.kinks {
            for (i, _) in held.iter().enumerate().filter(|(_, &hold)| hold) {
                k.j.set_column(i, &Vector2::zeros());
            }
        }
        // A positive definite smooth part keeps the model convex (the norms alone are flat
        // along their kinks): its eigenvalues are raised to a floor, not shifted all alike —
        // the norms bound the model, and an isotropic shift would damp every direction (with a
        // concave smooth part, as the distances from the concave side have, the steps would
        // crawl along a valley of kinks at a fixed length).
        let mut step = solve_kink_model(
            &g,
            &convex_clip(&h, scale),
            &self.kinks,
            radius,
            1e-3 * self.accuracy,
            &mut self.kink_columns,
        );
        let kinks = &self.kinks;
        // Not past the radius (the model is convex: a shorter step still descends).
        if step.amax() > radius {
            step *= radius / step.amax();
        }
        let model = |x: &Vector2<f64>| {
            g.dot(x)
                + 0.5 * x.dot(&(h * x))
                + kinks
                    .iter()
                    .map(|(_, k)| (k.w + k.j * x).norm())
                    .sum::<f64>()
        };
        let predicted = model(&Vector2::zeros()) - model(&step);
        Proposal {
            step,
            predicted,
            converged: predicted <= tol * here.f,
        }
    }

    /// Damped Newton on `objective` from the current iterate, whose expansions are `at`, until
    /// the predicted decrease is below `tol` of the objective; returns why it stopped.
    fn newton(
        &mut self,
        objective: Objective,
        at: &mut [Taylor; 2],
        tol: f64,
    ) -> TerminationReason {
        let which = match objective {
            Objective::LeastSquares => 0,
            Objective::MeanDeviation => 1,
        };
        // Longest step (∞-norm in μ): at most a factor e in the scales; cut after a failed step.
        let mut radius: f64 = 0.3;
        let use_kinks = objective == Objective::MeanDeviation;
        while self.evaluations < MAX_EVALUATIONS {
            let here = at[which];
            let proposal = match self.propose(&here, radius, tol, use_kinks) {
                Ok(p) => p,
                Err(reason) => return reason,
            };
            if proposal.converged {
                return TerminationReason::Converged;
            }
            let predicted = proposal.predicted;
            let mu_trial = (self.mu + proposal.step).map(|v| v.clamp(-MU_BOUND, self.mu_max));
            if mu_trial == self.mu {
                // Held at the scales' bound, or a step below the resolution of μ.
                return if self.at_bound() {
                    TerminationReason::AtScaleBound
                } else {
                    TerminationReason::Converged
                };
            }
            let step = mu_trial - self.mu;
            let trial = self.evaluate(&mu_trial, &step);
            let actual = here.f - trial[which].f;
            let length = step.amax();
            if actual > 0.0 {
                let rho = actual / predicted.max(f64::MIN_POSITIVE);
                self.mu = mu_trial;
                *at = trial;
                std::mem::swap(&mut self.current, &mut self.trial);
                // A full (uncapped) step that gained less than the tolerance, as its model
                // predicted to 10 %: Newton's method is in its quadratic regime (or the kink
                // model at its vertex), and what remains is far below the tolerance.
                if (rho - 1.0).abs() <= 0.1
                    && length < 0.999 * radius
                    && actual <= tol.max(NOISE_TOL) * here.f
                {
                    return TerminationReason::Converged;
                }
                if rho > 0.75 {
                    radius = (2.0 * radius).min(1.0);
                } else if rho < 0.25 {
                    radius = 0.5 * length;
                }
            } else {
                if predicted <= tol.max(NOISE_TOL) * here.f {
                    // A step that fails where the model promises less than the objective's
                    // evaluation noise (the projections' accuracy, round-off in the sums): the
                    // current iterate is the minimum to that noise.
                    return TerminationReason::NoiseFloor;
                }
                // The minimum of the quadratic through f(0), f'(0) ≈ −predicted-ish slope and
                // f(step): backtracking by a factor in [0.1, 0.5].
                let slope = -here.g.dot(&step).abs().max(predicted);
                let t = -slope / (2.0 * (-actual - slope));
                radius = t.clamp(0.1, 0.5) * length;
            }
        }
        TerminationReason::MaxIterations
    }
}

impl ScaleProblem {
    /// Whether a log-scale sits at a bound of its box [−[`MU_BOUND`], `mu_max`].
    pub(super) fn at_bound(&self) -> bool {
        self.mu.iter().any(|&m| m <= -MU_BOUND || m >= self.mu_max)
    }
}

/// Which log-scales sit at a bound of their box [−[`MU_BOUND`], `mu_max`] with the gradient `g`
/// pushing them further out (a descent step would leave the box there).
fn held_at_bound(mu: &Vector2<f64>, g: &Vector2<f64>, mu_max: f64) -> [bool; 2] {
    [0, 1].map(|i| (mu[i] <= -MU_BOUND && g[i] > 0.0) || (mu[i] >= mu_max && g[i] < 0.0))
}

/// The expansion `g`, `h` with the `held` coordinates removed: no gradient, no coupling, and
/// `scale` on their diagonal (so a Newton step leaves them exactly where they are).
fn reduce(
    g: &Vector2<f64>,
    h: &Matrix2<f64>,
    held: [bool; 2],
    scale: f64,
) -> (Vector2<f64>, Matrix2<f64>) {
    let (mut g, mut h) = (*g, *h);
    for i in (0..2).filter(|&i| held[i]) {
        g[i] = 0.0;
        h[(0, 1)] = 0.0;
        h[(1, 0)] = 0.0;
        h[(i, i)] = scale;
    }
    (g, h)
}

/// A trial step in μ, the decrease its model predicts, and whether that prediction already
/// meets the tolerance.
struct Proposal {
    step: Vector2<f64>,
    predicted: f64,
    converged: bool,
}

/// The least λ ≥ 0 that makes `h + λI` positive definite, with a margin of 1e-3·`scale` when a
/// shift is needed at all.
pub(super) fn definite_shift(h: &Matrix2<f64>, scale: f64) -> f64 {
    let (a, b, c) = (h[(0, 0)], h[(0, 1)], h[(1, 1)]);
    let eig_min = 0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt();
    if eig_min <= 1e-10 * scale {
        1e-3 * scale - eig_min
    } else {
        0.0
    }
}

/// `h` (symmetric) with its eigenvalues raised to at least 1e-6·`scale`: positive definite,
/// and unchanged along the directions where it already was.
fn convex_clip(h: &Matrix2<f64>, scale: f64) -> Matrix2<f64> {
    let floor = 1e-6 * scale;
    let eigen = nalgebra::SymmetricEigen::new(*h);
    if eigen.eigenvalues.iter().all(|&l| l >= floor) {
        return *h;
    }
    let clipped = eigen.eigenvalues.map(|l| l.max(floor));
    eigen.eigenvectors * Matrix2::from_diagonal(&clipped) * eigen.eigenvectors.transpose()
}
