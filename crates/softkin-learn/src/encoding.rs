//! How configuration parameters become network targets, and back.
//!
//! A network regresses a vector of real numbers; the configuration parameters are not all such
//! numbers. The bending-plane angle φ is periodic and undefined for a straight actuator (κ = 0),
//! so a network asked for φ would have to jump by 2π across φ = ±π and guess wildly near κ = 0.
//! The unit tip tangent lives on a sphere, and the Hermite tangent scales and the lengths must
//! stay positive. The encodings below map each representation to coordinates in which the
//! pressure → configuration map is smooth, and decode *any* finite network output to a valid
//! configuration:
//!
//! | model | parameters | encoding (network outputs) | decoding |
//! |---|---|---|---|
//! | `pcc` | κ `[1/m]`, φ `[rad]`, ℓ `[m]` | `(κ cos φ, κ sin φ, ℓ)` | κ = ‖(y₀, y₁)‖, φ = atan2(y₁, y₀) (0 when κ = 0), ℓ = max(y₂, [`MIN_LENGTH`]) |
//! | `epcc` | κ′, φ, arc_length, s = base_length = tip_length | `(κ′ cos φ, κ′ sin φ, arc_length, s)` | as pcc for κ′, φ; arc_length = max(y₂, 0), s = max(y₃, 0), and the total length at least [`MIN_LENGTH`] |
//! | `hermite` | tip x₁ `[m]` (3), unit tip tangent v̂₁ (3), m₀, m₁ `[m]` | `(x₁, v̂₁, ln m₀, ln m₁)` | v̂₁ = y₃..₅ / ‖y₃..₅‖, m = exp(y) |
//!
//! - `(κ cos φ, κ sin φ)` is the curvature vector: the bending direction scaled by the
//!   curvature, the arc's equivalent of the bending moment's direction. It is a smooth function of
//!   the chamber pressures, 0 for a straight actuator, and has no branch cut; a pcc arc is also
//!   uniquely described by it and ℓ for any bending angle θ = κℓ, 180° and beyond included.
//! - The extended PCC of the core ([`softkin::ExtendedArc::from_pcc`]) has equal straight ends
//!   `base_length = tip_length = s` by construction, so one number encodes both; should they
//!   differ, their mean is encoded.
//! - The Hermite tip and tangent are Cartesian vectors (smooth, no angles); the decoded tangent
//!   is normalised, which projects the network's estimate onto the sphere. The scales are
//!   positive by the fit's construction (`m = ℓ·exp(μ)`) and vary by factors, so their logarithm
//!   is the natural coordinate and its exponential is always positive.
//!
//! Decoding fails only for non-finite outputs or a Hermite tangent of (near) zero length.

use crate::LearnError;
use softkin::{Model, Params};

/// The smallest arc length a decoded pcc or epcc configuration gets `[m]` (1 nm): a network
/// extrapolated far outside its training set could predict a length ≤ 0, which no arc has.
pub const MIN_LENGTH: f64 = 1e-9;

/// The number of network outputs of a representation: pcc 3, epcc 4, hermite 8.
pub fn encoded_len(model: Model) -> usize {
    output_names(model).len()
}

/// The names of the encoded outputs, in order (units: 1/m for curvature components, m for
/// lengths and the tip, 1 for the tangent, ln m for the log scales).
pub fn output_names(model: Model) -> &'static [&'static str] {
    match model {
        Model::Pcc => &["kappa_cos_phi", "kappa_sin_phi", "length"],
        Model::Epcc => &[
            "kappa_cos_phi",
            "kappa_sin_phi",
            "arc_length",
            "straight_length",
        ],
        Model::Hermite => &[
            "tip_x",
            "tip_y",
            "tip_z",
            "tangent_x",
            "tangent_y",
            "tangent_z",
            "ln_m0",
            "ln_m1",
        ],
    }
}

/// The representation of a set of parameters.
pub fn model_of(params: &Params) -> Model {
    match params {
        Params::Pcc { .. } => Model::Pcc,
        Params::Epcc { .. } => Model::Epcc,
        Params::Hermite { .. } => Model::Hermite,
    }
}

/// Encode configuration parameters as network targets (see the module documentation). Errors
/// when a number is not finite or a Hermite scale is not positive.
pub fn encode(params: &Params) -> Result<Vec<f64>, LearnError> {
    let model = model_of(params);
    let bad = |reason: String| LearnError::Decode { model, reason };
    let y = match *params {
        Params::Pcc { kappa, phi, length } => {
            vec![kappa * phi.cos(), kappa * phi.sin(), length]
        }
        Params::Epcc {
            kappa,
            phi,
            arc_length,
            base_length,
            tip_length,
        } => vec![
            kappa * phi.cos(),
            kappa * phi.sin(),
            arc_length,
            0.5 * (base_length + tip_length),
        ],
        Params::Hermite {
            tip,
            tip_tangent,
            m0,
            m1,
        } => {
            if !(m0 > 0.0 && m1 > 0.0) {
                return Err(bad(format!(
                    "the tangent scales must be positive to be encoded as logarithms: m0 = {m0}, m1 = {m1}"
                )));
            }
            vec![
                tip[0],
                tip[1],
                tip[2],
                tip_tangent[0],
                tip_tangent[1],
                tip_tangent[2],
                m0.ln(),
                m1.ln(),
            ]
        }
    };
    if let Some(v) = y.iter().find(|v| !v.is_finite()) {
        return Err(bad(format!("a parameter is not finite ({v})")));
    }
    Ok(y)
}

/// The curvature and bending-plane angle of a curvature vector `(κ cos φ, κ sin φ)`; φ = 0 for
/// κ = 0 (where it is undefined).
fn polar(x: f64, y: f64) -> (f64, f64) {
    let kappa = x.hypot(y);
    let phi = if kappa > 0.0 { y.atan2(x) } else { 0.0 };
    (kappa, phi)
}

/// Decode network outputs `y` (length [`encoded_len`]) to configuration parameters (see the
/// module documentation). Allocates nothing. The result always gives a configuration
/// ([`Params::configuration`] is `Some`).
pub fn decode(model: Model, y: &[f64]) -> Result<Params, LearnError> {
    let bad = |reason: String| LearnError::Decode { model, reason };
    let n = encoded_len(model);
    if y.len() != n {
        return Err(bad(format!("{n} outputs expected, got {}", y.len())));
    }
    if let Some((i, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(bad(format!(
            "output {i} ({}) is not finite ({v})",
            output_names(model)[i]
        )));
    }
    Ok(match model {
        Model::Pcc => {
            let (kappa, phi) = polar(y[0], y[1]);
            Params::Pcc {
                kappa,
                phi,
                length: y[2].max(MIN_LENGTH),
            }
        }
        Model::Epcc => {
            let (kappa, phi) = polar(y[0], y[1]);
            let s = y[3].max(0.0);
            let mut arc_length = y[2].max(0.0);
            if arc_length + 2.0 * s < MIN_LENGTH {
                arc_length = MIN_LENGTH;
            }
            Params::Epcc {
                kappa,
                phi,
                arc_length,
                base_length: s,
                tip_length: s,
            }
        }
        Model::Hermite => {
            let norm = (y[3] * y[3] + y[4] * y[4] + y[5] * y[5]).sqrt();
            if norm <= 1e-12 {
                return Err(bad(format!(
                    "the tip tangent ({}, {}, {}) has (near) zero length",
                    y[3], y[4], y[5]
                )));
            }
            let m0 = y[6].exp();
            let m1 = y[7].exp();
            if !(m0 > 0.0 && m1 > 0.0 && m0.is_finite() && m1.is_finite()) {
                return Err(bad(format!(
                    "the log tangent scales ({}, {}) overflow or underflow",
                    y[6], y[7]
                )));
            }
            Params::Hermite {
                tip: [y[0], y[1], y[2]],
                tip_tangent: [y[3] / norm, y[4] / norm, y[5] / norm],
                m0,
                m1,
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use softkin::{CcArc, Configuration, Curve, ExtendedArc, HermiteSpline, Point3, UnitVector3};
    use std::f64::consts::PI;

    fn same_shape(a: &Configuration, b: &Configuration, tol: f64) {
        for i in 0..=20 {
            let u = i as f64 / 20.0;
            let (pa, pb) = (a.eval(u), b.eval(u));
            assert!(
                (pa - pb).norm() < tol,
                "u = {u}: wanted {pa:?}, got {pb:?} ({a:?} vs {b:?})"
            );
        }
    }

    fn round_trip(c: Configuration) -> Configuration {
        let p = c.params();
        let y = encode(&p).unwrap();
        assert_eq!(y.len(), encoded_len(c.model()));
        let q = decode(c.model(), &y).unwrap();
        q.configuration().expect("a valid configuration")
    }

    fn arcs() -> Vec<CcArc> {
        let l = 0.12;
        vec![
            CcArc {
                kappa: 0.0,
                phi: 0.0,
                length: l,
            },
            CcArc {
                kappa: 1e-12,
                phi: 2.0,
                length: l,
            },
            CcArc {
                kappa: 5.0,
                phi: 1.0,
                length: l,
            },
            CcArc {
                kappa: (120f64).to_radians() / l,
                phi: -2.5,
                length: l,
            },
            CcArc {
                kappa: (200f64).to_radians() / l,
                phi: PI,
                length: l,
            },
            CcArc {
                kappa: (300f64).to_radians() / l,
                phi: -0.3,
                length: l,
            },
        ]
    }

    #[test]
    fn pcc_round_trip_straight_bent_and_beyond_180_degrees() {
        for arc in arcs() {
            let c = Configuration::Pcc(arc);
            let back = round_trip(c);
            let Configuration::Pcc(b) = back else {
                panic!("not pcc")
            };
            assert!((b.kappa - arc.kappa).abs() <= 1e-12 * arc.kappa.max(1.0));
            assert!((b.length - arc.length).abs() <= 1e-15);
            if arc.kappa > 1e-9 {
                let dphi = (b.phi - arc.phi).rem_euclid(2.0 * PI);
                assert!(
                    dphi.min(2.0 * PI - dphi) < 1e-12,
                    "phi {} vs {}",
                    arc.phi,
                    b.phi
                );
            }
            same_shape(&c, &back, 1e-13);
        }
        // Straight: φ is undefined, and decodes to 0.
        let y = encode(&Params::Pcc {
            kappa: 0.0,
            phi: 0.0,
            length: 0.1,
        })
        .unwrap();
        assert_eq!(y, vec![0.0, 0.0, 0.1]);
        assert!(
            matches!(decode(Model::Pcc, &[-0.0, 0.0, 0.1]).unwrap(), Params::Pcc { kappa, phi, .. } if kappa == 0.0 && phi == 0.0)
        );
    }

    #[test]
    fn epcc_round_trip() {
        for arc in arcs() {
            for frac in [0.0, 0.3, 0.9] {
                let s = frac * ExtendedArc::max_straight_length(&arc);
                let c = Configuration::Epcc(ExtendedArc::from_pcc(&arc, s).unwrap());
                let back = round_trip(c);
                same_shape(&c, &back, 1e-13);
                // The tip is the conventional arc's tip.
                assert!((back.eval(1.0) - arc.eval(1.0)).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn hermite_round_trip() {
        for arc in arcs() {
            let tip = arc.eval(1.0);
            let t = UnitVector3::new_normalize(arc.deriv(1.0));
            let c = Configuration::Hermite(HermiteSpline::new(tip, t, 0.11, 0.13));
            let back = round_trip(c);
            same_shape(&c, &back, 1e-13);
            let Configuration::Hermite(h) = back else {
                panic!("not hermite")
            };
            assert!((h.m0() - 0.11).abs() < 1e-15 && (h.m1() - 0.13).abs() < 1e-15);
        }
        // A bend past 180°: the tip below the base, the tangent pointing down.
        let c = Configuration::Hermite(HermiteSpline::new(
            Point3::new(0.05, 0.0, -0.02),
            UnitVector3::new_normalize(nalgebra::Vector3::new(-0.3, 0.0, -1.0)),
            0.1,
            0.2,
        ));
        same_shape(&c, &round_trip(c), 1e-13);
    }

    #[test]
    fn any_finite_output_decodes_to_a_valid_configuration() {
        let outputs: [&[f64]; 3] = [
            &[3.0, -4.0, -1.0],
            &[0.0, 0.0, -0.2, -0.1],
            &[0.1, 0.2, -0.3, 5.0, -2.0, 0.5, -30.0, 3.0],
        ];
        for (m, y) in Model::ALL.into_iter().zip(outputs) {
            let p = decode(m, y).unwrap();
            assert!(p.configuration().is_some(), "{m}: {p:?}");
        }
        let err = decode(Model::Hermite, &[0.0; 8]).unwrap_err().to_string();
        assert!(err.contains("zero length"), "{err}");
        let err = decode(Model::Pcc, &[f64::NAN, 0.0, 0.1])
            .unwrap_err()
            .to_string();
        assert!(err.contains("not finite"), "{err}");
        let err = decode(Model::Pcc, &[0.0; 4]).unwrap_err().to_string();
        assert!(err.contains("3 outputs expected, got 4"), "{err}");
    }
}
