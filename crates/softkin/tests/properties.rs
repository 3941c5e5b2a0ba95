//! Invariants under property tests: frames stay orthonormal; rotating the input about z rotates
//! the outputs.

use proptest::prelude::*;
use softkin::nalgebra::{Unit, UnitQuaternion};
use softkin::{
    fit_sample, integrate_profile, rmf, surface_paths, surface_paths_along, CcArc, Curve,
    FitOptions, HermiteSpline, Model, Params, Point3, Sample, Vector3,
};

fn spline(tip: [f64; 3], tangent: [f64; 3], m0: f64, m1: f64) -> HermiteSpline {
    HermiteSpline::new(
        Point3::from(tip),
        Unit::new_normalize(Vector3::from(tangent)),
        m0,
        m1,
    )
}

#[path = "../src/proptest_config.rs"]
mod proptest_config;

proptest! {
    #![proptest_config(proptest_config::config(64))]

    #[test]
    fn rmf_frames_stay_orthonormal(
        x in -0.08f64..0.08, y in -0.08f64..0.08, z in 0.02f64..0.1,
        tx in -1.0f64..1.0, ty in -1.0f64..1.0, tz in 0.05f64..1.0,
        m0 in 0.03f64..0.2, m1 in 0.03f64..0.2,
    ) {
        let h = spline([x, y, z], [tx, ty, tz], m0, m1);
        let us: Vec<f64> = (0..=16).map(|i| i as f64 / 16.0).collect();
        for (u, f) in us.iter().zip(rmf(&h, &us, 64)) {
            let r = f.rotation.to_rotation_matrix();
            let m = r.matrix();
            let err = (m.transpose() * m - softkin::nalgebra::Matrix3::identity()).abs().max();
            prop_assert!(err < 1e-12, "u {}: RᵀR − I = {:e}", u, err);
            prop_assert!((m.determinant() - 1.0).abs() < 1e-12);
            let t = h.deriv(*u).normalize();
            prop_assert!((m.column(2) - t).norm() < 1e-12, "third column is the tangent");
            prop_assert!((f.translation.vector - h.eval(*u).coords).norm() < 1e-15);
        }
        // The RMF at the base is the base frame.
        let base = rmf(&h, &[0.0], 64)[0];
        prop_assert!(base.rotation.angle() < 1e-12);
    }

    #[test]
    fn rotating_the_input_about_z_rotates_the_outputs(
        theta in 0.1f64..2.5, phi in -3.0f64..3.0, alpha in -3.0f64..3.0, twist in -2.0f64..2.0,
    ) {
        rotation_invariance(theta, phi, alpha, twist)?;
    }

    #[test]
    fn pcc_arcs_round_trip_through_the_tip(theta in 1e-4f64..6.2, phi in -3.1f64..3.1, length in 0.01f64..0.5) {
        let arc = CcArc { kappa: theta / length, phi, length };
        let back = CcArc::through_tip(&arc.end()).unwrap();
        prop_assert!((back.kappa - arc.kappa).abs() < 1e-8 * arc.kappa.max(1.0));
        prop_assert!((back.length - arc.length).abs() < 1e-9 * length.max(1.0) / (1.0 - theta / 6.3));
        // The closed-form nearest point of a point on the arc is itself.
        for i in 0..=10 {
            let u = i as f64 / 10.0;
            let n = arc.nearest(&arc.eval(u), 0.0);
            prop_assert!(n.distance < 1e-12, "distance {:e} at u {}", n.distance, u);
        }
    }
}

#[test]
fn arc_paths_are_reproduced() {
    // surface_paths' mean is the centre curve (paper eq. 1 recovers it).
    let arc = CcArc {
        kappa: 10.0,
        phi: 0.3,
        length: 0.1,
    };
    let paths = surface_paths(&arc, 0.0175, 3, 20, 512);
    let bb = softkin::Backbone::from_paths(
        &paths
            .iter()
            .map(|p| p.iter().copied().map(Some).collect())
            .collect::<Vec<_>>(),
    );
    for (i, p) in bb.points.iter().enumerate() {
        let want = arc.eval(i as f64 / 19.0);
        assert!((p - want).norm() < 1e-15, "point {i}");
    }
}

/// Fits of a shape and of the same shape turned by `alpha` about z agree (the mean deviation,
/// the tangent error, the tip frame turned with the shape, PCC's φ turned by α).
fn rotation_invariance(theta: f64, phi: f64, alpha: f64, twist: f64) -> Result<(), TestCaseError> {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), alpha);
    // A shape that no model matches exactly (varying curvature, turning plane).
    let (pts, tans) = integrate_profile(0.1, 30, |s| {
        (theta * 10.0 * (1.0 - 5.0 * s), phi + twist * s * 10.0)
    });
    let paths = surface_paths_along(&pts, &tans, 0.0175, 3);
    let rotated: Vec<Vec<Point3>> = paths
        .iter()
        .map(|p| p.iter().map(|x| q * x).collect())
        .collect();
    let (a, b) = (
        Sample::from_paths("a", paths),
        Sample::from_paths("b", rotated),
    );
    for model in Model::ALL {
        let fa = fit_sample(&a, model, &FitOptions::default()).unwrap();
        let fb = fit_sample(&b, model, &FitOptions::default()).unwrap();
        let rel = (fa.mean_deviation - fb.mean_deviation).abs() / fa.mean_deviation.max(1e-12);
        // The spline's optimum is converged to ~1e-13 of the objective; rounding in the
        // rotated coordinates moves it less than 1e-7.
        let tol = if model == Model::Hermite { 1e-7 } else { 1e-9 };
        prop_assert!(
            rel < tol,
            "{}: mean deviation {} vs {}",
            model,
            fa.mean_deviation,
            fb.mean_deviation
        );
        prop_assert!((fa.tip_error_deg.tangent - fb.tip_error_deg.tangent).abs() < 1e-6);
        // (The normal error is not invariant: the rotated paths put path 0 at 180° + α at the
        // base, while every model's frame starts from the fixed base frame.)
        // Tip frames: T_b = Q·T_a·Qᵀ (the base frame is kept, so the frame turns with the shape).
        let ta = softkin::frame_from_column_major(&fa.tip_frame).unwrap();
        let tb = softkin::frame_from_column_major(&fb.tip_frame).unwrap();
        let want = softkin::Frame::from_parts(
            (q * ta.translation.vector).into(),
            q * ta.rotation * q.inverse(),
        );
        prop_assert!((want.translation.vector - tb.translation.vector).norm() < 1e-9);
        prop_assert!(
            want.rotation.angle_to(&tb.rotation) < 1e-6,
            "{}: tip frames differ by {}",
            model,
            want.rotation.angle_to(&tb.rotation)
        );
        if let (
            Params::Pcc {
                phi: pa, kappa: ka, ..
            },
            Params::Pcc {
                phi: pb, kappa: kb, ..
            },
        ) = (fa.params, fb.params)
        {
            let d = (pb - pa - alpha + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            prop_assert!(d.abs() < 1e-9, "φ turns by α");
            prop_assert!((ka - kb).abs() < 1e-9 * ka);
        }
    }
    Ok(())
}

/// An input a random run found: the spline's m1 at its bound, where m0 must reach its minimum
/// in every frame (stopping short by a different amount in each frame puts the means 5e-7
/// apart).
#[test]
fn rotation_invariance_with_a_scale_at_its_bound() {
    rotation_invariance(
        2.385760164956099,
        -1.5580008864456596,
        -0.1252043915140058,
        -0.041511917212570595,
    )
    .unwrap();
}
