//! The curve abstraction every configuration implements.

use crate::frames::rmf_at;
use crate::{Frame, Point3, Vector3};

/// The default accuracy of approximate curve routines `[m]`: nearest points and arc lengths are
/// found to within 1e-10 m, i.e. 1e-9 of a 100 mm actuator — well inside the 1e-6 of the length
/// that `docs/architecture.md` asks of deviations.
pub const DEFAULT_ACCURACY: f64 = 1e-10;

/// Number of samples of the coarse scan that seeds the nearest-point search.
const NEAREST_SCAN: usize = 24;

/// The nearest point of a curve to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// Curve parameter of the nearest point, in `[0, 1]`.
    pub u: f64,
    /// Distance from the query point to the curve `[m]`.
    pub distance: f64,
}

/// A smooth space curve on the parameter interval `u ∈ [0, 1]`, base (`u = 0`) to tip (`u = 1`).
///
/// Implementors give the position and its first two derivatives; arc length, nearest point and
/// frames come from default methods, which the closed-form models (arcs) override.
pub trait Curve {
    /// Position at parameter `u ∈ [0, 1]` `[m]`.
    fn eval(&self, u: f64) -> Point3;
    /// First derivative dx/du `[m]`.
    fn deriv(&self, u: f64) -> Vector3;
    /// Second derivative d²x/du² `[m]`.
    fn deriv2(&self, u: f64) -> Vector3;

    /// The base point, `eval(0)`.
    fn start(&self) -> Point3 {
        self.eval(0.0)
    }

    /// The tip point, `eval(1)`.
    fn end(&self) -> Point3 {
        self.eval(1.0)
    }

    /// Arc length `[m]` to within `accuracy` `[m]` (adaptive Gauss–Legendre quadrature).
    fn arclen(&self, accuracy: f64) -> f64 {
        arclen_between(self, 0.0, 1.0, accuracy)
    }

    /// The nearest point of the curve to `p`, its distance accurate to `accuracy` `[m]`.
    ///
    /// The default scans the curve at a few parameters and polishes the best candidate with a
    /// safeguarded Newton iteration on `(x(u) − p)·x'(u) = 0`; the curve's end points are
    /// candidates too, so the result is the true nearest point for any curve that does not
    /// fold back on itself within one scan interval (1/24 of the parameter range).
    fn nearest(&self, p: &Point3, accuracy: f64) -> Nearest {
        nearest_by_newton(self, p, accuracy)
    }

    /// The frame `[n b t]` at parameter `u`, with origin on the curve.
    ///
    /// The default is the rotation-minimising frame started from the base frame (identity
    /// rotation), propagated by the double reflection method in
    /// [`DEFAULT_FRAME_STEPS`](crate::DEFAULT_FRAME_STEPS) uniform steps per unit of parameter
    /// (see [`rmf`](crate::rmf)); it assumes the curve leaves the base along +z.
    fn frame(&self, u: f64) -> Frame
    where
        Self: Sized,
    {
        rmf_at(self, u, crate::frames::DEFAULT_FRAME_STEPS)
    }

    /// The frame at the tip, `frame(1)`.
    fn tip_frame(&self) -> Frame
    where
        Self: Sized,
    {
        self.frame(1.0)
    }
}

/// Arc length of `curve` between `a` and `b` to within `accuracy` `[m]`.
pub(crate) fn arclen_between<C: Curve + ?Sized>(curve: &C, a: f64, b: f64, accuracy: f64) -> f64 {
    fn gauss<C: Curve + ?Sized>(curve: &C, a: f64, b: f64) -> f64 {
        // 8-point Gauss–Legendre on [a, b].
        const X: [f64; 4] = [
            0.183_434_642_495_649_8,
            0.525_532_409_916_329,
            0.796_666_477_413_626_7,
            0.960_289_856_497_536_3,
        ];
        const W: [f64; 4] = [
            0.362_683_783_378_362,
            0.313_706_645_877_887_3,
            0.222_381_034_453_374_5,
            0.101_228_536_290_376_3,
        ];
        let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
        let mut sum = 0.0;
        for (x, w) in X.iter().zip(W) {
            sum += w * (curve.deriv(m - h * x).norm() + curve.deriv(m + h * x).norm());
        }
        sum * h
    }
    fn recurse<C: Curve + ?Sized>(
        curve: &C,
        a: f64,
        b: f64,
        whole: f64,
        accuracy: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (left, right) = (gauss(curve, a, m), gauss(curve, m, b));
        if depth == 0 || (left + right - whole).abs() <= accuracy {
            left + right
        } else {
            recurse(curve, a, m, left, 0.5 * accuracy, depth - 1)
                + recurse(curve, m, b, right, 0.5 * accuracy, depth - 1)
        }
    }
    let whole = gauss(curve, a, b);
    recurse(curve, a, b, whole, accuracy.max(f64::EPSILON), 24)
}

/// Nearest point by a coarse scan and a safeguarded Newton polish (see [`Curve::nearest`]).
pub(crate) fn nearest_by_newton<C: Curve + ?Sized>(
    curve: &C,
    p: &Point3,
    accuracy: f64,
) -> Nearest {
    let mut best_k = 0;
    let mut best_d2 = f64::INFINITY;
    for k in 0..=NEAREST_SCAN {
        let d2 = (curve.eval(k as f64 / NEAREST_SCAN as f64) - p).norm_squared();
        if d2 < best_d2 {
            best_d2 = d2;
            best_k = k;
        }
    }
    let h = 1.0 / NEAREST_SCAN as f64;
    let lo = (best_k.saturating_sub(1)) as f64 * h;
    let hi = ((best_k + 1).min(NEAREST_SCAN)) as f64 * h;
    let u = polish(curve, p, best_k as f64 * h, lo, hi, accuracy);
    Nearest {
        u,
        distance: (curve.eval(u) - p).norm(),
    }
}

/// Minimise |x(u) − p| over `u ∈ [lo, hi]` from `u0`, by Newton on g(u) = (x − p)·x' with a
/// bisection safeguard. Returns the parameter of the minimum (an end of the bracket if g does not
/// change sign inside it).
pub(crate) fn polish<C: Curve + ?Sized>(
    curve: &C,
    p: &Point3,
    u0: f64,
    mut lo: f64,
    mut hi: f64,
    accuracy: f64,
) -> f64 {
    let g = |u: f64| (curve.eval(u) - p).dot(&curve.deriv(u));
    let (g_lo, g_hi) = (g(lo), g(hi));
    if g_lo >= 0.0 && g_hi <= 0.0 {
        // A maximum of the distance inside: the minimum is at one of the ends.
        let d_lo = (curve.eval(lo) - p).norm_squared();
        let d_hi = (curve.eval(hi) - p).norm_squared();
        return if d_lo <= d_hi { lo } else { hi };
    }
    if g_lo >= 0.0 {
        return lo;
    }
    if g_hi <= 0.0 {
        return hi;
    }
    // Now g(lo) < 0 < g(hi): a minimum lies strictly inside.
    let mut u = u0.clamp(lo, hi);
    for _ in 0..60 {
        let x = curve.eval(u);
        let d1 = curve.deriv(u);
        let e = x - p;
        let gu = e.dot(&d1);
        if gu < 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let dg = d1.norm_squared() + e.dot(&curve.deriv2(u));
        let mut next = if dg > 0.0 { u - gu / dg } else { f64::NAN };
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        let step = (next - u).abs() * d1.norm();
        u = next;
        if step < accuracy || hi - lo < 4.0 * f64::EPSILON {
            break;
        }
    }
    u
}
