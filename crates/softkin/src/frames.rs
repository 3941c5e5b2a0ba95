//! Rotation-minimising frames by the double reflection method (paper Section III.B).

use crate::{Curve, Frame, HermiteSpline, Point3, Vector3};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

/// Rotation-minimising frames along sampled points by the double reflection method
/// (Wang, Jüttler, Zheng, Liu, "Computation of rotation minimizing frames", ACM TOG 27(1), 2008,
/// Algorithm in Sec. 4; paper Section III.B and Fig. 2).
///
/// `points[i]` and unit `tangents[i]` sample the curve; `initial` is the frame at `points[0]`
/// (its third column must equal `tangents[0]`). Each step reflects the frame across the bisecting
/// plane of `x_i x_{i+1}` and then across the plane that maps the reflected tangent onto
/// `t_{i+1}`; only `n` and `t` are reflected and `b = t × n` (paper eq. 13). The global error in the
/// frame is O(h⁴) in the step h.
///
/// Returns one frame per point, origin at the point. Panics if the two slices differ in length.
///
/// ```
/// use softkin::{double_reflection, Frame, Point3, Vector3};
/// // A planar quarter circle in the x–z plane: its RMF normal stays in the plane, so the
/// // frame at the end is the base frame turned by 90° about +y.
/// let n = 200;
/// let (points, tangents): (Vec<Point3>, Vec<Vector3>) = (0..=n)
///     .map(|i| {
///         let a = std::f64::consts::FRAC_PI_2 * i as f64 / n as f64;
///         (Point3::new(1.0 - a.cos(), 0.0, a.sin()), Vector3::new(a.sin(), 0.0, a.cos()))
///     })
///     .unzip();
/// let frames = double_reflection(&points, &tangents, &Frame::identity());
/// let r = frames[n].rotation.to_rotation_matrix();
/// assert!((r.matrix().column(0) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12); // n
/// assert!((r.matrix().column(1) - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12); // b
/// ```
pub fn double_reflection(points: &[Point3], tangents: &[Vector3], initial: &Frame) -> Vec<Frame> {
    assert_eq!(points.len(), tangents.len(), "one tangent per point");
    let mut frames = Vec::with_capacity(points.len());
    if points.is_empty() {
        return frames;
    }
    let r0 = initial.rotation.to_rotation_matrix();
    let mut n = r0.matrix().column(0).into_owned();
    let mut t = tangents[0];
    frames.push(frame_from_nt(&points[0], &n, &t));
    for i in 0..points.len() - 1 {
        let (n_next, t_next) = reflect_step(&points[i], &points[i + 1], &n, &t, &tangents[i + 1]);
        n = orthonormalise(&n_next, &t_next);
        t = t_next;
        frames.push(frame_from_nt(&points[i + 1], &n, &t));
    }
    frames
}

/// One double-reflection step from (x_i, n_i, t_i) to x_{i+1} with tangent t_{i+1} (the two
/// reflections are orthogonal maps: n stays a unit normal up to round-off, see
/// [`orthonormalise`]).
#[inline]
fn reflect_step(
    x_i: &Point3,
    x_next: &Point3,
    n_i: &Vector3,
    t_i: &Vector3,
    t_next: &Vector3,
) -> (Vector3, Vector3) {
    let v1 = x_next - x_i;
    let c1 = v1.norm_squared();
    let (n_l, t_l) = if c1 > 0.0 {
        (
            n_i - v1 * (2.0 / c1 * v1.dot(n_i)),
            t_i - v1 * (2.0 / c1 * v1.dot(t_i)),
        )
    } else {
        (*n_i, *t_i)
    };
    let v2 = t_next - t_l;
    let c2 = v2.norm_squared();
    let n_next = if c2 > 0.0 {
        n_l - v2 * (2.0 / c2 * v2.dot(&n_l))
    } else {
        n_l
    };
    (n_next, *t_next)
}

/// `n` made a unit vector normal to the unit tangent `t`: against the round-off drift of many
/// reflection steps.
#[inline]
fn orthonormalise(n: &Vector3, t: &Vector3) -> Vector3 {
    (n - t * t.dot(n)).normalize()
}

/// Reflection steps between re-orthonormalisations in [`rmf`] (each step's drift is a few
/// ulp; the normalisation is the slow part of a step).
const ORTHONORMALISE_EVERY: usize = 8;
// The extrapolated walk re-orthonormalises inside its every-fourth-point branch.
const _: () = assert!(ORTHONORMALISE_EVERY.is_multiple_of(4));

/// The frame with normal `n`, tangent `t` and binormal `b = t × n`, at `x`.
pub(crate) fn frame_from_nt(x: &Point3, n: &Vector3, t: &Vector3) -> Frame {
    let b = t.cross(n);
    let m = Matrix3::from_columns(&[*n, b, *t]);
    Frame::from_parts(
        Translation3::from(x.coords),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m)),
    )
}

/// Double-reflection steps per unit parameter wherever softkin does not say otherwise (the
/// spline's frames in fits, [`crate::Curve::frame`]): on a twisted shape of varying curvature
/// the tip frame is then within 7e-10 rad of a 4 096-step one (the error falls as steps⁻⁴:
/// 1.8e-7 rad at 16 steps, 1.1e-8 at 32; asserted in the tests).
pub const DEFAULT_FRAME_STEPS: usize = 64;

/// Rotation-minimising frames of `curve` at the parameters `us` (any order, each in `[0, 1]`),
/// started from the base frame (identity rotation) at `u = 0` and propagated by
/// [`double_reflection`] in uniform parameter steps no longer than `1 / steps_per_unit`.
///
/// The base tangent of the curve must be +z (the clamped-base convention); if it is not, the
/// frame is started from the identity's normal made orthogonal to the actual tangent.
pub fn rmf<C: Curve + ?Sized>(curve: &C, us: &[f64], steps_per_unit: usize) -> Vec<Frame> {
    let mut order: Vec<usize> = (0..us.len()).collect();
    order.sort_by(|&a, &b| us[a].total_cmp(&us[b]));
    let mut out = vec![Frame::identity(); us.len()];
    let mut walk = RmfWalk::start(curve, steps_per_unit);
    for &k in &order {
        walk.advance(curve, us[k]);
        out[k] = walk.frame();
    }
    out
}

/// The rotation-minimising frame of `curve` at one parameter `u` ∈ [0, 1], as [`rmf`] gives
/// it (the same steps, the same bits), without allocating: for control loops.
pub fn rmf_at<C: Curve + ?Sized>(curve: &C, u: f64, steps_per_unit: usize) -> Frame {
    let mut walk = RmfWalk::start(curve, steps_per_unit);
    walk.advance(curve, u);
    walk.frame()
}

/// The rotation-minimising frame of `curve` at `u` ∈ [0, 1] by double reflection in m, 2m and
/// 4m uniform steps (m = ⌈u·`steps_per_unit`⌉, at least 1), Richardson-extrapolated: far more
/// accurate per step than [`rmf_at`], for forward kinematics in control loops. Allocates nothing.
///
/// The three walks share the curve's points (the coarser ones use every second and fourth),
/// and the tangent and position are exact; only the normal carries an error, a turn about the
/// tangent whose expansion in the step h starts C₄h⁴ + C₆h⁶ ([`double_reflection`] is of order
/// four). With θ_m the normal's angle after m steps, the Richardson table
/// R(m) = θ_2m + (θ_2m − θ_m)/15 removes h⁴ and R(2m) + (R(2m) − R(m))/63 removes h⁶: the
/// finest normal is turned by that angle. On a three-segment robot of splines bent 80–110°
/// with twist the end frame is 1.9e-10 rad from a 4 096-step plain walk at m = 4 (16 curve
/// points a segment; 16 plain steps are 1e-7 rad off), 8e-13 at m = 8. The h⁸ rate needs a
/// smooth curve (a spline; EPCC's curvature jumps). Since m = ⌈u·steps⌉ changes at u = j/steps,
/// the frame jumps there by about the error (1e-10 rad): difference it in u with care.
pub fn rmf_at_extrapolated<C: Curve + ?Sized>(curve: &C, u: f64, steps_per_unit: usize) -> Frame {
    let (target, fine) = extrapolation_steps(u, steps_per_unit);
    let step = target / fine as f64;
    extrapolated_walk(fine, curve.eval(0.0), curve.deriv(0.0), |i| {
        let u_i = if i == fine { target } else { step * i as f64 };
        (curve.eval(u_i), curve.deriv(u_i))
    })
}

/// [`rmf_at_extrapolated`] for the spline, its points and derivatives walked by forward
/// differences of the cubic (three additions a coordinate instead of a Horner evaluation; the
/// last point evaluated exactly): the same frame to round-off (1e-15 rad), a third faster.
pub(crate) fn hermite_rmf_at_extrapolated(
    h: &HermiteSpline,
    u: f64,
    steps_per_unit: usize,
) -> Frame {
    let (target, fine) = extrapolation_steps(u, steps_per_unit);
    let (c1, c2, c3) = h.power_basis();
    let step = target / fine as f64;
    let (h1, h2, h3) = (step, step * step, step * step * step);
    // x(u) = c1 u + c2 u² + c3 u³ and x′(u) = c1 + 2 c2 u + 3 c3 u², stepped from u = 0.
    let mut x = Vector3::zeros();
    let mut dx = c1 * h1 + c2 * h2 + c3 * h3;
    let mut ddx = c2 * (2.0 * h2) + c3 * (6.0 * h3);
    let dddx = c3 * (6.0 * h3);
    let mut d = c1;
    let mut dd = c2 * (2.0 * h1) + c3 * (3.0 * h2);
    let ddd = c3 * (6.0 * h2);
    extrapolated_walk(fine, Point3::origin(), c1, |i| {
        if i == fine {
            return (h.eval(target), h.deriv(target));
        }
        x += dx;
        dx += ddx;
        ddx += dddx;
        d += dd;
        dd += ddd;
        (Point3::from(x), d)
    })
}

/// The target parameter (clamped to [0, 1], NaN as 0) and the finest walk's steps, 4m.
fn extrapolation_steps(u: f64, steps_per_unit: usize) -> (f64, usize) {
    let target = if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) };
    let coarse = ((target * steps_per_unit.max(1) as f64).ceil() as usize).max(1);
    (target, 4 * coarse)
}

/// The three walks of [`rmf_at_extrapolated`] over the points `point(i)` = (x_i, x′_i),
/// i = 1 ..= `fine` (`fine` a multiple of 4), from `x0` with derivative `d0`, and the
/// extrapolated frame at the last point.
#[inline]
fn extrapolated_walk(
    fine: usize,
    x0: Point3,
    d0: Vector3,
    mut point: impl FnMut(usize) -> (Point3, Vector3),
) -> Frame {
    let t0 = d0.normalize();
    let n0 = (Vector3::x() - t0 * t0.x).normalize();
    // Walks of 4m, 2m and m steps: the normals, and the points they last reached (the finest
    // walk's is the previous point, the others' two and four points back).
    let (mut n_4, mut n_2, mut n_1) = (n0, n0, n0);
    let (mut x_prev, mut t_prev) = (x0, t0);
    let (mut x_2, mut t_2) = (x0, t0);
    let (mut x_1, mut t_1) = (x0, t0);
    for i in 1..=fine {
        let (x, d) = point(i);
        // One division for the three components (`normalize` divides each).
        let t = d * (1.0 / d.norm());
        n_4 = reflect_step(&x_prev, &x, &n_4, &t_prev, &t).0;
        if i % 2 == 0 {
            n_2 = reflect_step(&x_2, &x, &n_2, &t_2, &t).0;
            (x_2, t_2) = (x, t);
            if i % 4 == 0 {
                n_1 = reflect_step(&x_1, &x, &n_1, &t_1, &t).0;
                (x_1, t_1) = (x, t);
                if i % ORTHONORMALISE_EVERY == 0 {
                    n_4 = orthonormalise(&n_4, &t);
                    n_2 = orthonormalise(&n_2, &t);
                    n_1 = orthonormalise(&n_1, &t);
                }
            }
        }
        (x_prev, t_prev) = (x, t);
    }
    let (x, t) = (x_prev, t_prev);
    let (n_4, n_2, n_1) = (
        orthonormalise(&n_4, &t),
        orthonormalise(&n_2, &t),
        orthonormalise(&n_1, &t),
    );
    // Angles about t of the coarser normals from the finest (θ_4m = 0).
    let angle = |n: &Vector3| n_4.cross(n).dot(&t).atan2(n_4.dot(n));
    let (theta_1, theta_2) = (angle(&n_1), angle(&n_2));
    let r_1 = theta_2 + (theta_2 - theta_1) / 15.0;
    let r_2 = -theta_2 / 15.0;
    let turn = r_2 + (r_2 - r_1) / 63.0;
    let (sin, cos) = turn.sin_cos();
    let n = orthonormalise(&(n_4 * cos + t.cross(&n_4) * sin), &t);
    frame_from_nt(&x, &n, &t)
}

/// The state of a double-reflection walk along a curve from its base.
struct RmfWalk {
    u: f64,
    x: Point3,
    t: Vector3,
    n: Vector3,
    h_max: f64,
}

impl RmfWalk {
    fn start<C: Curve + ?Sized>(curve: &C, steps_per_unit: usize) -> RmfWalk {
        let t = curve.deriv(0.0).normalize();
        RmfWalk {
            u: 0.0,
            x: curve.eval(0.0),
            n: (Vector3::x() - t * t.x).normalize(),
            t,
            h_max: 1.0 / steps_per_unit.max(1) as f64,
        }
    }

    /// Walks on to `target` (clamped to [0, 1]; a target behind the walk leaves it where it is)
    /// in uniform steps no longer than the walk's step.
    fn advance<C: Curve + ?Sized>(&mut self, curve: &C, target: f64) {
        let target = target.clamp(0.0, 1.0);
        let steps = ((target - self.u) / self.h_max).ceil().max(0.0) as usize;
        let h = if steps > 0 {
            (target - self.u) / steps as f64
        } else {
            0.0
        };
        for j in 1..=steps {
            let u_next = if j == steps { target } else { self.u + h };
            let x_next = curve.eval(u_next);
            let t_next = curve.deriv(u_next).normalize();
            let (n_next, _) = reflect_step(&self.x, &x_next, &self.n, &self.t, &t_next);
            self.u = u_next;
            self.x = x_next;
            self.t = t_next;
            self.n = if j % ORTHONORMALISE_EVERY == 0 {
                orthonormalise(&n_next, &self.t)
            } else {
                n_next
            };
        }
        self.n = orthonormalise(&self.n, &self.t);
    }

    fn frame(&self) -> Frame {
        frame_from_nt(&self.x, &self.n, &self.t)
    }
}

/// A frame as a 4×4 homogeneous matrix `T = [[R, x], [0, 1]]`, column-major, 16 numbers
/// (the layout of softkin's files, `docs/formats.md`).
pub fn frame_to_column_major(frame: &Frame) -> [f64; 16] {
    let m = frame.to_homogeneous();
    let mut out = [0.0; 16];
    out.copy_from_slice(m.as_slice());
    out
}

/// Reads a column-major 4×4 homogeneous matrix. Returns `None` unless every number is finite,
/// the rotation block is orthonormal with determinant +1 (to 1e-6) and the last row is `0 0 0 1`.
pub fn frame_from_column_major(m: &[f64; 16]) -> Option<Frame> {
    if m.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let h = nalgebra::Matrix4::from_column_slice(m);
    let last_row_ok = h[(3, 0)].abs() < 1e-9
        && h[(3, 1)].abs() < 1e-9
        && h[(3, 2)].abs() < 1e-9
        && (h[(3, 3)] - 1.0).abs() < 1e-9;
    let r: Matrix3<f64> = h.fixed_view::<3, 3>(0, 0).into_owned();
    let orthonormal = (r.transpose() * r - Matrix3::identity()).abs().max() < 1e-6;
    if !last_row_ok || !orthonormal || r.determinant() < 0.0 {
        return None;
    }
    let x = Vector3::new(h[(0, 3)], h[(1, 3)], h[(2, 3)]);
    Some(Frame::from_parts(
        Translation3::from(x),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    ))
}
