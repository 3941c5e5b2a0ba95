//! The minimisation problem of eq. 8: the deviations of the backbone points from the spline of
//! the log-scales μ, summed into the mean (or the sum of squares) with its gradient and Hessian.

use super::kink::{Kink, KinkColumns};
use super::lanes::{project_points, sum4, LaneSpline, Lanes, Points, Results};
use super::HermiteSpline;
use crate::{Point3, UnitVector3, Vector3};
use nalgebra::{Matrix2, Vector2};

/// What the scale fit minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The mean deviation, Σ dᵢ / N (the definition of `docs/architecture.md`; the default). Two
    /// phases: least squares, then the mean from there.
    #[default]
    MeanDeviation,
    /// The sum of squared deviations, Σ dᵢ² (what a least-squares solver does with the vector of
    /// distances, as the paper's MATLAB fit did); about twice as fast, with a mean deviation up to
    /// about 1 % higher.
    LeastSquares,
}

impl Objective {
    /// Both objectives, the default first.
    pub const ALL: [Objective; 2] = [Objective::MeanDeviation, Objective::LeastSquares];

    /// The objective's name, as files, the command line (`--objective`) and the Python package
    /// spell it: `mean_deviation`, `least_squares`.
    pub fn name(self) -> &'static str {
        match self {
            Objective::MeanDeviation => "mean_deviation",
            Objective::LeastSquares => "least_squares",
        }
    }

    /// The objective of a name: [`Objective::name`]'s, or an older spelling (`mean`,
    /// `mean-deviation`, `least-squares`). `None` for any other.
    ///
    /// ```
    /// use softkin::Objective;
    /// for o in Objective::ALL {
    ///     assert_eq!(Objective::from_name(o.name()), Some(o));
    /// }
    /// assert_eq!(Objective::from_name("mean"), Some(Objective::MeanDeviation));
    /// assert_eq!(Objective::from_name("least-squares"), Some(Objective::LeastSquares));
    /// assert_eq!(Objective::from_name("median"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<Objective> {
        match name {
            "mean_deviation" | "mean" | "mean-deviation" => Some(Objective::MeanDeviation),
            "least_squares" | "least-squares" => Some(Objective::LeastSquares),
            _ => None,
        }
    }
}

/// One backbone point's state in the scale fit: its nearest point and the first-order model
/// of its offset from the spline (read from [`Results`]).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct PointState {
    /// Nearest parameter u*.
    pub(super) u: f64,
    /// Distance to the nearest point `[m]`.
    pub(super) distance: f64,
    /// ∇d = e·x_μ `[m]`: the offset's rate along e = (x − q)/d.
    pub(super) grad: Vector2<f64>,
    /// b·x_μ `[m]`: the offset's rate along the binormal b = e × x̂_u of the normal plane.
    pub(super) cone: Vector2<f64>,
}

/// Objective value, gradient and Hessian in μ.
#[derive(Clone, Copy, Debug)]
pub(super) struct Taylor {
    pub(super) f: f64,
    pub(super) g: Vector2<f64>,
    pub(super) h: Matrix2<f64>,
}

/// The minimisation problem of eq. 8 in the log-scales μ = ln(m/ℓ), with the solver's iterate
/// (see [`ScaleProblem::minimise`]).
pub(super) struct ScaleProblem {
    tip: Point3,
    tip_tangent: UnitVector3,
    /// The backbone's polyline length ℓ `[m]`.
    pub(super) length: f64,
    /// The projections' accuracy `[m]`.
    pub(super) accuracy: f64,
    /// The accepted iterate.
    pub(super) mu: Vector2<f64>,
    /// Nearest points and their terms at the accepted iterate.
    pub(super) current: Results,
    /// Nearest points and their terms at the trial iterate.
    pub(super) trial: Results,
    /// Objective evaluations (with gradient and Hessian) so far.
    pub(super) evaluations: usize,
    /// The upper bound of the log-scales μ (the lower one is −[`MU_BOUND`](super::solver::MU_BOUND)).
    pub(super) mu_max: f64,
    /// Scratch: the points modelled near their kinks in the current step.
    pub(super) kinks: Vec<(usize, Kink)>,
    /// The points, one array per coordinate.
    pub(super) lanes: Lanes,
    /// Scratch of [`ScaleProblem::evaluate`]: the first guesses of the nearest parameters.
    guess: Vec<f64>,
    /// Scratch of the kink model's solve.
    pub(super) kink_columns: KinkColumns,
}

impl ScaleProblem {
    pub(super) fn new(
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
        for (u, p) in current.columns_mut().u.iter_mut().zip(points) {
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
            mu_max: super::solver::MU_BOUND,
        }
    }

    /// First guesses of the nearest parameters on the spline of `mu`: each point's
    /// chord-length position along the backbone (in `self.current.u`, a fraction of ℓ)
    /// mapped to the parameter at the same fraction of the spline's own length (a 32-chord
    /// polyline of it), so that Newton starts near the nearest point.
    pub(super) fn reparameterise(&mut self, mu: &Vector2<f64>) {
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
        for u in self.current.columns_mut().u {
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

    /// The spline of the log-scales `mu`.
    pub(super) fn spline(&self, mu: &Vector2<f64>) -> HermiteSpline {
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
    /// The projections and per-point terms run point-parallel over [`Lanes`] (see
    /// [`project_points`]). The sums run in a fixed order ([`sum4`]).
    pub(super) fn evaluate(&mut self, mu: &Vector2<f64>, step: &Vector2<f64>) -> [Taylor; 2] {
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
        let trial = self.trial.columns();
        let squares = &trial.squares;
        let ls = Taylor {
            f: sum4(squares.value),
            g: Vector2::new(sum4(squares.grad[0]), sum4(squares.grad[1])),
            h: symmetric(&squares.hessian),
        };
        let mean = Taylor {
            f: sum4(trial.distance),
            g: Vector2::new(sum4(trial.grad[0]), sum4(trial.grad[1])),
            h: symmetric(&trial.mean_hessian),
        };
        [ls, mean]
    }
}

/// The symmetric 2×2 matrix of the sums of the columns of its entries (0,0), (0,1), (1,1).
fn symmetric([h00, h01, h11]: &[&[f64]; 3]) -> Matrix2<f64> {
    let off = sum4(h01);
    Matrix2::new(sum4(h00), off, off, sum4(h11))
}

#[cfg(test)]
mod tests {
    use crate::hermite::tests::{backbone, problem_at};
    use nalgebra::Vector2;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(crate::proptest_config::config(24))]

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
            derivatives_match(kappa0, phi, twist, mu0, mu1)?;
        }
    }

    /// The case a fresh seed found where a plain central difference at h = 1e-5 missed the
    /// (right) analytic Hessian by 1.4e-5: a point 1.4e-4 of the length from a tightly bent
    /// spline.
    #[test]
    fn derivatives_match_next_to_a_tight_bend() {
        derivatives_match(
            24.917888610472275,
            0.0,
            0.9111527210516858,
            -0.07159065596379767,
            0.2706705507387631,
        )
        .unwrap();
    }

    /// The check of [`derivatives_match_finite_differences`] at one input.
    fn derivatives_match(
        kappa0: f64,
        phi: f64,
        twist: f64,
        mu0: f64,
        mu1: f64,
    ) -> Result<(), TestCaseError> {
        let (points, t) = backbone(kappa0, phi, twist, 30);
        let mu = Vector2::new(mu0, mu1);
        let mut p = problem_at(&points, t, &mu);
        // Away from kinks: every interior point well off the spline at this μ.
        let length = p.length;
        let n = p.current.n;
        let min_d = p.current.columns().distance[1..n - 1]
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b));
        prop_assume!(min_d > 1e-4 * length);
        let at = p.evaluate(&mu, &Vector2::zeros());
        // Central differences at h and h/2, extrapolated (Richardson): D = (4 D(h/2) − D(h))/3
        // cancels the h² term of the truncation error. Near a point at distance d from the
        // spline moving at |x_μ| = v, the k-th μ-derivative of its distance scales as
        // (v/d)^(k-1), so a plain central difference of the gradient errs by about
        // (h v/d)²/6 of the Hessian — 1.4e-5 at h = 1e-5 for a point 1.4e-4 of the length
        // from a tightly bent spline (κ₀ = 24.9 /m), beyond the 1e-5 tolerance although the
        // analytic Hessian is right (the difference falls as h², to 8e-10 at h = 1e-7). The
        // extrapolation leaves (h v/d)⁴: below 1e-9 here, far inside the tolerance.
        let h = 1e-5;
        let du_at: Vec<Vec<f64>> = (0..2).map(|k| p.current.columns().du[k].to_vec()).collect();
        let mut differences = |k: usize, h: f64| {
            let mut e = Vector2::zeros();
            e[k] = h;
            let plus = p.evaluate(&(mu + e), &e);
            let u_plus = p.trial.columns().u.to_vec();
            let minus = p.evaluate(&(mu - e), &-e);
            let u_minus = p.trial.columns().u.to_vec();
            let f: Vec<f64> = (0..2)
                .map(|w| (plus[w].f - minus[w].f) / (2.0 * h))
                .collect();
            let g: Vec<Vector2<f64>> = (0..2)
                .map(|w| (plus[w].g - minus[w].g) / (2.0 * h))
                .collect();
            let u: Vec<f64> = u_plus
                .iter()
                .zip(&u_minus)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            (f, g, u)
        };
        let extrapolate = |coarse: f64, fine: f64| (4.0 * fine - coarse) / 3.0;
        for (k, du_k) in du_at.iter().enumerate() {
            let (f1, g1, u1) = differences(k, h);
            let (f2, g2, u2) = differences(k, h / 2.0);
            for (which, name) in [(0, "Σd²"), (1, "Σd")] {
                let g_fd = extrapolate(f1[which], f2[which]);
                let g = at[which].g[k];
                let g_scale = at[which].g.norm().max(at[which].f);
                prop_assert!(
                    (g - g_fd).abs() <= 1e-6 * g_scale,
                    "{name} ∂/∂μ{k}: analytic {g:e}, differences {g_fd:e}"
                );
                let h_fd = (4.0 * g2[which] - g1[which]) / 3.0;
                let h_col = at[which].h.column(k).into_owned();
                let h_scale = at[which].h.norm();
                prop_assert!(
                    (h_col - h_fd).norm() <= 1e-5 * h_scale,
                    "{name} Hessian column {k}: analytic {h_col:?}, differences {h_fd:?}"
                );
            }
            for (i, &du) in du_k.iter().enumerate() {
                let du_fd = extrapolate(u1[i], u2[i]);
                prop_assert!(
                    (du - du_fd).abs() <= 1e-5 * (1.0 + du_fd.abs()),
                    "point {i}: ∂u*/∂μ{k} analytic {du}, differences {du_fd}"
                );
            }
        }
        Ok(())
    }
}
