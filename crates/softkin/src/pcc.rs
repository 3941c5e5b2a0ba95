//! Conventional piecewise constant curvature: one circular arc (Webster & Jones 2010).

use crate::{Curve, FitError, Frame, Nearest, Point3, Vector3};
use nalgebra::{Translation3, UnitQuaternion};

/// A constant-curvature arc from the origin, leaving it along +z: the conventional PCC
/// configuration `(κ, φ, ℓ)`.
///
/// Its torsion-free transform (Webster & Jones, IJRR 29(13), 2010, eq. 3) is
/// `T(s) = Rz(φ)·Ry(κs)·Rz(−φ)` with position
/// `[cos φ (1 − cos κs)/κ, sin φ (1 − cos κs)/κ, sin κs / κ]`, `s ∈ [0, ℓ]`.
/// As a [`Curve`] it is parametrised by `u = s / ℓ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CcArc {
    /// Curvature κ ≥ 0 `[1/m]`; 0 for a straight actuator.
    pub kappa: f64,
    /// Bending-plane angle φ ∈ (−π, π] `[rad]`, measured from +x about +z: the direction the
    /// actuator bends toward. 0 by convention when κ = 0.
    pub phi: f64,
    /// Arc length ℓ > 0 `[m]`.
    pub length: f64,
}

/// sin(x)/x, accurate near 0.
#[inline]
pub(crate) fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Position in the bending plane `(ρ, z)` at arc length `s` of an arc of curvature `kappa`
/// leaving the origin along +z and bending toward +ρ; stable as κ → 0.
#[inline]
pub(crate) fn planar_arc_point(kappa: f64, s: f64) -> (f64, f64) {
    let half = 0.5 * kappa * s;
    // (1 − cos κs)/κ = s·sin(κs/2)·sinc(κs/2);  sin(κs)/κ = s·sinc(κs).
    (s * half.sin() * sinc(half), s * sinc(kappa * s))
}

/// Nearest point to `(a, c)` (bending-plane coordinates) on the arc of curvature `kappa ≥ 0` and
/// length `length` leaving the origin along +z toward +a. Returns `(s, distance)`; exact, and
/// stable as κ → 0 and for bending angles up to 2π.
pub(crate) fn planar_arc_nearest(a: f64, c: f64, kappa: f64, length: f64) -> (f64, f64) {
    if kappa == 0.0 {
        let s = c.clamp(0.0, length);
        return (s, a.hypot(c - s));
    }
    let theta = kappa * length;
    // Angle of the query point about the centre (1/κ, 0), measured from the start point.
    let mut psi = (kappa * c).atan2(1.0 - kappa * a);
    if psi < 0.0 {
        psi += std::f64::consts::TAU;
    }
    if psi <= theta {
        // |w| − r = (κ(a² + c²) − 2a) / (κ|w| + 1), free of cancellation for small κ.
        let kw = (kappa * a - 1.0).hypot(kappa * c);
        let d = ((kappa * (a * a + c * c) - 2.0 * a) / (kw + 1.0)).abs();
        (psi / kappa, d)
    } else {
        let d0 = a.hypot(c);
        let (ea, ec) = planar_arc_point(kappa, length);
        let d1 = (a - ea).hypot(c - ec);
        if d0 <= d1 {
            (0.0, d0)
        } else {
            (length, d1)
        }
    }
}

/// The rotation `Rz(φ)·Ry(β)·Rz(−φ)`: a torsion-free bend by `β` toward the direction `φ`.
#[inline]
pub(crate) fn bend_rotation(phi: f64, beta: f64) -> UnitQuaternion<f64> {
    let axis = nalgebra::Unit::new_unchecked(Vector3::new(-phi.sin(), phi.cos(), 0.0));
    UnitQuaternion::from_axis_angle(&axis, beta)
}

impl CcArc {
    /// The arc through the origin (tangent +z) and `tip` `[m]`: closed form.
    ///
    /// With d the tip's distance from the z axis and c its distance from the origin, the
    /// chord makes the angle α = atan2(d, z) with +z, the bending angle is θ = 2α, κ = 2 sin α / c
    /// and ℓ = c / sinc α. Bending past 90° (z < d) and past 180° (z < 0) is covered; a tip at the
    /// origin or on the −z axis (no such arc) is an error.
    ///
    /// ```
    /// use softkin::{CcArc, Curve, Point3};
    /// // A quarter circle of radius 0.1 m bending toward +x: tip at (r, 0, r).
    /// let arc = CcArc::through_tip(&Point3::new(0.1, 0.0, 0.1))?;
    /// assert!((arc.kappa - 10.0).abs() < 1e-12 && arc.phi.abs() < 1e-12);
    /// assert!((arc.length - std::f64::consts::FRAC_PI_2 * 0.1).abs() < 1e-12);
    /// assert!((arc.eval(1.0) - Point3::new(0.1, 0.0, 0.1)).norm() < 1e-15);
    /// assert!(CcArc::through_tip(&Point3::new(0.0, 0.0, -0.1)).is_err());
    /// # Ok::<(), softkin::FitError>(())
    /// ```
    pub fn through_tip(tip: &Point3) -> Result<CcArc, FitError> {
        if !(tip.x.is_finite() && tip.y.is_finite() && tip.z.is_finite()) {
            return Err(FitError::Degenerate(
                "the tip position is not finite".into(),
            ));
        }
        let d = tip.x.hypot(tip.y);
        let c = tip.coords.norm();
        if c == 0.0 {
            return Err(FitError::Degenerate("the tip lies at the base".into()));
        }
        let alpha = d.atan2(tip.z);
        let sa = sinc(alpha);
        if sa < 1e-9 {
            return Err(FitError::Degenerate(format!(
                "no arc leaving the base along +z reaches a tip on the −z axis ({tip:?})"
            )));
        }
        let phi = if d > 0.0 { tip.y.atan2(tip.x) } else { 0.0 };
        Ok(CcArc {
            kappa: 2.0 * alpha.sin() / c,
            phi,
            length: c / sa,
        })
    }

    /// Total bending angle θ = κℓ `[rad]`.
    pub fn theta(&self) -> f64 {
        self.kappa * self.length
    }

    /// Position at arc length `s ∈ [0, ℓ]` `[m]`.
    pub fn position(&self, s: f64) -> Point3 {
        let (rho, z) = planar_arc_point(self.kappa, s);
        Point3::new(self.phi.cos() * rho, self.phi.sin() * rho, z)
    }

    /// The torsion-free transform T(s) = Rz(φ)·Ry(κs)·Rz(−φ) with origin at [`CcArc::position`],
    /// `s ∈ [0, ℓ]` `[m]` (Webster & Jones 2010).
    pub fn transform(&self, s: f64) -> Frame {
        Frame::from_parts(
            Translation3::from(self.position(s).coords),
            bend_rotation(self.phi, self.kappa * s),
        )
    }
}

impl Curve for CcArc {
    fn eval(&self, u: f64) -> Point3 {
        self.position(u * self.length)
    }

    fn deriv(&self, u: f64) -> Vector3 {
        let ks = self.kappa * u * self.length;
        let (sp, cp) = self.phi.sin_cos();
        Vector3::new(cp * ks.sin(), sp * ks.sin(), ks.cos()) * self.length
    }

    fn deriv2(&self, u: f64) -> Vector3 {
        let ks = self.kappa * u * self.length;
        let (sp, cp) = self.phi.sin_cos();
        Vector3::new(cp * ks.cos(), sp * ks.cos(), -ks.sin())
            * (self.kappa * self.length * self.length)
    }

    fn arclen(&self, _accuracy: f64) -> f64 {
        self.length
    }

    fn nearest(&self, p: &Point3, _accuracy: f64) -> Nearest {
        let (sp, cp) = self.phi.sin_cos();
        let a = cp * p.x + sp * p.y;
        let b = -sp * p.x + cp * p.y;
        let (s, d) = planar_arc_nearest(a, p.z, self.kappa, self.length);
        Nearest {
            u: s / self.length,
            distance: d.hypot(b),
        }
    }

    fn frame(&self, u: f64) -> Frame {
        self.transform(u * self.length)
    }
}
