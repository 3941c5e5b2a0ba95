//! The design keys of a hoop-reinforced, extruded-mesh design: `[reinforcement]`, `[range]`,
//! `mesh.kind` and `mesh.axial_size` parse, round-trip, and every error names its key.

use softkin_sim::{Design, DesignError, MeshKind};

const SOFT: &str = r#"
name = "reinforced"
length = 0.1
outer_radius = 0.0175
base_length = 0.006
cap_length = 0.01

[body]
yeoh = [19000.0, 900.0, 0.0]
poisson_ratio = 0.49
density = 1070.0

[cap]
neo_hookean = 100000.0
poisson_ratio = 0.49
density = 1080.0

[[chambers]]
angle_deg = 0.0
inner_radius = 0.004
outer_radius = 0.0145
span_deg = 90.0

[reinforcement]
thickness = 0.001
hoop_modulus = 2.0e7

[range]
max_pressure = 40000.0
limit_pressure = 60000.0

[mesh]
size = 0.004
order = 2
kind = "extruded"
axial_size = 0.008
"#;

fn edit(old: &str, new: &str) -> String {
    assert!(SOFT.contains(old), "the test design has no `{old}`");
    SOFT.replacen(old, new, 1)
}

fn err(text: &str) -> DesignError {
    Design::from_toml_str(text).expect_err("the design should be rejected")
}

fn assert_key(e: &DesignError, key: &str) {
    assert_eq!(e.key(), Some(key), "error `{e}` should name {key}");
}

#[test]
fn keys_parse_and_round_trip() {
    let d = Design::from_toml_str(SOFT).unwrap();
    let r = d.reinforcement.expect("[reinforcement] is read");
    assert_eq!((r.thickness, r.hoop_modulus), (0.001, 2.0e7));
    let range = d.range.expect("[range] is read");
    assert_eq!(range.max_pressure, 40000.0);
    assert_eq!(range.limit_pressure, Some(60000.0));
    assert_eq!(d.mesh.kind, MeshKind::Extruded);
    assert_eq!(d.mesh.axial_size(), 0.008);
    let back = Design::from_toml_str(&d.to_toml_string()).unwrap();
    assert_eq!(back, d);
    // Without the keys: no reinforcement, no range, tetrahedra, layers of 2 × size.
    let plain = edit(
        "[reinforcement]\nthickness = 0.001\nhoop_modulus = 2.0e7\n",
        "",
    );
    let plain = plain.replace("kind = \"extruded\"\naxial_size = 0.008\n", "");
    let p = Design::from_toml_str(&plain).unwrap();
    assert_eq!(p.reinforcement, None);
    assert_eq!(p.mesh.kind, MeshKind::Tetrahedra);
    assert_eq!(p.mesh.axial_size(), 0.008);
    assert_eq!(Design::from_toml_str(&p.to_toml_string()).unwrap(), p);
}

#[test]
fn reinforcement_errors_name_the_key() {
    // The skin must lie outside the chambers: 17.5 − 3.5 = 14.0 < 14.5 mm.
    let e = err(&edit("thickness = 0.001", "thickness = 0.0035"));
    assert_key(&e, "reinforcement.thickness");
    assert!(e.to_string().contains("chamber 0"), "{e}");
    assert_key(
        &err(&edit("thickness = 0.001", "thickness = -0.001")),
        "reinforcement.thickness",
    );
    // A hoop reinforcement softer than the body (E = 4·C10·(1 + ν) = 113 kPa) is no
    // reinforcement.
    let e = err(&edit("hoop_modulus = 2.0e7", "hoop_modulus = 5.0e4"));
    assert_key(&e, "reinforcement.hoop_modulus");
    assert!(e.to_string().contains("softer than the body"), "{e}");
    assert_key(
        &err(&edit("hoop_modulus = 2.0e7", "hoop_modulus = nan")),
        "reinforcement.hoop_modulus",
    );
    assert_key(
        &err(&edit("hoop_modulus = 2.0e7\n", "")),
        "reinforcement.hoop_modulus",
    );
    assert_key(
        &err(&edit(
            "hoop_modulus = 2.0e7",
            "hoop_modulus = 2.0e7\nangle = 3",
        )),
        "reinforcement.angle",
    );
}

#[test]
fn range_and_mesh_errors_name_the_key() {
    assert_key(
        &err(&edit("max_pressure = 40000.0", "max_pressure = 0.0")),
        "range.max_pressure",
    );
    let e = err(&edit(
        "limit_pressure = 60000.0",
        "limit_pressure = 30000.0",
    ));
    assert_key(&e, "range.limit_pressure");
    assert!(e.to_string().contains("below range.max_pressure"), "{e}");
    let e = err(&edit("kind = \"extruded\"", "kind = \"hexahedra\""));
    assert_key(&e, "mesh.kind");
    assert!(e.to_string().contains("\"extruded\""), "{e}");
    assert_key(&err(&edit("kind = \"extruded\"", "kind = 2")), "mesh.kind");
    assert_key(
        &err(&edit("axial_size = 0.008", "axial_size = -1.0")),
        "mesh.axial_size",
    );
}

#[test]
fn chamber_containment_is_the_sector() {
    let d = Design::from_toml_str(SOFT).unwrap();
    let c = &d.chambers[0];
    let deg = std::f64::consts::PI / 180.0;
    assert!(c.contains(0.010, 0.0));
    assert!(c.contains(0.010, 44.9 * deg));
    assert!(c.contains(0.010, -44.9 * deg));
    assert!(c.contains(0.010, 315.1 * deg), "angles wrap around 2π");
    assert!(!c.contains(0.010, 45.1 * deg));
    assert!(!c.contains(0.003, 0.0), "inside the inner radius");
    assert!(!c.contains(0.015, 0.0), "outside the outer radius");
}

#[test]
fn every_design_file_in_the_repository_is_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            let d =
                Design::from_toml_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!(Design::from_toml_str(&d.to_toml_string()).unwrap(), d);
            n += 1;
        }
    }
    assert!(n >= 2, "{n} design files in {}", dir.display());
    let soft =
        Design::from_toml_str(&std::fs::read_to_string(dir.join("soft-reinforced.toml")).unwrap())
            .unwrap();
    assert!(soft.reinforcement.is_some());
    assert_eq!(soft.mesh.kind, MeshKind::Extruded);
    // The robot files in designs/robots, their designs named relative to them.
    let robots = dir.join("robots");
    let mut n = 0;
    for entry in std::fs::read_dir(&robots).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            softkin_sim::Robot::from_toml_str(&text, |name| {
                std::fs::read_to_string(robots.join(name)).map_err(|e| e.to_string())
            })
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 1, "{n} robot files in {}", robots.display());
}
