//! Rotation-minimising frames by the double reflection method (paper Section III.B).

use crate::{Curve, Frame, Point3, Vector3};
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
    let steps_per_unit = steps_per_unit.max(1);
    let mut order: Vec<usize> = (0..us.len()).collect();
    order.sort_by(|&a, &b| us[a].total_cmp(&us[b]));
    let mut out = vec![Frame::identity(); us.len()];

    let tangent = |u: f64| curve.deriv(u).normalize();
    let mut u = 0.0;
    let mut x = curve.eval(0.0);
    let mut t = tangent(0.0);
    let mut n = (Vector3::x() - t * t.x).normalize();
    let h_max = 1.0 / steps_per_unit as f64;
    for &k in &order {
        let target = us[k].clamp(0.0, 1.0);
        let steps = ((target - u) / h_max).ceil().max(0.0) as usize;
        let h = if steps > 0 {
            (target - u) / steps as f64
        } else {
            0.0
        };
        for j in 1..=steps {
            let u_next = if j == steps { target } else { u + h };
            let x_next = curve.eval(u_next);
            let t_next = tangent(u_next);
            let (n_next, _) = reflect_step(&x, &x_next, &n, &t, &t_next);
            u = u_next;
            x = x_next;
            t = t_next;
            n = if j % ORTHONORMALISE_EVERY == 0 {
                orthonormalise(&n_next, &t)
            } else {
                n_next
            };
        }
        n = orthonormalise(&n, &t);
        out[k] = frame_from_nt(&x, &n, &t);
    }
    out
}

/// A frame as a 4×4 homogeneous matrix `T = [[R, x], [0, 1]]`, column-major, 16 numbers
/// (the layout of `DESIGN.md` files).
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
