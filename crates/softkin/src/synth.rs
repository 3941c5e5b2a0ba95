//! Synthetic surface paths around a known centre curve: how closed-form test shapes and example
//! datasets are made.

use crate::frames::{double_reflection, rmf};
use crate::{Curve, Frame, Point3, Vector3};

/// The angle of surface path `k` of `count` about +z in the material frame `[rad]`, in [0, 2π)
/// (`docs/architecture.md`: path 0 at 180°, opposite chamber 0, the others counter-clockwise and
/// equally spaced: π + 2πk/count, so 180°, 300°, 60° for three). `count` 0 is read as 1 (path 0 at
/// 180°).
/// The one definition: the simulator and the FEA mesher use it too (`softkin_sim::path_angle`).
///
/// ```
/// let deg: Vec<f64> = (0..3).map(|k| softkin::path_angle(k, 3).to_degrees()).collect();
/// assert!((deg[0] - 180.0).abs() < 1e-12 && (deg[1] - 300.0).abs() < 1e-12);
/// assert!((deg[2] - 60.0).abs() < 1e-12);
/// assert_eq!(softkin::path_angle(0, 0), std::f64::consts::PI);
/// ```
pub fn path_angle(k: usize, count: usize) -> f64 {
    use std::f64::consts::{PI, TAU};
    (PI + TAU * k as f64 / count.max(1) as f64).rem_euclid(TAU)
}

/// `count` surface paths of `points` points each at distance `radius` `[m]` around `curve`,
/// sampled uniformly in the curve parameter: path k's point is `x + r(cos α n + sin α b)` with the
/// rotation-minimising frame `[n b t]` (started from the base frame, `frame_steps` steps per unit
/// parameter) and α = [`path_angle`]. For equally spaced paths their mean is the curve itself.
pub fn surface_paths<C: Curve + ?Sized>(
    curve: &C,
    radius: f64,
    count: usize,
    points: usize,
    frame_steps: usize,
) -> Vec<Vec<Point3>> {
    let us: Vec<f64> = (0..points)
        .map(|i| i as f64 / (points.max(2) - 1) as f64)
        .collect();
    offset_paths(&rmf(curve, &us, frame_steps), radius, count)
}

/// `count` surface paths at distance `radius` `[m]` around sampled centre points with unit
/// `tangents`, framed by [`double_reflection`] from the base frame (the tangents should start
/// along +z). Used for shapes known only as points, e.g. integrated curvature profiles.
pub fn surface_paths_along(
    points: &[Point3],
    tangents: &[Vector3],
    radius: f64,
    count: usize,
) -> Vec<Vec<Point3>> {
    offset_paths(
        &double_reflection(points, tangents, &Frame::identity()),
        radius,
        count,
    )
}

fn offset_paths(frames: &[Frame], radius: f64, count: usize) -> Vec<Vec<Point3>> {
    (0..count)
        .map(|k| {
            let (s, c) = path_angle(k, count).sin_cos();
            frames
                .iter()
                .map(|f| {
                    let r = f.rotation.to_rotation_matrix();
                    let n = r.matrix().column(0).into_owned();
                    let b = r.matrix().column(1).into_owned();
                    Point3::from(f.translation.vector + (n * c + b * s) * radius)
                })
                .collect()
        })
        .collect()
}

/// A centre line of `length` `[m]` sampled at `points` points base → tip (with unit tangents),
/// integrated from a curvature profile: at arc length s it bends with curvature κ(s) `[1/m]`
/// toward the base-frame direction (cos φ(s), sin φ(s), 0) projected normal to the tangent,
/// where `(κ, φ) = profile(s)`. Midpoint steps, 256 per output interval (errors ~1e-9 of the
/// length for the profiles the tests and demo use). Leaves the base along +z.
pub fn integrate_profile(
    length: f64,
    points: usize,
    profile: impl Fn(f64) -> (f64, f64),
) -> (Vec<Point3>, Vec<Vector3>) {
    let sub = 256;
    let points = points.max(2);
    let steps = (points - 1) * sub;
    let h = length / steps as f64;
    let mut x = Point3::origin();
    let mut t = Vector3::z();
    let (mut pts, mut tans) = (vec![x], vec![t]);
    let bend = |t: &Vector3, s: f64| {
        let (kappa, phi) = profile(s);
        let dir = Vector3::new(phi.cos(), phi.sin(), 0.0);
        let normal = dir - t * t.dot(&dir);
        let len = normal.norm();
        if len > 0.0 {
            normal * (kappa / len)
        } else {
            Vector3::zeros()
        }
    };
    for i in 0..steps {
        let s = i as f64 * h;
        let t_mid = (t + bend(&t, s) * (0.5 * h)).normalize();
        x += t_mid * h;
        t = (t + bend(&t_mid, s + 0.5 * h) * h).normalize();
        if (i + 1) % sub == 0 {
            pts.push(x);
            tans.push(t);
        }
    }
    (pts, tans)
}
