//! The cubic Hermite spline configuration (paper Section III.A, eqs. 2–8).

use crate::curve::nearest_by_newton;
use crate::{Curve, FitError, Nearest, Point3, UnitVector3, Vector3};
use nalgebra::{Matrix2, Vector2};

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
    /// Evaluations of the objective with its gradient and Hessian (projections of all the
    /// points), both phases.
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
    /// minimise the mean deviation from `backbone` (paper eq. 8) — or, with
    /// [`Objective::LeastSquares`], the sum of squared deviations — by Newton's method with the
    /// exact Hessian.
    ///
    /// **Deviations.** dᵢ(m) = min_u |x(u, m) − qᵢ| is the distance of backbone point qᵢ to the
    /// spline itself. Its nearest parameter uᵢ* is found by Newton's method on
    /// ψ_u = (x − qᵢ)·x_u = 0 (ψ = ½|x − qᵢ|²) to `accuracy` `[m]`, warm-started from the
    /// previous iterate's uᵢ* moved by the first-order prediction ∂uᵢ*/∂μ·Δμ (one or two Newton
    /// steps), with the full search of [`Curve::nearest`] as the fallback; the very first
    /// guesses are the points' chord-length positions mapped onto the starting spline's length.
    ///
    /// **Derivatives.** The scales are optimised as `m = ℓ·exp(μ)`, ℓ the backbone's polyline
    /// length, which keeps them positive. The spline (eqs. 2–7) is linear in m: x_μ0 = m0·h2(u)·ẑ,
    /// x_μ1 = m1·h3(u)·v̂1, x_μu = (m0·h2'(u)·ẑ, m1·h3'(u)·v̂1), x_μkμk = x_μk, x_μ0μ1 = 0. For the
    /// minimum over u the envelope theorem gives ∇ψ* = r·x_μ (r = x(u*) − qᵢ), and the Hessian of
    /// a min-function is ∇²ψ* = ψ_μμ − ψ_μu ψ_μuᵀ / ψ_uu, with ψ_μμ = x_μᵀx_μ + diag(r·x_μ),
    /// ψ_μu = x_μᵀx_u + r·x_μu, ψ_uu = x_u·x_u + r·x_uu (and ∂u*/∂μ = −ψ_μu / ψ_uu). The
    /// least-squares objective Σ dᵢ² = Σ 2ψᵢ* is smooth. For the mean, ∇dᵢ = e·x_μ
    /// (e = r/dᵢ) and ∇²dᵢ = (∇²ψ* − ∇dᵢ∇dᵢᵀ)/dᵢ (the φ_μμ − φ_μu φ_uu⁻¹ φ_uμ of φ = |x − qᵢ|)
    /// is evaluated without cancellation as (b·x_μ)(b·x_μ)ᵀ/dᵢ plus bounded terms, b = e × x̂_u
    /// the binormal of the normal plane: only the cone of dᵢ about its kink (where the spline
    /// passes through qᵢ) has a 1/dᵢ. A point whose nearest point is an end of the spline (the
    /// base, the tip) has a distance independent of m.
    ///
    /// **Kinks.** A planar shape (an exact arc) has its mean minimum on such kinks, as an L1 fit
    /// does, and a quadratic model cannot find it. So points whose offset a step changes by more
    /// than half their distance are modelled exactly to first order, dᵢ ≈ |wᵢ + Jᵢ·Δμ| with
    /// wᵢ = (dᵢ, 0) and Jᵢ = [∇dᵢᵀ; (b·x_μ)ᵀ] in the normal plane, the rest by its quadratic
    /// model; this small convex model is minimised by Newton on √(|v|² + η²) with η lowered to
    /// 1e-3·`accuracy`.
    ///
    /// **Solver.** From `m0 = m1 = ℓ` (exact for a straight actuator and close for arcs: the
    /// classic cubic arc of angle θ has m = 4r·tan(θ/4) ≈ ℓ), Newton steps on Σ dᵢ² to 1e-6
    /// (the mean's minimum is near: its mean is within about 1 %), then on the mean itself.
    /// Steps are Newton steps (Hessian shifted where not positive definite), no longer than a
    /// radius that is cut by quadratic backtracking after a failed step and doubled (up to a
    /// factor e in the scales) after a well-predicted one, so every accepted step lowers the
    /// objective and the last steps converge quadratically. It stops when the predicted
    /// remaining decrease (the Newton decrement ½∇FᵀH⁻¹∇F, or the kink model's decrease) is
    /// below 1e-13 of the objective: the objective is then within about 1e-13 relative of its
    /// (local) minimum. A pattern search around the result on 120 twisted shapes and 12 exact
    /// arcs lowered the mean by at most 1.2e-9 relative. `iterations` counts evaluations of the
    /// objective with its gradient and Hessian (one projection of every point each: typically
    /// 5–10 for the mean, 4–8 for least squares; more on near-planar shapes whose mean minimum
    /// lies on many kinks); nothing is allocated per iteration.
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
        let mut problem = ScaleProblem::new(backbone, tip, tip_tangent, length, accuracy);
        let mut converged = problem.minimise(objective);
        let spline = problem.spline(&problem.mu);
        // The distances only see the curve near the backbone points; a spline that runs far
        // away between them (a backbone that does not start at the clamped base, say) is not a
        // converged fit of this actuator.
        if spline.arclen(1e-9 * length) > 3.0 * length {
            converged = false;
        }
        if !spline.m0.is_finite() || !spline.m1.is_finite() {
            return Err(FitError::NotConverged {
                iterations: problem.evaluations,
                reason: "the tangent scales are not finite".into(),
            });
        }
        let nearest = problem
            .current
            .iter()
            .map(|s| Nearest {
                u: s.u,
                distance: s.distance,
            })
            .collect();
        Ok((
            spline,
            ScaleFitReport {
                iterations: problem.evaluations,
                converged,
                nearest,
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

impl HermiteSpline {
    /// Position, first and second derivative at `u` in one pass.
    #[inline]
    fn jet(&self, u: f64) -> (Vector3, Vector3, Vector3) {
        let c3u = self.c3 * u;
        (
            ((c3u + self.c2) * u + self.c1) * u,
            (c3u * 3.0 + self.c2 * 2.0) * u + self.c1,
            c3u * 6.0 + self.c2 * 2.0,
        )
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
    /// The mean deviation, Σ dᵢ / N (DESIGN.md's definition; the default). Two phases: least
    /// squares, then the mean from there.
    #[default]
    MeanDeviation,
    /// The sum of squared deviations, Σ dᵢ² (what a least-squares solver does with the vector of
    /// distances, as the paper's MATLAB fit did); about twice as fast, with a mean deviation up to
    /// about 1 % higher.
    LeastSquares,
}

/// One backbone point's state in the scale fit: its nearest point, how that moves with μ, and
/// the first-order model of its offset from the spline.
#[derive(Clone, Copy, Debug, Default)]
struct PointState {
    /// Nearest parameter u*.
    u: f64,
    /// Distance to the nearest point `[m]`.
    distance: f64,
    /// ∂u*/∂μ, for predicting u* at the next trial point.
    du_dmu: [f64; 2],
    /// ∇d = e·x_μ `[m]`: the offset's rate along e = (x − q)/d.
    grad: Vector2<f64>,
    /// b·x_μ `[m]`: the offset's rate along the binormal b = e × x̂_u of the normal plane.
    cone: Vector2<f64>,
}

/// Objective value, gradient and Hessian in μ.
#[derive(Clone, Copy, Debug)]
struct Taylor {
    f: f64,
    g: Vector2<f64>,
    h: Matrix2<f64>,
}

/// The minimisation problem of eq. 8 in the log-scales μ = ln(m/ℓ).
struct ScaleProblem<'a> {
    points: &'a [Point3],
    tip: Point3,
    tip_tangent: UnitVector3,
    length: f64,
    accuracy: f64,
    /// The accepted iterate.
    mu: Vector2<f64>,
    /// Nearest points at the accepted iterate.
    current: Vec<PointState>,
    /// Nearest points at the trial iterate.
    trial: Vec<PointState>,
    /// Objective evaluations (with gradient and Hessian) so far.
    evaluations: usize,
    /// Scratch: the points modelled near their kinks in the current step.
    kinks: Vec<(usize, Kink)>,
}

/// Scales beyond e^±8 of the length are never a sane actuator; clamping keeps exp finite.
const MU_BOUND: f64 = 8.0;
/// Most objective evaluations per minimisation.
const MAX_EVALUATIONS: usize = 100;
/// Stop when the predicted remaining decrease is below this fraction of the objective.
const DECREMENT_TOL: f64 = 1e-13;
/// The least-squares phase that starts the mean's stops at this relative decrement.
const LEAST_SQUARES_START_TOL: f64 = 1e-6;

/// A point modelled near its kink: distance ≈ |w + J·δ|, w = (d, 0), J = [∇dᵀ; (b·x_μ)ᵀ].
#[derive(Clone, Copy, Debug, Default)]
struct Kink {
    w: Vector2<f64>,
    j: Matrix2<f64>,
}

impl<'a> ScaleProblem<'a> {
    fn new(
        points: &'a [Point3],
        tip: Point3,
        tip_tangent: UnitVector3,
        length: f64,
        accuracy: f64,
    ) -> Self {
        // First guesses: the points' chord-length positions along the backbone.
        let mut acc = 0.0;
        let mut prev = points[0];
        let current: Vec<PointState> = points
            .iter()
            .map(|p| {
                acc += (p - prev).norm();
                prev = *p;
                PointState {
                    u: acc / length,
                    ..Default::default()
                }
            })
            .collect();
        ScaleProblem {
            points,
            tip,
            tip_tangent,
            length,
            accuracy,
            mu: Vector2::zeros(),
            trial: current.clone(),
            kinks: Vec::with_capacity(current.len()),
            current,
            evaluations: 0,
        }
    }

    /// First guesses of the nearest parameters on the spline of `mu`: each point's
    /// chord-length position along the backbone (in `self.current[i].u`, a fraction of ℓ)
    /// mapped to the parameter at the same fraction of the spline's own length (a 32-chord
    /// polyline of it), so that Newton starts near the nearest point.
    fn reparameterise(&mut self, mu: &Vector2<f64>) {
        const CHORDS: usize = 32;
        let spline = self.spline(mu);
        let mut cumulative = [0.0; CHORDS + 1];
        let mut prev = Vector3::zeros();
        for (k, c) in cumulative.iter_mut().enumerate().skip(1) {
            let x = spline.jet(k as f64 / CHORDS as f64).0;
            *c = (x - prev).norm();
            prev = x;
        }
        for k in 1..=CHORDS {
            cumulative[k] += cumulative[k - 1];
        }
        let total = cumulative[CHORDS];
        if total.is_nan() || total <= 0.0 {
            return;
        }
        let mut k = 0;
        for s in self.current.iter_mut() {
            let target = s.u * total;
            while k < CHORDS - 1 && cumulative[k + 1] < target {
                k += 1;
            }
            let span = cumulative[k + 1] - cumulative[k];
            let w = if span > 0.0 {
                ((target - cumulative[k]) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            s.u = (k as f64 + w) / CHORDS as f64;
        }
    }

    fn spline(&self, mu: &Vector2<f64>) -> HermiteSpline {
        HermiteSpline::new(
            self.tip,
            self.tip_tangent,
            self.length * mu.x.exp(),
            self.length * mu.y.exp(),
        )
    }

    /// Projects every point on the spline of `mu` (warm-started from `self.current`, moved by
    /// `step` = `mu` − the current iterate) into `self.trial`, and returns both objectives with
    /// their gradients and Hessians there: (Σ dᵢ², Σ dᵢ).
    fn evaluate(&mut self, mu: &Vector2<f64>, step: &Vector2<f64>) -> [Taylor; 2] {
        self.evaluations += 1;
        let spline = self.spline(mu);
        let (m0, m1) = (spline.m0, spline.m1);
        let t1 = self.tip_tangent.into_inner();
        let zero = Taylor {
            f: 0.0,
            g: Vector2::zeros(),
            h: Matrix2::zeros(),
        };
        let (mut ls, mut mean) = (zero, zero);
        for ((q, old), new) in self
            .points
            .iter()
            .zip(&self.current)
            .zip(self.trial.iter_mut())
        {
            let guess = old.u + old.du_dmu[0] * step.x + old.du_dmu[1] * step.y;
            let (u, x, xu, xuu) = project(&spline, q, guess.clamp(0.0, 1.0), self.accuracy);
            let r = x - q.coords;
            let d = r.norm();
            *new = PointState {
                u,
                distance: d,
                ..Default::default()
            };
            ls.f += d * d;
            mean.f += d;
            if let Some((grad, cone, du, rest)) = point_terms(u, &r, d, &xu, &xuu, m0, m1, &t1) {
                new.grad = grad;
                new.cone = cone;
                new.du_dmu = [du.x, du.y];
                // ∇d² = 2d∇d, ∇²d² = 2(∇d∇dᵀ + d∇²d), d∇²d = (b·x_μ)(b·x_μ)ᵀ + d·rest.
                let cc = cone * cone.transpose();
                ls.g += grad * (2.0 * d);
                ls.h += (grad * grad.transpose() + cc + rest * d) * 2.0;
                mean.g += grad;
                mean.h += rest;
                if d > 0.0 {
                    mean.h += cc / d;
                }
            }
        }
        [ls, mean]
    }

    /// Collects into `self.kinks` (indices into `self.current`) the points to model by their
    /// exact distance model for the step `step`: those whose offset the step changes by more
    /// than half their distance to first order (|J·δ| > d/2), where the quadratic model of the
    /// distance is poor and a kink may be crossed.
    fn collect_kinks(&mut self, step: &Vector2<f64>) {
        self.kinks.clear();
        for (i, s) in self.current.iter().enumerate() {
            let moved = Vector2::new(s.grad.dot(step), s.cone.dot(step));
            if moved != Vector2::zeros() && moved.norm() > 0.5 * s.distance {
                self.kinks.push((
                    i,
                    Kink {
                        w: Vector2::new(s.distance, 0.0),
                        j: Matrix2::new(s.grad.x, s.grad.y, s.cone.x, s.cone.y),
                    },
                ));
            }
        }
    }

    /// Minimises `objective` from the current iterate; returns whether the convergence test was
    /// met. The mean starts from the least-squares optimum, which is near it: its kinks then lie
    /// within reach of a few steps.
    fn minimise(&mut self, objective: Objective) -> bool {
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

    /// Damped Newton on `objective` from the current iterate, whose expansions are `at`, until
    /// the predicted decrease is below `tol` of the objective; returns whether it got there.
    fn newton(&mut self, objective: Objective, at: &mut [Taylor; 2], tol: f64) -> bool {
        let which = match objective {
            Objective::LeastSquares => 0,
            Objective::MeanDeviation => 1,
        };
        // Longest step (∞-norm in μ): at most a factor e in the scales; cut after a failed step.
        let mut radius: f64 = 0.3;
        let eta_min = 1e-3 * self.accuracy;
        let use_kinks = objective == Objective::MeanDeviation;
        while self.evaluations < MAX_EVALUATIONS {
            let here = at[which];
            let scale = here.h[(0, 0)]
                .abs()
                .max(here.h[(1, 1)].abs())
                .max(f64::MIN_POSITIVE);
            // Levenberg–Marquardt damping only where H is not positive definite.
            let shift = definite_shift(&here.h, scale);
            let Some(inv) = (here.h + Matrix2::identity() * shift).try_inverse() else {
                return false;
            };
            let mut step = -(inv * here.g);
            self.kinks.clear();
            if use_kinks {
                let capped = if step.amax() > radius {
                    step * (radius / step.amax())
                } else {
                    step
                };
                self.collect_kinks(&capped);
            }
            let n_kinks = self.kinks.len();
            let (predicted, converged);
            if n_kinks == 0 {
                // The Newton decrement ½gᵀH⁻¹g (H positive definite).
                converged = shift == 0.0 && -0.5 * here.g.dot(&step) <= tol * here.f;
                if step.amax() > radius {
                    step *= radius / step.amax();
                }
                predicted = -(here.g.dot(&step) + 0.5 * step.dot(&(here.h * step)));
            } else {
                // The smooth part: everything but the kinks' distance models (their remaining
                // curvature stays in H).
                let mut g = here.g;
                let mut h = here.h;
                for (i, _) in &self.kinks {
                    let s = &self.current[*i];
                    g -= s.grad;
                    if s.distance > 0.0 {
                        h -= s.cone * s.cone.transpose() / s.distance;
                    }
                }
                let kinks = &self.kinks;
                // A positive definite smooth part keeps the model convex (the norms alone are
                // flat along their kinks).
                let shift = definite_shift(&h, scale);
                step = solve_kink_model(
                    &g,
                    &(h + Matrix2::identity() * shift),
                    kinks,
                    radius,
                    eta_min,
                );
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
                predicted = model(&Vector2::zeros()) - model(&step);
                converged = predicted <= tol * here.f;
            }
            if converged {
                return true;
            }
            let mu_trial = (self.mu + step).map(|v| v.clamp(-MU_BOUND, MU_BOUND));
            if mu_trial == self.mu {
                return true;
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
                if rho > 0.75 {
                    radius = (2.0 * radius).min(1.0);
                } else if rho < 0.25 {
                    radius = 0.5 * length;
                }
            } else {
                if predicted <= tol * here.f {
                    // The decrease is below round-off: the current iterate is the minimum.
                    return true;
                }
                // The minimum of the quadratic through f(0), f'(0) ≈ −predicted-ish slope and
                // f(step): backtracking by a factor in [0.1, 0.5].
                let slope = -here.g.dot(&step).abs().max(predicted);
                let t = -slope / (2.0 * (-actual - slope));
                radius = t.clamp(0.1, 0.5) * length;
            }
        }
        false
    }
}

/// The least λ ≥ 0 that makes `h + λI` positive definite, with a margin of 1e-3·`scale` when a
/// shift is needed at all.
fn definite_shift(h: &Matrix2<f64>, scale: f64) -> f64 {
    let (a, b, c) = (h[(0, 0)], h[(0, 1)], h[(1, 1)]);
    let eig_min = 0.5 * (a + c) - (0.25 * (a - c) * (a - c) + b * b).sqrt();
    if eig_min <= 1e-10 * scale {
        1e-3 * scale - eig_min
    } else {
        0.0
    }
}

/// `(∇d, b·x_μ, ∂u*/∂μ, ∇²d − (b·x_μ)(b·x_μ)ᵀ/d)` of one point (see [`point_terms`]).
type PointTerms = (Vector2<f64>, Vector2<f64>, Vector2<f64>, Matrix2<f64>);

/// One point's derivatives for the mean at its nearest point u (offset r = x − q, d = |r|,
/// x_u, x_uu): `(∇d, b·x_μ, ∂u*/∂μ, ∇²d − (b·x_μ)(b·x_μ)ᵀ/d)`, the last free of the 1/d of the
/// cone (see [`HermiteSpline::fit`]); `None` at an end of the spline, where d does not depend
/// on m.
#[allow(clippy::too_many_arguments)]
#[inline]
fn point_terms(
    u: f64,
    r: &Vector3,
    d: f64,
    xu: &Vector3,
    xuu: &Vector3,
    m0: f64,
    m1: f64,
    t1: &Vector3,
) -> Option<PointTerms> {
    if u <= 0.0 || u >= 1.0 {
        return None;
    }
    let tt = xu.norm_squared();
    if tt <= 0.0 {
        return None;
    }
    // The normal plane's basis: e along the offset (any normal if the point is on the curve),
    // b = e × x̂_u.
    let tangent = xu / tt.sqrt();
    let e = if d > 0.0 {
        r / d
    } else {
        let any = if tangent.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        (any - tangent * tangent.dot(&any)).normalize()
    };
    let b = e.cross(&tangent);
    // x_μ = (a0 ẑ, a1 v̂1), x_μu = (b0 ẑ, b1 v̂1).
    let (u2, u3) = (u * u, u * u * u);
    let a0 = m0 * (u - 2.0 * u2 + u3);
    let a1 = m1 * (u3 - u2);
    let b0 = m0 * (1.0 - 4.0 * u + 3.0 * u2);
    let b1 = m1 * (3.0 * u2 - 2.0 * u);
    let (et, bt, ut) = (e.dot(t1), b.dot(t1), xu.dot(t1));
    let grad = Vector2::new(a0 * e.z, a1 * et);
    let cone = Vector2::new(a0 * b.z, a1 * bt);
    let p = Vector2::new(a0 * xu.z, a1 * ut);
    let k = Vector2::new(b0 * e.z, b1 * et);
    let cu = e.dot(xuu);
    let mut psi_uu = tt + d * cu;
    if psi_uu <= 1e-3 * tt {
        // Not a strict minimum in u (a focal point): keep the model bounded.
        psi_uu = 1e-3 * tt;
    }
    let psi_muu = p + k * d;
    let du = -psi_muu / psi_uu;
    let pk = p * k.transpose();
    let rest = (p * p.transpose() * cu - (pk + pk.transpose() + k * k.transpose() * d) * tt)
        / (tt * psi_uu)
        + Matrix2::from_diagonal(&grad);
    Some((grad, cone, du, rest))
}

/// Minimises the local model gᵀδ + ½δᵀHδ + Σₖ |wₖ + Jₖδ| over |δ|∞ ≤ `radius`: Newton on the
/// smoothed norms √(|v|² + η²) (its Hessian shifted where it is not positive definite, steps
/// kept inside the box, backtracking on the model), η lowered tenfold each time Newton has
/// converged, down to `eta_min`. The model is a few 2×2 operations per kink: cheap next to a
/// projection of the points.
fn solve_kink_model(
    g: &Vector2<f64>,
    h: &Matrix2<f64>,
    kinks: &[(usize, Kink)],
    radius: f64,
    eta_min: f64,
) -> Vector2<f64> {
    let value = |x: &Vector2<f64>, eta2: f64| {
        g.dot(x)
            + 0.5 * x.dot(&(h * x))
            + kinks
                .iter()
                .map(|(_, k)| ((k.w + k.j * x).norm_squared() + eta2).sqrt())
                .sum::<f64>()
    };
    let mut x = Vector2::zeros();
    let mut eta = kinks
        .iter()
        .map(|(_, k)| k.w.norm())
        .fold(eta_min, f64::max);
    for _ in 0..60 {
        let eta2 = eta * eta;
        let mut grad = g + h * x;
        let mut hess = *h;
        for (_, k) in kinks {
            let v = k.w + k.j * x;
            let phi = (v.norm_squared() + eta2).sqrt();
            let jtv = k.j.transpose() * v;
            grad += jtv / phi;
            hess += (k.j.transpose() * k.j) / phi - jtv * jtv.transpose() / (phi * phi * phi);
        }
        let scale = hess[(0, 0)]
            .abs()
            .max(hess[(1, 1)].abs())
            .max(f64::MIN_POSITIVE);
        let shift = definite_shift(&hess, scale);
        let Some(inv) = (hess + Matrix2::identity() * shift).try_inverse() else {
            break;
        };
        let mut s = -(inv * grad);
        // Stay inside the box |x|∞ ≤ radius.
        let mut room = f64::INFINITY;
        for i in 0..2 {
            if s[i] > 0.0 {
                room = room.min((radius - x[i]) / s[i]);
            } else if s[i] < 0.0 {
                room = room.min((-radius - x[i]) / s[i]);
            }
        }
        let decrement = -grad.dot(&s);
        if room < 1.0 {
            s *= room.max(0.0);
        }
        if decrement <= 1e-3 * eta || s.amax() == 0.0 {
            if eta <= eta_min {
                break;
            }
            eta = (eta * 0.1).max(eta_min);
            continue;
        }
        let f0 = value(&x, eta2);
        let slope = grad.dot(&s);
        let mut t = 1.0;
        while t > 1e-12 && value(&(x + s * t), eta2) > f0 + 0.25 * t * slope {
            t *= 0.5;
        }
        if t <= 1e-12 {
            if eta <= eta_min {
                break;
            }
            eta = (eta * 0.1).max(eta_min);
            continue;
        }
        x += s * t;
    }
    x
}

/// The nearest point of `spline` to `p` by Newton's method from `u_guess`, with the position and
/// its first two derivatives there: `(u, x, x_u, x_uu)` (x as a vector from the origin). If
/// Newton wanders more than 0.1 from the guess, does not converge in 8 steps, or ends where the
/// distance is not a local minimum, the full search of [`Curve::nearest`] decides. Newton stops
/// after a step that moves the point by less than `accuracy` `[m]`.
#[inline]
fn project(
    spline: &HermiteSpline,
    p: &Point3,
    u_guess: f64,
    accuracy: f64,
) -> (f64, Vector3, Vector3, Vector3) {
    let mut u = u_guess;
    for _ in 0..8 {
        let (x, d1, d2) = spline.jet(u);
        let e = x - p.coords;
        let g = e.dot(&d1);
        let dg = d1.norm_squared() + e.dot(&d2);
        if dg.is_nan() || dg <= 0.0 {
            break;
        }
        let next = (u - g / dg).clamp(0.0, 1.0);
        let step = (next - u).abs() * d1.norm();
        if step < accuracy {
            // At an end, Newton pushes outward (g ≥ 0 at 0, g ≤ 0 at 1) by construction.
            if next == u {
                return (u, x, d1, d2);
            }
            let (x, d1, d2) = spline.jet(next);
            return (next, x, d1, d2);
        }
        u = next;
        if (u - u_guess).abs() > 0.1 {
            break;
        }
    }
    let u = nearest_by_newton(spline, p, accuracy).u;
    let (x, d1, d2) = spline.jet(u);
    (u, x, d1, d2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A bent, twisted centre line of length 0.1 m (curvature κ0 falling to 0.2 κ0, bending
    /// plane turning by `twist`), as backbone points.
    fn backbone(kappa0: f64, phi: f64, twist: f64, points: usize) -> (Vec<Point3>, UnitVector3) {
        let (pts, tans) = crate::integrate_profile(0.1, points, |s| {
            (kappa0 * (1.0 - 8.0 * s), phi + twist * s / 0.1)
        });
        let t = UnitVector3::new_normalize(*tans.last().unwrap());
        (pts, t)
    }

    /// The problem with its accepted state at `mu` (nearest points found from scratch).
    fn problem_at<'a>(points: &'a [Point3], t: UnitVector3, mu: &Vector2<f64>) -> ScaleProblem<'a> {
        let length: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let tip = *points.last().unwrap();
        let mut p = ScaleProblem::new(points, tip, t, length, 1e-14 * length);
        p.reparameterise(mu);
        p.mu = *mu;
        p.evaluate(mu, &Vector2::zeros());
        std::mem::swap(&mut p.current, &mut p.trial);
        p
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// The analytic gradients and Hessians of Σ dᵢ² and Σ dᵢ in μ (envelope theorem and the
        /// Hessian of a min-function), and ∂uᵢ*/∂μ, match central differences.
        #[test]
        fn derivatives_match_finite_differences(
            kappa0 in 2.0f64..25.0,
            phi in -3.0f64..3.0,
            twist in 0.2f64..2.0,
            mu0 in -0.4f64..0.4,
            mu1 in -0.4f64..0.4,
        ) {
            let (points, t) = backbone(kappa0, phi, twist, 30);
            let mu = Vector2::new(mu0, mu1);
            let mut p = problem_at(&points, t, &mu);
            // Away from kinks: every interior point well off the spline at this μ.
            let length = p.length;
            let n = p.current.len();
            let min_d = p.current[1..n - 1].iter().map(|s| s.distance).fold(f64::INFINITY, f64::min);
            prop_assume!(min_d > 1e-4 * length);
            let at = p.evaluate(&mu, &Vector2::zeros());
            let h = 1e-5;
            for k in 0..2 {
                let mut e = Vector2::zeros();
                e[k] = h;
                let plus = p.evaluate(&(mu + e), &e);
                let u_plus: Vec<f64> = p.trial.iter().map(|s| s.u).collect();
                let minus = p.evaluate(&(mu - e), &-e);
                let u_minus: Vec<f64> = p.trial.iter().map(|s| s.u).collect();
                for (which, name) in [(0, "Σd²"), (1, "Σd")] {
                    let g_fd = (plus[which].f - minus[which].f) / (2.0 * h);
                    let g = at[which].g[k];
                    let g_scale = at[which].g.norm().max(at[which].f);
                    prop_assert!(
                        (g - g_fd).abs() <= 1e-6 * g_scale,
                        "{name} ∂/∂μ{k}: analytic {g:e}, differences {g_fd:e}"
                    );
                    let h_fd = (plus[which].g - minus[which].g) / (2.0 * h);
                    let h_col = at[which].h.column(k).into_owned();
                    let h_scale = at[which].h.norm();
                    prop_assert!(
                        (h_col - h_fd).norm() <= 1e-5 * h_scale,
                        "{name} Hessian column {k}: analytic {h_col:?}, differences {h_fd:?}"
                    );
                }
                for (i, s) in p.current.iter().enumerate() {
                    let du_fd = (u_plus[i] - u_minus[i]) / (2.0 * h);
                    prop_assert!(
                        (s.du_dmu[k] - du_fd).abs() <= 1e-5 * (1.0 + du_fd.abs()),
                        "point {i}: ∂u*/∂μ{k} analytic {}, differences {du_fd}", s.du_dmu[k]
                    );
                }
            }
        }
    }

    /// The fit's optimum is a minimum: a pattern search around it does not lower the mean, and
    /// the least-squares optimum has a vanishing gradient.
    #[test]
    fn fit_is_a_minimum_on_twisted_shapes() {
        for &(kappa0, phi, twist) in &[(15.0, 0.5, 0.6), (5.0, -1.0, 1.5), (22.0, 2.0, 0.3)] {
            let (points, t) = backbone(kappa0, phi, twist, 50);
            let length: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let accuracy = 1e-9 * length;
            for objective in [Objective::MeanDeviation, Objective::LeastSquares] {
                let (h, report) = HermiteSpline::fit(&points, t, accuracy, objective).unwrap();
                assert!(report.converged, "{objective:?} on {kappa0}/{phi}/{twist}");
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
}
