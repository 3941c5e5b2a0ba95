//! The kink model: near the kinks of the mean (where the spline passes through a backbone
//! point, dᵢ is a cone in μ) the distances are modelled exactly to first order, dᵢ ≈ |wᵢ + Jᵢδ|,
//! and the convex model F(δ) = gᵀδ + ½δᵀHδ + Σₖ |wₖ + Jₖδ| is minimised in the trust region.

use super::lanes::{sum4, Results};
use super::solver::definite_shift;
use nalgebra::{Matrix2, Vector2};

/// A point modelled near its kink: distance ≈ |w + J·δ|, w = (d, 0), J = [∇dᵀ; (b·x_μ)ᵀ].
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Kink {
    pub(super) w: Vector2<f64>,
    pub(super) j: Matrix2<f64>,
}

/// Collects into `kinks` (indices into `current`) the points to model by their exact distance
/// model for the step `step`: those whose offset the step changes by more than half their
/// distance to first order (|J·δ| > d/2), where the quadratic model of the distance is poor and
/// a kink may be crossed.
pub(super) fn collect_kinks(
    current: &Results,
    step: &Vector2<f64>,
    kinks: &mut Vec<(usize, Kink)>,
) {
    kinks.clear();
    let columns = current.columns();
    for i in 0..current.n {
        let s = columns.state(i);
        let moved = Vector2::new(s.grad.dot(step), s.cone.dot(step));
        if moved != Vector2::zeros() && moved.norm_squared() > 0.25 * s.distance * s.distance {
            kinks.push((
                i,
                Kink {
                    w: Vector2::new(s.distance, 0.0),
                    j: Matrix2::new(s.grad.x, s.grad.y, s.cone.x, s.cone.y),
                },
            ));
        }
    }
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
pub(super) fn solve_kink_model(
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
        let Some((s, decrement)) = boxed_newton_step(&hess, &grad, &x, radius) else {
            break;
        };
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

/// The Newton step at `x` of a model with gradient `grad` and Hessian `hess` (shifted where it
/// is not positive definite), cut short to stay inside the box |x|∞ ≤ `radius`, and the Newton
/// decrement −gradᵀs of the uncut step; `None` when the shifted Hessian is singular.
fn boxed_newton_step(
    hess: &Matrix2<f64>,
    grad: &Vector2<f64>,
    x: &Vector2<f64>,
    radius: f64,
) -> Option<(Vector2<f64>, f64)> {
    let scale = hess[(0, 0)]
        .abs()
        .max(hess[(1, 1)].abs())
        .max(f64::MIN_POSITIVE);
    let shift = definite_shift(hess, scale);
    let inv = (hess + Matrix2::identity() * shift).try_inverse()?;
    let mut s = -(inv * grad);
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
    Some((s, decrement))
}

/// The kinks of one model, a column per quantity (so its sums run in SIMD lanes): w = (d, 0)
/// as d, J's entries, the entries of JᵀJ, and per-kink scratch.
#[derive(Clone, Debug, Default)]
pub(super) struct KinkColumns {
    d: Vec<f64>,
    /// J row-major: `j[0]` = J₀₀, `j[1]` = J₀₁, `j[2]` = J₁₀, `j[3]` = J₁₁.
    j: [Vec<f64>; 4],
    /// JᵀJ: (0,0), (0,1), (1,1).
    jtj: [Vec<f64>; 3],
    /// Per kink: φ = √(|v|² + η²), v = w + Jx.
    phi: Vec<f64>,
    /// Per kink: φ's gradient.
    grad: [Vec<f64>; 2],
    /// Per kink: φ's Hessian, (0,0), (0,1), (1,1).
    hessian: [Vec<f64>; 3],
    /// Per kink: |v|².
    norm2: Vec<f64>,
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
            .chain(std::iter::once(&mut self.phi))
            .chain(self.grad.iter_mut())
            .chain(self.hessian.iter_mut())
            .chain(std::iter::once(&mut self.norm2));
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
        let phi = &mut self.phi[..n];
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
        let (phi, [g0, g1], [h00, h01, h11], v2) = (
            &mut self.phi,
            &mut self.grad,
            &mut self.hessian,
            &mut self.norm2,
        );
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
