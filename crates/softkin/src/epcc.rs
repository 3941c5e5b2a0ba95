//! Extended PCC: straight base segment, circular arc, straight tip segment (Wiese et al. 2018).

use crate::pcc::{bend_rotation, planar_arc_nearest, planar_arc_point};
use crate::{CcArc, Curve, Frame, Nearest, Point3, Vector3};
use nalgebra::Translation3;

/// The extended PCC configuration: a straight segment of `base_length` along +z, an arc of
/// curvature `kappa` and length `arc_length` bending toward `phi`, and a straight segment of
/// `tip_length` along the arc's end tangent.
///
/// Fitted to a backbone it keeps the conventional arc's bending plane φ and total bending angle θ,
/// and its tip meets the backbone tip ("by definition the frame at the actuator's tip is the same
/// for the conventional and the extended PCC approach", paper Sec. IV). With those constraints the
/// two straight segments are necessarily of equal length s (see [`ExtendedArc::from_pcc`]).
/// As a [`Curve`] it is parametrised by `u = σ / L`, σ the arc length along the whole curve and
/// `L = base_length + arc_length + tip_length`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtendedArc {
    /// Curvature κ′ ≥ 0 of the middle arc `[1/m]`.
    pub kappa: f64,
    /// Bending-plane angle φ `[rad]` (as for [`CcArc`]).
    pub phi: f64,
    /// Length of the middle arc `[m]`.
    pub arc_length: f64,
    /// Length of the straight base segment along +z `[m]`.
    pub base_length: f64,
    /// Length of the straight tip segment `[m]`.
    pub tip_length: f64,
}

/// g(θ) = (θ/2)·cot(θ/2), → 1 as θ → 0.
fn half_cot(theta: f64) -> f64 {
    let h = 0.5 * theta;
    if h.abs() < 1e-4 {
        1.0 - h * h / 3.0
    } else {
        h * h.cos() / h.sin()
    }
}

impl ExtendedArc {
    /// The extended arc with straight ends of length `s` that has the conventional arc's tip
    /// position and tip frame.
    ///
    /// In the bending plane a base segment a, an arc of radius r′ and a tip segment b must reach
    /// the conventional tip (r(1 − cos θ), r sin θ) with the same end angle θ. The two equations
    /// are linear in (a, b, r′): with δ = r − r′ they give b = δ tan(θ/2) and a = δ tan(θ/2), so
    /// a = b = s and r′ = r − s·cot(θ/2). In the stable form used here, with
    /// g = (θ/2)·cot(θ/2): arc length ℓ′ = ℓ − 2 s g and κ′ = θ / ℓ′.
    ///
    /// `s` must lie in `[0, s_max(pcc)]` (see [`ExtendedArc::max_straight_length`]).
    pub fn from_pcc(pcc: &CcArc, s: f64) -> ExtendedArc {
        let theta = pcc.theta();
        let arc_length = (pcc.length - 2.0 * s * half_cot(theta)).max(0.0);
        let kappa = if arc_length > 0.0 {
            theta / arc_length
        } else {
            0.0
        };
        ExtendedArc {
            kappa,
            phi: pcc.phi,
            arc_length,
            base_length: s,
            tip_length: s,
        }
    }

    /// The longest straight ends an extended arc with `pcc`'s tip frame can have `[m]`: up to
    /// θ < π the arc shrinks to a corner at s = ℓ/(2g) = r·tan(θ/2); beyond π there is no such
    /// limit and the ends are capped at ℓ.
    pub fn max_straight_length(pcc: &CcArc) -> f64 {
        let g = half_cot(pcc.theta());
        if g > 0.0 {
            (pcc.length / (2.0 * g)).min(pcc.length)
        } else {
            pcc.length
        }
    }

    /// Total bending angle θ = κ′·arc_length `[rad]`.
    pub fn theta(&self) -> f64 {
        self.kappa * self.arc_length
    }

    /// Length of the whole curve `[m]`.
    pub fn total_length(&self) -> f64 {
        self.base_length + self.arc_length + self.tip_length
    }

    /// Bending-plane point `(ρ, z)` and bend angle at arc length σ along the whole curve.
    fn planar(&self, sigma: f64) -> (f64, f64, f64) {
        let a = self.base_length;
        if sigma <= a {
            return (0.0, sigma, 0.0);
        }
        let s_arc = (sigma - a).min(self.arc_length);
        let (rho, z) = planar_arc_point(self.kappa, s_arc);
        let beta = self.kappa * s_arc;
        let beyond = (sigma - a - self.arc_length).max(0.0);
        (rho + beyond * beta.sin(), a + z + beyond * beta.cos(), beta)
    }

    /// Position at arc length σ ∈ [0, L] `[m]`.
    pub fn position(&self, sigma: f64) -> Point3 {
        let (rho, z, _) = self.planar(sigma);
        Point3::new(self.phi.cos() * rho, self.phi.sin() * rho, z)
    }

    /// The torsion-free transform at arc length σ ∈ [0, L]: identity rotation on the base
    /// segment, Rz(φ)·Ry(κ′(σ − a))·Rz(−φ) on the arc, constant on the tip segment.
    pub fn transform(&self, sigma: f64) -> Frame {
        let (rho, z, beta) = self.planar(sigma);
        Frame::from_parts(
            Translation3::new(self.phi.cos() * rho, self.phi.sin() * rho, z),
            bend_rotation(self.phi, beta),
        )
    }

    fn tangent_at(&self, sigma: f64) -> (Vector3, f64) {
        let (_, _, beta) = self.planar(sigma);
        let (sp, cp) = self.phi.sin_cos();
        let on_arc = sigma > self.base_length && sigma < self.base_length + self.arc_length;
        (
            Vector3::new(cp * beta.sin(), sp * beta.sin(), beta.cos()),
            if on_arc { beta } else { f64::NAN },
        )
    }
}

impl Curve for ExtendedArc {
    fn eval(&self, u: f64) -> Point3 {
        self.position(u * self.total_length())
    }

    fn deriv(&self, u: f64) -> Vector3 {
        let l = self.total_length();
        self.tangent_at(u * l).0 * l
    }

    fn deriv2(&self, u: f64) -> Vector3 {
        let l = self.total_length();
        let (_, beta) = self.tangent_at(u * l);
        if beta.is_nan() {
            return Vector3::zeros();
        }
        let (sp, cp) = self.phi.sin_cos();
        Vector3::new(cp * beta.cos(), sp * beta.cos(), -beta.sin()) * (self.kappa * l * l)
    }

    fn arclen(&self, _accuracy: f64) -> f64 {
        self.total_length()
    }

    /// Exact: the nearest of the base segment, the arc and the tip segment.
    fn nearest(&self, p: &Point3, _accuracy: f64) -> Nearest {
        let (sp, cp) = self.phi.sin_cos();
        let a = cp * p.x + sp * p.y;
        let b = -sp * p.x + cp * p.y;
        let c = p.z;
        let l = self.total_length();
        let base = self.base_length;
        // Base segment (0, 0) → (0, base).
        let s0 = c.clamp(0.0, base);
        let mut best = (s0, a.hypot(c - s0));
        // Arc, starting at (0, base).
        let (s_arc, d_arc) = planar_arc_nearest(a, c - base, self.kappa, self.arc_length);
        if d_arc < best.1 {
            best = (base + s_arc, d_arc);
        }
        // Tip segment from the arc's end along (sin θ, cos θ).
        let (er, ez) = planar_arc_point(self.kappa, self.arc_length);
        let (er, ez) = (er, ez + base);
        let theta = self.theta();
        let (st, ct) = theta.sin_cos();
        let along = ((a - er) * st + (c - ez) * ct).clamp(0.0, self.tip_length);
        let d_tip = (a - er - along * st).hypot(c - ez - along * ct);
        if d_tip < best.1 {
            best = (base + self.arc_length + along, d_tip);
        }
        Nearest {
            u: if l > 0.0 { best.0 / l } else { 0.0 },
            distance: best.1.hypot(b),
        }
    }

    fn frame(&self, u: f64) -> Frame {
        self.transform(u * self.total_length())
    }
}
