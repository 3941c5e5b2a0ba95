//! The design hash and the written TOML are fingerprints that models, datasets and campaigns
//! store: they must not change for any design. Each design file's `physics_hash` and the hash of
//! its `to_toml_string` text are pinned here.

use softkin_sim::design::fnv1a64;
use softkin_sim::Design;

/// (file under `designs/`, physics hash, hash of the written TOML text)
const PINNED: &[(&str, &str, &str)] = &[
    (
        "bending-actuator.toml",
        "fnv1a64:85e38c277e31276d",
        "fnv1a64:f74200a6e470e331",
    ),
    (
        "soft-bores.toml",
        "fnv1a64:9b7f6f6038e9b652",
        "fnv1a64:5bb32f09afb88439",
    ),
    (
        "soft-plain.toml",
        "fnv1a64:8950910e8d048fa8",
        "fnv1a64:dea39206159b649b",
    ),
    (
        "soft-reinforced.toml",
        "fnv1a64:7af459aa8e3d8ec8",
        "fnv1a64:e6092f84f2c216ef",
    ),
    (
        "soft-slender.toml",
        "fnv1a64:5ab39020f394e886",
        "fnv1a64:d4d62dc9af723588",
    ),
    (
        "thick-walls.toml",
        "fnv1a64:41adbc7888e7c0cb",
        "fnv1a64:0293c53f3ea58a93",
    ),
];

fn designs_dir() -> String {
    format!("{}/../../designs", env!("CARGO_MANIFEST_DIR"))
}

fn design_file(name: &str) -> Design {
    let path = format!("{}/{name}", designs_dir());
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Design::from_toml_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn assert_pinned(label: &str, d: &Design, hash: &str, text_hash: &str) {
    assert_eq!(d.physics_hash(), hash, "{label}: physics_hash");
    let text = d.to_toml_string();
    assert_eq!(fnv1a64(text.as_bytes()), text_hash, "{label}: written TOML");
    let back = Design::from_toml_str(&text).unwrap();
    assert_eq!(
        back.to_toml_string(),
        text,
        "{label}: written TOML round trip"
    );
}

#[test]
fn every_design_file_keeps_its_hash_and_written_text() {
    let mut names: Vec<String> = std::fs::read_dir(designs_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    let pinned: Vec<&str> = PINNED.iter().map(|p| p.0).collect();
    assert_eq!(names, pinned, "a design file without a pinned hash");
    for (name, hash, text_hash) in PINNED {
        assert_pinned(name, &design_file(name), hash, text_hash);
    }
}

#[test]
fn built_in_designs_keep_their_hash() {
    let (_, hash, text_hash) = PINNED[0];
    assert_pinned(
        "default_design",
        &softkin_sim::default_design(),
        hash,
        text_hash,
    );
    let (_, hash, text_hash) = PINNED[5];
    assert_pinned(
        "thick_walls_design",
        &softkin_sim::thick_walls_design(),
        hash,
        text_hash,
    );
}

#[test]
fn robot_segments_keep_their_hash() {
    let robot = softkin_sim::default_robot();
    let (_, hash, _) = PINNED[5];
    for seg in &robot.segments {
        assert_eq!(seg.design.physics_hash(), hash);
    }
}
