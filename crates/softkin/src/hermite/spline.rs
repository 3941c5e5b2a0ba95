//! The spline itself (paper eqs. 2–7): its parameters, the Hermite basis and its power-basis
//! evaluation.

use crate::{Curve, Point3, UnitVector3, Vector3};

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
    // Power basis x(u) = c1 u + c2 u² + c3 u³ (x0 = 0), cached for fast evaluation (and read by
    // the point-parallel projection).
    pub(super) c1: Vector3,
    pub(super) c2: Vector3,
    pub(super) c3: Vector3,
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

    /// The power-basis coefficients (c1, c2, c3) of x(u) = c1 u + c2 u² + c3 u³.
    pub(crate) fn power_basis(&self) -> (Vector3, Vector3, Vector3) {
        (self.c1, self.c2, self.c3)
    }

    /// Position, first and second derivative at `u` in one pass.
    #[inline]
    pub(super) fn jet(&self, u: f64) -> (Vector3, Vector3, Vector3) {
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
