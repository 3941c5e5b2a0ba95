//! The engine's pure parts: geometry script, deck writer, options, case files, resampling.
//! No external tool needed.

use softkin::Point3;
use softkin_fea::{
    cases_from_csv, check_design, compressibility_d1, find_tool, geometry_script, resample_path,
    write_deck, ElementType, FeMesh, FeaError, FeaLoad, FeaOptions, LoadCase, MeshSettings,
    ModelSets, Part, Resample, Shard, StepOptions,
};

#[test]
fn geometry_script_of_the_thick_walled_design() {
    let d = softkin_sim::thick_walls_design();
    let geo = geometry_script(&d, &MeshSettings::from_design(&d, 3)).unwrap();
    for needle in [
        "SetFactory(\"OpenCASCADE\");",
        "Mesh.HighOrderOptimize = 2;",
        "Mesh.Algorithm3D = 10;",
        "Mesh.SaveAll = 0;",
        "Mesh.ScalingFactor = 0.001;",
        "Mesh.ElementOrder = 2;",
        "Cylinder(1) = {0, 0, 0.0, 0, 0, 90.0, 17.5};",
        "Cylinder(2) = {0, 0, 90.0, 0, 0, 10.0, 17.5};",
        "BooleanDifference(10) = { Volume{1}; Delete; }{ Volume{102, 112, 122}; Delete; };",
        "BooleanFragments{ Volume{10, 2}; Delete; }{ Curve{1000, 1001, 1002}; Delete; }",
        "Physical Volume(\"BODY\") = body();",
        "Physical Volume(\"CAP\") = cap();",
    ] {
        assert!(geo.contains(needle), "missing `{needle}` in\n{geo}");
    }
    // Path 0 starts on −x at the base and ends on −x at the tip (mm).
    assert!(geo.contains("Point(1000) = {-17.5, "), "{geo}");
    assert!(geo.contains(", 100.0};"), "{geo}");
    // Chamber sectors from z = 10 mm, 80 mm long, between r = 5 and 9.5 mm.
    assert!(
        geo.contains("Cylinder(100) = {0, 0, 10.0, 0, 0, 80.0, 9.5, "),
        "{geo}"
    );
    assert!(
        geo.contains("Cylinder(101) = {0, 0, 10.0, 0, 0, 80.0, 5.0, "),
        "{geo}"
    );
}

#[test]
fn conical_designs_use_cones_and_rods_have_no_chambers() {
    let mut d = softkin_sim::thick_walls_design();
    d.outer_radius_tip = 0.015;
    let geo = geometry_script(&d, &MeshSettings::from_design(&d, 4)).unwrap();
    assert!(
        geo.contains("Cone(1) = {0, 0, 0.0, 0, 0, 90.0, 17.5, "),
        "{geo}"
    );
    assert!(geo.contains("Line(1003)"), "four paths");
    let rod = softkin_sim::Design::from_toml_str(
        "length = 0.1\nouter_radius = 0.005\nbase_length = 0.0\ncap_length = 0.0\n\
         [body]\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\ndensity = 1000.0\n",
    )
    .unwrap();
    let geo = geometry_script(&rod, &MeshSettings::from_design(&rod, 3)).unwrap();
    assert!(
        !geo.contains("BooleanDifference") && !geo.contains("CAP"),
        "{geo}"
    );
    assert!(
        geo.contains("BooleanFragments{ Volume{1}; Delete; }"),
        "{geo}"
    );
}

#[test]
fn designs_and_settings_that_cannot_be_meshed_are_refused() {
    let mut d = softkin_sim::thick_walls_design();
    d.base_length = 0.0;
    let e = check_design(&d).unwrap_err();
    assert!(
        matches!(&e, FeaError::Design { field, .. } if field == "base_length"),
        "{e}"
    );
    let d = softkin_sim::thick_walls_design();
    let bad = MeshSettings {
        size: 0.0,
        ..MeshSettings::from_design(&d, 3)
    };
    assert!(geometry_script(&d, &bad)
        .unwrap_err()
        .to_string()
        .contains("mesh.size"));
    // 1 m elements on a 35 mm actuator (a size in the wrong unit) are refused, not meshed.
    let huge = MeshSettings {
        size: 1.0,
        ..MeshSettings::from_design(&d, 3)
    };
    let e = geometry_script(&d, &huge).unwrap_err().to_string();
    assert!(
        e.contains("mesh.size") && e.contains("larger than the actuator's diameter 0.035 m"),
        "{e}"
    );
    let two_paths = MeshSettings::from_design(&d, 2);
    assert!(geometry_script(&d, &two_paths)
        .unwrap_err()
        .to_string()
        .contains("paths"));
}

/// A two-element hand-made mesh with hand-made sets, enough to read the deck.
fn tiny_model() -> (FeMesh, ModelSets) {
    let coords = vec![
        [0.0, 0.0, 0.0],
        [0.01, 0.0, 0.0],
        [0.0, 0.01, 0.0],
        [0.0, 0.0, 0.01],
        [0.01, 0.01, 0.01],
    ];
    let mesh = FeMesh {
        node_ids: vec![1, 2, 3, 4, 5],
        coordinates: coords,
        element_type: ElementType::C3D4,
        element_ids: vec![1, 2],
        connectivity: vec![vec![0, 1, 2, 3], vec![1, 2, 3, 4]],
        parts: vec![Part::Body, Part::Cap],
    };
    let sets = ModelSets {
        base: vec![0, 1, 2],
        chamber_faces: vec![vec![(0, 2)], vec![(1, 0)], vec![(1, 1)]],
        paths: vec![vec![0, 3], vec![1, 4], vec![2, 4]],
    };
    (mesh, sets)
}

#[test]
fn deck_holds_the_model() {
    let d = softkin_sim::thick_walls_design();
    let (mesh, sets) = tiny_model();
    let case = LoadCase::pressures(vec![23e3, 0.0, 1e3]).with_gravity([0.0, -9.81, 0.0]);
    let deck = write_deck(&d, &mesh, &sets, &case, &StepOptions::default()).unwrap();
    assert_eq!(
        deck.matches("*HEADING").count(),
        1,
        "a second *HEADING is fatal in ccx"
    );
    assert_eq!(
        deck.matches("*STEP, NLGEOM").count(),
        2,
        "gravity step, then the pressure ramp"
    );
    assert!(
        deck.contains("*ELEMENT, TYPE=C3D4, ELSET=BODY\n1, 1, 2, 3, 4\n"),
        "{deck}"
    );
    assert!(
        deck.contains("*ELEMENT, TYPE=C3D4, ELSET=CAP\n2, 2, 3, 4, 5\n"),
        "{deck}"
    );
    assert!(deck.contains("*NSET, NSET=BASE\n1, 2, 3\n"), "{deck}");
    assert!(deck.contains("*NSET, NSET=PATH0\n1, 4\n"), "{deck}");
    assert!(deck.contains("*BOUNDARY\nBASE, 1, 3\n"));
    let d1 = compressibility_d1(19e3, 0.49);
    assert!(d1.is_finite() && d1 > 0.0);
    assert!(
        deck.contains(&format!(
            "*HYPERELASTIC, YEOH\n{:.12e}, {:.12e}, {:.12e}, {:.12e}, 1., 1.\n",
            19e3, 900.0, 0.0, d1
        )),
        "{deck}"
    );
    assert!(
        deck.contains("*HYPERELASTIC, NEO HOOKE\n"),
        "Dragon Skin cap"
    );
    assert!(deck.contains("*DENSITY\n1.070000000000e3\n"), "{deck}");
    // Follower pressure on the walls of the pressurised chambers only (face numbers 1-based).
    assert!(deck.contains("1, P3, 2.300000000000e4\n"), "{deck}");
    assert!(!deck.contains("2, P1, "), "chamber 1 has no pressure");
    assert!(deck.contains("2, P2, 1.000000000000e3\n"), "{deck}");
    assert!(
        deck.contains(
            "BODY, GRAV, 9.810000000000e0, 0.000000000000e0, -1.000000000000e0, 0.000000000000e0\n"
        ),
        "{deck}"
    );
    assert!(deck.contains("CAP, GRAV, "));
    assert!(
        deck.contains("*STATIC\n1.000000000000e-1, 1.0, 1.000000000000e-3, 1.000000000000e-1\n"),
        "{deck}"
    );
    assert!(deck.contains("*CONTROLS, PARAMETERS=TIME INCREMENTATION\n"));
    assert!(deck.contains("*CONTROLS, PARAMETERS=FIELD\n"));
    assert!(
        deck.contains("*TIME POINTS, NAME=OUT\n0.25, 0.5, 0.75, 1.0\n"),
        "{deck}"
    );
    assert!(deck.contains("*NODE PRINT, NSET=PATH2, TIME POINTS=OUT\nU\n"));
    assert!(deck.contains("*NODE FILE, TIME POINTS=OUT\nU\n"));
    // The gravity step comes before the pressure.
    assert!(deck.find("GRAV").unwrap() < deck.find("P3").unwrap());

    // Pressure only: one step. Gravity only: one step that ramps gravity.
    let p_only = write_deck(
        &d,
        &mesh,
        &sets,
        &LoadCase::pressures(vec![1e3, 0.0, 0.0]),
        &StepOptions::default(),
    )
    .unwrap();
    assert_eq!(p_only.matches("*STEP").count(), 1);
    assert!(!p_only.contains("GRAV"));
    let g_only = write_deck(
        &d,
        &mesh,
        &sets,
        &LoadCase::pressures(vec![0.0; 3]).with_gravity([0.0, 0.0, -9.81]),
        &StepOptions::default(),
    )
    .unwrap();
    assert_eq!(g_only.matches("*STEP").count(), 1);
    assert!(g_only.contains("GRAV") && !g_only.contains(", P1, "));
}

#[test]
fn linear_elastic_materials_and_d1() {
    let mut d = softkin_sim::thick_walls_design();
    d.body.model = softkin_sim::MaterialModel::LinearElastic {
        youngs_modulus: 1e6,
    };
    let (mesh, sets) = tiny_model();
    let deck = write_deck(
        &d,
        &mesh,
        &sets,
        &LoadCase::pressures(vec![1.0, 0.0, 0.0]),
        &StepOptions::default(),
    )
    .unwrap();
    assert!(
        deck.contains("*ELASTIC\n1.000000000000e6, 4.900000000000e-1\n"),
        "{deck}"
    );
    // D1 = 2/K0 with K0 = 2 mu (1 + nu) / (3 (1 - 2 nu)), mu = 2 C10; nu -> 0.5 makes it small
    // but never 0 (which ccx would read as nu = 0.475).
    for nu in [0.0, 0.3, 0.45, 0.49, 0.499] {
        let d1 = compressibility_d1(1e4, nu);
        let k0 = 2.0 / d1;
        let e = 4.0 * 1e4 * (1.0 + nu);
        assert!(
            (k0 - e / (3.0 * (1.0 - 2.0 * nu))).abs() <= 1e-9 * k0,
            "nu {nu}"
        );
    }
}

#[test]
fn load_cases_and_options_are_checked() {
    let d = softkin_sim::thick_walls_design();
    let e = LoadCase::pressures(vec![1.0, 2.0])
        .check(&d, "case-0007")
        .unwrap_err();
    assert!(
        e.to_string().contains("case-0007.pressure") && e.to_string().contains("3 chambers"),
        "{e}"
    );
    let e = LoadCase::pressures(vec![1.0, f64::NAN, 0.0])
        .check(&d, "c")
        .unwrap_err();
    assert!(e.to_string().contains("c.pressure[1]"), "{e}");
    // One load-case type for both engines: the deck has no tip loads and says so.
    let e = LoadCase::pressures(vec![1e4, 0.0, 0.0])
        .with_tip_force([0.0, 0.0, -0.1])
        .check(&d, "case-0002")
        .unwrap_err();
    assert!(
        e.to_string().contains("case-0002.tip_force")
            && e.to_string().contains("pressures and gravity only"),
        "{e}"
    );
    let e = LoadCase::pressures(vec![0.0; 3])
        .with_tip_moment([1e-3, 0.0, 0.0])
        .check(&d, "m")
        .unwrap_err();
    assert!(e.to_string().contains("m.tip_moment"), "{e}");
    // Campaign manifests keep their form: no tip keys for a case without tip loads.
    let case = LoadCase::pressures(vec![1e4, 0.0, 0.0]).with_gravity([0.0, -9.81, 0.0]);
    let text = serde_json::to_string(&case).unwrap();
    assert_eq!(
        text,
        r#"{"pressure":[10000.0,0.0,0.0],"gravity":[0.0,-9.81,0.0]}"#
    );
    let back: LoadCase = serde_json::from_str(r#"{"pressure":[1.0,2.0,3.0]}"#).unwrap();
    assert_eq!(back, LoadCase::pressures(vec![1.0, 2.0, 3.0]));
    let bad = StepOptions {
        load_fractions: vec![0.5, 0.5],
        ..StepOptions::default()
    };
    assert!(bad
        .check()
        .unwrap_err()
        .to_string()
        .contains("load_fractions[1]"));
    let ok = StepOptions {
        load_fractions: vec![0.3],
        ..StepOptions::default()
    };
    assert_eq!(ok.fractions(), vec![0.3, 1.0], "1 is always written");
    let opts = FeaOptions {
        points: 1,
        ..FeaOptions::default()
    };
    assert!(opts.check().unwrap_err().to_string().contains("points"));
    let half = LoadCase::pressures(vec![2e4, 0.0, 0.0])
        .with_gravity([0.0, -9.81, 0.0])
        .at_fraction(0.5);
    assert_eq!(half.pressure, vec![1e4, 0.0, 0.0]);
    assert_eq!(
        half.gravity,
        [0.0, -9.81, 0.0],
        "gravity is held while the pressure ramps"
    );
}

#[test]
fn missing_tools_say_how_to_install_them() {
    let e = find_tool("softkin-no-such-tool-here").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("apt-get install -y gmsh calculix-ccx"),
        "{msg}"
    );
    assert!(msg.contains("softkin-no-such-tool-here"), "{msg}");
}

#[test]
fn resampling_by_arc_length() {
    // Undeformed: a straight line with uneven nodes; deformed: stretched ×2 along z.
    let zs = [0.0, 0.1, 0.15, 0.6, 1.0];
    let und: Vec<Point3> = zs.iter().map(|&z| Point3::new(0.0, 0.0, z)).collect();
    let def: Vec<Point3> = zs.iter().map(|&z| Point3::new(0.0, 0.0, 2.0 * z)).collect();
    let r = resample_path(&und, &def, 11, Resample::UndeformedArcLength);
    assert_eq!(r.len(), 11);
    for (j, p) in r.iter().enumerate() {
        assert!((p.z - 0.2 * j as f64).abs() < 1e-12, "point {j}: {p}");
    }
    // Deformed arc length: a bent polyline (two legs of lengths 1 and 3).
    let und: Vec<Point3> = (0..3).map(|i| Point3::new(0.0, 0.0, i as f64)).collect();
    let def = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(0.0, 0.0, 1.0),
        Point3::new(3.0, 0.0, 1.0),
    ];
    let r = resample_path(&und, &def, 5, Resample::DeformedArcLength);
    assert_eq!(r[1], Point3::new(0.0, 0.0, 1.0));
    assert_eq!(r[4], Point3::new(3.0, 0.0, 1.0));
    assert!((r[2] - Point3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
}

#[test]
fn case_files_name_line_and_column() {
    let e = cases_from_csv("p0,p1\n1,2\n", "c.csv", 3, [0.0; 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("c.csv: line 1") && e.contains("p2"), "{e}");
    let e = cases_from_csv("p0,p1,p2\n1,2,3\n1,x,3\n", "c.csv", 3, [0.0; 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 3") && e.contains("`p1`"), "{e}");
    let e = cases_from_csv("p0,p1,p2,q\n", "c.csv", 3, [0.0; 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown column `q`"), "{e}");
    let c = cases_from_csv(
        "# cases\nid,p2,p1,p0\na,3,2,1\n\n",
        "c.csv",
        3,
        [0.0, -9.81, 0.0],
    )
    .unwrap();
    assert_eq!(c[0].pressure, vec![1.0, 2.0, 3.0]);
    assert_eq!(c[0].gravity, [0.0, -9.81, 0.0]);
}

#[test]
fn shards() {
    assert!(Shard::parse("0/1").is_ok());
    for bad in ["1/1", "a/2", "2", "-1/3", "0/0"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
    let s = Shard::parse("1/3").unwrap();
    let mine: Vec<usize> = (0..8).filter(|&i| s.contains(i)).collect();
    assert_eq!(mine, [1, 4, 7]);
}

/// A hoop-reinforced design meshed as extruded hexahedra.
fn reinforced_design() -> softkin_sim::Design {
    softkin_sim::Design::from_toml_str(
        "length = 0.1\nouter_radius = 0.0175\nbase_length = 0.006\ncap_length = 0.01\n\
         [body]\nyeoh = [19000.0, 900.0, 0.0]\npoisson_ratio = 0.49\ndensity = 1070.0\n\
         [cap]\nneo_hookean = 100000.0\npoisson_ratio = 0.49\ndensity = 1080.0\n\
         [[chambers]]\nangle_deg = 0.0\ninner_radius = 0.004\nouter_radius = 0.0145\nspan_deg = 90.0\n\
         [[chambers]]\nangle_deg = 120.0\ninner_radius = 0.004\nouter_radius = 0.0145\nspan_deg = 90.0\n\
         [[chambers]]\nangle_deg = 240.0\ninner_radius = 0.004\nouter_radius = 0.0145\nspan_deg = 90.0\n\
         [reinforcement]\nthickness = 0.001\nhoop_modulus = 2.0e7\n\
         [mesh]\nsize = 0.004\norder = 2\nkind = \"extruded\"\naxial_size = 0.008\n",
    )
    .unwrap()
}

#[test]
fn extruded_geometry_is_a_polar_grid_in_three_stages() {
    let d = reinforced_design();
    let geo = geometry_script(&d, &MeshSettings::from_design(&d, 3)).unwrap();
    for needle in [
        "Mesh.RecombineAll = 1;",
        "Mesh.RecombinationAlgorithm = 1;",
        "Mesh.SecondOrderIncomplete = 1;",
        "Mesh.ElementOrder = 2;",
        "Mesh.ScalingFactor = 0.001;",
        "Physical Volume(\"BODY\") = {",
        "Physical Volume(\"SKIN\") = {",
        "Physical Volume(\"CAP\") = {",
        // Base 6 mm in 1 layer, the chambered part 84 mm in 11 layers of ≤ 8 mm, the cap in 2.
        "ex0[] = Extrude{0, 0, 6.0}",
        "Layers{1}; Recombine; };",
        "ex1[] = Extrude{0, 0, 84.0}",
        "Layers{11}; Recombine; };",
        "ex2[] = Extrude{0, 0, 10.0}",
        "Layers{2}; Recombine; };",
    ] {
        assert!(geo.contains(needle), "missing `{needle}` in\n{geo}");
    }
    assert!(!geo.contains("OpenCASCADE"), "the built-in kernel extrudes");
    // Grid points on the outer radius at every path angle: path 0 on −x (180°).
    assert!(geo.contains("= {-17.5, 0.0, 0, 4.0};"), "{geo}");
    // Rings at the chambers' radii and the skin's inner radius.
    for r in [
        "4.0, 0.0, 0",
        "14.5, 0.0, 0",
        "16.5, 0.0, 0",
        "17.5, 0.0, 0",
    ] {
        assert!(
            geo.contains(&format!("= {{{r}, 4.0}};")),
            "ring at {r}: {geo}"
        );
    }
    // Every cell of the grid is a structured patch (the core disc is the one free surface).
    let cells = geo.matches("Transfinite Surface{").count();
    let surfaces = geo.matches("Plane Surface(").count();
    assert_eq!(cells + 1, surfaces, "{geo}");
    // The chamber cells of the chambered stage are cavities: in no physical volume. 3 rings
    // (chamber, wall, skin) × 12 sectors + the core; 3 chambers × 2 sectors are cavities.
    assert_eq!(surfaces, 1 + 3 * 12);
    let body = geo
        .lines()
        .find(|l| l.starts_with("Physical Volume(\"BODY\")"))
        .unwrap();
    let skin = geo
        .lines()
        .find(|l| l.starts_with("Physical Volume(\"SKIN\")"))
        .unwrap();
    let cap = geo
        .lines()
        .find(|l| l.starts_with("Physical Volume(\"CAP\")"))
        .unwrap();
    let count = |l: &str| l.matches("ex").count();
    assert_eq!(count(skin), 12, "the skin ring in the chambered stage only");
    assert!(
        skin.split(',').all(|v| v.contains("ex1[")),
        "the skin is the chambered stage's (ex1): {skin}"
    );
    assert_eq!(count(cap), 37, "the whole section in the cap stage");
    assert_eq!(
        count(body),
        37 + (37 - 12 - 6),
        "base: the whole section (its skin ring too); chambered: all but the skin and the cavities"
    );
}

#[test]
fn extruded_meshes_need_a_prismatic_actuator_and_reinforcement_needs_them() {
    let mut d = reinforced_design();
    d.mesh.kind = softkin_sim::MeshKind::Tetrahedra;
    let e = geometry_script(&d, &MeshSettings::from_design(&d, 3)).unwrap_err();
    assert!(e.to_string().contains("mesh.kind"), "{e}");
    let mut d = reinforced_design();
    d.outer_radius_tip = 0.016;
    let e = geometry_script(&d, &MeshSettings::from_design(&d, 3)).unwrap_err();
    assert!(e.to_string().contains("prismatic"), "{e}");
    let mut d = reinforced_design();
    d.reinforcement = None;
    d.chambers[1].inner_radius = 0.0;
    let e = geometry_script(&d, &MeshSettings::from_design(&d, 3)).unwrap_err();
    assert!(e.to_string().contains("chambers[1].inner_radius"), "{e}");
    let mut d = reinforced_design();
    d.chambers[1] = softkin_sim::Chamber::circular(d.chambers[1].angle, 0.009, 0.004);
    let e = geometry_script(&d, &MeshSettings::from_design(&d, 3)).unwrap_err();
    assert!(e.to_string().contains("chambers of one shape"), "{e}");
    let d = reinforced_design();
    let mut s = MeshSettings::from_design(&d, 3);
    s.axial_size = 0.0;
    let e = geometry_script(&d, &s).unwrap_err();
    assert!(e.to_string().contains("mesh.axial_size"), "{e}");
}

/// One 20-node hexahedron (a 10 mm cube) in the skin and one in the body.
fn hex_model() -> (FeMesh, ModelSets) {
    let mut coords = Vec::new();
    let corners = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.0, 1.0, 1.0],
    ];
    let edges = [
        (0, 1),
        (1, 2),
        (2, 3),
        (3, 0),
        (4, 5),
        (5, 6),
        (6, 7),
        (7, 4),
        (0, 4),
        (1, 5),
        (2, 6),
        (3, 7),
    ];
    for c in corners {
        coords.push(c.map(|x| 0.01 * x));
    }
    for (a, b) in edges {
        let (p, q) = (coords[a], coords[b]);
        coords.push([
            0.5 * (p[0] + q[0]),
            0.5 * (p[1] + q[1]),
            0.5 * (p[2] + q[2]),
        ]);
    }
    let n = coords.len();
    let mesh = FeMesh {
        node_ids: (1..=n as u32).collect(),
        coordinates: coords,
        element_type: ElementType::C3D20,
        element_ids: vec![7, 8],
        connectivity: vec![(0..20).collect(), (0..20).collect()],
        parts: vec![Part::Skin, Part::Body],
    };
    let sets = ModelSets {
        base: vec![0, 1, 2, 3],
        chamber_faces: vec![vec![(1, 2)], vec![], vec![]],
        paths: vec![vec![0, 4], vec![1, 5], vec![2, 6]],
    };
    (mesh, sets)
}

#[test]
fn hexahedral_decks_hold_the_skin() {
    let d = reinforced_design();
    let (mesh, sets) = hex_model();
    assert_eq!(
        mesh.boundary_faces().len(),
        0,
        "two coincident cubes share every face"
    );
    let case = LoadCase::pressures(vec![1e4, 0.0, 0.0]).with_gravity([0.0, -9.81, 0.0]);
    let deck = write_deck(&d, &mesh, &sets, &case, &StepOptions::default()).unwrap();
    // C3D20R, 16 entries a line at most: the element continues after a trailing comma.
    assert!(
        deck.contains(
            "*ELEMENT, TYPE=C3D20R, ELSET=SKIN\n7, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15,\n16, 17, 18, 19, 20\n"
        ),
        "{deck}"
    );
    assert!(
        deck.contains("*ELEMENT, TYPE=C3D20R, ELSET=BODY\n8, "),
        "{deck}"
    );
    for line in deck.lines() {
        let entries = line.split(',').filter(|s| !s.trim().is_empty()).count();
        assert!(entries <= 16, "too many entries: {line}");
    }
    // The skin: orthotropic in a cylindrical system about z, stiff around the circumference.
    let e = 4.0 * 19e3 * 1.49;
    assert!(
        deck.contains(&format!(
            "*ELASTIC, TYPE=ENGINEERING CONSTANTS\n{e:.12e}, {:.12e}, {e:.12e}, ",
            2.0e7
        )),
        "{deck}"
    );
    assert!(deck.contains("*ORIENTATION, NAME=OCYL, SYSTEM=CYLINDRICAL\n0., 0., 0., 0., 0., 1.\n"));
    assert!(deck.contains("*SOLID SECTION, ELSET=SKIN, MATERIAL=MSKIN, ORIENTATION=OCYL\n"));
    assert!(
        deck.contains("SKIN, GRAV, "),
        "gravity acts on the skin too"
    );
    // D2 and D3 are given (1 /Pa), never 0: ccx would replace a 0 by a ~1e-11 default.
    assert!(deck.contains(", 1., 1.\n"), "{deck}");
    // Pressure on hexahedron face 3 (1-5-6-2) of element 8.
    assert!(deck.contains("8, P3, 1.000000000000e4\n"), "{deck}");
    // The compliance of the skin is positive definite: 1 − ν12ν21 − ν23ν32 − ν13ν31 − 2ν21ν32ν13.
    let (nu, k) = (0.45, 2.0e7 / e);
    let (n12, n21, n23, n32, n13) = (nu / k, nu, nu, nu / k, nu);
    assert!(1.0 - n12 * n21 - n23 * n32 - n13 * n13 - 2.0 * n21 * n32 * n13 > 0.0);
}

#[test]
fn hexahedron_faces_are_calculix_faces() {
    let (mut mesh, _) = hex_model();
    mesh.connectivity.truncate(1);
    mesh.element_ids.truncate(1);
    mesh.parts.truncate(1);
    let faces = mesh.boundary_faces();
    assert_eq!(faces.len(), 6);
    // Each face's 8 nodes lie on one face of the cube, corners first, then midside nodes on the
    // edges between consecutive corners; the corners' right-hand normal points into the cube.
    let x = &mesh.coordinates;
    for f in 0..6 {
        let nodes = ElementType::C3D20.face_nodes(f);
        assert_eq!(nodes.len(), 8);
        for k in 0..4 {
            let (a, b, m) = (x[nodes[k]], x[nodes[(k + 1) % 4]], x[nodes[4 + k]]);
            for i in 0..3 {
                assert!(
                    (m[i] - 0.5 * (a[i] + b[i])).abs() < 1e-15,
                    "face {f} edge {k}"
                );
            }
        }
        let (p0, p1, p3) = (x[nodes[0]], x[nodes[1]], x[nodes[3]]);
        let u = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
        let v = [p3[0] - p0[0], p3[1] - p0[1], p3[2] - p0[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let c: Vec<f64> = (0..3)
            .map(|i| nodes[..4].iter().map(|&j| x[j][i]).sum::<f64>() / 4.0 - 0.005)
            .collect();
        let out = n[0] * c[0] + n[1] * c[1] + n[2] * c[2];
        assert!(
            out < 0.0,
            "face {f}: normal by the node order points inwards"
        );
    }
}

/// The tiny hand-made model with the default design, as a meshed model for `solve_case`.
fn tiny_meshed_model() -> softkin_fea::MeshedModel {
    let design = softkin_sim::thick_walls_design();
    let (mesh, sets) = tiny_model();
    softkin_fea::MeshedModel {
        settings: MeshSettings::from_design(&design, 3),
        design,
        mesh,
        sets,
        gmsh_version: "none".into(),
    }
}

/// Tools with `ccx` standing in for CalculiX (no gmsh: the model is meshed already).
fn fake_tools(ccx: std::path::PathBuf) -> softkin_fea::Tools {
    softkin_fea::Tools {
        gmsh: "/nonexistent/gmsh".into(),
        gmsh_version: "none".into(),
        ccx,
        ccx_version: "fake".into(),
    }
}

/// A stand-in for ccx killed at the wall-clock limit: it writes a `.sta` converged to 0.75 of
/// the ramp and a `.dat` with full tables at 0.25 and 0.5 and one cut off mid-line at 0.75, then
/// hangs.
#[cfg(unix)]
fn hanging_ccx(dir: &std::path::Path) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let mut dat = String::new();
    for (time, scale) in [("0.2500000E+00", 1.0), ("0.5000000E+00", 2.0)] {
        for (k, nodes) in [(0, [1, 4]), (1, [2, 5]), (2, [3, 5])] {
            dat.push_str(&format!(
                "\n displacements (vx,vy,vz) for set PATH{k} and time  {time}\n\n"
            ));
            for n in nodes {
                dat.push_str(&format!(
                    "{n:>10} {:e} 0.000000E+00 {:e}\n",
                    -1e-3 * scale * n as f64,
                    1e-4 * scale
                ));
            }
        }
    }
    dat.push_str("\n displacements (vx,vy,vz) for set PATH0 and time  0.7500000E+00\n\n");
    dat.push_str("         1 -3.000000E-03 0.0000");
    let sta = "SUMMARY OF JOB INFORMATION\n  STEP      INC     ATT  ITRS     TOT TIME     STEP TIME      INC TIME\n     1          1     1     2  0.250000E+00  0.250000E+00  0.250000E+00\n     1          2     1     2  0.500000E+00  0.500000E+00  0.250000E+00\n     1          3     1     3  0.750000E+00  0.750000E+00  0.250000E+00\n";
    std::fs::write(dir.join("fixture.dat"), dat).unwrap();
    std::fs::write(dir.join("fixture.sta"), sta).unwrap();
    let script = dir.join("ccx");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\ncp '{0}/fixture.sta' job.sta\ncp '{0}/fixture.dat' job.dat\n\
             echo ' increment 4 attempt 1'\nexec sleep 60\n",
            dir.display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    script
}

#[cfg(unix)]
#[test]
fn a_ccx_run_killed_at_its_time_limit_keeps_the_levels_it_converged() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tiny_meshed_model();
    let tools = fake_tools(hanging_ccx(tmp.path()));
    let opts = FeaOptions {
        solve_timeout_s: Some(1.0),
        ..FeaOptions::default()
    };
    let case = LoadCase::pressures(vec![20e3, 0.0, 0.0]);
    let dir = tmp.path().join("case");
    let t0 = std::time::Instant::now();
    let out = softkin_fea::solve_case(&model, "c1", &case, &dir, &tools, &opts).unwrap();
    assert!(
        t0.elapsed().as_secs_f64() < 30.0,
        "the hanging ccx was not killed"
    );
    let reason = out.failure.as_deref().unwrap();
    assert!(
        reason.starts_with("failed: ccx ran past its wall-clock limit of 1 s (--timeout)")
            && reason.contains("0.750 of the load (p = 15.00 kPa)")
            && reason.contains("--retry-failed"),
        "{reason}"
    );
    assert!(out.limit.is_none(), "a timeout is not a limit point");
    assert_eq!(out.converged_fraction, 0.75);
    // The cut-off table at 0.75 is dropped; 0.25 and 0.5 are samples at their own load.
    let ids: Vec<&str> = out.points.iter().map(|p| p.sample.id.as_str()).collect();
    assert_eq!(ids, ["c1@0.25", "c1@0.50"]);
    let half = &out.points[1].sample;
    assert_eq!(half.pressure, vec![10e3, 0.0, 0.0]);
    // Path 0 ends at node 4, (0, 0, 10) mm, moved by (-8, 0, 0.2) mm at half load.
    let tip = half.paths[0].last().unwrap().unwrap();
    assert!(
        (tip - Point3::new(-8e-3, 0.0, 0.0102)).norm() < 1e-12,
        "{tip}"
    );
    assert_eq!(out.provenance.solve_seconds, 1.0);
}

#[cfg(unix)]
#[test]
fn a_ccx_run_that_stops_converging_is_stopped_at_its_stall_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tiny_meshed_model();
    let tools = fake_tools(hanging_ccx(tmp.path()));
    // No total limit: the hanging run is ended by the stall limit alone.
    let opts = FeaOptions {
        stall_timeout_s: Some(2.0),
        ..FeaOptions::default()
    };
    assert_eq!(opts.solve_timeout_s, None, "no total limit by default");
    let case = LoadCase::pressures(vec![20e3, 0.0, 0.0]);
    let dir = tmp.path().join("case");
    let t0 = std::time::Instant::now();
    let out = softkin_fea::solve_case(&model, "c1", &case, &dir, &tools, &opts).unwrap();
    let took = t0.elapsed().as_secs_f64();
    assert!((2.0..30.0).contains(&took), "stopped after {took} s");
    let reason = out.failure.as_deref().unwrap();
    assert!(
        reason.starts_with("failed: ccx converged no increment for 2 s (the stall limit")
            && reason.contains("0.750 of the load (p = 15.00 kPa)")
            && reason.contains("--stall-timeout and --retry-failed"),
        "{reason}"
    );
    assert_eq!(out.converged_fraction, 0.75);
    let ids: Vec<&str> = out.points.iter().map(|p| p.sample.id.as_str()).collect();
    assert_eq!(ids, ["c1@0.25", "c1@0.50"]);
    assert!(out.provenance.solve_seconds >= 2.0);
}

/// A stand-in for a slow ccx that keeps converging: it adds an increment of 1/100 of the ramp
/// to its `.sta` every 0.4 s and never finishes.
#[cfg(unix)]
fn slow_ccx(dir: &std::path::Path) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let script = dir.join("ccx");
    std::fs::write(
        &script,
        "#!/bin/sh
printf 'SUMMARY OF JOB INFORMATION\n  STEP      INC     ATT  ITRS     TOT TIME     STEP TIME      INC TIME\n' > job.sta
         i=1
while true; do
  printf '     1   %8d     1     2  %s  %s  0.100000E-01\n' $i 0.$i 0.$i >> job.sta
  i=$((i+1))
  sleep 0.4
done
",
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    script
}

#[cfg(unix)]
#[test]
fn a_slow_ccx_run_that_keeps_converging_outlives_its_stall_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tiny_meshed_model();
    let tools = fake_tools(slow_ccx(tmp.path()));
    // A stall limit of 2 s against increments every 0.4 s: only the total limit (6 s) ends it.
    let opts = FeaOptions {
        stall_timeout_s: Some(2.0),
        solve_timeout_s: Some(6.0),
        ..FeaOptions::default()
    };
    let case = LoadCase::pressures(vec![20e3, 0.0, 0.0]);
    let out = softkin_fea::solve_case(&model, "c1", &case, &tmp.path().join("case"), &tools, &opts)
        .unwrap();
    let reason = out.failure.as_deref().unwrap();
    assert!(
        reason.starts_with("failed: ccx ran past its wall-clock limit of 6 s (--timeout)"),
        "{reason}"
    );
}

#[cfg(unix)]
#[test]
fn a_ccx_killed_by_a_signal_is_said_in_words() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = tempfile::tempdir().unwrap();
    let model = tiny_meshed_model();
    // A stand-in for ccx that crashes at once.
    let script = tmp.path().join("ccx");
    std::fs::write(
        &script,
        "#!/bin/sh\necho 'reading the deck'\nkill -SEGV $$\n",
    )
    .unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let tools = fake_tools(script);
    let case = LoadCase::pressures(vec![20e3, 0.0, 0.0]);
    let e = softkin_fea::solve_case(
        &model,
        "c1",
        &case,
        &tmp.path().join("case"),
        &tools,
        &FeaOptions::default(),
    )
    .unwrap_err();
    let message = e.to_string();
    assert!(
        message.starts_with("ccx failed (killed by signal 11 (SIGSEGV: the program crashed))")
            && message.contains("reading the deck"),
        "{message}"
    );
    assert_eq!(softkin_fea::exit_text(3), "exit status 3");
    assert_eq!(softkin_fea::exit_text(-77), "killed by signal 77");
}
