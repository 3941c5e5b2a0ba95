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
    /// `None` unless `s` lies in `[0, s_max(pcc)]` (see [`ExtendedArc::max_straight_length`];
    /// an `s` above s_max by rounding, 1e-12 relative, is taken as s_max): beyond s_max no
    /// extended arc has `pcc`'s tip frame.
    ///
    /// ```
    /// use softkin::{CcArc, ExtendedArc};
    /// let pcc = CcArc { kappa: 10.0, phi: 0.0, length: 0.1 };
    /// let s_max = ExtendedArc::max_straight_length(&pcc);
    /// let e = ExtendedArc::from_pcc(&pcc, 0.5 * s_max).unwrap();
    /// assert!((e.kappa * e.arc_length - 1.0).abs() < 1e-12); // the same bending angle θ
    /// assert!(ExtendedArc::from_pcc(&pcc, 1.01 * s_max).is_none());
    /// ```
    pub fn from_pcc(pcc: &CcArc, s: f64) -> Option<ExtendedArc> {
        let s_max = ExtendedArc::max_straight_length(pcc);
        (s >= 0.0 && s <= s_max * (1.0 + 1e-12)).then(|| ExtendedArc::from_pcc_within(pcc, s))
    }

    /// [`ExtendedArc::from_pcc`] for an `s` known to lie in `[0, s_max]` up to rounding.
    fn from_pcc_within(pcc: &CcArc, s: f64) -> ExtendedArc {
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

/// The mean deviation of backbone points from the extended arcs of one conventional arc, as a
/// function of the straight-end length s: the exact distances of [`ExtendedArc::nearest`], with
/// the points' bending-plane coordinates computed once and the arc's angular test done without
/// trigonometry (an evaluation costs a square root or three per point).
struct MeanDeviation {
    pcc: CcArc,
    /// Per point: (a, c, b²) — along the bending direction φ, along z, squared distance across
    /// the bending plane.
    points: Vec<[f64; 3]>,
}

impl MeanDeviation {
    fn new(pcc: &CcArc, points: &[Point3]) -> MeanDeviation {
        let (sp, cp) = pcc.phi.sin_cos();
        MeanDeviation {
            pcc: *pcc,
            points: points
                .iter()
                .map(|p| {
                    let b = -sp * p.x + cp * p.y;
                    [cp * p.x + sp * p.y, p.z, b * b]
                })
                .collect(),
        }
    }

    fn at(&self, s: f64) -> f64 {
        let e = ExtendedArc::from_pcc_within(&self.pcc, s);
        let (kappa, len, base) = (e.kappa, e.arc_length, e.base_length);
        let theta = kappa * len;
        let (st, ct) = theta.sin_cos();
        let (er, ez) = planar_arc_point(kappa, len);
        let ez = ez + base;
        let beyond_half = theta > std::f64::consts::PI;
        let mut sum = 0.0;
        for &[a, c, b2] in &self.points {
            // Base segment (0, 0) → (0, base).
            let dz = c - c.clamp(0.0, base);
            let mut d2 = a * a + dz * dz;
            // The arc from (0, base), centre (1/κ, base): the angle ψ of the point about the
            // centre has cos ψ ∝ u, sin ψ ∝ v; it lies over the arc iff ψ ∈ [0, θ].
            let cc = c - base;
            if kappa > 0.0 {
                let (u, v) = (1.0 - kappa * a, kappa * cc);
                let before_end = st * u - ct * v >= 0.0; // sin(θ − ψ) ≥ 0
                let over = if v >= 0.0 {
                    beyond_half || before_end
                } else {
                    beyond_half && before_end
                };
                if over {
                    let d = (kappa * (a * a + cc * cc) - 2.0 * a) / ((u * u + v * v).sqrt() + 1.0);
                    d2 = d2.min(d * d);
                } else {
                    let (ea, ec) = (a - er, c - ez);
                    d2 = d2.min(a * a + cc * cc).min(ea * ea + ec * ec);
                }
            } else {
                let t = cc.clamp(0.0, len);
                d2 = d2.min(a * a + (cc - t) * (cc - t));
            }
            // Tip segment from the arc's end along (sin θ, cos θ).
            let along = ((a - er) * st + (c - ez) * ct).clamp(0.0, e.tip_length);
            let (ta, tc) = (a - er - along * st, c - ez - along * ct);
            d2 = d2.min(ta * ta + tc * tc);
            sum += (d2 + b2).sqrt();
        }
        sum / self.points.len().max(1) as f64
    }
}

/// Brent's minimisation of `f` on `[lo, hi]` (golden sections with parabolic steps; Brent,
/// *Algorithms for Minimization without Derivatives*, 1973, ch. 5), to an interval of
/// `tol` in x, or until f at both ends of the bracket is within `ftol` (relative) of the best
/// value (on a kinked minimum, where the parabolic steps fail, this ends the golden sections
/// long before the x tolerance); `f_lo`, `f_hi`: f at the bracket's ends. Returns (x, f(x),
/// evaluations).
fn brent(
    f: impl Fn(f64) -> f64,
    (lo, f_lo): (f64, f64),
    (hi, f_hi): (f64, f64),
    tol: f64,
    ftol: f64,
) -> (f64, f64, usize) {
    const C: f64 = 0.381_966_011_250_105_1; // (3 − √5)/2
    let (mut a, mut b) = (lo, hi);
    let (mut fa, mut fb) = (f_lo, f_hi);
    let mut x = a + C * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let mut evals = 1;
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let tol1 = tol + 1e-12 * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        if fa.max(fb) - fx <= ftol * fx.abs() {
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            if let Some(step) = parabolic_step((x, fx), (w, fw), (v, fv), (a, b), e) {
                e = d;
                d = step;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < m { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x < m { b - x } else { a - x };
            d = C * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else if d > 0.0 {
            x + tol1
        } else {
            x - tol1
        };
        let fu = f(u);
        evals += 1;
        if fu <= fx {
            if u < x {
                (b, fb) = (x, fx);
            } else {
                (a, fa) = (x, fx);
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                (a, fa) = (u, fu);
            } else {
                (b, fb) = (u, fu);
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx, evals)
}

/// Brent's parabolic step from `x`: to the vertex of the parabola through `(x, fx)`, `(w, fw)`
/// and `(v, fv)`, when it lies inside the bracket `(a, b)` and is shorter than half the step
/// `e` before last; `None` when a golden section must be taken instead.
fn parabolic_step(
    (x, fx): (f64, f64),
    (w, fw): (f64, f64),
    (v, fv): (f64, f64),
    (a, b): (f64, f64),
    e: f64,
) -> Option<f64> {
    let r = (x - w) * (fx - fv);
    let q0 = (x - v) * (fx - fw);
    let mut p = (x - v) * q0 - (x - w) * r;
    let mut q = 2.0 * (q0 - r);
    if q > 0.0 {
        p = -p;
    }
    q = q.abs();
    (p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x)).then(|| p / q)
}

impl ExtendedArc {
    /// The extended arc of `pcc` (its φ and θ, the same tip frame) whose straight-end length s ∈
    /// [0, s_max] minimises the mean deviation of `points` from it (`docs/architecture.md`): a scan
    /// of s on 12 intervals brackets the minimum (the mean is not smooth in s — a point's nearest
    /// part of the curve changes — and may have several local minima), then Brent's method refines
    /// the best scan minimum (and the next, if it is within 5 %) to 1e-8·s_max or until the
    /// bracket's ends are within 1e-11 of the best mean. Returns the arc and the number of mean
    /// evaluations.
    pub fn fit(pcc: &CcArc, points: &[Point3]) -> (ExtendedArc, usize) {
        // At s_max itself the arc shrinks to a corner and its length rounds to zero; stay inside.
        let s_max = ExtendedArc::max_straight_length(pcc) * (1.0 - 1e-6);
        if pcc.theta() < 1e-9 || s_max.is_nan() || s_max <= 0.0 || points.is_empty() {
            return (ExtendedArc::from_pcc_within(pcc, 0.0), 0);
        }
        let mean = MeanDeviation::new(pcc, points);
        const N: usize = 6;
        let scan: Vec<(f64, f64)> = (0..=N)
            .map(|j| {
                let s = s_max * j as f64 / N as f64;
                (s, mean.at(s))
            })
            .collect();
        let mut evals = scan.len();
        // Local minima of the scan, best first.
        let mut minima: Vec<usize> = (0..=N)
            .filter(|&j| {
                (j == 0 || scan[j].1 <= scan[j - 1].1) && (j == N || scan[j].1 <= scan[j + 1].1)
            })
            .collect();
        minima.sort_by(|&i, &j| scan[i].1.total_cmp(&scan[j].1));
        let mut best = minima
            .first()
            .map_or((0.0, scan[0].1), |&j| (scan[j].0, scan[j].1));
        // A second local minimum is refined too when the scan cannot rule it out (within 5 %).
        let cut = 1.05 * best.1;
        for &j in minima.iter().take(2).filter(|&&j| scan[j].1 <= cut) {
            // A minimum at a bound (the ends do not help, or the arc wants to vanish) is
            // recognised by the slope there instead of being approached by golden sections.
            if j == 0 || j == N {
                let h = 1e-9 * s_max;
                let inner = if j == 0 { h } else { scan[N].0 - h };
                evals += 1;
                if mean.at(inner) >= scan[j].1 {
                    continue;
                }
            }
            let lo = scan[j.saturating_sub(1)];
            let hi = scan[(j + 1).min(N)];
            let (s, f, n) = brent(|s| mean.at(s), lo, hi, 1e-8 * s_max, 1e-11);
            evals += n;
            if f < best.1 {
                best = (s, f);
            }
        }
        (ExtendedArc::from_pcc_within(pcc, best.0), evals)
    }
}

#[cfg(test)]
#[allow(clippy::print_stderr)] // tests report what they measure
mod tests {
    use super::brent;

    #[test]
    fn brent_takes_parabolic_steps_on_a_smooth_minimum() {
        let f = |x: f64| (x - 0.3).powi(2) + 0.1 * (x - 0.3).powi(4) + 2.0;
        let (x, f, n) = brent(f, (0.0, f(0.0)), (1.0, f(1.0)), 1e-8, 0.0);
        eprintln!("x {x} f {f} evaluations {n}");
        assert!((x - 0.3).abs() < 3e-8, "{x}");
        assert!(n < 15, "{n} evaluations");
        // A kink (|x − a|) is found too, by golden sections.
        let g = |x: f64| (x - 0.123_456).abs();
        let (x, _, n) = brent(g, (0.0, g(0.0)), (1.0, g(1.0)), 1e-9, 0.0);
        eprintln!("kink: x {x}, {n} evaluations");
        assert!((x - 0.123_456).abs() < 1e-8, "{x}");
    }
}
