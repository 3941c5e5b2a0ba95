//! Design TOML: write → read → the same design and the same hash, over seeded perturbations of
//! every file in `designs/`.
//!
//! `Design::to_toml_string` promises a text that `Design::from_toml_str` reads back to the last
//! digit (numbers are printed shortest-exact); `softkin calibrate` writes a design that way and
//! refuses its own file if the `physics_hash` changed. Each case scales every number of a design
//! file by a random factor near 1 (every mantissa bit in play), keeps those that validate, and
//! checks that the written text reads back to an equal design with an equal hash, and that
//! writing it again gives the same text. The cases are drawn from fixed seeds
//! ([`softkin_sim::Rng`]), so every run checks the same designs.

use softkin_sim::{Chamber, ChamberShape, Design, MaterialModel, Rng};

/// Seeded cases per design file.
const CASES: u64 = 48;

fn design_files() -> Vec<(String, Design)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let d = Design::from_toml_str(&std::fs::read_to_string(&p).unwrap())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            (name, d)
        })
        .collect()
}

/// `x` times a random factor in [1 − `rel`, 1 + `rel`).
fn jitter(rng: &mut Rng, x: f64, rel: f64) -> f64 {
    x * (1.0 + rel * (2.0 * rng.uniform() - 1.0))
}

/// An angle `[rad]` as a file gives it: a random number of degrees near `angle`'s, converted.
fn jitter_angle(rng: &mut Rng, angle: f64) -> f64 {
    (angle.to_degrees() + 2.0 * rng.uniform() - 1.0).to_radians()
}

/// `d` with every number scaled by a factor within 2 % of 1 (angles moved by up to 1°).
fn perturbed(d: &Design, rng: &mut Rng) -> Design {
    let mut d = d.clone();
    let r = 0.02;
    d.name = format!("{} #{}", d.name, rng.below(1000));
    d.length = jitter(rng, d.length, r);
    let conical = d.is_conical();
    d.outer_radius_base = jitter(rng, d.outer_radius_base, r);
    d.outer_radius_tip = if conical {
        jitter(rng, d.outer_radius_tip, r)
    } else {
        d.outer_radius_base
    };
    d.base_length = jitter(rng, d.base_length, r);
    d.cap_length = jitter(rng, d.cap_length, r);
    let materials = std::iter::once(&mut d.body).chain(d.cap.as_mut());
    for m in materials {
        m.model = match m.model {
            MaterialModel::Yeoh { c10, c20, c30 } => MaterialModel::Yeoh {
                c10: jitter(rng, c10, r),
                c20: jitter(rng, c20, r),
                c30: jitter(rng, c30, r),
            },
            MaterialModel::NeoHookean { c10 } => MaterialModel::NeoHookean {
                c10: jitter(rng, c10, r),
            },
            MaterialModel::LinearElastic { youngs_modulus } => MaterialModel::LinearElastic {
                youngs_modulus: jitter(rng, youngs_modulus, r),
            },
        };
        m.poisson_ratio = jitter(rng, m.poisson_ratio, 0.001);
        m.density = jitter(rng, m.density, r);
    }
    for c in &mut d.chambers {
        let angle = jitter_angle(rng, c.angle);
        *c = match c.shape {
            ChamberShape::Circular {
                center_radius,
                radius,
            } => Chamber::circular(angle, jitter(rng, center_radius, r), jitter(rng, radius, r)),
            ChamberShape::Sector => Chamber::sector(
                angle,
                jitter(rng, c.inner_radius, r),
                jitter(rng, c.outer_radius, r),
                jitter_angle(rng, c.span),
            ),
        };
    }
    if let Some(f) = &mut d.reinforcement {
        f.thickness = jitter(rng, f.thickness, r);
        f.hoop_modulus = jitter(rng, f.hoop_modulus, r);
    }
    if let Some(w) = &mut d.range {
        w.max_pressure = jitter(rng, w.max_pressure, r);
        w.limit_pressure = w.limit_pressure.map(|l| jitter(rng, l, r));
    }
    if let Some(c) = &mut d.calibration {
        c.bending_stiffness = jitter(rng, c.bending_stiffness, r);
        c.axial_stiffness = jitter(rng, c.axial_stiffness, r);
        c.chamber_force = jitter(rng, c.chamber_force, r);
        c.chamber_force_growth = jitter(rng, c.chamber_force_growth, r);
        c.chamber_force_coupling = jitter(rng, c.chamber_force_coupling, r);
        if let Some(p) = &mut c.provenance {
            p.tip_error_mean = p.tip_error_mean.map(|v| jitter(rng, v, r));
            p.tip_error_max = p.tip_error_max.map(|v| jitter(rng, v, r));
        }
    }
    d.mesh.size = jitter(rng, d.mesh.size, r);
    d.mesh.axial_size = d.mesh.axial_size.map(|a| jitter(rng, a, r));
    d
}

/// `back` with its chamber angles replaced by `want`'s, after checking that they agree to
/// rounding. An angle is written in degrees (`angle_deg`, `span_deg`) and read back in radians:
/// for about 4 % of angles (12° and 57° among them) that comes back one unit in the last place
/// off. The text, and so the hash, is the same either way (checked by the callers).
fn equal_but_angles(back: &Design, want: &Design) -> Design {
    let mut out = back.clone();
    assert_eq!(back.chambers.len(), want.chambers.len());
    for (k, (b, w)) in out.chambers.iter_mut().zip(&want.chambers).enumerate() {
        for (what, x, y) in [("angle", b.angle, w.angle), ("span", b.span, w.span)] {
            assert!(
                (x - y).abs() <= 2.0 * f64::EPSILON * y.abs().max(1.0),
                "chambers[{k}].{what}: wanted {y:?}, got {x:?}"
            );
        }
        b.angle = w.angle;
        b.span = w.span;
    }
    out
}

#[test]
fn every_design_file_round_trips_as_it_stands() {
    for (name, d) in design_files() {
        let text = d.to_toml_string();
        let back = Design::from_toml_str(&text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(back, d, "{name}");
        assert_eq!(back.physics_hash(), d.physics_hash(), "{name}");
        assert_eq!(
            back.to_toml_string(),
            text,
            "{name}: a second write differs"
        );
    }
}

#[test]
fn perturbed_designs_round_trip_with_their_hash() {
    for (name, base) in design_files() {
        let mut checked = 0;
        for seed in 0..CASES {
            let d = perturbed(&base, &mut Rng::new(seed));
            if d.validate().is_err() {
                continue;
            }
            checked += 1;
            let text = d.to_toml_string();
            let back = Design::from_toml_str(&text)
                .unwrap_or_else(|e| panic!("{name}, seed {seed}: {e}\n{text}"));
            assert_eq!(equal_but_angles(&back, &d), d, "{name}, seed {seed}");
            assert_eq!(back.physics_hash(), d.physics_hash(), "{name}, seed {seed}");
            assert_eq!(
                back.to_toml_string(),
                text,
                "{name}, seed {seed}: a second write differs"
            );
        }
        // Most perturbations stay valid; a design whose every case is refused checks nothing.
        assert!(
            checked >= CASES / 2,
            "{name}: only {checked} of {CASES} perturbed designs validate"
        );
    }
}
