//! The cubic Hermite spline configuration (paper Section III.A, eqs. 2–8).

use crate::curve::nearest_by_newton;
use crate::fit::TerminationReason;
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
    /// Whether the solver met its convergence test ([`TerminationReason::is_converged`]).
    pub converged: bool,
    /// Why the solver stopped.
    pub termination: TerminationReason,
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
    /// ψ_u = (x − qᵢ)·x_u = 0 (ψ = ½|x − qᵢ|²), warm-started from the previous iterate's uᵢ*
    /// moved by the first-order prediction ∂uᵢ*/∂μ·Δμ: two Halley steps (Newton's method with
    /// the second derivative of ψ_u, cubically convergent) for all points at once (SIMD lanes,
    /// AVX2/AVX-512 code where the CPU has it, bit-identical to the baseline), settled when the
    /// error after the last step, estimated from the last two, is below `accuracy` `[m]`; a
    /// point that has not settled so (or lies on the spline) gets the safeguarded Newton
    /// iteration with the full search of [`Curve::nearest`] as its fallback. The very first guesses are the points' chord-length positions mapped
    /// onto the starting spline's length.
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
    /// 1e-3·`accuracy`, or exactly at a kink's vertex when that meets the optimality condition.
    ///
    /// **Solver.** From `m0 = m1 = ℓ` (exact for a straight actuator and close for arcs: the
    /// classic cubic arc of angle θ has m = 4r·tan(θ/4) ≈ ℓ), Newton steps on Σ dᵢ² until the
    /// predicted decrease is below 1 % (the mean's minimum is near: its mean is within about
    /// 1 %), then on the mean itself.
    /// Steps are Newton steps (Hessian shifted where not positive definite), no longer than a
    /// radius that is cut by quadratic backtracking after a failed step and doubled (up to a
    /// factor e in the scales) after a well-predicted one, so every accepted step lowers the
    /// objective and the last steps converge quadratically. It stops when the predicted
    /// remaining decrease (the Newton decrement ½∇FᵀH⁻¹∇F, or the kink model's decrease) is
    /// below 1e-13 of the objective (the objective is then within about 1e-13 relative of its
    /// local minimum), or when a step fails although it was predicted to gain less than 1e-10
    /// of the objective (the noise of its evaluation: on 200 simulated planar cases the mean
    /// then ended at most 2.2e-10 relative above the previous solver's, which went on). A pattern search around the converged
    /// results on 120 twisted and 12 planar shapes lowered the mean by at most 1e-13 relative
    /// (only a nearly straight one, whose mean deviation of 2e-13 m is round-off, by more);
    /// planar shapes bent past 90° toward a fixed direction (L-shapes, best fitted by m1 → 0)
    /// end at the scales' bound e^±8 and are reported not converged. `iterations` counts evaluations of the
    /// objective with its gradient and Hessian (one projection of every point each: typically
    /// 5–10 for the mean, 4–8 for least squares; more on near-planar shapes whose mean minimum
    /// lies on many kinks); nothing is allocated per iteration.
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
        let mut problem = ScaleProblem::new(backbone, tip, tip_tangent, length, accuracy);
        let mut termination = problem.minimise(objective);
        // A scale at its bound (e^±8 of the length): the optimum lies beyond any sane
        // actuator (an L-shaped backbone wants m1 → 0, say).
        if problem.mu.amax() >= MU_BOUND {
            termination = TerminationReason::AtScaleBound;
        }
        let spline = problem.spline(&problem.mu);
        // The distances only see the curve near the backbone points; a spline that runs far
        // away between them (a backbone that does not start at the clamped base, say) is not a
        // converged fit of this actuator.
        if spline.arclen(1e-9 * length) > 3.0 * length {
            termination = TerminationReason::TooLong;
        }
        let converged = termination.is_converged();
        if !spline.m0.is_finite() || !spline.m1.is_finite() {
            return Err(FitError::NotConverged {
                iterations: problem.evaluations,
                reason: "the tangent scales are not finite".into(),
            });
        }
        let nearest = (0..problem.current.n)
            .map(|i| {
                let s = problem.current.state(i);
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

/// One backbone point's state in the scale fit: its nearest point and the first-order model
/// of its offset from the spline (read from [`Results`]).
#[derive(Clone, Copy, Debug, Default)]
struct PointState {
    /// Nearest parameter u*.
    u: f64,
    /// Distance to the nearest point `[m]`.
    distance: f64,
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
struct ScaleProblem {
    tip: Point3,
    tip_tangent: UnitVector3,
    length: f64,
    accuracy: f64,
    /// The accepted iterate.
    mu: Vector2<f64>,
    /// Nearest points and their terms at the accepted iterate.
    current: Results,
    /// Nearest points and their terms at the trial iterate.
    trial: Results,
    /// Objective evaluations (with gradient and Hessian) so far.
    evaluations: usize,
    /// Scratch: the points modelled near their kinks in the current step.
    kinks: Vec<(usize, Kink)>,
    /// The points, one array per coordinate.
    lanes: Lanes,
    /// Scratch of [`ScaleProblem::evaluate`]: the first guesses of the nearest parameters.
    guess: Vec<f64>,
    /// Scratch of the kink model's solve.
    kink_columns: KinkColumns,
}

/// Scales beyond e^±8 of the length are never a sane actuator; clamping keeps exp finite.
const MU_BOUND: f64 = 8.0;
/// Most objective evaluations per minimisation.
const MAX_EVALUATIONS: usize = 100;
/// Stop when the predicted remaining decrease is below this fraction of the objective.
const DECREMENT_TOL: f64 = 1e-13;
/// A failed step whose predicted decrease is below this fraction of the objective ends the
/// minimisation: the objective is not evaluated more accurately than that.
const NOISE_TOL: f64 = 1e-10;
/// The least-squares phase that starts the mean's stops at this relative decrement.
const LEAST_SQUARES_START_TOL: f64 = 1e-2;

/// A point modelled near its kink: distance ≈ |w + J·δ|, w = (d, 0), J = [∇dᵀ; (b·x_μ)ᵀ].
#[derive(Clone, Copy, Debug, Default)]
struct Kink {
    w: Vector2<f64>,
    j: Matrix2<f64>,
}

impl ScaleProblem {
    fn new(
        points: &[Point3],
        tip: Point3,
        tip_tangent: UnitVector3,
        length: f64,
        accuracy: f64,
    ) -> Self {
        // First guesses: the points' chord-length positions along the backbone.
        let mut current = Results::new(points.len());
        let mut acc = 0.0;
        let mut prev = points[0];
        for (u, p) in current.column_mut(U).iter_mut().zip(points) {
            acc += (p - prev).norm();
            prev = *p;
            *u = acc / length;
        }
        ScaleProblem {
            tip,
            tip_tangent,
            length,
            accuracy,
            mu: Vector2::zeros(),
            trial: current.clone(),
            kinks: Vec::with_capacity(points.len()),
            lanes: Lanes::new(points),
            guess: vec![0.0; points.len()],
            kink_columns: KinkColumns::default(),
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
        for u in self.current.column_mut(U) {
            let target = *u * total;
            while k < CHORDS - 1 && cumulative[k + 1] < target {
                k += 1;
            }
            let span = cumulative[k + 1] - cumulative[k];
            let w = if span > 0.0 {
                ((target - cumulative[k]) / span).clamp(0.0, 1.0)
            } else {
                0.0
            };
            *u = (k as f64 + w) / CHORDS as f64;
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
    ///
    /// The projections and per-point terms run point-parallel over [`Lanes`] (SIMD; AVX2 or
    /// AVX-512 code when the CPU has it, the same operations in the same order, so
    /// bit-identical results); a point whose Halley steps did not settle is projected again by
    /// [`project`]. The sums run in a fixed order ([`sum4`]).
    fn evaluate(&mut self, mu: &Vector2<f64>, step: &Vector2<f64>) -> [Taylor; 2] {
        self.evaluations += 1;
        let spline = self.spline(mu);
        let t1 = self.tip_tangent.into_inner();
        let coefficients = LaneSpline::new(&spline, &t1);
        let points = Points {
            spline: &spline,
            lanes: &self.lanes,
            current: &self.current,
            step,
            accuracy: self.accuracy,
        };
        project_points(&coefficients, &points, &mut self.guess, &mut self.trial);
        // The sums, four partial sums per quantity in a fixed order (the same in every code
        // path).
        let sum = |k: usize| sum4(self.trial.column(k));
        let ls = Taylor {
            f: sum(LS),
            g: Vector2::new(sum(LS + 1), sum(LS + 2)),
            h: Matrix2::new(sum(LS + 3), sum(LS + 4), sum(LS + 4), sum(LS + 5)),
        };
        let mean = Taylor {
            f: sum(DISTANCE),
            g: Vector2::new(sum(GRAD), sum(GRAD + 1)),
            h: Matrix2::new(
                sum(MEAN_H),
                sum(MEAN_H + 1),
                sum(MEAN_H + 1),
                sum(MEAN_H + 2),
            ),
        };
        [ls, mean]
    }

    /// Collects into `self.kinks` (indices into `self.current`) the points to model by their
    /// exact distance model for the step `step`: those whose offset the step changes by more
    /// than half their distance to first order (|J·δ| > d/2), where the quadratic model of the
    /// distance is poor and a kink may be crossed.
    fn collect_kinks(&mut self, step: &Vector2<f64>) {
        self.kinks.clear();
        for i in 0..self.current.n {
            let s = self.current.state(i);
            let moved = Vector2::new(s.grad.dot(step), s.cone.dot(step));
            if moved != Vector2::zeros() && moved.norm_squared() > 0.25 * s.distance * s.distance {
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

    /// Minimises `objective` from the current iterate; returns why it stopped. The mean starts
    /// from the least-squares optimum, which is near it: its kinks then lie within reach of a
    /// few steps.
    fn minimise(&mut self, objective: Objective) -> TerminationReason {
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
                return TerminationReason::SingularHessian;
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
                    let s = self.current.state(*i);
                    g -= s.grad;
                    if s.distance > 0.0 {
                        h -= s.cone * s.cone.transpose() / s.distance;
                    }
                }
                // A positive definite smooth part keeps the model convex (the norms alone are
                // flat along their kinks): its eigenvalues are raised to a floor, not shifted
                // all alike — the norms bound the model, and an isotropic shift would damp
                // every direction (a concave smooth part, as the distances from the concave
                // side have, then crawled along a valley of kinks at a fixed step: 100
                // evaluations where 23 do now).
                step = solve_kink_model(
                    &g,
                    &convex_clip(&h, scale),
                    &self.kinks,
                    radius,
                    eta_min,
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
                predicted = model(&Vector2::zeros()) - model(&step);
                converged = predicted <= tol * here.f;
            }
            if converged {
                return TerminationReason::Converged;
            }
            let mu_trial = (self.mu + step).map(|v| v.clamp(-MU_BOUND, MU_BOUND));
            if mu_trial == self.mu {
                // Held at the scales' bound, or a step below the resolution of μ.
                return if self.mu.amax() >= MU_BOUND {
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

/// The backbone points, one array per coordinate (structure of arrays, in one allocation), so
/// that [`project_points`] runs point-parallel in SIMD lanes.
#[derive(Clone, Debug)]
struct Lanes {
    n: usize,
    data: Vec<f64>,
}

/// Halley steps of the point-parallel projection (2 settle all but a few points in a thousand
/// of a warm start; the rest go to [`project`]).
const LANE_STEPS: usize = 2;

impl Lanes {
    fn new(points: &[Point3]) -> Lanes {
        let n = points.len();
        let mut data = vec![0.0; n * 3];
        for (i, p) in points.iter().enumerate() {
            for k in 0..3 {
                data[k * n + i] = p[k];
            }
        }
        Lanes { n, data }
    }

    fn column(&self, k: usize) -> &[f64] {
        &self.data[k * self.n..(k + 1) * self.n]
    }
}

/// Each point's nearest point, terms and contributions to the objectives' sums at one iterate,
/// a column per quantity (in one allocation), in the order of [`LaneTerms::to_array`].
#[derive(Clone, Debug)]
struct Results {
    n: usize,
    data: Vec<f64>,
}

/// Columns of [`Results`]: the [`TERMS`] terms of [`LaneTerms`] — u (NaN where the
/// point-parallel projection did not settle), d, ∇d (2), b·x_μ (2), ∂u*/∂μ (2), rest (3:
/// entries (0,0), (0,1), (1,1)) — then the contributions to Σ dᵢ² (value, gradient 2, Hessian
/// 3) and to the Hessian of Σ dᵢ (3); the mean's value and gradient are the d and ∇d columns.
const U: usize = 0;
const DISTANCE: usize = 1;
const GRAD: usize = 2;
const CONE: usize = 4;
const DU: usize = 6;
const REST: usize = 8;
const TERMS: usize = 11;
const LS: usize = 11;
const MEAN_H: usize = 17;
const RESULT_COLUMNS: usize = 20;

impl Results {
    fn new(n: usize) -> Results {
        Results {
            n,
            data: vec![0.0; n * RESULT_COLUMNS],
        }
    }

    fn column(&self, k: usize) -> &[f64] {
        &self.data[k * self.n..(k + 1) * self.n]
    }

    fn column_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.data[k * self.n..(k + 1) * self.n]
    }

    /// Point i's nearest point and offset model.
    fn state(&self, i: usize) -> PointState {
        let at = |k: usize| self.data[k * self.n + i];
        PointState {
            u: at(U),
            distance: at(DISTANCE),
            grad: Vector2::new(at(GRAD), at(GRAD + 1)),
            cone: Vector2::new(at(CONE), at(CONE + 1)),
        }
    }

    /// Sets point i's terms.
    fn set(&mut self, i: usize, terms: &[f64; TERMS]) {
        for (k, &v) in terms.iter().enumerate() {
            self.data[k * self.n + i] = v;
        }
    }

    /// Each point's contributions to the sums from its terms (a loop over columns: SIMD).
    ///
    /// ∇d² = 2d∇d, ∇²d² = 2(∇d∇dᵀ + d∇²d), d∇²d = (b·x_μ)(b·x_μ)ᵀ + d·rest; the mean's Hessian
    /// term ∇²d = rest + (b·x_μ)(b·x_μ)ᵀ/d (the cone is zero where d = 0: at the ends, where
    /// all terms are zero).
    #[inline(always)]
    fn contributions(&mut self) {
        let n = self.n;
        let (terms, sums) = self.data.split_at_mut(TERMS * n);
        let column = |k: usize| &terms[k * n..(k + 1) * n];
        let (d, g0, g1, c0, c1) = (
            column(DISTANCE),
            column(GRAD),
            column(GRAD + 1),
            column(CONE),
            column(CONE + 1),
        );
        let (r0, r1, r2) = (column(REST), column(REST + 1), column(REST + 2));
        let mut out = sums.chunks_exact_mut(n.max(1));
        let mut next = || out.next().map(|c| &mut c[..n]).unwrap_or_default();
        let (ls_f, ls_g0, ls_g1, ls_h0, ls_h1, ls_h2) =
            (next(), next(), next(), next(), next(), next());
        let (mean_h0, mean_h1, mean_h2) = (next(), next(), next());
        for i in 0..n.min(d.len()) {
            let (d, g0, g1, c0, c1) = (d[i], g0[i], g1[i], c0[i], c1[i]);
            ls_f[i] = d * d;
            ls_g0[i] = 2.0 * d * g0;
            ls_g1[i] = 2.0 * d * g1;
            ls_h0[i] = 2.0 * (g0 * g0 + c0 * c0 + r0[i] * d);
            ls_h1[i] = 2.0 * (g0 * g1 + c0 * c1 + r1[i] * d);
            ls_h2[i] = 2.0 * (g1 * g1 + c1 * c1 + r2[i] * d);
            let inv_d = if d > 0.0 { 1.0 / d } else { 0.0 };
            mean_h0[i] = r0[i] + c0 * c0 * inv_d;
            mean_h1[i] = r1[i] + c0 * c1 * inv_d;
            mean_h2[i] = r2[i] + c1 * c1 * inv_d;
        }
    }
}

/// Σ xs in a fixed order: four interleaved partial sums, then ((s0 + s1) + (s2 + s3)), then the
/// remainder — vectorisable, and the same in every code path.
#[inline]
fn sum4(xs: &[f64]) -> f64 {
    let chunks = xs.chunks_exact(4);
    let tail: f64 = chunks.remainder().iter().sum();
    let mut acc = [0.0; 4];
    for c in chunks {
        for j in 0..4 {
            acc[j] += c[j];
        }
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + tail
}

/// The spline's power basis and the tangent-scale data, as plain numbers for the lanes.
#[derive(Clone, Copy, Debug)]
struct LaneSpline {
    c1: [f64; 3],
    c2: [f64; 3],
    c3: [f64; 3],
    m0: f64,
    m1: f64,
    t1: [f64; 3],
    /// x_uuu = 6 c3.
    xuuu: [f64; 3],
}

impl LaneSpline {
    fn new(spline: &HermiteSpline, t1: &Vector3) -> LaneSpline {
        LaneSpline {
            c1: spline.c1.into(),
            c2: spline.c2.into(),
            c3: spline.c3.into(),
            m0: spline.m0,
            m1: spline.m1,
            t1: (*t1).into(),
            xuuu: (spline.c3 * 6.0).into(),
        }
    }

    /// Position, first and second derivative at `u` (as [`HermiteSpline::jet`]).
    #[inline(always)]
    fn jet(&self, u: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (c1, c2, c3) = (self.c1, self.c2, self.c3);
        let x = std::array::from_fn(|k| ((c3[k] * u + c2[k]) * u + c1[k]) * u);
        let xu = std::array::from_fn(|k| (c3[k] * (3.0 * u) + c2[k] * 2.0) * u + c1[k]);
        let xuu = std::array::from_fn(|k| c3[k] * (6.0 * u) + c2[k] * 2.0);
        (x, xu, xuu)
    }
}

#[inline(always)]
fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// One point's nearest parameter, distance and derivatives for the objectives (see
/// [`HermiteSpline::fit`]).
#[derive(Clone, Copy, Debug)]
struct LaneTerms {
    u: f64,
    distance: f64,
    /// ∇d = e·x_μ.
    grad: [f64; 2],
    /// b·x_μ.
    cone: [f64; 2],
    /// ∂u*/∂μ.
    du: [f64; 2],
    /// ∇²d − (b·x_μ)(b·x_μ)ᵀ/d, entries (0,0), (0,1), (1,1).
    rest: [f64; 3],
}

impl LaneTerms {
    /// The point's terms, in the order of the first [`TERMS`] columns of [`Results`].
    #[inline(always)]
    fn to_array(self) -> [f64; TERMS] {
        [
            self.u,
            self.distance,
            self.grad[0],
            self.grad[1],
            self.cone[0],
            self.cone[1],
            self.du[0],
            self.du[1],
            self.rest[0],
            self.rest[1],
            self.rest[2],
        ]
    }
}

/// One point's terms for the mean at its nearest point u (position x, derivatives x_u, x_uu,
/// point q): distance, ∇d, b·x_μ, ∂u*/∂μ and ∇²d − (b·x_μ)(b·x_μ)ᵀ/d, the last free of the 1/d
/// of the cone (see [`HermiteSpline::fit`]); all derivatives zero at an end of the spline, where
/// d does not depend on m. Where the point lies on the curve (d = 0) the offset direction e is
/// any normal with `ANY_NORMAL`, else NaN (the point-parallel code leaves such points to the
/// scalar path). Without `ANY_NORMAL` branch-free (selects), so a loop over points runs in SIMD
/// lanes.
#[inline(always)]
fn lane_terms<const ANY_NORMAL: bool>(
    c: &LaneSpline,
    u: f64,
    x: [f64; 3],
    xu: [f64; 3],
    xuu: [f64; 3],
    q: [f64; 3],
) -> LaneTerms {
    let r: [f64; 3] = std::array::from_fn(|k| x[k] - q[k]);
    let d = dot3(&r, &r).sqrt();
    let tt = dot3(&xu, &xu);
    let inside = u > 0.0 && u < 1.0 && tt > 0.0;
    // The normal plane's basis: e along the offset (any normal if the point is on the curve),
    // b = e × x̂_u.
    let inv_t = 1.0 / tt.sqrt();
    let tangent: [f64; 3] = std::array::from_fn(|k| xu[k] * inv_t);
    let inv_d = 1.0 / d;
    let e: [f64; 3] = if ANY_NORMAL && d == 0.0 {
        let any = if tangent[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let along = dot3(&tangent, &any);
        let normal: [f64; 3] = std::array::from_fn(|k| any[k] - tangent[k] * along);
        let inv_normal = 1.0 / dot3(&normal, &normal).sqrt();
        normal.map(|v| v * inv_normal)
    } else {
        r.map(|v| v * inv_d)
    };
    let b = [
        e[1] * tangent[2] - e[2] * tangent[1],
        e[2] * tangent[0] - e[0] * tangent[2],
        e[0] * tangent[1] - e[1] * tangent[0],
    ];
    // x_μ = (a0 ẑ, a1 v̂1), x_μu = (b0 ẑ, b1 v̂1).
    let (u2, u3) = (u * u, u * u * u);
    let a0 = c.m0 * (u - 2.0 * u2 + u3);
    let a1 = c.m1 * (u3 - u2);
    let b0 = c.m0 * (1.0 - 4.0 * u + 3.0 * u2);
    let b1 = c.m1 * (3.0 * u2 - 2.0 * u);
    let (et, bt, ut) = (dot3(&e, &c.t1), dot3(&b, &c.t1), dot3(&xu, &c.t1));
    let grad = [a0 * e[2], a1 * et];
    let cone = [a0 * b[2], a1 * bt];
    let p = [a0 * xu[2], a1 * ut];
    let k = [b0 * e[2], b1 * et];
    let cu = dot3(&e, &xuu);
    // Not a strict minimum in u (a focal point): keep the model bounded.
    let psi_uu = (tt + d * cu).max(1e-3 * tt);
    let inv_psi = 1.0 / psi_uu;
    let psi_muu = [p[0] + k[0] * d, p[1] + k[1] * d];
    let du = [-psi_muu[0] * inv_psi, -psi_muu[1] * inv_psi];
    // rest = (p pᵀ·cu − (p kᵀ + k pᵀ + k kᵀ·d)·tt) / (tt·ψ_uu) + diag(∇d).
    let scale = inv_psi * inv_t * inv_t;
    let entry = |i: usize, j: usize| {
        (p[i] * p[j] * cu - (p[i] * k[j] + k[i] * p[j] + k[i] * k[j] * d) * tt) * scale
    };
    let rest = [entry(0, 0) + grad[0], entry(0, 1), entry(1, 1) + grad[1]];
    let keep = |v: f64| if inside { v } else { 0.0 };
    LaneTerms {
        u,
        distance: d,
        grad: grad.map(keep),
        cone: cone.map(keep),
        du: du.map(keep),
        rest: rest.map(keep),
    }
}

/// Each point's warm-start guess, [`LANE_STEPS`] Halley steps from it, then its
/// [`lane_terms`] into the result columns; where the steps did not settle (a curvature
/// ψ_uu ≤ 0 on the way, an estimated remaining error above `accuracy` `[m]`, or a wander of more
/// than 0.1 from the guess) or the point lies on the curve, the scalar [`project`] decides.
/// Then the per-point contributions. Branch-free over the points: SIMD lanes.
#[inline(always)]
fn project_lanes_generic(c: &LaneSpline, points: &Points, guess: &mut [f64], out: &mut Results) {
    let (lanes, current, step) = (points.lanes, points.current, points.step);
    let n = lanes.n;
    let (qx, qy, qz) = (lanes.column(0), lanes.column(1), lanes.column(2));
    let (qx, qy, qz, guess) = (&qx[..n], &qy[..n], &qz[..n], &mut guess[..n]);
    {
        let (u, du0, du1) = (
            current.column(U),
            current.column(DU),
            current.column(DU + 1),
        );
        let (u, du0, du1) = (&u[..n], &du0[..n], &du1[..n]);
        for i in 0..n {
            guess[i] = (u[i] + du0[i] * step.x + du1[i] * step.y).clamp(0.0, 1.0);
        }
    }
    let accuracy2 = points.accuracy * points.accuracy;
    {
        let out = &mut out.data[..TERMS * n];
        for i in 0..n {
            let q = [qx[i], qy[i], qz[i]];
            let mut u = guess[i];
            let mut settled = true;
            // The last two steps' squared lengths `[m²]`.
            let (mut before, mut last) = (0.0, 0.0);
            for _ in 0..LANE_STEPS {
                let (x, xu, xuu) = c.jet(u);
                let e: [f64; 3] = std::array::from_fn(|k| x[k] - q[k]);
                let g = dot3(&e, &xu);
                let tt = dot3(&xu, &xu);
                let dg = tt + dot3(&e, &xuu);
                settled &= dg > 0.0;
                // Halley's step (cubic convergence): g'' = 3 x_u·x_uu + e·x_uuu.
                let ddg = 3.0 * dot3(&xu, &xuu) + dot3(&e, &c.xuuu);
                let next = (u - 2.0 * g * dg / (2.0 * dg * dg - g * ddg)).clamp(0.0, 1.0);
                before = last;
                last = (next - u) * (next - u) * tt;
                u = next;
            }
            // Settled: the last step was shorter than the accuracy, or the convergence rate puts
            // the error after it below the accuracy (estimated as for quadratic convergence,
            // error ≈ C·step² with C from the last two steps: s₂³/s₁² — conservative for
            // Halley's cubic rate).
            let quadratic = last * last * last <= accuracy2 * before * before;
            settled &= (last < accuracy2 || quadratic) && (u - guess[i]).abs() <= 0.1;
            let (x, xu, xuu) = c.jet(u);
            let mut t = lane_terms::<false>(c, u, x, xu, xuu, q);
            // e is NaN on the curve (d = 0), which reaches the kept terms only inside.
            if !settled || t.rest[0].is_nan() {
                t.u = f64::NAN;
            }
            for (k, v) in t.to_array().into_iter().enumerate() {
                out[k * n + i] = v;
            }
        }
    }
    for i in 0..n {
        if out.column(U)[i].is_nan() {
            // Not settled in the Halley steps, or on the curve: the safeguarded projection.
            let q = Point3::new(qx[i], qy[i], qz[i]);
            let (u, x, xu, xuu) = project(points.spline, &q, guess[i], points.accuracy);
            let t = lane_terms::<true>(c, u, x.into(), xu.into(), xuu.into(), [q.x, q.y, q.z]);
            out.set(i, &t.to_array());
        }
    }
    out.contributions();
}

/// What [`project_points`] reads: the spline, the points, the accepted iterate's results (for
/// the warm start, moved by `step`) and the projection accuracy `[m]`.
struct Points<'a> {
    spline: &'a HermiteSpline,
    lanes: &'a Lanes,
    current: &'a Results,
    step: &'a Vector2<f64>,
    accuracy: f64,
}

/// [`project_lanes_generic`] compiled for AVX2. The invariant is that no `a * b + c` is fused into an FMA (Rust
/// never contracts floating-point operations, and this code calls no `mul_add`), so every
/// result is bit-identical to the baseline's.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn project_lanes_avx2(
    c: &LaneSpline,
    points: &Points,
    guess: &mut [f64],
    out: &mut Results,
) {
    project_lanes_generic(c, points, guess, out)
}

/// [`project_lanes_generic`] compiled for AVX-512F; as for AVX2, no `a * b + c` is fused, so
/// the results are bit-identical to the baseline's.
///
/// # Safety
/// The CPU must support AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn project_lanes_avx512(
    c: &LaneSpline,
    points: &Points,
    guess: &mut [f64],
    out: &mut Results,
) {
    project_lanes_generic(c, points, guess, out)
}

/// Projects every point and fills `out` with its terms and contributions: the warm-start
/// guesses (into `guess`), [`LANE_STEPS`] Halley steps and [`lane_terms`] for all points
/// at once, the safeguarded [`project`] for a point that did not settle, then
/// [`Results::contributions`] — in AVX-512 or AVX2 code when the CPU has it.
fn project_points(c: &LaneSpline, points: &Points, guess: &mut [f64], out: &mut Results) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: AVX-512F support checked just above.
            return unsafe { project_lanes_avx512(c, points, guess, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 support checked just above.
            return unsafe { project_lanes_avx2(c, points, guess, out) };
        }
    }
    project_lanes_generic(c, points, guess, out)
}

/// Minimises the local model F(δ) = gᵀδ + ½δᵀHδ + Σₖ |wₖ + Jₖδ| over |δ|∞ ≤ `radius` (H
/// positive definite: F is convex): Newton on the smoothed norms √(|v|² + η²) (its Hessian
/// shifted where it is not positive definite, steps kept inside the box, backtracking on the
/// model), η lowered tenfold each time Newton has converged, down to `eta_min` — or straight to
/// `eta_min` when no norm is within 100η of its kink, where smoothing no longer matters. Each
/// time a stage has converged or the nearest kink is within 10η of its vertex, that vertex is
/// tried exactly (see [`kink_vertex`]): a vertex that meets the optimality condition ends the
/// solve. The model is a
/// few 2×2 operations per kink: cheap next to a projection of the points.
fn solve_kink_model(
    g: &Vector2<f64>,
    h: &Matrix2<f64>,
    kinks: &[(usize, Kink)],
    radius: f64,
    eta_min: f64,
    columns: &mut KinkColumns,
) -> Vector2<f64> {
    columns.load(kinks);
    let smooth = |x: &Vector2<f64>| g.dot(x) + 0.5 * x.dot(&(h * x));
    // Value, gradient and Hessian of the smoothed model, and the kink nearest its vertex.
    let expand = |x: &Vector2<f64>, eta2: f64, columns: &mut KinkColumns| {
        let e = columns.expand(x, eta2);
        (
            smooth(x) + e.f,
            g + h * x + e.g,
            h + e.h,
            e.nearest,
            e.nearest_index,
        )
    };
    let mut x = Vector2::zeros();
    let mut eta = kinks
        .iter()
        .map(|(_, k)| k.w.norm())
        .fold(eta_min, f64::max);
    let (mut f, mut grad, mut hess, mut nearest, mut nearest_index) =
        expand(&x, eta * eta, columns);
    for _ in 0..60 {
        let eta2 = eta * eta;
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
        let slope = grad.dot(&s);
        let mut t = 1.0;
        let mut stalled = decrement <= 1e-3 * eta || s.amax() == 0.0;
        if !stalled {
            loop {
                let trial = x + s * t;
                let ft = smooth(&trial) + columns.value(&trial, eta2);
                if ft <= f + 0.25 * t * slope {
                    x = trial;
                    break;
                }
                t *= 0.5;
                if t <= 1e-12 {
                    stalled = true;
                    break;
                }
            }
        }
        if stalled || nearest <= 10.0 * eta {
            // This stage has converged, or a kink is within reach of its vertex: try that
            // vertex exactly.
            if let Some(vertex) = kink_vertex(g, h, kinks, nearest_index, radius) {
                return vertex;
            }
        }
        if stalled {
            // Sharpen.
            if eta <= eta_min {
                break;
            }
            eta = if nearest > 100.0 * eta {
                eta_min
            } else {
                (eta * 0.1).max(eta_min)
            };
        }
        (f, grad, hess, nearest, nearest_index) = expand(&x, eta * eta, columns);
    }
    x
}

/// The kinks of one model, a column per quantity (so its sums run in SIMD lanes): w = (d, 0)
/// as d, J's entries, the entries of JᵀJ, and per-kink scratch.
#[derive(Clone, Debug, Default)]
struct KinkColumns {
    d: Vec<f64>,
    /// J row-major: j[0] = J₀₀, j[1] = J₀₁, j[2] = J₁₀, j[3] = J₁₁.
    j: [Vec<f64>; 4],
    /// JᵀJ: (0,0), (0,1), (1,1).
    jtj: [Vec<f64>; 3],
    /// Per kink: φ, the gradient (2) and the Hessian (3) of √(|v|² + η²), |v|².
    terms: [Vec<f64>; 7],
}

/// The smoothed norms' sum with its gradient and Hessian, and the kink nearest its vertex.
struct KinkExpansion {
    f: f64,
    g: Vector2<f64>,
    h: Matrix2<f64>,
    /// The smallest |v|.
    nearest: f64,
    nearest_index: usize,
}

impl KinkColumns {
    fn load(&mut self, kinks: &[(usize, Kink)]) {
        let n = kinks.len();
        let columns = std::iter::once(&mut self.d)
            .chain(self.j.iter_mut())
            .chain(self.jtj.iter_mut())
            .chain(self.terms.iter_mut());
        for c in columns {
            c.clear();
            c.resize(n, 0.0);
        }
        for (i, (_, k)) in kinks.iter().enumerate() {
            self.d[i] = k.w.x;
            let (a, b, c, e) = (k.j[(0, 0)], k.j[(0, 1)], k.j[(1, 0)], k.j[(1, 1)]);
            for (column, v) in self.j.iter_mut().zip([a, b, c, e]) {
                column[i] = v;
            }
            self.jtj[0][i] = a * a + c * c;
            self.jtj[1][i] = a * b + c * e;
            self.jtj[2][i] = b * b + e * e;
        }
    }

    /// Σ √(|wₖ + Jₖx|² + η²).
    fn value(&mut self, x: &Vector2<f64>, eta2: f64) -> f64 {
        let n = self.d.len();
        let phi = &mut self.terms[0][..n];
        let (d, [ja, jb, jc, je]) = (&self.d[..n], &self.j);
        let (ja, jb, jc, je) = (&ja[..n], &jb[..n], &jc[..n], &je[..n]);
        for i in 0..n {
            let v0 = d[i] + ja[i] * x.x + jb[i] * x.y;
            let v1 = jc[i] * x.x + je[i] * x.y;
            phi[i] = (v0 * v0 + v1 * v1 + eta2).sqrt();
        }
        sum4(phi)
    }

    fn expand(&mut self, x: &Vector2<f64>, eta2: f64) -> KinkExpansion {
        let n = self.d.len();
        let [phi, g0, g1, h00, h01, h11, v2] = &mut self.terms;
        let (phi, g0, g1) = (&mut phi[..n], &mut g0[..n], &mut g1[..n]);
        let (h00, h01, h11, v2) = (&mut h00[..n], &mut h01[..n], &mut h11[..n], &mut v2[..n]);
        let (d, [ja, jb, jc, je], [a00, a01, a11]) = (&self.d[..n], &self.j, &self.jtj);
        let (ja, jb, jc, je) = (&ja[..n], &jb[..n], &jc[..n], &je[..n]);
        let (a00, a01, a11) = (&a00[..n], &a01[..n], &a11[..n]);
        for i in 0..n {
            let v0 = d[i] + ja[i] * x.x + jb[i] * x.y;
            let v1 = jc[i] * x.x + je[i] * x.y;
            let norm2 = v0 * v0 + v1 * v1;
            let p = (norm2 + eta2).sqrt();
            let ip = 1.0 / p;
            let ip3 = ip * ip * ip;
            // Jᵀv.
            let t0 = ja[i] * v0 + jc[i] * v1;
            let t1 = jb[i] * v0 + je[i] * v1;
            v2[i] = norm2;
            phi[i] = p;
            g0[i] = t0 * ip;
            g1[i] = t1 * ip;
            h00[i] = a00[i] * ip - t0 * t0 * ip3;
            h01[i] = a01[i] * ip - t0 * t1 * ip3;
            h11[i] = a11[i] * ip - t1 * t1 * ip3;
        }
        let (mut nearest, mut nearest_index) = (f64::INFINITY, usize::MAX);
        for (i, &v) in v2.iter().enumerate() {
            if v < nearest {
                (nearest, nearest_index) = (v, i);
            }
        }
        let h01 = sum4(h01);
        KinkExpansion {
            f: sum4(phi),
            g: Vector2::new(sum4(g0), sum4(g1)),
            h: Matrix2::new(sum4(h00), h01, h01, sum4(h11)),
            nearest: nearest.sqrt(),
            nearest_index,
        }
    }
}

/// The exact minimum of the kink model at kink `k`'s vertex, if it is one: the point
/// δ* = −Jₖ⁻¹wₖ where that norm vanishes (Jₖ well conditioned, δ* inside the box) is the
/// minimum of the convex model iff 0 lies in its subdifferential, ∇S(δ*) + Jₖᵀu = 0 with
/// |u| ≤ 1, S the model without kink k (smooth at δ*).
fn kink_vertex(
    g: &Vector2<f64>,
    h: &Matrix2<f64>,
    kinks: &[(usize, Kink)],
    k: usize,
    radius: f64,
) -> Option<Vector2<f64>> {
    let j = kinks.get(k)?.1.j;
    let det = j.determinant();
    if det.is_nan() || det.abs() <= 1e-8 * j.norm_squared() {
        return None;
    }
    let inv = j.try_inverse()?;
    let vertex = -(inv * kinks[k].1.w);
    if vertex.iter().any(|v| v.is_nan()) || vertex.amax() > radius {
        return None;
    }
    let mut grad = g + h * vertex;
    for (index, (_, kink)) in kinks.iter().enumerate() {
        if index != k {
            let v = kink.w + kink.j * vertex;
            let norm = v.norm();
            if norm == 0.0 {
                return None;
            }
            grad += kink.j.transpose() * v / norm;
        }
    }
    let u = -(inv.transpose() * grad);
    (u.norm() <= 1.0).then_some(vertex)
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
    fn problem_at(points: &[Point3], t: UnitVector3, mu: &Vector2<f64>) -> ScaleProblem {
        let length = crate::fit::polyline_length(points);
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
            let n = p.current.n;
            let min_d = p.current.column(DISTANCE)[1..n - 1].iter().fold(f64::INFINITY, |a, &b| a.min(b));
            prop_assume!(min_d > 1e-4 * length);
            let at = p.evaluate(&mu, &Vector2::zeros());
            let h = 1e-5;
            for k in 0..2 {
                let mut e = Vector2::zeros();
                e[k] = h;
                let plus = p.evaluate(&(mu + e), &e);
                let u_plus = p.trial.column(U).to_vec();
                let minus = p.evaluate(&(mu - e), &-e);
                let u_minus = p.trial.column(U).to_vec();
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
                for (i, &du) in p.current.column(DU + k).iter().enumerate() {
                    let du_fd = (u_plus[i] - u_minus[i]) / (2.0 * h);
                    prop_assert!(
                        (du - du_fd).abs() <= 1e-5 * (1.0 + du_fd.abs()),
                        "point {i}: ∂u*/∂μ{k} analytic {du}, differences {du_fd}"
                    );
                }
            }
        }
    }

    /// The point-parallel projection gives bit-identical results in every code path (baseline,
    /// AVX2, AVX-512) and the distances of the scalar projection.
    #[test]
    fn lane_projection_is_the_same_in_every_code_path() {
        let (points, t) = backbone(15.0, 0.5, 0.6, 37);
        let mu = Vector2::new(-0.1, 0.2);
        let mut p = problem_at(&points, t, &mu);
        let spline = p.spline(&mu);
        let accuracy = 1e-9 * p.length; // the fit's default
        let c = LaneSpline::new(&spline, &t.into_inner());
        // Guesses a little off the nearest parameters, as a warm start gives them.
        let n = p.current.n;
        let guesses: Vec<f64> = (0..n)
            .map(|i| (p.current.column(U)[i] + 1e-3 * (i as f64 * 0.7).sin()).clamp(0.0, 1.0))
            .collect();
        p.current.column_mut(U).copy_from_slice(&guesses);
        let points_in = Points {
            spline: &spline,
            lanes: &p.lanes,
            current: &p.current,
            step: &Vector2::zeros(),
            accuracy,
        };
        let mut guess = vec![0.0; n];
        let mut baseline = Results::new(n);
        project_lanes_generic(&c, &points_in, &mut guess, &mut baseline);
        let bits = |r: &Results| r.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut avx2 = Results::new(n);
                // SAFETY: AVX2 support checked just above.
                unsafe { project_lanes_avx2(&c, &points_in, &mut guess, &mut avx2) };
                assert_eq!(bits(&avx2), bits(&baseline));
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                let mut avx512 = Results::new(n);
                // SAFETY: AVX-512F support checked just above.
                unsafe { project_lanes_avx512(&c, &points_in, &mut guess, &mut avx512) };
                assert_eq!(bits(&avx512), bits(&baseline));
            }
        }
        for (i, q) in points.iter().enumerate() {
            let (u_ref, ..) = project(&spline, q, guesses[i], 1e-3 * accuracy);
            let d_ref = (spline.eval(u_ref) - q).norm();
            let d = baseline.column(DISTANCE)[i];
            assert!((d - d_ref).abs() <= 1e-12, "point {i}: {d:e} vs {d_ref:e}");
        }
    }

    /// The fit's optimum is a minimum: a pattern search around it does not lower the mean, and
    /// the least-squares optimum has a vanishing gradient.
    #[test]
    fn fit_is_a_minimum_on_twisted_shapes() {
        for &(kappa0, phi, twist) in &[
            (15.0, 0.5, 0.6),
            (5.0, -1.0, 1.5),
            (22.0, 2.0, 0.3),
            // Planar and nearly planar: the mean's minimum lies on kinks (the first two crawled
            // along a valley of kinks for 38 and 100 evaluations before the smooth part's
            // eigenvalues were clipped instead of shifted).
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
}
