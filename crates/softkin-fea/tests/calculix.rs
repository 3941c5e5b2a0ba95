//! Tests that run the real gmsh and CalculiX: the slow tier (README, "Two commands for a
//! newcomer"), ignored by an ordinary `cargo test` and run by `cargo test -- --ignored` (as
//! `.ci/run` does).
//!
//! Without the tools at build time the ignore reason says so (see `build/fea_tools.rs`); run
//! anyway they print a note and return. With `SOFTKIN_FEA_TESTS=1` a missing tool is a failure
//! (CI installs them: `apt-get install -y gmsh calculix-ccx`). The ccx runs are serialised (one
//! at a time, one thread each).

use std::path::Path;
use std::sync::Mutex;

use softkin_fea::{
    collect, mesh_design, parse_dat, parse_frd, run_campaign, solve_case, CalculixRunner, Campaign,
    CaseState, FeaOptions, LoadCase, MeshSettings, RunOptions, Shard, StepOptions, Tools,
};
use softkin_sim::Design;

static CCX: Mutex<()> = Mutex::new(());

/// The tools, or `None` (with a printed note) when they are missing and not required.
fn tools() -> Option<Tools> {
    match Tools::locate() {
        Ok(t) => Some(t),
        Err(e) => {
            if std::env::var("SOFTKIN_FEA_TESTS").is_ok_and(|v| v == "1") {
                panic!("SOFTKIN_FEA_TESTS=1 but {e}");
            }
            eprintln!("note: skipping this FEA test: {e} (SOFTKIN_FEA_TESTS=1 makes it a failure)");
            None
        }
    }
}

fn tip(sample: &softkin::Sample) -> [f64; 3] {
    let k = sample.paths.len() as f64;
    let mut t = [0.0; 3];
    for p in &sample.paths {
        let q = p.last().copied().flatten().expect("complete paths");
        t[0] += q.x / k;
        t[1] += q.y / k;
        t[2] += q.z / k;
    }
    t
}

/// The default actuator on a coarse mesh (10 mm, quadratic): chamber 0 at 10 kPa under
/// gravity −y. Pressure in chamber 0 must bend it away from chamber 0 (tip x < 0), gravity must
/// make the tip sag along −y; the `.frd` must agree with the `.dat`.
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn coarse_actuator_end_to_end() {
    let Some(tools) = tools() else { return };
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    // The thick-walled test design: 10 mm tetrahedra resolve its walls (the soft default's
    // need its 0.8 mm extruded mesh and tens of minutes a case).
    let mut design = softkin_sim::thick_walls_design();
    design.mesh.size = 0.010;
    let settings = MeshSettings::from_design(&design, 3);
    let model = mesh_design(&design, &settings, &dir.path().join("mesh"), &tools, 300.0).unwrap();
    assert!(
        model.mesh.element_count() > 100,
        "{} elements",
        model.mesh.element_count()
    );
    let opts = FeaOptions {
        step: StepOptions {
            load_fractions: vec![0.5, 1.0],
            ..StepOptions::default()
        },
        ..FeaOptions::default()
    };
    let case = LoadCase::pressures(vec![10e3, 0.0, 0.0]).with_gravity([0.0, -9.81, 0.0]);
    let case_dir = dir.path().join("case");
    let out = solve_case(&model, "e2e", &case, &case_dir, &tools, &opts).unwrap();
    assert_eq!(out.failure, None);
    assert_eq!(out.points.len(), 2);
    let half = &out.points[0].sample;
    let full = &out.points[1].sample;
    assert_eq!(full.id, "e2e");
    assert_eq!(half.id, "e2e@0.50");
    assert_eq!(half.pressure, vec![5e3, 0.0, 0.0]);
    assert_eq!(full.gravity.y, -9.81);
    for s in [half, full] {
        assert_eq!(s.paths.len(), 3);
        for p in &s.paths {
            assert_eq!(p.len(), 50);
            let base = p[0].unwrap();
            assert!(
                base.z.abs() < 1e-9,
                "path starts at the clamped base: {base}"
            );
            assert!(
                (base.coords.norm() - 0.0175).abs() < 1e-9,
                "base point on the outer radius"
            );
        }
    }
    let (t_half, t_full) = (tip(half), tip(full));
    eprintln!(
        "coarse actuator ({} elements, {} nodes): tip at 5 kPa {:?} mm, at 10 kPa {:?} mm; {} \
         increments, {:.1} s",
        model.mesh.element_count(),
        model.mesh.node_count(),
        t_half.map(|x| x * 1e3),
        t_full.map(|x| x * 1e3),
        out.provenance.increments,
        out.provenance.solve_seconds
    );
    assert!(
        t_full[0] < -1e-4,
        "pressure in chamber 0 bends toward -x: tip {t_full:?}"
    );
    assert!(
        t_full[0] < t_half[0],
        "more pressure, more bending: {t_half:?} → {t_full:?}"
    );
    // The built-in rod under the same load sags 15.7 mm with its tip at z = 99.07 mm; ccx on
    // this coarse mesh gives 14.4 mm and 99.07 mm. A wrong density or gravity is off by far more.
    assert!(
        (-0.020..-0.010).contains(&t_full[1]),
        "gravity -y makes the tip sag along -y by 10 to 20 mm: {t_full:?}"
    );
    assert!(
        (t_full[2] - 0.099).abs() < 1e-3,
        "tip near z = 99 mm: {t_full:?}"
    );
    assert!(
        out.provenance.increments >= 10,
        "increment capped at 0.1 of the load"
    );
    assert_eq!(out.provenance.ccx_version, tools.ccx_version);

    // The .frd agrees with the .dat for the path nodes at full load.
    let frd = parse_frd(
        &std::fs::read_to_string(case_dir.join("job.frd")).unwrap(),
        "job.frd",
    )
    .unwrap();
    assert_eq!(frd.nodes.len(), model.mesh.node_count());
    let last = frd.displacements().last().expect("a DISP block");
    let dat = parse_dat(
        &std::fs::read_to_string(case_dir.join("job.dat")).unwrap(),
        "job.dat",
    )
    .unwrap();
    let table = dat.iter().rev().find(|t| t.set == "PATH0").unwrap();
    for (id, u) in &table.values {
        let v = &last.values[id];
        for (a, b) in u.iter().zip(v) {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs().max(1e-6),
                "node {id}: dat {u:?} frd {v:?}"
            );
        }
    }
    // The sample fits: the kinematic core takes it as it is.
    let fit = softkin::fit_sample(
        full,
        softkin::Model::Hermite,
        &softkin::FitOptions::default(),
    )
    .unwrap();
    assert!(
        fit.mean_deviation < 1e-3,
        "Hermite fit mean deviation {} m",
        fit.mean_deviation
    );
}

/// A straight linear-elastic cantilever (Ø10 mm × 100 mm rod, E = 20 MPa, ν = 0.3,
/// ρ = 1000 kg/m³) under its own weight (g = 9.81 m/s² along −y) against Timoshenko beam
/// theory: δ = qL⁴/(8EI) + qL²/(2κGA), q = ρgA, κ = 6(1 + ν)/(7 + 6ν). The deflection is ~1 %
/// of the length (geometric nonlinearity is negligible); the tolerance is 3 % (the clamp fixes
/// the base section's Poisson contraction, which beam theory ignores). Both mesh kinds: free
/// quadratic tetrahedra and extruded 20-node hexahedra.
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn cantilever_under_gravity_matches_beam_theory() {
    let Some(tools) = tools() else { return };
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    for kind in ["tetrahedra", "extruded"] {
        let design = Design::from_toml_str(&format!(
            "name = \"cantilever\"\nlength = 0.1\nouter_radius = 0.005\nbase_length = 0.0\n\
             cap_length = 0.0\n[body]\nyoungs_modulus = 2.0e7\npoisson_ratio = 0.3\n\
             density = 1000.0\n[mesh]\nsize = 0.0025\norder = 2\nkind = \"{kind}\"\n\
             axial_size = 0.005\n"
        ))
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let settings = MeshSettings::from_design(&design, 3);
        let model =
            mesh_design(&design, &settings, &dir.path().join("mesh"), &tools, 300.0).unwrap();
        let case = LoadCase::pressures(vec![]).with_gravity([0.0, -9.81, 0.0]);
        let out = solve_case(
            &model,
            "beam",
            &case,
            &dir.path().join("case"),
            &tools,
            &FeaOptions::default(),
        )
        .unwrap();
        assert_eq!(out.failure, None, "{kind}");
        let full = &out.points.last().unwrap().sample;
        let got = -tip(full)[1];
        let (r, l, e, nu, rho, g) = (0.005_f64, 0.1_f64, 2.0e7_f64, 0.3_f64, 1000.0, 9.81);
        let area = std::f64::consts::PI * r * r;
        let inertia = std::f64::consts::PI * r.powi(4) / 4.0;
        let q = rho * g * area;
        let kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu);
        let shear = e / (2.0 * (1.0 + nu));
        let want = q * l.powi(4) / (8.0 * e * inertia) + q * l * l / (2.0 * kappa * shear * area);
        eprintln!(
            "cantilever, {kind} ({} {} elements, {} nodes): tip deflection {:.5} mm, \
             Timoshenko {:.5} mm ({:+.2} %)",
            model.mesh.element_count(),
            model.mesh.element_type.name(),
            model.mesh.node_count(),
            got * 1e3,
            want * 1e3,
            100.0 * (got / want - 1.0)
        );
        assert!(
            (got / want - 1.0).abs() < 0.03,
            "{kind}: tip deflection: wanted {want:e} m, got {got:e} m"
        );
        // Gravity-only cases ramp gravity: the half-load sample has half the gravity and, in
        // this linear regime, about half the deflection.
        let half = &out
            .points
            .iter()
            .find(|p| (p.fraction - 0.5).abs() < 1e-12)
            .unwrap()
            .sample;
        assert!((half.gravity.y + 4.905).abs() < 1e-12);
        let ratio = tip(half)[1] / tip(full)[1];
        assert!(
            (ratio - 0.5).abs() < 0.01,
            "{kind}: half gravity, half deflection: ratio {ratio}"
        );
    }
}

/// The largest hoop strain of the outer surface over chamber 0 (|θ| ≤ 45°) at mid-length, from
/// the `.frd` at full load: chord lengths between neighbouring outer-surface nodes of one
/// section, deformed over undeformed.
fn outer_hoop_strain(case_dir: &Path, r_out: f64, z: f64) -> f64 {
    let frd = parse_frd(
        &std::fs::read_to_string(case_dir.join("job.frd")).unwrap(),
        "job.frd",
    )
    .unwrap();
    let u = &frd.displacements().last().unwrap().values;
    let mut ring: Vec<(f64, [f64; 3], [f64; 3])> = frd
        .nodes
        .iter()
        .filter(|(_, x)| (x[0].hypot(x[1]) - r_out).abs() < 1e-5 && (x[2] - z).abs() < 1e-5)
        .map(|(id, x)| {
            let d = &u[id];
            (
                x[1].atan2(x[0]),
                *x,
                [x[0] + d[0], x[1] + d[1], x[2] + d[2]],
            )
        })
        .collect();
    ring.sort_by(|a, b| a.0.total_cmp(&b.0));
    let dist = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    ring.windows(2)
        .filter(|w| w[0].0.abs() <= 0.79 && w[1].0.abs() <= 0.79)
        .map(|w| (dist(w[0].2, w[1].2) / dist(w[0].1, w[1].1) - 1.0).abs())
        .fold(0.0, f64::max)
}

/// The hoop reinforcement does what fibres do: with it, the outer wall over the pressurised
/// chamber hardly stretches around the circumference (it balloons without), while the
/// actuator still bends (the skin is as soft as the body along the axis). A skin oriented
/// wrongly (stiff along the axis) would stop the bending instead.
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn hoop_reinforcement_stops_ballooning_not_bending() {
    let Some(tools) = tools() else { return };
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    let text = "length = 0.1\nouter_radius = 0.0175\nbase_length = 0.006\ncap_length = 0.01\n\
         [body]\nyeoh = [19000.0, 900.0, 0.0]\npoisson_ratio = 0.49\ndensity = 1070.0\n\
         [cap]\nneo_hookean = 100000.0\npoisson_ratio = 0.49\ndensity = 1080.0\n\
         [[chambers]]\nangle_deg = 0.0\ninner_radius = 0.0055\nouter_radius = 0.0145\n\
         span_deg = 90.0\n\
         [[chambers]]\nangle_deg = 120.0\ninner_radius = 0.0055\nouter_radius = 0.0145\n\
         span_deg = 90.0\n\
         [[chambers]]\nangle_deg = 240.0\ninner_radius = 0.0055\nouter_radius = 0.0145\n\
         span_deg = 90.0\n\
         [reinforcement]\nthickness = 0.001\nhoop_modulus = 2.0e7\n\
         [mesh]\nsize = 0.006\norder = 2\nkind = \"extruded\"\naxial_size = 0.014\n";
    let reinforced = Design::from_toml_str(text).unwrap();
    let mut plain = reinforced.clone();
    plain.reinforcement = None;
    let case = LoadCase::pressures(vec![5e3, 0.0, 0.0]);
    let opts = FeaOptions {
        step: StepOptions {
            load_fractions: vec![1.0],
            max_increment: 0.25,
            ..StepOptions::default()
        },
        ..FeaOptions::default()
    };
    let mut results = Vec::new();
    for (name, design) in [("reinforced", &reinforced), ("plain", &plain)] {
        let dir = tempfile::tempdir().unwrap();
        let settings = MeshSettings::from_design(design, 3);
        let model =
            mesh_design(design, &settings, &dir.path().join("mesh"), &tools, 300.0).unwrap();
        let case_dir = dir.path().join("case");
        let out = solve_case(&model, name, &case, &case_dir, &tools, &opts).unwrap();
        assert_eq!(out.failure, None, "{name}");
        // Mid-length of the chambered part lies on a layer boundary: 6 + 6 × 14 / 2 mm.
        let strain = outer_hoop_strain(&case_dir, 0.0175, 0.048);
        let bend = -tip(&out.points.last().unwrap().sample)[0];
        eprintln!(
            "{name} ({} elements): hoop strain over chamber 0 {:.3} %, tip −x {:.2} mm",
            model.mesh.element_count(),
            100.0 * strain,
            bend * 1e3
        );
        results.push((strain, bend));
    }
    let ((s_r, b_r), (s_p, b_p)) = (results[0], results[1]);
    // Measured (ccx 2.20): 0.59 % reinforced (0.46 % while the skin also covered the solid
    // base), 17.7 % plain.
    assert!(s_r < 0.0075, "reinforced hoop strain {s_r}");
    assert!(
        s_r < s_p / 10.0,
        "the skin stops the ballooning: {s_r} vs {s_p}"
    );
    assert!(b_r > 0.0 && b_p > 0.0, "both bend away from chamber 0");
    assert!(
        b_r > 0.5 * b_p,
        "the skin keeps most of the bending: {b_r} vs {b_p} m"
    );
}

/// A plain-Ecoflex actuator balloons: its ramp ends at a limit point of the design (state
/// `limit` with a bracket), not in a failure. The geometry of `designs/soft-plain.toml` on a
/// coarser mesh (8 mm section, 21 mm layers, 408 elements; about 3 minutes of ccx); its limit
/// on the 6 mm / 14 mm mesh is 127 mbar.
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn ballooning_ends_at_a_limit_point() {
    let Some(tools) = tools() else { return };
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/soft-plain.toml"),
    )
    .unwrap();
    let mut design = Design::from_toml_str(&text).unwrap();
    design.mesh.size = 0.008;
    design.mesh.axial_size = Some(0.021);
    let dir = tempfile::tempdir().unwrap();
    let settings = MeshSettings::from_design(&design, 3);
    let model = mesh_design(&design, &settings, &dir.path().join("mesh"), &tools, 300.0).unwrap();
    let case = LoadCase::pressures(vec![20e3, 0.0, 0.0]);
    let opts = FeaOptions {
        step: StepOptions {
            load_fractions: vec![0.25, 1.0],
            ..StepOptions::default()
        },
        ..FeaOptions::default()
    };
    let out = solve_case(
        &model,
        "plain",
        &case,
        &dir.path().join("case"),
        &tools,
        &opts,
    )
    .unwrap();
    let reason = out
        .failure
        .clone()
        .expect("the ramp stops short of 200 mbar");
    let limit = out
        .limit
        .clone()
        .unwrap_or_else(|| panic!("not a limit point: {reason}"));
    eprintln!(
        "plain Ecoflex ({} elements): {reason}; bracket {:.4}-{:.4} of 200 mbar, {:.1} s",
        model.mesh.element_count(),
        limit.fraction,
        limit.upper_fraction,
        out.provenance.solve_seconds
    );
    assert!(reason.starts_with("limit point near p = "), "{reason}");
    assert!(limit.fraction < limit.upper_fraction);
    // 126.6 mbar on this mesh when written; 127.1 mbar on the 6 mm / 14 mm mesh.
    assert!(
        (limit.pressure[0] / 12.71e3 - 1.0).abs() < 0.1,
        "the limit lies within 10 % of the 127 mbar of the finer mesh: {:?}",
        limit.pressure
    );
    assert_eq!(limit.pressure[1], 0.0);
    assert!(
        out.points
            .iter()
            .all(|p| p.fraction <= limit.fraction + 1e-9),
        "no sample beyond the limit"
    );
}

/// A tiny rod meshed coarsely: cheap enough for a real campaign.
fn tiny_rod() -> Design {
    Design::from_toml_str(
        "name = \"tiny rod\"\nlength = 0.02\nouter_radius = 0.005\nbase_length = 0.0\n\
         cap_length = 0.0\n[body]\nneo_hookean = 1.0e5\npoisson_ratio = 0.45\n\
         density = 1000.0\n[mesh]\nsize = 0.01\norder = 1\n",
    )
    .unwrap()
}

/// A real (tiny) campaign with the CalculiX runner: two gravity cases, then collect.
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn real_campaign_runs_and_collects() {
    let Some(tools) = tools() else { return };
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let design = tiny_rod();
    let opts = FeaOptions {
        points: 5,
        ..FeaOptions::default()
    };
    let cases = vec![
        LoadCase::pressures(vec![]).with_gravity([0.0, -9.81, 0.0]),
        LoadCase::pressures(vec![]).with_gravity([9.81, 0.0, 0.0]),
    ];
    let campaign = Campaign::create_or_resume(
        dir.path(),
        &design,
        &MeshSettings::from_design(&design, 3),
        &opts,
        &cases,
    )
    .unwrap();
    let runner = CalculixRunner::new(tools);
    let run = RunOptions {
        jobs: 1,
        threads: 1,
        shard: Shard::ALL,
        retry_failed: false,
        wait_for_locked: false,
    };
    let summary = run_campaign(&campaign, &runner, &run, &|_| {}).unwrap();
    assert_eq!((summary.done, summary.failed), (2, 0), "{summary:?}");
    assert!(dir.path().join("mesh/mesh.inp").exists());
    assert_eq!(campaign.status("case-0002").unwrap().state, CaseState::Done);
    let ds = collect(dir.path()).unwrap();
    assert_eq!(ds.samples.len(), 2 * 4, "4 load fractions per case");
    assert!(ds.failed.is_empty());
    assert_eq!(ds.source.to_value()["kind"], "fea");
    let y = tip(ds.samples.iter().find(|s| s.id == "case-0001").unwrap())[1];
    let x = tip(ds.samples.iter().find(|s| s.id == "case-0002").unwrap())[0];
    assert!(y < 0.0 && x > 0.0, "sags along gravity: {y} {x}");
    // Rerun: nothing left to do.
    let again = run_campaign(&campaign, &runner, &run, &|_| {}).unwrap();
    assert_eq!((again.skipped, again.done), (2, 0));
}

/// The shipped `.frd` fixture is what this CalculiX writes for the shipped deck
/// (`tests/fixtures/tet10.inp`: one C3D10 tetrahedron under gravity, two time points).
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn frd_fixture_is_what_ccx_writes() {
    let Some(tools) = tools() else { return };
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixtures.join("tet10.inp"), dir.path().join("tet10.inp")).unwrap();
    let status = std::process::Command::new(&tools.ccx)
        .args(["-i", "tet10"])
        .current_dir(dir.path())
        .env("OMP_NUM_THREADS", "1")
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let read = |d: &Path| {
        parse_frd(
            &std::fs::read_to_string(d.join("tet10.frd")).unwrap(),
            "tet10.frd",
        )
        .unwrap()
    };
    let (fresh, shipped) = (read(dir.path()), read(&fixtures));
    assert_eq!(fresh.nodes, shipped.nodes);
    assert_eq!(fresh.blocks.len(), shipped.blocks.len());
    for (a, b) in fresh.blocks.iter().zip(&shipped.blocks) {
        assert_eq!((a.name.as_str(), a.time), (b.name.as_str(), b.time));
        for (id, u) in &a.values {
            for (x, y) in u.iter().zip(&b.values[id]) {
                assert!((x - y).abs() <= 1e-4 * x.abs() + 1e-12, "node {id}");
            }
        }
    }
}

/// The paper's two load cases on the default design at the mesh sizes of
/// `SOFTKIN_FEA_PAPER_MESH` (m, comma-separated, coarse to fine; default `0.0008,0.0006`, the
/// design's own and a finer one; an extruded mesh's layers scale with the size), printed
/// as a table with the built-in simulator's tips beside them. Asserts that every case reaches
/// full load and that each finer mesh moves the tip by less than 1 % of the length (the mesh
/// convergence a default mesh must show, `docs/designs.md`). Slow (minutes): run by hand with
/// `--ignored --nocapture`.
#[test]
#[ignore = "minutes of CalculiX; run by hand (the slow tier skips it)"]
fn paper_cases_report() {
    let tools = Tools::locate().unwrap();
    let _one = CCX.lock().unwrap_or_else(|e| e.into_inner());
    let sizes: Vec<f64> = std::env::var("SOFTKIN_FEA_PAPER_MESH")
        .unwrap_or_else(|_| "0.0008,0.0006".into())
        .split(',')
        .map(|s| s.trim().parse().unwrap())
        .collect();
    let cases = [
        (
            "230 mbar in chamber 0, no gravity",
            LoadCase::pressures(vec![23e3, 0.0, 0.0]),
        ),
        (
            "232 mbar in chambers 0 and 1, gravity -y",
            LoadCase::pressures(vec![23.2e3, 23.2e3, 0.0]).with_gravity([0.0, -9.81, 0.0]),
        ),
    ];
    let sim = softkin_sim::Simulator::new(
        &softkin_sim::default_design(),
        &softkin_sim::SolveOptions::default(),
    )
    .unwrap();
    let root = std::env::var("SOFTKIN_FEA_PAPER_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| std::env::temp_dir().join("softkin-fea-paper"));
    let mut tips: Vec<Vec<[f64; 3]>> = Vec::new();
    for &size in &sizes {
        let mut full_load = Vec::new();
        let mut design = softkin_sim::default_design();
        let layers = design.mesh.axial_size() / design.mesh.size;
        design.mesh.size = size;
        design.mesh.axial_size = Some(layers * size);
        let dir = root.join(format!("mesh-{:.2}mm", size * 1e3));
        let model = mesh_design(
            &design,
            &MeshSettings::from_design(&design, 3),
            &dir.join("mesh"),
            &tools,
            600.0,
        )
        .unwrap();
        for (i, (name, case)) in cases.iter().enumerate() {
            let out = solve_case(
                &model,
                &format!("paper-{i}"),
                case,
                &dir.join(format!("case-{i}")),
                &tools,
                &FeaOptions {
                    // The increments of the default design's campaign (data/fea/README.md).
                    step: softkin_fea::StepOptions {
                        max_increment: 0.025,
                        min_increment: 1e-4,
                        ..Default::default()
                    },
                    ..FeaOptions::default()
                },
            )
            .unwrap();
            let sim_tip = {
                let s = sim
                    .solve(
                        &softkin_sim::LoadCase::pressures(case.pressure.clone())
                            .with_gravity(case.gravity),
                    )
                    .unwrap();
                s.backbone.last().copied().unwrap()
            };
            println!(
                "mesh {:.1} mm: {} elements, {} nodes | {name}: {} | {} increments, {} iterations, {} cutbacks, {:.1} s",
                size * 1e3,
                model.mesh.element_count(),
                model.mesh.node_count(),
                out.failure.clone().unwrap_or_else(|| "converged".into()),
                out.provenance.increments,
                out.provenance.iterations,
                out.provenance.cutbacks,
                out.provenance.solve_seconds,
            );
            for p in &out.points {
                let t = tip(&p.sample);
                println!(
                    "    {:>4.0} % load: FEA tip ({:.2}, {:.2}, {:.2}) mm",
                    p.fraction * 100.0,
                    t[0] * 1e3,
                    t[1] * 1e3,
                    t[2] * 1e3
                );
            }
            println!(
                "    simulator tip at full load: ({:.2}, {:.2}, {:.2}) mm",
                sim_tip[0] * 1e3,
                sim_tip[1] * 1e3,
                sim_tip[2] * 1e3
            );
            assert!(
                out.failure.is_none(),
                "{name}, mesh {size} m: {:?}",
                out.failure
            );
            let last = out.points.last().expect("a converged case has points");
            assert_eq!(last.fraction, 1.0, "{name}, mesh {size} m: stopped early");
            full_load.push(tip(&last.sample));
        }
        tips.push(full_load);
    }
    let length = softkin_sim::default_design().length;
    for (w, pair) in tips.windows(2).zip(sizes.windows(2)) {
        for (c, (a, b)) in w[0].iter().zip(&w[1]).enumerate() {
            let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            println!(
                "case {c}: mesh {} → {} m moves the tip by {:.3} mm ({:.2} % of L)",
                pair[0],
                pair[1],
                d * 1e3,
                100.0 * d / length
            );
            assert!(
                d < 0.01 * length,
                "case {c}: the tip moved {d} m between meshes"
            );
        }
    }
}

/// A three-bore design (circular chambers, 5 mm bores centred 10 mm off the axis) meshed by
/// the real gmsh as `kind` with reinforcement or not.
fn bore_design(kind: &str, skin: bool) -> Design {
    let mut text = String::from(
        "length = 0.1\nouter_radius = 0.0175\nbase_length = 0.006\ncap_length = 0.01\n\
         [body]\nyeoh = [19000.0, 900.0, 0.0]\npoisson_ratio = 0.49\ndensity = 1070.0\n\
         [cap]\nneo_hookean = 100000.0\npoisson_ratio = 0.49\ndensity = 1080.0\n",
    );
    for a in [0.0, 120.0, 240.0] {
        text += &format!(
            "[[chambers]]\nshape = \"circular\"\nangle_deg = {a:?}\ncenter_radius = 0.010\n\
             radius = 0.005\n"
        );
    }
    if skin {
        text += "[reinforcement]\nthickness = 0.001\nhoop_modulus = 2.0e7\n";
    }
    text += &format!("[mesh]\nsize = 0.004\norder = 2\nkind = \"{kind}\"\naxial_size = 0.014\n");
    Design::from_toml_str(&text).unwrap()
}

/// Circular chambers mesh in both kinds: extruded into hexahedra only (with and without the
/// skin), and as tetrahedra. The pressure faces of every chamber lie on its bore (the wall at
/// distance ρ from the bore's axis, or its end faces at the ends of the chambered part) and
/// cover the wall all round; no node lies inside a cavity.
#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    not(fea_tools_missing),
    ignore = "slow tier: runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn circular_bores_mesh_with_their_walls_on_the_bores() {
    let Some(tools) = tools() else { return };
    let tmp = tempfile::tempdir().unwrap();
    for (kind, skin) in [
        ("extruded", true),
        ("extruded", false),
        ("tetrahedra", false),
    ] {
        let d = bore_design(kind, skin);
        let dir = tmp.path().join(format!("{kind}-{skin}"));
        let model = mesh_design(&d, &MeshSettings::from_design(&d, 3), &dir, &tools, 120.0)
            .unwrap_or_else(|e| panic!("{kind}, skin {skin}: {e}"));
        let mesh = &model.mesh;
        if kind == "extruded" {
            assert!(
                matches!(mesh.element_type, softkin_fea::ElementType::C3D20),
                "{kind}: {:?}",
                mesh.element_type
            );
            let skins = mesh
                .parts
                .iter()
                .filter(|p| **p == softkin_fea::Part::Skin)
                .count();
            assert_eq!(
                skins > 0,
                skin,
                "{kind}, skin {skin}: {skins} skin elements"
            );
            // The skin covers the chambered part only; the base's outer ring is body.
            let (zb, zc) = d.chambered_range();
            let r_skin = d.outer_radius_base - 0.001;
            let mut base_ring = 0;
            for (e, part) in mesh.parts.iter().enumerate() {
                let nodes = &mesh.connectivity[e];
                let c = nodes.iter().fold([0.0; 3], |mut a, &k| {
                    for (ai, xi) in a.iter_mut().zip(mesh.coordinates[k]) {
                        *ai += xi / nodes.len() as f64;
                    }
                    a
                });
                if *part == softkin_fea::Part::Skin {
                    assert!(
                        c[2] > zb && c[2] < zc,
                        "{kind}: skin element {e} at z = {} outside [{zb}, {zc}]",
                        c[2]
                    );
                } else if skin && c[2] < zb && c[0].hypot(c[1]) > r_skin {
                    assert_eq!(*part, softkin_fea::Part::Body, "{kind}: element {e}");
                    base_ring += 1;
                }
            }
            assert!(
                !skin || base_ring > 0,
                "{kind}: no body element in the base's skin ring"
            );
        }
        let (zb, zc) = d.chambered_range();
        let tol = 1e-6 * d.length;
        for (ci, c) in d.chambers.iter().enumerate() {
            let centre = [
                c.center_radius() * c.angle.cos(),
                c.center_radius() * c.angle.sin(),
            ];
            let faces = &model.sets.chamber_faces[ci];
            let mut wall_angles = Vec::new();
            for &(e, f) in faces {
                let nodes = mesh.element_type.face_nodes(f);
                let pts: Vec<[f64; 3]> = nodes
                    .iter()
                    .map(|&k| mesh.coordinates[mesh.connectivity[e][k]])
                    .collect();
                let end = pts.iter().all(|p| (p[2] - zb).abs() <= tol)
                    || pts.iter().all(|p| (p[2] - zc).abs() <= tol);
                for p in &pts {
                    let d_axis = (p[0] - centre[0]).hypot(p[1] - centre[1]);
                    if end {
                        assert!(d_axis <= c.bore_radius() + tol, "{kind}: {p:?}");
                    } else {
                        assert!(
                            (d_axis - c.bore_radius()).abs() <= 1e-3 * c.bore_radius(),
                            "{kind}, chamber {ci}: face node {p:?} is {d_axis} m from the bore's \
                             axis, not on its wall"
                        );
                        wall_angles.push((p[1] - centre[1]).atan2(p[0] - centre[0]));
                    }
                }
            }
            // The wall faces go all round: no gap wider than 45° between their nodes.
            wall_angles.sort_by(f64::total_cmp);
            let gaps = wall_angles
                .windows(2)
                .map(|w| w[1] - w[0])
                .chain([
                    wall_angles[0] + std::f64::consts::TAU - wall_angles[wall_angles.len() - 1]
                ]);
            let widest = gaps.fold(0.0, f64::max);
            assert!(
                widest < 0.25 * std::f64::consts::PI,
                "{kind}, chamber {ci}: gap {widest}"
            );
            // No node inside the cavity.
            let inside = mesh.coordinates.iter().find(|p| {
                p[2] > zb + tol
                    && p[2] < zc - tol
                    && (p[0] - centre[0]).hypot(p[1] - centre[1])
                        < c.bore_radius() - 1e-3 * c.bore_radius()
            });
            assert!(
                inside.is_none(),
                "{kind}: node {inside:?} inside chamber {ci}"
            );
        }
    }
}
