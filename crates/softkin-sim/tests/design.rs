//! Design files: the default parses, round-trips, and every validation error names its key.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use softkin_sim::{
    default_design, thick_walls_design, ChamberShape, Design, DesignError, MaterialModel,
    SectionKind, THICK_WALLS_TOML,
};
use std::f64::consts::PI;

/// The thick-walled design's text with one line replaced (or removed when `new` is empty).
fn edit(old: &str, new: &str) -> String {
    assert!(
        THICK_WALLS_TOML.contains(old),
        "the thick-walled design has no `{old}`"
    );
    THICK_WALLS_TOML.replacen(old, new, 1)
}

fn err(text: &str) -> DesignError {
    Design::from_toml_str(text).expect_err("the design should be rejected")
}

fn assert_key(e: &DesignError, key: &str) {
    assert_eq!(e.key(), Some(key), "error `{e}` should name {key}");
    assert!(
        e.to_string().starts_with(&format!("{key}:")),
        "display `{e}` should start with {key}"
    );
}

#[test]
fn default_design_is_the_documented_actuator() {
    let d = default_design();
    assert_eq!(d.name, "small soft three-bore actuator");
    assert_eq!(
        (d.length, d.outer_radius_base, d.base_length, d.cap_length),
        (0.097, 0.003125, 0.006, 0.01)
    );
    assert_eq!(
        d.body.model,
        MaterialModel::Yeoh {
            c10: 19000.0,
            c20: 900.0,
            c30: 0.0
        }
    );
    assert_eq!(
        d.cap.unwrap().model,
        MaterialModel::NeoHookean { c10: 100000.0 }
    );
    assert_eq!(d.chambers.len(), 3);
    for (i, c) in d.chambers.iter().enumerate() {
        assert!(matches!(c.shape, ChamberShape::Circular { .. }));
        assert!((c.angle - i as f64 * 2.0 * PI / 3.0).abs() < 1e-15);
        assert!((c.center_radius() - 0.001775).abs() < 1e-15);
        assert!((c.bore_radius() - 0.0009).abs() < 1e-15);
    }
    let skin = d.reinforcement.expect("a hoop-stiff skin");
    assert_eq!((skin.thickness, skin.hoop_modulus), (0.0001875, 2.0e7));
    assert_eq!((d.mesh.size, d.mesh.axial_size), (0.0008, Some(0.005)));
    assert_eq!(d.section_kind_at(0.005), SectionKind::Base);
    assert_eq!(d.section_kind_at(0.05), SectionKind::Chambered);
    assert_eq!(d.section_kind_at(0.09), SectionKind::Cap);
}

#[test]
fn thick_walls_design_is_the_documented_actuator() {
    let d = thick_walls_design();
    assert_eq!(d.name, "thick-walled 3-chamber actuator");
    assert_eq!(
        (d.length, d.outer_radius_base, d.base_length, d.cap_length),
        (0.1, 0.0175, 0.01, 0.01)
    );
    assert_eq!(
        d.body.model,
        MaterialModel::Yeoh {
            c10: 19000.0,
            c20: 900.0,
            c30: 0.0
        }
    );
    assert_eq!(
        d.cap.unwrap().model,
        MaterialModel::NeoHookean { c10: 100000.0 }
    );
    assert_eq!(d.body.density, 1070.0);
    assert_eq!(d.chambers.len(), 3);
    for (i, c) in d.chambers.iter().enumerate() {
        assert!((c.angle - i as f64 * 2.0 * PI / 3.0).abs() < 1e-15);
        assert!(
            d.outer_radius_base - c.outer_radius >= 0.0075,
            "outer wall ≥ 7.5 mm"
        );
    }
    assert_eq!((d.mesh.size, d.mesh.order), (0.004, 2));
    assert_eq!(d.sections().len(), 3);
    assert_eq!(d.section_kind_at(0.0), SectionKind::Base);
    assert_eq!(d.section_kind_at(0.005), SectionKind::Base);
    assert_eq!(d.section_kind_at(0.010), SectionKind::Chambered);
    assert_eq!(d.section_kind_at(0.095), SectionKind::Cap);
    assert_eq!(d.section_kind_at(0.1), SectionKind::Cap);
}

#[test]
fn toml_round_trip() {
    let d = thick_walls_design();
    assert_eq!(Design::from_toml_str(&d.to_toml_string()).unwrap(), d);
    let cone = Design::from_toml_str(&edit(
        "outer_radius = 0.0175 ",
        "outer_radius = [0.0175, 0.012] ",
    ))
    .unwrap();
    assert!(cone.is_conical());
    assert_eq!(Design::from_toml_str(&cone.to_toml_string()).unwrap(), cone);
}

#[test]
fn annular_sector_properties_match_a_numerical_integration() {
    let c = thick_walls_design().chambers[1];
    // Midpoint rule in polar coordinates over the sector.
    let (nr, na) = (400, 400);
    let (mut a, mut sx, mut sy, mut ixx, mut iyy, mut ixy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let dr = (c.outer_radius - c.inner_radius) / nr as f64;
    let dt = c.span / na as f64;
    for i in 0..nr {
        let r = c.inner_radius + (i as f64 + 0.5) * dr;
        for j in 0..na {
            let t = c.angle - 0.5 * c.span + (j as f64 + 0.5) * dt;
            let (x, y, da) = (r * t.cos(), r * t.sin(), r * dr * dt);
            a += da;
            sx += y * da;
            sy += x * da;
            ixx += y * y * da;
            iyy += x * x * da;
            ixy += x * y * da;
        }
    }
    let [xc, yc] = c.centroid();
    let [cxx, cyy, cxy] = c.second_moments();
    let close = |got: f64, want: f64, what: &str| {
        assert!(
            (got - want).abs() <= 1e-5 * want.abs().max(1e-12),
            "{what}: {got:e} vs {want:e}"
        )
    };
    close(c.area(), a, "area");
    close(xc * c.area(), sy, "S_y");
    close(yc * c.area(), sx, "S_x");
    close(cxx, ixx, "I_xx");
    close(cyy, iyy, "I_yy");
    close(cxy, ixy, "I_xy");
}

#[test]
fn one_chamber_shifts_the_neutral_axis() {
    let text = THICK_WALLS_TOML;
    let first = text.find("[[chambers]]").unwrap();
    let mesh = text.find("[mesh]").unwrap();
    let second = first + 1 + text[first + 1..].find("[[chambers]]").unwrap();
    let one = format!("{}{}", &text[..second], &text[mesh..]);
    let d = Design::from_toml_str(&one).unwrap();
    assert_eq!(d.chambers.len(), 1);
    let p = d.section_properties(0.05);
    let c = d.chambers[0];
    let want = -c.area() * c.centroid()[0] / p.area;
    assert!(
        (p.centroid[0] - want).abs() < 1e-15 && want < 0.0,
        "centroid {:?}",
        p.centroid
    );
    let sym = thick_walls_design().section_properties(0.05);
    assert!(sym.centroid[0].abs() < 1e-15 && sym.centroid[1].abs() < 1e-15);
    // Three equal, equally spaced chambers: isotropic bending, no product term.
    assert!((sym.bending_stiffness[0] / sym.bending_stiffness[1] - 1.0).abs() < 1e-12);
    assert!(sym.bending_stiffness[2].abs() < 1e-12 * sym.bending_stiffness[0]);
}

#[test]
fn missing_key_is_named() {
    assert_key(&err(&edit("length = 0.100 ", "")), "length");
    assert_key(&err(&edit("density = 1070.0", "")), "body.density");
    assert_key(
        &err(&edit(
            "span_deg = 66.0\n\n[[chambers]]\nangle_deg = 120.0",
            "\n[[chambers]]\nangle_deg = 120.0",
        )),
        "chambers[0].span_deg",
    );
    let e = err(&edit("neo_hookean = 100000.0  # Pa: C10\n", ""));
    assert_key(&e, "cap.yeoh");
    assert!(matches!(e, DesignError::Missing { .. }));
    // cap_length > 0 without a [cap] table.
    let start = THICK_WALLS_TOML.find("[cap]").unwrap();
    let end = THICK_WALLS_TOML.find("[[chambers]]").unwrap();
    let no_cap = format!("{}{}", &THICK_WALLS_TOML[..start], &THICK_WALLS_TOML[end..]);
    let e = err(&no_cap);
    assert_key(&e, "cap");
    assert!(matches!(e, DesignError::Missing { .. }));
    let renamed = edit("[cap]", "[unused]");
    assert!(matches!(err(&renamed), DesignError::UnknownKey { ref key, .. } if key == "unused"));
}

#[test]
fn bad_numbers_are_named() {
    assert_key(&err(&edit("length = 0.100 ", "length = -0.1 ")), "length");
    assert_key(&err(&edit("length = 0.100 ", "length = 0 ")), "length");
    assert_key(&err(&edit("length = 0.100 ", "length = nan ")), "length");
    assert!(matches!(
        err(&edit("length = 0.100 ", "length = inf ")),
        DesignError::NotFinite { .. }
    ));
    assert_key(
        &err(&edit("length = 0.100 ", "length = \"long\" ")),
        "length",
    );
    assert_key(
        &err(&edit("cap_length = 0.010", "cap_length = 0.095")),
        "cap_length",
    );
    assert_key(
        &err(&edit("base_length = 0.010", "base_length = -0.005")),
        "base_length",
    );
    assert_key(
        &err(&edit(
            "poisson_ratio = 0.49\ndensity = 1070",
            "poisson_ratio = 0.5\ndensity = 1070",
        )),
        "body.poisson_ratio",
    );
    assert_key(
        &err(&edit(
            "poisson_ratio = 0.49\ndensity = 1080",
            "poisson_ratio = -1.0\ndensity = 1080",
        )),
        "cap.poisson_ratio",
    );
    assert_key(
        &err(&edit("yeoh = [19000.0, 900.0, 0.0]", "yeoh = [-19000.0]")),
        "body.yeoh[0]",
    );
    assert_key(
        &err(&edit(
            "yeoh = [19000.0, 900.0, 0.0]",
            "yeoh = [1.0, 2.0, 3.0, 4.0]",
        )),
        "body.yeoh",
    );
    assert_key(&err(&edit("size = 0.004", "size = 0.0")), "mesh.size");
    assert_key(&err(&edit("order = 2", "order = 3")), "mesh.order");
    assert_key(&err(&edit("order = 2", "order = 2.0")), "mesh.order");
    assert_key(
        &err(&edit("outer_radius = 0.0175 ", "outer_radius = [0.0175] ")),
        "outer_radius",
    );
}

#[test]
fn chamber_outside_the_radius_is_named() {
    let e = err(&edit("outer_radius = 0.0095   # m", "outer_radius = 0.02"));
    assert_key(&e, "chambers[0].outer_radius");
    assert_eq!(
        e.to_string(),
        "chambers[0].outer_radius: 0.02 m lies outside the actuator's outer radius 0.0175 m"
    );
    assert_key(
        &err(&edit("inner_radius = 0.005    # m", "inner_radius = 0.011")),
        "chambers[0].inner_radius",
    );
    // A cone whose tip is too narrow for the chambers.
    let e = err(&edit(
        "outer_radius = 0.0175 ",
        "outer_radius = [0.0175, 0.008] ",
    ));
    assert_key(&e, "chambers[0].outer_radius");
    assert!(e.to_string().contains("at s ="), "{e}");
    assert_key(
        &err(&edit("span_deg = 66.0", "span_deg = 0.0")),
        "chambers[0].span_deg",
    );
    assert_key(
        &err(&edit("span_deg = 66.0", "span_deg = 360.0")),
        "chambers[0].span_deg",
    );
}

#[test]
fn overlapping_chambers_are_named() {
    let e = err(&edit("angle_deg = 120.0", "angle_deg = 60.0"));
    assert_key(&e, "chambers[1]");
    assert!(e.to_string().contains("overlaps chambers[0]"), "{e}");
    // Across 0°: chamber 2 at 300° + 66° wide reaches past 333°, chamber 0 starts at 327°.
    assert_key(
        &err(&edit("angle_deg = 240.0", "angle_deg = 300.0")),
        "chambers[2]",
    );
    // Radially nested sectors at the same angle do not overlap.
    let nested = edit(
        "angle_deg = 120.0\ninner_radius = 0.005\nouter_radius = 0.0095",
        "angle_deg = 0.0\ninner_radius = 0.011\nouter_radius = 0.013",
    );
    assert!(Design::from_toml_str(&nested).is_ok());
}

#[test]
fn unknown_keys_and_models_are_named() {
    assert_key(&err(&edit("length = 0.100 ", "lenght = 0.100 ")), "lenght");
    let e = err(&edit("yeoh = [19000.0, 900.0, 0.0]", "ogden = [1.0, 2.0]"));
    assert!(
        matches!(e, DesignError::UnknownMaterialModel { ref model, .. } if model == "ogden"),
        "{e}"
    );
    assert_key(&e, "body");
    let e = err(&edit(
        "neo_hookean = 100000.0",
        "neo_hookean = 1.0\nyeoh = 2.0",
    ));
    assert_key(&e, "cap.neo_hookean");
    assert!(e.to_string().contains("conflicts with cap.yeoh"), "{e}");
    assert_key(
        &err(&edit("span_deg = 66.0", "span = 66.0")),
        "chambers[0].span",
    );
    assert!(matches!(err("length = [1"), DesignError::Syntax(_)));
}

#[test]
fn plain_rod_needs_no_cap() {
    let d = Design::from_toml_str(
        "length = 0.2\nouter_radius = 0.01\nbase_length = 0.0\ncap_length = 0\n\
         [body]\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\ndensity = 1000\n",
    )
    .unwrap();
    assert!(d.cap.is_none() && d.chambers.is_empty());
    assert_eq!(d.sections(), vec![(SectionKind::Chambered, 0.0, 0.2)]);
    assert_eq!(d.mesh, softkin_sim::Mesh::default());
    assert!((d.body.youngs_modulus() - 1e6).abs() < 1e-6);
    let e = err(
        "length = 0.2\nouter_radius = 0.01\nbase_length = 0.0\ncap_length = 0.01\n\
         [body]\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\ndensity = 1000\n",
    );
    assert_key(&e, "cap");
}
