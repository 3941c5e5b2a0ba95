//! The whole tip frame of an encoded configuration — position, normal, binormal and tangent —
//! and its exact derivatives with respect to the encoding: what a robot's inverse kinematics
//! chains, and what an orientation target needs.
//!
//! The frame is the one a [`softkin::Chain`] uses ([`softkin::segment_frame`] at the tip): the
//! closed-form arc frame for PCC and EPCC, and for the spline the rotation-minimising frame by
//! double reflection, Richardson-extrapolated ([`softkin::rmf_at_extrapolated`]). The
//! derivatives are carried through that very computation in forward mode ([`crate::dual`]),
//! so they are the derivatives of the frame computed, not of an approximation of it.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use crate::dual::{self, constant3, Dual, V3};
use crate::encoding::{encoded_len, MIN_LENGTH};
use crate::tip::ArcFunctions;
use crate::LearnError;
use softkin::Model;

/// A tip frame and its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipFrame {
    /// The columns of the 4×4 transform: normal n, binormal b, tangent t (the rotation) and the
    /// position x `[m]`, in the segment's base frame.
    pub columns: [[f64; 3]; 4],
    /// `derivative[j][c]` = ∂columns\[c\]/∂yⱼ; rows beyond [`encoded_len`] are 0.
    pub derivative: [[[f64; 3]; 4]; 8],
}

impl TipFrame {
    fn of(columns: [V3; 4]) -> TipFrame {
        let mut out = TipFrame {
            columns: [[0.0; 3]; 4],
            derivative: [[[0.0; 3]; 4]; 8],
        };
        for (c, col) in columns.iter().enumerate() {
            for r in 0..3 {
                out.columns[c][r] = col[r].v;
                for j in 0..8 {
                    out.derivative[j][c][r] = col[r].d[j];
                }
            }
        }
        out
    }

    /// The frame as a [`softkin::Frame`].
    pub fn frame(&self) -> softkin::Frame {
        let [n, b, t, x] = self.columns;
        let m = nalgebra::Matrix3::from_columns(&[n.into(), b.into(), t.into()]);
        softkin::Frame::from_parts(
            softkin::Vector3::from(x).into(),
            nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix_unchecked(m),
            ),
        )
    }
}

/// The tip frame of the configuration that the encoded outputs `y` decode to
/// ([`crate::encoding::decode`]), with the spline's frame walked in `frame_steps` coarse steps
/// (as [`softkin::Chain::with_frame_steps`]; [`softkin::CHAIN_FRAME_STEPS`] is a chain's
/// default). Where decoding clamps an output the derivative with respect to it is 0. Errors as
/// decoding does.
///
/// ```
/// use softkin::Model;
/// use softkin_learn::tip_frame;
/// // A quarter circle toward +x: the tangent ends along +x, the normal along −z.
/// let f = tip_frame(Model::Pcc, &[10.0, 0.0, std::f64::consts::PI / 20.0], 4)?;
/// assert!((f.columns[2][0] - 1.0).abs() < 1e-15 && (f.columns[0][2] + 1.0).abs() < 1e-15);
/// # Ok::<(), softkin_learn::LearnError>(())
/// ```
pub fn tip_frame(model: Model, y: &[f64], frame_steps: usize) -> Result<TipFrame, LearnError> {
    crate::encoding::decode(model, y)?;
    debug_assert_eq!(y.len(), encoded_len(model));
    let columns = match model {
        Model::Pcc => {
            let l = if y[2] < MIN_LENGTH {
                Dual::constant(MIN_LENGTH)
            } else {
                Dual::variable(y[2], 2)
            };
            let (rotation, p) = arc(Dual::variable(y[0], 0), Dual::variable(y[1], 1), l);
            [rotation[0], rotation[1], rotation[2], p]
        }
        Model::Epcc => epcc_frame(y),
        Model::Hermite => hermite_frame(y, frame_steps),
    };
    Ok(TipFrame::of(columns))
}

/// The arc of curvature vector `(a, b)` and length `l`: its end rotation's columns (n, b, t)
/// and end position, smooth through the straight arc. With k⊥ = (−b, a, 0) (κ times the axis
/// of the bend) and θ² = q = l²κ², Rodrigues' formula reads R = I + F·l·[k⊥]× + G·l²·[k⊥]×²
/// with F = sin θ/θ and G = (1 − cos θ)/θ², and the position is (a·l²G, b·l²G, l·F).
fn arc(a: Dual, b: Dual, l: Dual) -> ([V3; 3], V3) {
    let k2 = a * a + b * b;
    let q = l * l * k2;
    let m = ArcFunctions::of(q.v);
    let f = q.map(m.f, m.df);
    let g = q.map(m.g, m.dg);
    let fl = f * l;
    let gl2 = g * l * l;
    let k = [-b, a, Dual::constant(0.0)];
    let zero = Dual::constant(0.0);
    let one = Dual::constant(1.0);
    let basis = [[one, zero, zero], [zero, one, zero], [zero, zero, one]];
    let mut rotation = basis;
    for (column, e) in rotation.iter_mut().zip(&basis) {
        // R e = e + F l (k × e) + G l² (k (k·e) − κ² e).
        let ke = dual::cross(&k, e);
        let kk = dual::sub(&dual::scale(&k, dual::dot(&k, e)), &dual::scale(e, k2));
        *column = dual::add(&dual::add(e, &dual::scale(&ke, fl)), &dual::scale(&kk, gl2));
    }
    let position = [a * gl2, b * gl2, fl];
    (rotation, position)
}

/// The extended arc: a straight base s along +z, the arc, a straight tip s along the arc's end
/// tangent (decoded as [`crate::encoding::decode`] does, clamps included).
fn epcc_frame(y: &[f64]) -> [V3; 4] {
    let s = if y[3] > 0.0 {
        Dual::variable(y[3], 3)
    } else {
        Dual::constant(0.0)
    };
    let mut arc_length = if y[2] > 0.0 {
        Dual::variable(y[2], 2)
    } else {
        Dual::constant(0.0)
    };
    if arc_length.v + 2.0 * s.v < MIN_LENGTH {
        arc_length = Dual::constant(MIN_LENGTH);
    }
    let (r, p) = arc(Dual::variable(y[0], 0), Dual::variable(y[1], 1), arc_length);
    // x = (0, 0, s) + p + s·t.
    let base = [Dual::constant(0.0), Dual::constant(0.0), s];
    let x = dual::add(&dual::add(&base, &p), &dual::scale(&r[2], s));
    [r[0], r[1], r[2], x]
}

/// Reflection steps between re-orthonormalisations, as the core's walk takes them.
const ORTHONORMALISE_EVERY: usize = 8;

/// One double-reflection step of the normal from (x_i, n_i, t_i) to x_{i+1} with tangent
/// t_{i+1}.
fn reflect(x_i: &V3, x_next: &V3, n_i: &V3, t_i: &V3, t_next: &V3) -> V3 {
    let v1 = dual::sub(x_next, x_i);
    let c1 = dual::dot(&v1, &v1);
    let (n_l, t_l) = if c1.v > 0.0 {
        let k = Dual::constant(2.0) / c1;
        (
            dual::sub(n_i, &dual::scale(&v1, k * dual::dot(&v1, n_i))),
            dual::sub(t_i, &dual::scale(&v1, k * dual::dot(&v1, t_i))),
        )
    } else {
        (*n_i, *t_i)
    };
    let v2 = dual::sub(t_next, &t_l);
    let c2 = dual::dot(&v2, &v2);
    if c2.v > 0.0 {
        let k = Dual::constant(2.0) / c2;
        dual::sub(&n_l, &dual::scale(&v2, k * dual::dot(&v2, &n_l)))
    } else {
        n_l
    }
}

/// `n` made a unit vector normal to the unit tangent `t`.
fn orthonormalise(n: &V3, t: &V3) -> V3 {
    dual::normalize(&dual::sub(n, &dual::scale(t, dual::dot(t, n))))
}

/// The spline's tip frame: the walk of [`softkin::rmf_at_extrapolated`] at u = 1 (m, 2m and 4m
/// double-reflection steps, m = `frame_steps`, the normal's angle Richardson-extrapolated) in
/// dual numbers.
fn hermite_frame(y: &[f64], frame_steps: usize) -> [V3; 4] {
    let var = |j: usize| Dual::variable(y[j], j);
    let x1 = [var(0), var(1), var(2)];
    let tangent = dual::normalize(&[var(3), var(4), var(5)]);
    let (m0, m1) = (var(6).exp(), var(7).exp());
    let v0 = [Dual::constant(0.0), Dual::constant(0.0), m0];
    let v1 = dual::scale(&tangent, m1);
    // x(u) = c1 u + c2 u² + c3 u³ (HermiteSpline::new).
    let c1 = v0;
    let c2 = dual::sub(
        &dual::sub(&dual::scale_f(&x1, 3.0), &dual::scale_f(&v0, 2.0)),
        &v1,
    );
    let c3 = dual::add(&dual::add(&dual::scale_f(&x1, -2.0), &v0), &v1);
    let fine = 4 * frame_steps.clamp(1, 1 << 20);
    let point = |i: usize| -> (V3, V3) {
        let u = if i == fine {
            1.0
        } else {
            i as f64 / fine as f64
        };
        let mut x = [Dual::constant(0.0); 3];
        let mut d = [Dual::constant(0.0); 3];
        for r in 0..3 {
            x[r] = ((c3[r] * u + c2[r]) * u + c1[r]) * u;
            d[r] = (c3[r] * (3.0 * u) + c2[r] * 2.0) * u + c1[r];
        }
        (x, d)
    };
    let t0 = dual::normalize(&c1);
    let ex = constant3([1.0, 0.0, 0.0]);
    let n0 = dual::normalize(&dual::sub(&ex, &dual::scale(&t0, t0[0])));
    let (mut n_4, mut n_2, mut n_1) = (n0, n0, n0);
    let zero = constant3([0.0; 3]);
    let (mut x_prev, mut t_prev) = (zero, t0);
    let (mut x_2, mut t_2) = (zero, t0);
    let (mut x_1, mut t_1) = (zero, t0);
    for i in 1..=fine {
        let (x, d) = point(i);
        let t = dual::normalize(&d);
        n_4 = reflect(&x_prev, &x, &n_4, &t_prev, &t);
        if i % 2 == 0 {
            n_2 = reflect(&x_2, &x, &n_2, &t_2, &t);
            (x_2, t_2) = (x, t);
            if i % 4 == 0 {
                n_1 = reflect(&x_1, &x, &n_1, &t_1, &t);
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
    let angle = |n: &V3| dual::dot(&dual::cross(&n_4, n), &t).atan2(dual::dot(&n_4, n));
    let (theta_1, theta_2) = (angle(&n_1), angle(&n_2));
    let r_1 = theta_2 + (theta_2 - theta_1) * (1.0 / 15.0);
    let r_2 = theta_2 * (-1.0 / 15.0);
    let turn = r_2 + (r_2 - r_1) * (1.0 / 63.0);
    let (sin, cos) = turn.sin_cos();
    let n = orthonormalise(
        &dual::add(
            &dual::scale(&n_4, cos),
            &dual::scale(&dual::cross(&t, &n_4), sin),
        ),
        &t,
    );
    let b = dual::cross(&t, &n);
    [n, b, t, x]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoding::decode;

    fn cases() -> Vec<(Model, Vec<f64>)> {
        vec![
            (Model::Pcc, vec![3.0, -2.0, 0.1]),
            (Model::Pcc, vec![1e-4, 2e-4, 0.1]),
            (Model::Pcc, vec![0.0, 0.0, 0.1]),
            (Model::Pcc, vec![-20.0, 35.0, 0.12]),
            (Model::Epcc, vec![5.0, 1.0, 0.08, 0.01]),
            (Model::Epcc, vec![5.0, 1.0, -0.01, 0.02]),
            (
                Model::Hermite,
                vec![0.01, -0.02, 0.09, 0.2, -0.1, 1.1, -2.3, -2.2],
            ),
            // Bent past 90° and twisted out of plane.
            (
                Model::Hermite,
                vec![0.045, 0.03, 0.05, 0.8, 0.5, -0.3, -2.4, -2.6],
            ),
        ]
    }

    #[test]
    fn the_frame_is_the_chains_segment_frame() {
        for (model, y) in cases() {
            let f = tip_frame(model, &y, softkin::CHAIN_FRAME_STEPS).unwrap();
            let config = decode(model, &y).unwrap().configuration().unwrap();
            let want = softkin::segment_frame(&config, 1.0, softkin::CHAIN_FRAME_STEPS);
            let m = want.to_homogeneous();
            for c in 0..4 {
                for r in 0..3 {
                    assert!(
                        (f.columns[c][r] - m[(r, c)]).abs() < 1e-13,
                        "{model} {y:?}: column {c} row {r}: {} vs {}",
                        f.columns[c][r],
                        m[(r, c)]
                    );
                }
            }
        }
    }

    #[test]
    fn derivatives_match_central_differences_to_second_order() {
        for (model, y) in cases() {
            let exact = tip_frame(model, &y, 4).unwrap();
            for j in 0..y.len() {
                let fd = |h: f64| {
                    let (mut up, mut down) = (y.clone(), y.clone());
                    up[j] += h;
                    down[j] -= h;
                    let (a, b) = (
                        tip_frame(model, &up, 4).unwrap(),
                        tip_frame(model, &down, 4).unwrap(),
                    );
                    let mut d = [[0.0; 3]; 4];
                    for c in 0..4 {
                        for r in 0..3 {
                            d[c][r] = (a.columns[c][r] - b.columns[c][r]) / (2.0 * h);
                        }
                    }
                    d
                };
                let h = 1e-4 * y[j].abs().max(1e-2);
                let (coarse, fine) = (fd(h), fd(0.5 * h));
                for c in 0..4 {
                    for r in 0..3 {
                        let e = exact.derivative[j][c][r];
                        let (e1, e2) = ((coarse[c][r] - e).abs(), (fine[c][r] - e).abs());
                        let scale = e.abs().max(1.0);
                        assert!(
                            e2 < 1e-6 * scale,
                            "{model} {y:?} ∂col{c}[{r}]/∂y{j}: exact {e}, differences {}",
                            fine[c][r]
                        );
                        if e1 > 1e-8 * scale {
                            assert!(
                                e2 < 0.35 * e1,
                                "{model} ∂col{c}[{r}]/∂y{j}: {e1:e} → {e2:e}"
                            );
                        }
                    }
                }
            }
        }
    }
}
