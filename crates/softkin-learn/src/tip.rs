//! The tip pose of an encoded configuration and its exact derivatives with respect to the
//! encoding: what inverse kinematics composes with the network's Jacobian.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use crate::encoding::{encoded_len, MIN_LENGTH};
use crate::LearnError;
use softkin::Model;

/// The tip position and unit tip tangent of the configuration that network outputs `y` decode
/// to ([`crate::encoding::decode`]), with `jacobian[r][j] = ∂poseᵣ/∂yⱼ`: rows 0–2 the position
/// `[m]`, rows 3–5 the tangent; columns beyond [`encoded_len`] are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipPose {
    /// Tip position in the base frame `[m]`.
    pub position: [f64; 3],
    /// Unit tip tangent.
    pub tangent: [f64; 3],
    /// ∂(position, tangent)/∂y, 6 rows × 8 columns.
    pub jacobian: [[f64; 8]; 6],
}

/// `Σₙ weight(n)·cₙ·qⁿ⁻ᶠⁱʳˢᵗ` for `n ≥ first`, with `cₙ = (−1)ⁿ / (2n + shift)!`, summed to n = 12
/// (for q ≤ 1/4 the remainder is below 1e-20 of the leading term).
fn series(q: f64, first: u32, shift: u32, weight: impl Fn(u32) -> f64) -> f64 {
    // c starts at 1/(2·first + shift)! with the sign of (−1)^first.
    let mut fact = 1.0;
    for k in 1..=(2 * first + shift) {
        fact *= k as f64;
    }
    let mut c = if first.is_multiple_of(2) { 1.0 } else { -1.0 } / fact;
    let mut power = 1.0;
    let mut sum = 0.0;
    for n in first..=12 {
        sum += weight(n) * c * power;
        power *= q;
        let (a, b) = ((2 * n + shift + 1) as f64, (2 * n + shift + 2) as f64);
        c = -c / (a * b);
    }
    sum
}

/// The arc functions of q = θ² (θ = κℓ the bending angle), all smooth in q:
/// `F = sin θ/θ`, `F′ = dF/dq`, `G = (1 − cos θ)/θ²`, `G′ = dG/dq`, `C = cos θ` (`C′ = −F/2`).
pub(crate) struct ArcFunctions {
    pub(crate) f: f64,
    pub(crate) df: f64,
    pub(crate) g: f64,
    pub(crate) dg: f64,
    c: f64,
}

impl ArcFunctions {
    pub(crate) fn of(q: f64) -> ArcFunctions {
        let theta = q.sqrt();
        let half = 0.5 * theta;
        let sinc = |x: f64| if x == 0.0 { 1.0 } else { x.sin() / x };
        let f = sinc(theta);
        // G = ½·sinc²(θ/2): free of the cancellation in 1 − cos θ.
        let g = 0.5 * sinc(half) * sinc(half);
        let (df, dg) = if q < 0.25 {
            // F = Σ (−q)ⁿ/(2n+1)!,  G = Σ (−q)ⁿ/(2n+2)!: differentiated term by term.
            (series(q, 1, 1, |n| n as f64), series(q, 1, 2, |n| n as f64))
        } else {
            let (s, c) = theta.sin_cos();
            (
                (theta * c - s) / (2.0 * q * theta),
                (theta * s - 2.0 * (1.0 - c)) / (2.0 * q * q),
            )
        };
        ArcFunctions {
            f,
            df,
            g,
            dg,
            c: theta.cos(),
        }
    }
}

/// Position and tangent of a constant-curvature arc with curvature vector `(a, b)` (κ cos φ,
/// κ sin φ) and length `l`, and their derivatives with respect to (a, b, l): `d[r][j]`.
fn arc_pose(a: f64, b: f64, l: f64) -> ([f64; 3], [f64; 3], [[f64; 3]; 6]) {
    let k2 = a * a + b * b;
    let q = l * l * k2;
    let m = ArcFunctions::of(q);
    // p = (a l² G, b l² G, l F), t = (a l F, b l F, C); ∂q = (2l²a, 2l²b, 2l κ²).
    let dq = [2.0 * l * l * a, 2.0 * l * l * b, 2.0 * l * k2];
    let l2 = l * l;
    let position = [a * l2 * m.g, b * l2 * m.g, l * m.f];
    let tangent = [a * l * m.f, b * l * m.f, m.c];
    let mut d = [[0.0; 3]; 6];
    for j in 0..3 {
        d[0][j] = a * l2 * m.dg * dq[j];
        d[1][j] = b * l2 * m.dg * dq[j];
        d[2][j] = l * m.df * dq[j];
        d[3][j] = a * l * m.df * dq[j];
        d[4][j] = b * l * m.df * dq[j];
        d[5][j] = -0.5 * m.f * dq[j];
    }
    // The coefficients' own derivatives.
    d[0][0] += l2 * m.g;
    d[0][2] += 2.0 * a * l * m.g;
    d[1][1] += l2 * m.g;
    d[1][2] += 2.0 * b * l * m.g;
    d[2][2] += m.f;
    d[3][0] += l * m.f;
    d[3][2] += a * m.f;
    d[4][1] += l * m.f;
    d[4][2] += b * m.f;
    (position, tangent, d)
}

/// The tip pose of the configuration that the encoded outputs `y` decode to, with its exact
/// derivatives (see [`TipPose`]). Where decoding clamps an output (a length at its floor), the
/// derivative with respect to it is 0. Errors as [`crate::encoding::decode`] does: the wrong
/// number of outputs, a value that is not finite, a Hermite tangent of (near) zero length.
///
/// ```
/// use softkin::Model;
/// use softkin_learn::tip_pose;
/// // A quarter circle of radius 0.1 m bending toward +x: κ = 10 1/m, ℓ = π/20 m.
/// let pose = tip_pose(Model::Pcc, &[10.0, 0.0, std::f64::consts::PI / 20.0])?;
/// assert!((pose.position[0] - 0.1).abs() < 1e-15 && (pose.position[2] - 0.1).abs() < 1e-15);
/// assert!((pose.tangent[0] - 1.0).abs() < 1e-15);
/// # Ok::<(), softkin_learn::LearnError>(())
/// ```
pub fn tip_pose(model: Model, y: &[f64]) -> Result<TipPose, LearnError> {
    // Decoding checks the length, finiteness and the Hermite tangent.
    crate::encoding::decode(model, y)?;
    debug_assert_eq!(y.len(), encoded_len(model));
    let mut pose = TipPose {
        position: [0.0; 3],
        tangent: [0.0; 3],
        jacobian: [[0.0; 8]; 6],
    };
    match model {
        Model::Pcc => {
            let clamped = y[2] < MIN_LENGTH;
            let (p, t, d) = arc_pose(y[0], y[1], y[2].max(MIN_LENGTH));
            pose.position = p;
            pose.tangent = t;
            for (row, d) in pose.jacobian.iter_mut().zip(&d) {
                row[..3].copy_from_slice(d);
                if clamped {
                    row[2] = 0.0;
                }
            }
        }
        Model::Epcc => epcc_pose(y, &mut pose),
        Model::Hermite => {
            let v = [y[3], y[4], y[5]];
            let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            pose.position = [y[0], y[1], y[2]];
            pose.tangent = v.map(|x| x / norm);
            for r in 0..3 {
                pose.jacobian[r][r] = 1.0;
                for c in 0..3 {
                    let identity = if r == c { 1.0 } else { 0.0 };
                    pose.jacobian[3 + r][3 + c] =
                        (identity - pose.tangent[r] * pose.tangent[c]) / norm;
                }
            }
        }
    }
    Ok(pose)
}

/// The extended PCC's tip: a straight base s along +z, the arc (a, b, ℓ′), a straight tip s
/// along the arc's end tangent (decoded as [`crate::encoding::decode`] does).
fn epcc_pose(y: &[f64], pose: &mut TipPose) {
    let s = y[3].max(0.0);
    let mut arc_length = y[2].max(0.0);
    let mut arc_free = y[2] > 0.0;
    if arc_length + 2.0 * s < MIN_LENGTH {
        arc_length = MIN_LENGTH;
        arc_free = false;
    }
    let (p, t, d) = arc_pose(y[0], y[1], arc_length);
    // tip = (0, 0, s) + p + s·t; tangent t.
    for r in 0..3 {
        pose.position[r] = p[r] + s * t[r] + if r == 2 { s } else { 0.0 };
        pose.tangent[r] = t[r];
        for j in 0..3 {
            pose.jacobian[r][j] = d[r][j] + s * d[3 + r][j];
            pose.jacobian[3 + r][j] = d[3 + r][j];
        }
        if !arc_free {
            pose.jacobian[r][2] = 0.0;
            pose.jacobian[3 + r][2] = 0.0;
        }
        if y[3] > 0.0 {
            pose.jacobian[r][3] = t[r] + if r == 2 { 1.0 } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoding::decode;
    use softkin::Curve;

    /// Tip position and tangent of the decoded configuration, from the core's curves.
    fn reference(model: Model, y: &[f64]) -> ([f64; 3], [f64; 3]) {
        let config = decode(model, y).unwrap().configuration().unwrap();
        let tip = config.eval(1.0);
        let t = config.deriv(1.0).normalize();
        ([tip.x, tip.y, tip.z], [t.x, t.y, t.z])
    }

    fn cases() -> Vec<(Model, Vec<f64>)> {
        vec![
            (Model::Pcc, vec![3.0, -2.0, 0.1]),
            (Model::Pcc, vec![1e-4, 2e-4, 0.1]), // θ ≈ 2e-5: the series branch
            (Model::Pcc, vec![0.0, 0.0, 0.1]),   // straight
            (Model::Pcc, vec![-20.0, 35.0, 0.12]), // θ ≈ 4.8 rad, past 180°
            (Model::Pcc, vec![4.0, 2.0, 0.02]),  // θ ≈ 0.09: near the branch switch
            (Model::Epcc, vec![5.0, 1.0, 0.08, 0.01]),
            (Model::Epcc, vec![0.5, -0.2, 0.1, 0.002]),
            (
                Model::Hermite,
                vec![0.01, -0.02, 0.09, 0.2, -0.1, 1.1, -2.3, -2.2],
            ),
            // Clamped by the decoding: a negative length (ℓ = MIN_LENGTH), a negative arc
            // length and a negative straight length (both 0): the derivatives there are 0.
            (Model::Pcc, vec![3.0, 1.0, -0.05]),
            (Model::Epcc, vec![5.0, 1.0, -0.01, 0.02]),
            (Model::Epcc, vec![5.0, 1.0, 0.08, -0.01]),
        ]
    }

    #[test]
    fn tip_pose_is_the_decoded_configurations_tip() {
        for (model, y) in cases() {
            let pose = tip_pose(model, &y).unwrap();
            let (p, t) = reference(model, &y);
            for r in 0..3 {
                assert!(
                    (pose.position[r] - p[r]).abs() < 1e-15,
                    "{model} {y:?}: {pose:?}"
                );
                assert!(
                    (pose.tangent[r] - t[r]).abs() < 1e-14,
                    "{model} {y:?}: {pose:?}"
                );
            }
        }
    }

    #[test]
    fn jacobian_matches_central_differences_to_second_order() {
        for (model, y) in cases() {
            let pose = tip_pose(model, &y).unwrap();
            for j in 0..y.len() {
                // Central differences: error O(h²); two step sizes show the order.
                let fd = |h: f64| {
                    let (mut up, mut down) = (y.clone(), y.clone());
                    up[j] += h;
                    down[j] -= h;
                    let (a, b) = (
                        tip_pose(model, &up).unwrap(),
                        tip_pose(model, &down).unwrap(),
                    );
                    let mut d = [0.0; 6];
                    for r in 0..3 {
                        d[r] = (a.position[r] - b.position[r]) / (2.0 * h);
                        d[3 + r] = (a.tangent[r] - b.tangent[r]) / (2.0 * h);
                    }
                    d
                };
                let h = 1e-5 * y[j].abs().max(1e-3);
                let coarse = fd(h);
                let fine = fd(0.5 * h);
                for r in 0..6 {
                    let exact = pose.jacobian[r][j];
                    let (e1, e2) = ((coarse[r] - exact).abs(), (fine[r] - exact).abs());
                    let scale = exact.abs().max(1.0);
                    assert!(
                        e2 < 1e-6 * scale,
                        "{model} {y:?} ∂{r}/∂y{j}: exact {exact}, differences {}",
                        fine[r]
                    );
                    // Where truncation dominates rounding, halving h quarters the error.
                    if e1 > 1e-8 * scale {
                        assert!(e2 < 0.35 * e1, "{model} ∂{r}/∂y{j}: {e1:e} → {e2:e}");
                    }
                }
            }
        }
    }

    #[test]
    fn series_and_closed_forms_agree_at_the_switch() {
        // Both branches at q = 1/4 (θ = 0.5): the series' and the closed forms' F′ and G′.
        let q: f64 = 0.25;
        let below = ArcFunctions::of(q * (1.0 - 1e-12));
        let above = ArcFunctions::of(q);
        assert!(
            (below.df - above.df).abs() < 1e-13,
            "{} {}",
            below.df,
            above.df
        );
        assert!(
            (below.dg - above.dg).abs() < 1e-13,
            "{} {}",
            below.dg,
            above.dg
        );
        // At 0: F′ = −1/6, G′ = −1/24.
        let zero = ArcFunctions::of(0.0);
        assert!((zero.df + 1.0 / 6.0).abs() < 1e-16 && (zero.dg + 1.0 / 24.0).abs() < 1e-16);
    }
}
