//! Readers of CalculiX and gmsh files on shipped fixtures, and on broken files (truncated,
//! garbled): errors, never panics. No external tool needed.

use std::path::Path;

use softkin_fea::{
    parse_dat, parse_frd, parse_sta, ElementType, FeMesh, FeaError, Part, SolveProgress,
};

fn fixture(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(name),
    )
    .unwrap()
}

#[test]
fn frd_fixture_reads() {
    let frd = parse_frd(&fixture("tet10.frd"), "tet10.frd").unwrap();
    assert_eq!(frd.nodes.len(), 10);
    assert_eq!(frd.nodes[&2], [0.01, 0.0, 0.0]);
    assert_eq!(frd.nodes[&10], [0.0, 0.005, 0.005]);
    let disp: Vec<_> = frd.displacements().collect();
    assert_eq!(disp.len(), 2);
    assert_eq!(disp[0].time, 0.5);
    assert_eq!(disp[1].time, 1.0);
    assert_eq!(disp[0].components, ["D1", "D2", "D3"]);
    // Numbers that run together (`6.57851E-08-7.82856E-06`) are split by column.
    assert_eq!(
        disp[0].values[&4],
        vec![6.57851e-8, -7.82856e-6, -1.40377e-6]
    );
    assert_eq!(
        disp[1].values[&10],
        vec![-1.77326e-6, -8.70401e-6, 3.79677e-7]
    );
    // Clamped nodes do not move.
    for id in [1, 2, 3, 5, 6, 7] {
        assert_eq!(disp[1].values[&id], vec![0.0; 3]);
    }
    // Gravity −y: the free nodes sag along −y.
    for id in [4, 8, 9, 10] {
        assert!(disp[1].values[&id][1] < 0.0);
    }
}

#[test]
fn dat_fixture_reads_and_agrees_with_the_frd() {
    let tables = parse_dat(&fixture("tet10.dat"), "tet10.dat").unwrap();
    assert_eq!(tables.len(), 2);
    assert_eq!(tables[1].set, "TOP");
    assert_eq!(tables[1].time, 1.0);
    assert_eq!(tables[1].values.len(), 4);
    let frd = parse_frd(&fixture("tet10.frd"), "tet10.frd").unwrap();
    let last = frd.displacements().last().unwrap();
    for (id, u) in &tables[1].values {
        for (a, v) in u.iter().zip(&last.values[id]) {
            assert!(
                (a - v).abs() <= 1e-5 * a.abs(),
                "node {id}: dat {u:?} frd {v}"
            );
        }
    }
}

#[test]
fn sta_fixture_reads() {
    let rows = parse_sta(&fixture("tet10.sta"), "tet10.sta").unwrap();
    assert!(!rows.is_empty());
    assert!(rows.iter().all(|r| r.step == 1));
    let last = rows.last().unwrap();
    assert!(last.converged);
    assert_eq!(last.step_time, 1.0);
    let text = " SUMMARY\n  STEP INC\n     1  5  1U  5  0.35E+00  0.35E+00  0.1E+00\n";
    let rows = parse_sta(text, "x.sta").unwrap();
    assert!(!rows[0].converged);
    assert_eq!(rows[0].iterations, 5);
}

#[test]
fn solve_progress_from_a_sta_file_being_written() {
    let head = " SUMMARY OF JOB INFORMATION\n  STEP      INC     ATT  ITRS     TOT TIME     STEP TIME      INC TIME\n";
    assert_eq!(SolveProgress::from_sta(""), None);
    assert_eq!(SolveProgress::from_sta(head), None);
    // Gravity in step 1, then the pressure ramp: one increment at 0.25, one cut back.
    let text = format!(
        "{head}     1    1     1     3  0.100000E+01  0.100000E+01  0.100000E+01\n\
              2    1     1     4  0.125000E+01  0.250000E+00  0.250000E+00\n\
              2    2     1U    9  0.150000E+01  0.500000E+00  0.250000E+00\n"
    );
    let p = SolveProgress::from_sta(&text).unwrap();
    assert_eq!(
        p,
        SolveProgress {
            step: 2,
            fraction: 0.25,
            increments: 2,
            cutbacks: 1
        }
    );
    // A half-written last row is not read yet.
    let partial = format!("{text}     2    2     2     5  0.1375");
    assert_eq!(SolveProgress::from_sta(&partial), Some(p));
    // A step just begun has reached nothing of its load.
    let begun = format!("{head}     1    1     1     3  0.100000E+01  0.100000E+01  0.100000E+01\n     2    1     1U   12  0.150000E+01  0.500000E+00  0.500000E+00\n");
    let p = SolveProgress::from_sta(&begun).unwrap();
    assert_eq!(
        (p.step, p.fraction, p.increments, p.cutbacks),
        (2, 0.0, 1, 1)
    );
    // The whole fixture: one step, all of its load.
    let p = SolveProgress::from_sta(&fixture("tet10.sta")).unwrap();
    assert_eq!((p.step, p.fraction, p.cutbacks), (1, 1.0, 0));
}

fn assert_parse_error(r: Result<impl std::fmt::Debug, FeaError>, what: &str) {
    match r {
        Err(FeaError::Parse { .. }) => {}
        other => panic!("{what}: expected a parse error, got {other:?}"),
    }
}

#[test]
fn frd_rejects_broken_files() {
    let good = fixture("tet10.frd");
    let lines: Vec<&str> = good.lines().collect();
    // Truncated after every line but the last: always an error (no end record), never a panic.
    for n in 0..lines.len() - 1 {
        let text = lines[..n].join("\n");
        assert_parse_error(parse_frd(&text, "cut.frd"), &format!("cut after {n} lines"));
    }
    // A number garbled in a displacement record.
    let garbled = good.replacen("-7.82856E-06", "-7.82X56E-06", 1);
    let err = parse_frd(&garbled, "g.frd").unwrap_err().to_string();
    assert!(
        err.contains("g.frd: line") && err.contains("not a number"),
        "{err}"
    );
    // A record cut short inside its columns.
    let short = good.replacen(
        " -1         4 6.57851E-08-7.82856E-06-1.40377E-06",
        " -1         4 6.57851E-08",
        1,
    );
    assert_parse_error(parse_frd(&short, "s.frd"), "short record");
    // A node block that announces more nodes than it holds.
    let missing = good.replacen(" -1         5 5.00000E-03 0.00000E+00 0.00000E+00\n", "", 1);
    assert_parse_error(parse_frd(&missing, "m.frd"), "missing node");
    assert_parse_error(parse_frd("", "empty.frd"), "empty");
    assert_parse_error(parse_frd("garbage\n 9999\n", "x.frd"), "no nodes");
}

/// A tiny deterministic generator for the fuzz-ish tests.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

#[test]
fn parsers_never_panic_on_mutated_files() {
    let inputs = [
        fixture("tet10.frd"),
        fixture("tet10.dat"),
        fixture("tet10.sta"),
        fixture("tet10.inp"),
    ];
    let alphabet = b" -+.0123456789E*,\nCX";
    let mut rng = Lcg(42);
    for round in 0..1500 {
        let base = inputs[round % inputs.len()].as_bytes();
        let mut bytes = base.to_vec();
        for _ in 0..1 + rng.next() % 6 {
            if bytes.is_empty() {
                break;
            }
            let i = (rng.next() as usize) % bytes.len();
            match rng.next() % 3 {
                0 => bytes[i] = alphabet[(rng.next() as usize) % alphabet.len()],
                1 => {
                    bytes.remove(i);
                }
                _ => bytes.truncate(i.max(1)),
            }
        }
        // Bytes may stop being UTF-8 only if we wrote non-ASCII; we did not, but be safe.
        let text = String::from_utf8_lossy(&bytes);
        let _ = parse_frd(&text, "f.frd");
        let _ = parse_dat(&text, "f.dat");
        let _ = parse_sta(&text, "f.sta");
        let _ = FeMesh::from_inp_str(&text, "f.inp");
    }
    // Multi-byte characters at the fixed columns must not split a character.
    let text = fixture("tet10.frd").replacen("1.00000E-02", "1.0000é-02", 1);
    assert!(parse_frd(&text, "u.frd").is_err());
}

#[test]
fn dat_and_sta_reject_garbage() {
    let good = fixture("tet10.dat");
    assert_parse_error(
        parse_dat(&good.replacen("-7.828563E-06", "-7.8x8563E-06", 1), "g.dat"),
        "garbled dat",
    );
    assert_parse_error(
        parse_dat(&good.replacen("1.403767E-06", "", 1), "s.dat"),
        "short row",
    );
    assert_parse_error(
        parse_dat(
            " displacements (vx,vy,vz) for set A and time  abc\n",
            "t.dat",
        ),
        "bad time",
    );
    let sta = fixture("tet10.sta");
    assert_parse_error(
        parse_sta(&sta.replacen("0.250000E+00", "0.2500z0E+00", 1), "g.sta"),
        "garbled sta",
    );
    assert_parse_error(parse_sta("  1  2  3\n", "s.sta"), "short sta row");
}

#[test]
fn mesh_reader_reads_and_rejects() {
    let inp = "*Heading\n x\n*NODE\n1, 0, 0, 0\n2, 1, 0, 0\n3, 0, 1, 0\n4, 0, 0, 1\n\
               *ELEMENT, type=C3D4, ELSET=Volume1\n1, 1, 2, 3, 4\n*ELSET,ELSET=BODY\n1,\n";
    let m = FeMesh::from_inp_str(inp, "m.inp").unwrap();
    assert_eq!((m.node_count(), m.element_count()), (4, 1));
    assert_eq!(m.boundary_faces().len(), 4);
    // An element outside the physical sets, an unknown node, a surface element.
    let e = FeMesh::from_inp_str(&inp.replace("*ELSET,ELSET=BODY\n1,\n", ""), "m.inp").unwrap_err();
    assert!(
        e.to_string()
            .contains("none of the BODY, SKIN and CAP sets"),
        "{e}"
    );
    let e =
        FeMesh::from_inp_str(&inp.replace("1, 1, 2, 3, 4", "1, 1, 2, 3, 9"), "m.inp").unwrap_err();
    assert!(e.to_string().contains("unknown node 9"), "{e}");
    let e = FeMesh::from_inp_str(&inp.replace("type=C3D4", "type=CPS3"), "m.inp").unwrap_err();
    assert!(
        e.to_string().contains("line 8") && e.to_string().contains("CPS3"),
        "{e}"
    );
    let e = FeMesh::from_inp_str(&inp.replace("2, 1, 0, 0", "2, 1, zero, 0"), "m.inp").unwrap_err();
    assert!(e.to_string().contains("m.inp: line 5"), "{e}");
    // Mixed element types are refused by name.
    let mixed = inp.replace(
        "*ELSET,ELSET=BODY
1,
",
        "*ELEMENT, type=C3D10, ELSET=Volume2
2, 1, 2, 3, 4, 1, 2, 3, 4, 1, 2
*ELSET,ELSET=BODY
1, 2
",
    );
    let e = FeMesh::from_inp_str(&mixed, "m.inp").unwrap_err();
    assert!(
        e.to_string()
            .contains("mixed element types (C3D4 and C3D10)"),
        "{e}"
    );
}

#[test]
fn mesh_reader_reads_hexahedra_and_drops_free_nodes() {
    // One 8-node hexahedron (the unit cube) in the SKIN set, one 20-node one would need
    // continuation lines: gmsh writes 16 entries a line and continues.
    let mut inp = String::from(
        "*NODE
",
    );
    let corners = [
        (0, 0, 0),
        (1, 0, 0),
        (1, 1, 0),
        (0, 1, 0),
        (0, 0, 1),
        (1, 0, 1),
        (1, 1, 1),
        (0, 1, 1),
    ];
    for (i, c) in corners.iter().enumerate() {
        inp.push_str(&format!("{}, {}, {}, {}\n", i + 1, c.0, c.1, c.2));
    }
    // A node no element uses (gmsh writes those of the cavities of an extruded mesh).
    inp.push_str("99, 5, 5, 5\n");
    inp.push_str("*ELEMENT, type=C3D8, ELSET=Volume1\n7, 1, 2, 3, 4, 5, 6, 7, 8\n");
    inp.push_str("*ELSET,ELSET=SKIN\n7,\n");
    let m = FeMesh::from_inp_str(&inp, "h.inp").unwrap();
    assert_eq!(m.element_type, ElementType::C3D8);
    assert_eq!(m.element_type.name(), "C3D8I");
    assert_eq!(
        (m.node_count(), m.element_count()),
        (8, 1),
        "node 99 dropped"
    );
    assert!(!m.node_ids.contains(&99));
    assert_eq!(m.parts, vec![Part::Skin]);
    assert_eq!(m.boundary_faces().len(), 6);
}
