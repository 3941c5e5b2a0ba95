//! The kinematic core against closed forms: exact arcs, arcs with straight ends, helices.

use softkin::nalgebra::{Rotation3, UnitQuaternion};
use softkin::{
    angle_between, fit_sample, rmf, surface_paths, CcArc, Curve, ExtendedArc, FitOptions, Frame,
    Model, Params, Point3, Sample, TerminationReason, Vector3,
};
use std::f64::consts::PI;

const R: f64 = 0.0175; // actuator radius [m]

fn arc_sample(arc: &CcArc, points: usize) -> Sample {
    Sample::from_paths("arc", surface_paths(arc, R, 3, points, 2048))
}

fn rotation_error(a: &Frame, b: &Frame) -> f64 {
    a.rotation.angle_to(&b.rotation)
}

#[test]
fn pcc_recovers_exact_arcs_to_1e9() {
    for &theta_deg in &[0.0, 1e-6, 30.0, 90.0, 135.0, 179.0, 181.0, 270.0, 340.0] {
        for &phi in &[0.0, 0.7, PI, -2.0] {
            let length = 0.1;
            let kappa = f64::to_radians(theta_deg) / length;
            let want = CcArc {
                kappa,
                phi: if kappa == 0.0 { 0.0 } else { phi },
                length,
            };
            let fit =
                fit_sample(&arc_sample(&want, 50), Model::Pcc, &FitOptions::default()).unwrap();
            let Params::Pcc {
                kappa: k,
                phi: p,
                length: l,
            } = fit.params
            else {
                panic!("pcc params")
            };
            let dphi = if kappa * length < 1e-6 {
                0.0
            } else {
                (p - want.phi + PI).rem_euclid(2.0 * PI) - PI
            };
            assert!(
                (k - kappa).abs() < 1e-9 * kappa.max(1.0),
                "θ {theta_deg}°: κ wanted {kappa}, got {k}"
            );
            assert!(
                dphi.abs() < 1e-9,
                "θ {theta_deg}°: φ wanted {}, got {p}",
                want.phi
            );
            assert!(
                (l - length).abs() < 1e-9 * length,
                "θ {theta_deg}°: ℓ wanted {length}, got {l}"
            );
            assert!(
                fit.mean_deviation < 1e-9 * length,
                "θ {theta_deg}°: mean deviation {}",
                fit.mean_deviation
            );
            let e = fit.tip_error_deg;
            assert!(
                e.tangent < 1e-6 && e.normal.unwrap() < 1e-6 && e.binormal.unwrap() < 1e-6,
                "θ {theta_deg}°, φ {phi}: tip errors {e:?}"
            );
        }
    }
}

#[test]
fn pcc_transform_is_webster_jones() {
    let arc = CcArc {
        kappa: 12.0,
        phi: 0.4,
        length: 0.1,
    };
    for i in 0..=10 {
        let s = 0.01 * i as f64;
        let t = arc.transform(s);
        let rz = |a: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), a);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), arc.kappa * s);
        let want = rz(arc.phi) * ry * rz(-arc.phi);
        let diff = (t.rotation.to_rotation_matrix().matrix() - want.matrix())
            .abs()
            .max();
        assert!(diff < 1e-14, "s {s}: rotation differs by {diff}");
        let (k, p) = (arc.kappa, arc.phi);
        let want_x = Vector3::new(
            p.cos() * (1.0 - (k * s).cos()) / k,
            p.sin() * (1.0 - (k * s).cos()) / k,
            (k * s).sin() / k,
        );
        assert!((t.translation.vector - want_x).norm() < 1e-15, "s {s}");
        // The tangent is the frame's third column.
        let tangent = arc.deriv(s / arc.length).normalize();
        assert!(angle_between(&tangent, &(t.rotation * Vector3::z())) < 1e-14);
    }
}

#[test]
fn epcc_recovers_straight_ends() {
    for &(theta_deg, frac) in &[
        (30.0, 0.1),
        (90.0, 0.25),
        (90.0, 0.05),
        (150.0, 0.15),
        (200.0, 0.2),
    ] {
        let length = 0.1;
        let pcc = CcArc {
            kappa: f64::to_radians(theta_deg) / length,
            phi: -2.5,
            length,
        };
        let s_true = frac * ExtendedArc::max_straight_length(&pcc).min(length);
        let shape = ExtendedArc::from_pcc(&pcc, s_true).unwrap();
        // The shape keeps the arc's tip frame.
        let tip_err = rotation_error(&shape.tip_frame(), &pcc.tip_frame());
        assert!(tip_err < 1e-12, "tip frame differs by {tip_err}");
        assert!((shape.end() - pcc.end()).norm() < 1e-15 * 1e3);
        let fit = fit_sample(
            &Sample::from_paths("e", surface_paths(&shape, R, 3, 60, 4096)),
            Model::Epcc,
            &FitOptions::default(),
        )
        .unwrap();
        let Params::Epcc {
            base_length,
            tip_length,
            kappa,
            ..
        } = fit.params
        else {
            panic!()
        };
        eprintln!("θ {theta_deg}°: s wanted {s_true:.9}, got base {base_length:.9} tip {tip_length:.9}; mean dev {:.2e} m, {} it", fit.mean_deviation, fit.iterations);
        assert!(
            (base_length - s_true).abs() < 1e-7 * length,
            "θ {theta_deg}°: base_length wanted {s_true}, got {base_length}"
        );
        assert!((tip_length - s_true).abs() < 1e-7 * length);
        assert!((kappa - shape.kappa).abs() < 1e-5 * shape.kappa);
        assert!(
            fit.mean_deviation < 1e-8 * length,
            "mean deviation {}",
            fit.mean_deviation
        );
    }
}

#[test]
fn hermite_on_exact_arcs() {
    // How close a cubic comes to an exact arc: the classic Bézier arc (tangents 4r·tan(θ/4)) has
    // a radial error of about 2.7e-4·r at 90°, growing like θ⁶; the fitted spline must do at
    // least as well (bounds relative to ℓ = rθ: 30° → 3.7e-7·r/ℓ·…, rounded up).
    for &(theta_deg, bound) in &[(30.0, 1e-6), (90.0, 2e-4), (180.0, 5e-3)] {
        let length = 0.1;
        let arc = CcArc {
            kappa: f64::to_radians(theta_deg) / length,
            phi: 1.0,
            length,
        };
        let fit = fit_sample(
            &arc_sample(&arc, 50),
            Model::Hermite,
            &FitOptions::default(),
        )
        .unwrap();
        let rel = fit.mean_deviation / length;
        eprintln!(
            "Hermite on a {theta_deg}° arc: mean deviation {:.3e} m ({rel:.2e} of ℓ), max {:.3e} m, tip errors {:?}, {} iterations",
            fit.mean_deviation, fit.max_deviation, fit.tip_error_deg, fit.iterations
        );
        assert!(fit.converged);
        assert!(
            rel < bound,
            "θ {theta_deg}°: mean deviation {rel:e} of ℓ, bound {bound:e}"
        );
        assert!(fit.tip_error_deg.tangent < 1e-9);
    }
}

/// Unit-speed helix of radius a and pitch parameter b: x(s) = (a cos(s/c), a sin(s/c), b s/c).
struct Helix {
    a: f64,
    b: f64,
    len: f64,
}

impl Helix {
    fn c(&self) -> f64 {
        self.a.hypot(self.b)
    }
    fn frenet(&self, s: f64) -> (Vector3, Vector3, Vector3) {
        let (c, w) = (self.c(), s / self.c());
        let t = Vector3::new(-self.a * w.sin(), self.a * w.cos(), self.b) / c;
        let n = Vector3::new(-w.cos(), -w.sin(), 0.0);
        (t, n, t.cross(&n))
    }
}

impl Curve for Helix {
    fn eval(&self, u: f64) -> Point3 {
        let w = u * self.len / self.c();
        Point3::new(self.a * w.cos(), self.a * w.sin(), self.b * w)
    }
    fn deriv(&self, u: f64) -> Vector3 {
        self.frenet(u * self.len).0 * self.len
    }
    fn deriv2(&self, u: f64) -> Vector3 {
        let w = u * self.len / self.c();
        Vector3::new(-w.cos(), -w.sin(), 0.0)
            * (self.a * self.len * self.len / (self.c() * self.c()))
    }
}

#[test]
fn double_reflection_on_a_helix_is_fourth_order() {
    // The RMF normal turns against the Frenet normal at the rate −τ, τ = b/c².
    let h = Helix {
        a: 0.03,
        b: 0.02,
        len: 0.3,
    };
    let tau = h.b / (h.c() * h.c());
    let (t0, n0, b0) = h.frenet(0.0);
    let exact = |s: f64| {
        let (_, n, b) = h.frenet(s);
        let ang = -tau * s;
        n * ang.cos() + b * ang.sin()
    };
    let points_for = |steps: usize| -> Vec<(Point3, Vector3)> {
        (0..=steps)
            .map(|i| {
                let u = i as f64 / steps as f64;
                (h.eval(u), h.deriv(u).normalize())
            })
            .collect()
    };
    let start = softkin::Frame::from_parts(
        Point3::origin().coords.into(),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[n0, b0, t0])),
    );
    let mut errors = Vec::new();
    for &steps in &[8usize, 16, 32, 64] {
        let samples = points_for(steps);
        let (pts, tans): (Vec<Point3>, Vec<Vector3>) = samples.into_iter().unzip();
        let frames = softkin::double_reflection(&pts, &tans, &start);
        let n_end = frames.last().unwrap().rotation * Vector3::x();
        let err = angle_between(&n_end, &exact(h.len));
        errors.push(err);
        // Frames stay orthonormal and right-handed, with t the curve tangent.
        for (f, t) in frames.iter().zip(&tans) {
            assert!(angle_between(&(f.rotation * Vector3::z()), t) < 1e-12);
        }
    }
    let orders: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("helix RMF end-normal errors {errors:?}, observed orders {orders:.3?}");
    for o in &orders {
        assert!((3.7..4.3).contains(o), "observed order {o}, expected 4");
    }
}

#[test]
fn rmf_agrees_with_the_pcc_transform_on_an_arc() {
    for &theta_deg in &[10.0, 90.0, 180.0, 300.0] {
        let arc = CcArc {
            kappa: f64::to_radians(theta_deg) / 0.1,
            phi: 2.2,
            length: 0.1,
        };
        let us: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
        let frames = rmf(&arc, &us, 256);
        let worst = us
            .iter()
            .zip(&frames)
            .map(|(&u, f)| rotation_error(f, &arc.transform(u * arc.length)))
            .fold(0.0, f64::max);
        eprintln!("θ {theta_deg}°: max RMF vs closed-form rotation difference {worst:.2e} rad (256 steps)");
        assert!(
            worst < 1e-9,
            "θ {theta_deg}°: RMF and PCC transform differ by {worst} rad"
        );
    }
}

#[test]
fn hermite_tip_frame_accuracy_with_the_default_steps() {
    let arc = CcArc {
        kappa: PI / 0.1,
        phi: 0.3,
        length: 0.1,
    };
    let sample = arc_sample(&arc, 50);
    let coarse = fit_sample(&sample, Model::Hermite, &FitOptions::default()).unwrap();
    let fine = fit_sample(
        &sample,
        Model::Hermite,
        &FitOptions {
            frame_steps: 4096,
            ..Default::default()
        },
    )
    .unwrap();
    let dn = (coarse.tip_error_deg.normal.unwrap() - fine.tip_error_deg.normal.unwrap()).abs();
    eprintln!(
        "180° spline: tip normal error {} ° (128 steps) vs {} ° (4096): difference {dn:.2e}°",
        coarse.tip_error_deg.normal.unwrap(),
        fine.tip_error_deg.normal.unwrap()
    );
    assert!(
        dn < 1e-6,
        "default frame steps change the tip normal error by {dn}°"
    );
}

#[test]
fn hermite_tip_frame_steps_on_a_twisted_shape() {
    // A shape with varying curvature and a turning bending plane: the spline's RMF is not an
    // arc's, so the double reflection error shows. The default steps put the tip frame within
    // 1e-9 rad of a 4 096-step one, and the error falls as steps⁻⁴.
    let (pts, tans) =
        softkin::integrate_profile(0.1, 50, |s| (20.0 * (1.0 - 8.0 * s), 0.5 + 8.0 * s));
    let sample = Sample::from_paths("twist", softkin::surface_paths_along(&pts, &tans, R, 3));
    let tip_frame = |steps: usize| {
        let fit = fit_sample(
            &sample,
            Model::Hermite,
            &FitOptions {
                frame_steps: steps,
                ..Default::default()
            },
        )
        .unwrap();
        softkin::frame_from_column_major(&fit.tip_frame).unwrap()
    };
    let reference = tip_frame(4096);
    let mut errors = Vec::new();
    for &steps in &[16usize, 32, 64, 128] {
        let e = rotation_error(&tip_frame(steps), &reference);
        eprintln!("{steps} steps: tip frame {e:.2e} rad from 4096 steps");
        if steps == softkin::DEFAULT_FRAME_STEPS {
            assert!(e < 1e-9, "{steps} steps: {e} rad");
        }
        errors.push(e);
    }
    for w in errors.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (3.7..4.3).contains(&order),
            "observed order {order} ({errors:?})"
        );
    }
}

#[test]
fn epcc_on_a_corner_stays_an_arc_through_the_tip() {
    // An L-shaped backbone (the limit s → s_max, where the arc shrinks to a corner): the fit
    // must still end on the tip with the conventional arc's tip frame, never collapse to a rod.
    let mut pts: Vec<Point3> = (0..=10)
        .map(|i| Point3::new(0.0, 0.0, 0.005 * i as f64))
        .collect();
    let d = Vector3::new(1.0, 0.0, 1.0).normalize();
    pts.extend((1..=10).map(|i| Point3::new(0.0, 0.0, 0.05) + d * (0.005 * i as f64)));
    let fit = fit_sample(
        &Sample::from_backbone("corner", pts.clone()),
        Model::Epcc,
        &FitOptions::default(),
    )
    .unwrap();
    let config = fit.params.configuration().unwrap();
    let tip = *pts.last().unwrap();
    assert!(
        (config.end() - tip).norm() < 1e-9,
        "tip misses by {}",
        (config.end() - tip).norm()
    );
    let Params::Epcc { kappa, .. } = fit.params else {
        panic!()
    };
    assert!(kappa.is_finite() && kappa < 1e7, "κ′ {kappa}");
    assert!(
        fit.mean_deviation < 1e-3,
        "mean deviation {}",
        fit.mean_deviation
    );
}

/// The mean deviation of backbone points from the extended arc of `pcc` with straight ends `s`,
/// by the public nearest-point query (the definition the fit must minimise).
fn epcc_mean(pcc: &CcArc, points: &[Point3], s: f64) -> f64 {
    let e = ExtendedArc::from_pcc(pcc, s).unwrap();
    points
        .iter()
        .map(|p| e.nearest(p, 0.0).distance)
        .sum::<f64>()
        / points.len() as f64
}

#[test]
fn epcc_minimises_the_mean_deviation() {
    // Shapes no extended arc matches: curvature falling or rising along the body, a bending
    // plane that turns, bending from 20° to 300°. A scan of 2 000 values of s, each of the
    // five best refined by golden sections, finds no mean lower than the fit's by 1e-9.
    let shapes: [(f64, f64, f64, f64); 8] = [
        (4.0, 0.8, 0.5, 0.0),
        (15.0, -7.0, 0.5, 0.6),
        (20.0, 8.0, -2.0, 0.0),
        (35.0, -30.0, 1.0, -0.4),
        (45.0, 5.0, 3.0, 0.2),
        (60.0, -40.0, 2.2, 0.0),
        (9.0, 60.0, 0.0, 0.0),
        (50.0, 0.0, -1.0, 0.9),
    ];
    for (k0, slope, phi, twist) in shapes {
        let (pts, tans) =
            softkin::integrate_profile(0.1, 50, |s| (k0 + slope * s, phi + twist * s / 0.1));
        let sample = Sample::from_paths("s", softkin::surface_paths_along(&pts, &tans, R, 3));
        let fit = fit_sample(&sample, Model::Epcc, &FitOptions::default()).unwrap();
        let (backbone, _) = sample.condense().unwrap();
        let pcc = CcArc::through_tip(&backbone.tip().unwrap()).unwrap();
        let Params::Epcc { base_length, .. } = fit.params else {
            panic!()
        };
        let f_fit = epcc_mean(&pcc, &backbone.points, base_length);
        assert!(
            (f_fit - fit.mean_deviation).abs() <= 1e-12 * f_fit,
            "the reported mean {} is the objective {f_fit}",
            fit.mean_deviation
        );
        let s_max = ExtendedArc::max_straight_length(&pcc) * (1.0 - 1e-6);
        let n = 2000;
        let scan: Vec<(f64, f64)> = (0..=n)
            .map(|j| {
                let s = s_max * j as f64 / n as f64;
                (s, epcc_mean(&pcc, &backbone.points, s))
            })
            .collect();
        let mut order: Vec<usize> = (0..=n).collect();
        order.sort_by(|&a, &b| scan[a].1.total_cmp(&scan[b].1));
        let mut brute = scan[order[0]].1;
        for &j in order.iter().take(5) {
            let (mut a, mut b) = (scan[j.saturating_sub(1)].0, scan[(j + 1).min(n)].0);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..100 {
                let (x1, x2) = (b - g * (b - a), a + g * (b - a));
                if epcc_mean(&pcc, &backbone.points, x1) < epcc_mean(&pcc, &backbone.points, x2) {
                    b = x2;
                } else {
                    a = x1;
                }
            }
            brute = brute.min(epcc_mean(&pcc, &backbone.points, 0.5 * (a + b)));
        }
        eprintln!(
            "θ {:.0}°: fit mean {f_fit:.6e} m ({} evaluations), brute force {brute:.6e} m",
            pcc.theta().to_degrees(),
            fit.iterations
        );
        assert!(
            f_fit <= brute * (1.0 + 1e-9),
            "θ {:.1}°: fit mean {f_fit:e} above the brute-force {brute:e}",
            pcc.theta().to_degrees()
        );
    }
}

/// The mean distance of `points` to the spline through `tip` with tip tangent `t1` and scales
/// (m0, m1), each distance by the robust search of [`Curve::nearest`].
fn spline_mean(points: &[Point3], tip: Point3, t1: softkin::UnitVector3, m: (f64, f64)) -> f64 {
    let h = softkin::HermiteSpline::new(tip, t1, m.0, m.1);
    points
        .iter()
        .map(|q| h.nearest(q, 1e-15).distance)
        .sum::<f64>()
        / points.len() as f64
}

#[test]
#[ignore = "slow tier: a 200 × 200 brute-force grid per shape (cargo test -- --ignored)"]
fn hermite_on_exact_arcs_reaches_the_brute_force_optimum() {
    // Exact arcs of 20°–300°, and arcs with straight ends: the fitted scales' mean deviation
    // is within 0.1 % of the best of a 200 × 200 grid of (m0, m1) around the fit (a factor
    // e^±0.3 each), refined by a compass search (eight directions: the mean has ridges along
    // its kinks) from the fit itself and from the grid's three best cells.
    use rayon::prelude::*;
    let length = 0.1;
    let mut shapes: Vec<(String, Sample)> = (2..=30)
        .map(|k| {
            let deg = 10.0 * k as f64;
            let arc = CcArc {
                kappa: deg.to_radians() / length,
                phi: 0.4,
                length,
            };
            (format!("{deg}° arc"), arc_sample(&arc, 50))
        })
        .collect();
    for (deg, straight) in [(90.0f64, 0.1), (180.0, 0.15), (270.0, 0.05)] {
        let kappa = deg.to_radians() / (length * (1.0 - 2.0 * straight));
        let (pts, tans) = softkin::integrate_profile(length, 50, |s| {
            let inside = s > straight * length && s < (1.0 - straight) * length;
            (if inside { kappa } else { 0.0 }, 0.4)
        });
        shapes.push((
            format!("{deg}° arc with straight ends of {straight}·ℓ"),
            Sample::from_paths("s", softkin::surface_paths_along(&pts, &tans, R, 3)),
        ));
    }
    for (name, sample) in shapes {
        let fit = fit_sample(&sample, Model::Hermite, &FitOptions::default()).unwrap();
        let Params::Hermite {
            tip,
            tip_tangent,
            m0,
            m1,
        } = fit.params
        else {
            panic!("hermite params")
        };
        let (backbone, _) = sample.condense().unwrap();
        let points = &backbone.points;
        let tip = Point3::from(tip);
        let t1 = softkin::UnitVector3::new_normalize(Vector3::from(tip_tangent));
        let f = |m: (f64, f64)| spline_mean(points, tip, t1, m);
        let f_fit = f((m0, m1));
        let n = 200;
        let at = |j: usize| (0.6 * j as f64 / (n - 1) as f64 - 0.3).exp();
        let grid: Vec<(f64, (f64, f64))> = (0..n * n)
            .into_par_iter()
            .map(|k| {
                let m = (m0 * at(k / n), m1 * at(k % n));
                (f(m), m)
            })
            .collect();
        let mut order: Vec<usize> = (0..grid.len()).collect();
        order.sort_by(|&a, &b| grid[a].0.total_cmp(&grid[b].0));
        let mut brute = grid[order[0]].0;
        let starts =
            std::iter::once((f_fit, (m0, m1))).chain(order.iter().take(3).map(|&k| grid[k]));
        for (mut best, mut m) in starts {
            let mut step = 0.6 / (n - 1) as f64;
            while step > 1e-7 {
                let moves = [
                    (step, 0.0),
                    (-step, 0.0),
                    (0.0, step),
                    (0.0, -step),
                    (step, step),
                    (-step, -step),
                    (step, -step),
                    (-step, step),
                ];
                match moves
                    .iter()
                    .map(|&(a, b)| {
                        let t = (m.0 * f64::exp(a), m.1 * f64::exp(b));
                        (f(t), t)
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                {
                    Some((v, t)) if v < best => (best, m) = (v, t),
                    _ => step *= 0.5,
                }
            }
            brute = brute.min(best);
        }
        eprintln!(
            "{name}: fit mean {f_fit:.6e} m (reported {:.6e}, {} evaluations, converged {}), brute force {brute:.6e} m ({:+.3} %)",
            fit.mean_deviation,
            fit.iterations,
            fit.converged,
            100.0 * (f_fit / brute - 1.0)
        );
        assert!(
            f_fit <= brute * (1.0 + 1e-3),
            "{name}: fit mean {f_fit:e} more than 0.1 % above the brute-force optimum {brute:e}"
        );
    }
}

#[test]
fn fits_record_why_they_stopped_and_warn_of_broken_conventions() {
    // Exact arcs up to 300°: PCC is a closed form, the others converge, nothing to warn of (a
    // bent body's first chord is tilted by half the turn to the next: no false alarm).
    for theta_deg in [10.0, 90.0, 300.0] {
        let length = 0.1;
        let arc = CcArc {
            kappa: f64::to_radians(theta_deg) / length,
            phi: 0.4,
            length,
        };
        let sample = arc_sample(&arc, 30);
        for (model, expected) in [
            (Model::Pcc, &[TerminationReason::ClosedForm][..]),
            (Model::Epcc, &[TerminationReason::Converged][..]),
            (
                Model::Hermite,
                &[TerminationReason::Converged, TerminationReason::NoiseFloor][..],
            ),
        ] {
            let fit = fit_sample(&sample, model, &FitOptions::default()).unwrap();
            assert!(
                expected.contains(&fit.termination),
                "{theta_deg}° {model:?}: {:?}",
                fit.termination
            );
            assert!(fit.converged);
            assert!(
                fit.warnings.is_empty(),
                "{theta_deg}° {model:?}: {:?}",
                fit.warnings
            );
        }
    }

    // The same arc not in the base frame: shifted off the origin, or leaving along +x.
    let arc = CcArc {
        kappa: 1.0,
        phi: 0.0,
        length: 0.1,
    };
    let points = arc_sample(&arc, 30).condense().unwrap().0.points;
    let shifted: Vec<Point3> = points
        .iter()
        .map(|p| p + Vector3::new(0.004, 0.0, 0.0))
        .collect();
    let fit = fit_sample(
        &Sample::from_backbone("shifted", shifted),
        Model::Pcc,
        &FitOptions::default(),
    )
    .unwrap();
    assert_eq!(fit.warnings.len(), 1, "{:?}", fit.warnings);
    assert!(
        fit.warnings[0].contains("4.000 mm from the base origin"),
        "{:?}",
        fit.warnings
    );
    let turn = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.5 * PI);
    let rotated: Vec<Point3> = points.iter().map(|p| turn * p).collect();
    let fit = fit_sample(
        &Sample::from_backbone("rotated", rotated),
        Model::Pcc,
        &FitOptions::default(),
    )
    .unwrap();
    // The first chord of the rotated arc: 90° and half the turn of a chord (0.1°).
    assert_eq!(fit.warnings.len(), 1, "{:?}", fit.warnings);
    assert!(
        fit.warnings[0].contains("90.1° away from +z"),
        "{:?}",
        fit.warnings
    );

    // A hairpin (up 50 mm, a 2 mm wide turn, back down): a cubic wants a loop far longer than
    // the backbone (the unbounded fit runs away); refitted within m ≤ 3ℓ it ends at that bound,
    // and the fit says both.
    let mut hairpin: Vec<Point3> = (0..=25)
        .map(|i| Point3::new(0.0, 0.0, 0.002 * i as f64))
        .collect();
    hairpin.extend((1..=24).map(|i| Point3::new(0.002, 0.0, 0.05 - 0.002 * i as f64)));
    let fit = fit_sample(
        &Sample::from_backbone("hairpin", hairpin),
        Model::Hermite,
        &FitOptions::default(),
    )
    .unwrap();
    assert!(!fit.converged);
    assert_eq!(
        fit.termination,
        TerminationReason::AtScaleBound,
        "{:?}",
        fit.params
    );
    assert_eq!(fit.warnings.len(), 2, "{:?}", fit.warnings);
    assert!(
        fit.warnings[0].contains("the unbounded fit ran away")
            && fit.warnings[1].contains("at the refit's bound of 3×"),
        "{:?}",
        fit.warnings
    );
    let softkin::Params::Hermite { m0, m1, .. } = fit.params else {
        panic!()
    };
    assert!(m0.max(m1) <= 3.0 * 0.0988 + 1e-3, "m0 {m0} m1 {m1}");

    // A right-angled corner just before the tip: a short tip tangent scale, still a minimum.
    let mut corner: Vec<Point3> = (0..=20)
        .map(|i| Point3::new(0.0, 0.0, 0.005 * i as f64))
        .collect();
    corner.extend((1..=2).map(|i| Point3::new(0.001 * i as f64, 0.0, 0.1)));
    let fit = fit_sample(
        &Sample::from_backbone("corner", corner),
        Model::Hermite,
        &FitOptions::default(),
    )
    .unwrap();
    assert!(fit.converged, "{:?} {:?}", fit.termination, fit.params);
    assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
}

#[test]
fn fits_of_data_against_the_conventions_warn_and_are_not_converged() {
    let arc = CcArc {
        kappa: f64::to_radians(90.0) / 0.1,
        phi: 0.4,
        length: 0.1,
    };
    let good = arc_sample(&arc, 30);
    let check = |sample: &Sample, want: &str| {
        for model in [Model::Pcc, Model::Epcc, Model::Hermite] {
            let fit = fit_sample(sample, model, &FitOptions::default()).unwrap();
            assert!(
                !fit.converged,
                "{} {model:?}: {:?}",
                sample.id, fit.warnings
            );
            assert!(
                fit.warnings.iter().any(|w| w.contains(want)),
                "{} {model:?}: {:?}",
                sample.id,
                fit.warnings
            );
        }
    };

    // Paths listed tip → base: the backbone ends at the origin (and only that is said).
    let mut reversed = good.clone();
    reversed.id = "reversed".into();
    reversed.paths.iter_mut().for_each(|p| p.reverse());
    check(&reversed, "run tip → base");
    let fit = fit_sample(&reversed, Model::Pcc, &FitOptions::default()).unwrap();
    assert_eq!(fit.warnings.len(), 1, "{:?}", fit.warnings);

    // Paths in clockwise order (0, 2, 1).
    let mut clockwise = good.clone();
    clockwise.id = "clockwise".into();
    clockwise.paths.swap(1, 2);
    check(&clockwise, "clockwise");

    // A full turn and more: exact arcs of 360° and 540°.
    for theta_deg in [360.0, 540.0] {
        let mut loop_ = arc_sample(
            &CcArc {
                kappa: f64::to_radians(theta_deg) / 0.1,
                ..arc
            },
            60,
        );
        loop_.id = format!("{theta_deg}");
        check(&loop_, &format!("turns {theta_deg:.0}° in all"));
    }

    // Marker noise on a straight body (±0.5 mm on 2 mm spacing) is no turn.
    let mut state = 7_u64;
    let mut noise = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e-3
    };
    let noisy: Vec<Point3> = (0..50)
        .map(|i| Point3::new(noise(), noise(), 0.002 * i as f64 + 0.2 * noise()))
        .collect();
    let fit = fit_sample(
        &Sample::from_backbone("noisy", noisy),
        Model::Pcc,
        &FitOptions::default(),
    )
    .unwrap();
    assert!(
        !fit.warnings.iter().any(|w| w.contains("in all")),
        "{:?}",
        fit.warnings
    );
    // And the 90° arc itself is left alone.
    let fit = fit_sample(&good, Model::Hermite, &FitOptions::default()).unwrap();
    assert!(
        fit.converged && fit.warnings.is_empty(),
        "{:?}",
        fit.warnings
    );
}
