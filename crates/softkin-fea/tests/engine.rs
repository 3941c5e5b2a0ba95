//! The engine's pure parts: geometry script, deck writer, options, case files, resampling.
//! No external tool needed.

use softkin::Point3;
use softkin_fea::{
    cases_from_csv, check_design, compressibility_d1, find_tool, geometry_script, resample_path,
    write_deck, ElementType, FeMesh, FeaError, FeaOptions, LoadCase, MeshSettings, ModelSets, Part,
    Resample, Shard, StepOptions,
};

#[test]
fn geometry_script_of_the_default_design() {
    let d = softkin_sim::default_design();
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
    let mut d = softkin_sim::default_design();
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
    let mut d = softkin_sim::default_design();
    d.base_length = 0.0;
    let e = check_design(&d).unwrap_err();
    assert!(
        matches!(&e, FeaError::Design { field, .. } if field == "base_length"),
        "{e}"
    );
    let d = softkin_sim::default_design();
    let bad = MeshSettings {
        size: 0.0,
        ..MeshSettings::from_design(&d, 3)
    };
    assert!(geometry_script(&d, &bad)
        .unwrap_err()
        .to_string()
        .contains("mesh.size"));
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
    let d = softkin_sim::default_design();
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
            "*HYPERELASTIC, YEOH\n{:.12e}, {:.12e}, {:.12e}, {:.12e}, 0., 0.\n",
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
    let mut d = softkin_sim::default_design();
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
    let d = softkin_sim::default_design();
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
