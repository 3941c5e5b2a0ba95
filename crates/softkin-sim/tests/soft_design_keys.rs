//! The design keys of a hoop-reinforced, extruded-mesh design: `[reinforcement]`, `[range]`,
//! `mesh.kind` and `mesh.axial_size` parse, round-trip, and every error names its key; circular
//! chambers (`shape = "circular"`) likewise, and their section properties against quadrature of
//! the bore itself.

use softkin_sim::{Chamber, ChamberShape, Design, DesignError, MeshKind};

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
max_increment = 0.025
min_increment = 1e-4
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
    assert_eq!(
        (d.mesh.max_increment, d.mesh.min_increment),
        (Some(0.025), Some(1e-4))
    );
    // Mesh and increments are how the FEA discretises, not the design's physics.
    let mut coarse = d.clone();
    coarse.mesh.max_increment = None;
    assert_eq!(coarse.physics_hash(), d.physics_hash());
    let back = Design::from_toml_str(&d.to_toml_string()).unwrap();
    assert_eq!(back, d);
    // Without the keys: no reinforcement, no range, tetrahedra, layers of 2 × size.
    let plain = edit(
        "[reinforcement]\nthickness = 0.001\nhoop_modulus = 2.0e7\n",
        "",
    );
    let plain = plain.replace(
        "kind = \"extruded\"\naxial_size = 0.008\nmax_increment = 0.025\nmin_increment = 1e-4\n",
        "",
    );
    let p = Design::from_toml_str(&plain).unwrap();
    assert_eq!(p.reinforcement, None);
    assert_eq!(p.mesh.kind, MeshKind::Tetrahedra);
    assert_eq!(p.mesh.axial_size(), 0.008);
    assert_eq!((p.mesh.max_increment, p.mesh.min_increment), (None, None));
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
    for bad in ["0.0", "1.5", "nan"] {
        assert_key(
            &err(&edit(
                "max_increment = 0.025",
                &format!("max_increment = {bad}"),
            )),
            "mesh.max_increment",
        );
    }
    let e = err(&edit("min_increment = 1e-4", "min_increment = 0.05"));
    assert_key(&e, "mesh.min_increment");
    assert!(e.to_string().contains("at most max_increment"), "{e}");
    assert_key(
        &err(&edit("min_increment = 1e-4", "min_increment = -1e-4")),
        "mesh.min_increment",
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

/// A design of three circular bores.
const BORES: &str = r#"
name = "bores"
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
shape = "circular"
angle_deg = 0.0
center_radius = 0.0088
radius = 0.0062

[[chambers]]
shape = "circular"
angle_deg = 120.0
center_radius = 0.0088
radius = 0.0062

[[chambers]]
shape = "circular"
angle_deg = 240.0
center_radius = 0.0088
radius = 0.0062
"#;

fn edit_bores(old: &str, new: &str) -> String {
    assert!(BORES.contains(old), "the bore design has no `{old}`");
    BORES.replacen(old, new, 1)
}

#[test]
fn circular_chambers_parse_and_round_trip() {
    let d = Design::from_toml_str(BORES).unwrap();
    let c = d.chambers[1];
    assert_eq!(
        c.shape,
        ChamberShape::Circular {
            center_radius: 0.0088,
            radius: 0.0062
        }
    );
    assert!(c.is_circular());
    assert_eq!((c.center_radius(), c.bore_radius()), (0.0088, 0.0062));
    // The bounding sector: radii c ∓ ρ, span 2·asin(ρ/c).
    assert!((c.inner_radius - 0.0026).abs() < 1e-15);
    assert!((c.outer_radius - 0.015).abs() < 1e-15);
    assert!((c.span - 2.0 * (0.0062f64 / 0.0088).asin()).abs() < 1e-15);
    let text = d.to_toml_string();
    assert!(text.contains("shape = \"circular\""), "{text}");
    assert!(!text.contains("span_deg"), "{text}");
    assert_eq!(Design::from_toml_str(&text).unwrap(), d);
    // A sector chamber writes no shape key (the hashes of existing designs do not change),
    // and `shape = "sector"` is the default spelled out.
    let sector =
        Design::from_toml_str(&softkin_sim::thick_walls_design().to_toml_string()).unwrap();
    assert!(!sector.to_toml_string().contains("shape"));
    let spelled = softkin_sim::thick_walls_design().to_toml_string().replacen(
        "[[chambers]]\n",
        "[[chambers]]\nshape = \"sector\"\n",
        1,
    );
    assert_eq!(
        Design::from_toml_str(&spelled).unwrap().physics_hash(),
        softkin_sim::thick_walls_design().physics_hash()
    );
}

#[test]
fn circular_chamber_errors_name_the_key() {
    assert_key(
        &err(&edit_bores("shape = \"circular\"", "shape = \"oval\"")),
        "chambers[0].shape",
    );
    assert_key(
        &err(&edit_bores("shape = \"circular\"", "shape = 1")),
        "chambers[0].shape",
    );
    // Sector keys are not bore keys, and the other way round.
    assert_key(
        &err(&edit_bores(
            "radius = 0.0062\n",
            "radius = 0.0062\nspan_deg = 60.0\n",
        )),
        "chambers[0].span_deg",
    );
    assert_key(
        &err(&edit_bores(
            "shape = \"circular\"\nangle_deg = 0.0\ncenter_radius = 0.0088\nradius = 0.0062\n",
            "angle_deg = 0.0\ncenter_radius = 0.0088\nradius = 0.0062\n",
        )),
        "chambers[0].center_radius",
    );
    assert_key(
        &err(&edit_bores("center_radius = 0.0088\n", "")),
        "chambers[0].center_radius",
    );
    assert_key(
        &err(&edit_bores(
            "radius = 0.0062\n\n[[chambers]]",
            "radius = -0.001\n\n[[chambers]]",
        )),
        "chambers[0].radius",
    );
    // On the axis, through the outer wall, overlapping.
    let e = err(&edit_bores(
        "center_radius = 0.0088",
        "center_radius = 0.006",
    ));
    assert_key(&e, "chambers[0].center_radius");
    assert!(e.to_string().contains("off the actuator's axis"), "{e}");
    let e = err(&edit_bores(
        "center_radius = 0.0088",
        "center_radius = 0.0115",
    ));
    assert_key(&e, "chambers[0].radius");
    assert!(e.to_string().contains("leaves no wall"), "{e}");
    let e = err(&edit_bores("angle_deg = 120.0", "angle_deg = 60.0"));
    assert_key(&e, "chambers[1]");
    assert!(e.to_string().contains("overlaps chambers[0]"), "{e}");
    // Built in code: Design::validate checks the same.
    let mut d = Design::from_toml_str(BORES).unwrap();
    d.chambers[2] = Chamber::circular(240f64.to_radians(), 0.0088, 0.0090);
    assert_key(&d.validate().unwrap_err(), "chambers[2].center_radius");
}

/// Area, centroid and second moments of a bore against a midpoint quadrature of
/// `Chamber::contains` over its bounding box (an independent route: only the membership test is
/// shared). The quadrature error of a disc on an n × n grid falls like n^(−3/2) on average; at
/// n = 1600 it is below 2e-4 relative.
#[test]
fn bore_section_properties_are_the_discs() {
    let c = Chamber::circular(100f64.to_radians(), 0.009, 0.005);
    let [cx, cy] = c.centroid();
    let n = 1600;
    let h = 2.0 * c.bore_radius() / n as f64;
    let (mut a, mut sx, mut sy, mut ixx, mut iyy, mut ixy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        for j in 0..n {
            let x = cx - c.bore_radius() + (i as f64 + 0.5) * h;
            let y = cy - c.bore_radius() + (j as f64 + 0.5) * h;
            if c.contains(x.hypot(y), y.atan2(x)) {
                let da = h * h;
                a += da;
                sx += x * da;
                sy += y * da;
                ixx += y * y * da;
                iyy += x * x * da;
                ixy += x * y * da;
            }
        }
    }
    let rel = |got: f64, want: f64| (got - want).abs() / want.abs();
    assert!(rel(a, c.area()) < 2e-4, "area {a} vs {}", c.area());
    assert!(
        (c.area() - std::f64::consts::PI * 0.005f64.powi(2)).abs() < 1e-18,
        "πρ²"
    );
    assert!(rel(sx / a, cx) < 2e-4 && rel(sy / a, cy) < 2e-4);
    assert!(
        (cx.hypot(cy) - 0.009).abs() < 1e-15,
        "the centroid is the centre"
    );
    let [jxx, jyy, jxy] = c.second_moments();
    assert!(rel(ixx, jxx) < 3e-4, "Ixx {ixx} vs {jxx}");
    assert!(rel(iyy, jyy) < 3e-4, "Iyy {iyy} vs {jyy}");
    assert!(rel(ixy, jxy) < 3e-4, "Ixy {ixy} vs {jxy}");
    // Membership: the centre and the rim are in, the bounding sector's corners are not.
    assert!(c.contains(0.009, 100f64.to_radians()));
    assert!(c.contains(0.004 + 1e-12, 100f64.to_radians()));
    assert!(!c.contains(0.0039, 100f64.to_radians()));
    assert!(!c.contains(c.outer_radius, 100f64.to_radians() + 0.45 * c.span));
}

/// The rod model sees a bore through its section: pressure in chamber 0 bends it away from the
/// bore, in the bore's plane, and a larger bore (more force, less material) bends it more.
#[test]
fn the_rod_bends_under_a_pressurised_bore() {
    let d = Design::from_toml_str(BORES).unwrap();
    let opts = softkin_sim::SolveOptions::default();
    let case = softkin_sim::LoadCase::pressures(vec![20000.0, 0.0, 0.0]);
    let tip = softkin_sim::solve(&d, &case, &opts).unwrap().backbone[opts.points - 1];
    assert!(
        tip[0] < -0.01,
        "pressure in chamber 0 (+x) bends it towards −x: {tip:?}"
    );
    assert!(tip[1].abs() < 1e-9, "in the plane of chamber 0: {tip:?}");
    let mut small = d.clone();
    for c in &mut small.chambers {
        *c = Chamber::circular(c.angle, 0.0088, 0.005);
    }
    let tip_small = softkin_sim::solve(&small, &case, &opts).unwrap().backbone[opts.points - 1];
    assert!(tip_small[0] > tip[0], "{tip_small:?} vs {tip:?}");
}
