//! The point-parallel projection: every backbone point's nearest point on the spline and its
//! terms of eq. 8's derivatives, in SIMD lanes (structure of arrays; AVX2 or AVX-512 code when
//! the CPU has it, the same operations in the same order as the generic code, so bit-identical
//! results), with the safeguarded scalar [`project`] for the points the lanes did not settle.

use super::objective::PointState;
use super::HermiteSpline;
use crate::curve::nearest_by_newton;
use crate::{Point3, Vector3};
use nalgebra::Vector2;

/// The backbone points, one array per coordinate (structure of arrays), so that
/// [`project_points`] runs point-parallel in SIMD lanes.
#[derive(Clone, Debug)]
pub(super) struct Lanes {
    n: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
}

/// Halley steps of the point-parallel projection (2 settle all but a few points in a thousand
/// of a warm start; the rest go to [`project`]).
const LANE_STEPS: usize = 2;

impl Lanes {
    pub(super) fn new(points: &[Point3]) -> Lanes {
        Lanes {
            n: points.len(),
            x: points.iter().map(|p| p.x).collect(),
            y: points.iter().map(|p| p.y).collect(),
            z: points.iter().map(|p| p.z).collect(),
        }
    }
}

/// Each point's nearest point, terms ([`LaneTerms`]) and contributions to the objectives' sums
/// at one iterate, one contiguous column per quantity in one allocation (so that the loops over
/// points run in SIMD lanes, and a fit allocates it once), read and written by name through
/// [`Results::columns`] and [`Results::columns_mut`].
#[derive(Clone, Debug)]
pub(super) struct Results {
    /// The number of points.
    pub(super) n: usize,
    /// The [`COLUMNS`] columns, in the order of the fields of [`Columns`].
    data: Vec<f64>,
}

/// The number of columns of [`Results`]: the fields of [`Columns`].
const COLUMNS: usize = 20;

/// The columns of [`Results`] by name, each as long as the points: `T` is `&[f64]` to read,
/// `&mut [f64]` to write. The mean's value and gradient are the `distance` and `grad` columns.
#[derive(Debug)]
pub(super) struct Columns<T> {
    /// Nearest parameter u* (NaN where the point-parallel projection did not settle, until the
    /// scalar projection has set it).
    pub(super) u: T,
    /// Distance d to the nearest point `[m]`.
    pub(super) distance: T,
    /// ∇d = e·x_μ `[m]`.
    pub(super) grad: [T; 2],
    /// b·x_μ `[m]`.
    pub(super) cone: [T; 2],
    /// ∂u*/∂μ.
    pub(super) du: [T; 2],
    /// ∇²d − (b·x_μ)(b·x_μ)ᵀ/d, entries (0,0), (0,1), (1,1) `[m]`.
    rest: [T; 3],
    /// Contributions to Σ dᵢ².
    pub(super) squares: SquareColumns<T>,
    /// Contributions to the Hessian of Σ dᵢ, entries (0,0), (0,1), (1,1) `[m]`.
    pub(super) mean_hessian: [T; 3],
}

/// Each point's contributions to Σ dᵢ²: dᵢ², its gradient and its Hessian (entries (0,0),
/// (0,1), (1,1)), a column per quantity.
#[derive(Debug)]
pub(super) struct SquareColumns<T> {
    pub(super) value: T,
    pub(super) grad: [T; 2],
    pub(super) hessian: [T; 3],
}

/// A buffer that [`Columns::split`] cuts into columns: a shared or a mutable slice.
pub(super) trait Column: Default + Sized {
    /// The first `n` entries and the rest.
    fn split_off(self, n: usize) -> (Self, Self);
}

impl Column for &[f64] {
    #[inline(always)]
    fn split_off(self, n: usize) -> (Self, Self) {
        self.split_at(n)
    }
}

impl Column for &mut [f64] {
    #[inline(always)]
    fn split_off(self, n: usize) -> (Self, Self) {
        self.split_at_mut(n)
    }
}

impl<T: Column> Columns<T> {
    /// `data` ([`COLUMNS`] × `n` entries) cut into its columns of `n`, in the order of the
    /// fields.
    #[inline(always)]
    fn split(data: T, n: usize) -> Columns<T> {
        let mut rest = data;
        let mut next = || {
            let (column, tail) = std::mem::take(&mut rest).split_off(n);
            rest = tail;
            column
        };
        Columns {
            u: next(),
            distance: next(),
            grad: [next(), next()],
            cone: [next(), next()],
            du: [next(), next()],
            rest: [next(), next(), next()],
            squares: SquareColumns {
                value: next(),
                grad: [next(), next()],
                hessian: [next(), next(), next()],
            },
            mean_hessian: [next(), next(), next()],
        }
    }
}

impl Columns<&[f64]> {
    /// Point i's nearest point and offset model.
    pub(super) fn state(&self, i: usize) -> PointState {
        PointState {
            u: self.u[i],
            distance: self.distance[i],
            grad: Vector2::new(self.grad[0][i], self.grad[1][i]),
            cone: Vector2::new(self.cone[0][i], self.cone[1][i]),
        }
    }
}

impl Columns<&mut [f64]> {
    /// Sets point i's terms.
    #[inline(always)]
    fn set(&mut self, i: usize, t: &LaneTerms) {
        self.u[i] = t.u;
        self.distance[i] = t.distance;
        for k in 0..2 {
            self.grad[k][i] = t.grad[k];
            self.cone[k][i] = t.cone[k];
            self.du[k][i] = t.du[k];
        }
        for k in 0..3 {
            self.rest[k][i] = t.rest[k];
        }
    }

    /// Each point's contributions to the sums from its terms (a loop over columns: SIMD).
    ///
    /// ∇d² = 2d∇d, ∇²d² = 2(∇d∇dᵀ + d∇²d), d∇²d = (b·x_μ)(b·x_μ)ᵀ + d·rest; the mean's Hessian
    /// term ∇²d = rest + (b·x_μ)(b·x_μ)ᵀ/d (the cone is zero where d = 0: at the ends, where
    /// all terms are zero).
    #[inline(always)]
    fn contributions(&mut self) {
        let (d, [g0, g1], [c0, c1], [r0, r1, r2]) =
            (&*self.distance, &self.grad, &self.cone, &self.rest);
        let squares = &mut self.squares;
        let (ls_f, [ls_g0, ls_g1], [ls_h0, ls_h1, ls_h2]) =
            (&mut *squares.value, &mut squares.grad, &mut squares.hessian);
        let [mean_h0, mean_h1, mean_h2] = &mut self.mean_hessian;
        for i in 0..d.len() {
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

impl Results {
    pub(super) fn new(n: usize) -> Results {
        Results {
            n,
            data: vec![0.0; n * COLUMNS],
        }
    }

    /// The columns, to read.
    #[inline(always)]
    pub(super) fn columns(&self) -> Columns<&[f64]> {
        Columns::split(&self.data[..], self.n)
    }

    /// The columns, to write.
    #[inline(always)]
    pub(super) fn columns_mut(&mut self) -> Columns<&mut [f64]> {
        Columns::split(&mut self.data[..], self.n)
    }
}

/// Σ xs in a fixed order: four interleaved partial sums, then ((s0 + s1) + (s2 + s3)), then the
/// remainder — vectorisable, and the same in every code path.
#[inline]
pub(super) fn sum4(xs: &[f64]) -> f64 {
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
pub(super) struct LaneSpline {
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
    pub(super) fn new(spline: &HermiteSpline, t1: &Vector3) -> LaneSpline {
        LaneSpline {
            c1: spline.c1.into(),
            c2: spline.c2.into(),
            c3: spline.c3.into(),
            m0: spline.m0(),
            m1: spline.m1(),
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

/// One point's nearest parameter, distance and derivatives for the objectives (see the
/// [module docs](super)).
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
/// One point's terms for the mean at its nearest point u (position x, derivatives x_u, x_uu,
/// point q): distance, ∇d, b·x_μ, ∂u*/∂μ and ∇²d − (b·x_μ)(b·x_μ)ᵀ/d, the last free of the 1/d
/// of the cone (see the [module docs](super)); all derivatives zero at an end of the spline, where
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
    let (qx, qy, qz, guess) = (&lanes.x[..n], &lanes.y[..n], &lanes.z[..n], &mut guess[..n]);
    {
        let current = current.columns();
        let (u, du0, du1) = (current.u, current.du[0], current.du[1]);
        for i in 0..n {
            guess[i] = (u[i] + du0[i] * step.x + du1[i] * step.y).clamp(0.0, 1.0);
        }
    }
    let accuracy2 = points.accuracy * points.accuracy;
    {
        let mut terms = out.columns_mut();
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
            terms.set(i, &t);
        }
    }
    let mut out = out.columns_mut();
    for i in 0..n {
        if out.u[i].is_nan() {
            // Not settled in the Halley steps, or on the curve: the safeguarded projection.
            let q = Point3::new(qx[i], qy[i], qz[i]);
            let (u, x, xu, xuu) = project(points.spline, &q, guess[i], points.accuracy);
            let t = lane_terms::<true>(c, u, x.into(), xu.into(), xuu.into(), [q.x, q.y, q.z]);
            out.set(i, &t);
        }
    }
    out.contributions();
}

/// What [`project_points`] reads: the spline, the points, the accepted iterate's results (for
/// the warm start, moved by `step`) and the projection accuracy `[m]`.
pub(super) struct Points<'a> {
    pub(super) spline: &'a HermiteSpline,
    pub(super) lanes: &'a Lanes,
    pub(super) current: &'a Results,
    pub(super) step: &'a Vector2<f64>,
    pub(super) accuracy: f64,
}

/// [`project_lanes_generic`] compiled for AVX2. The invariant is that no `a * b + c` is fused
/// into an FMA (Rust never contracts floating-point operations, and this code calls no
/// `mul_add`), so every result is bit-identical to the generic code's.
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
/// the results are bit-identical to the generic code's.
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
/// [`Columns::contributions`] — in AVX-512 or AVX2 code when the CPU has it.
pub(super) fn project_points(
    c: &LaneSpline,
    points: &Points,
    guess: &mut [f64],
    out: &mut Results,
) {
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

/// The nearest point of `spline` to `p` by Newton's method from `u_guess`, with the position and
/// its first two derivatives there: `(u, x, x_u, x_uu)` (x as a vector from the origin). If
/// Newton wanders more than 0.1 from the guess, does not converge in 8 steps, or ends where the
/// distance is not a local minimum, the full search of [`Curve::nearest`](crate::Curve::nearest) decides. Newton stops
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
    use crate::hermite::tests::{backbone, problem_at};
    use crate::Curve;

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
            .map(|i| (p.current.columns().u[i] + 1e-3 * (i as f64 * 0.7).sin()).clamp(0.0, 1.0))
            .collect();
        p.current.columns_mut().u.copy_from_slice(&guesses);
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
            let d = baseline.columns().distance[i];
            assert!((d - d_ref).abs() <= 1e-12, "point {i}: {d:e} vs {d_ref:e}");
        }
    }
}
