//! Known-answer vectors: the seeded generator, the Latin hypercube and the design fingerprint
//! against fixed numbers.
//!
//! The sampling module promises that a seed gives the same cases on every platform and every
//! version (no `rand` dependency), and datasets, calibrations and models record a design's
//! [`Design::physics_hash`] so that data of one design is never taken for another's. A change
//! that alters any number here breaks those promises: every recorded sweep, campaign and
//! `design_hash` in users' files would stop matching. Such a change is a format change, not a
//! refactor; it needs a new seed scheme or hash prefix, not new numbers in this file.
//!
//! The `u64` vectors are xoshiro256** seeded through splitmix64 (Blackman & Vigna 2018), as
//! `sampling.rs` documents; floats are compared bit for bit (`to_bits`).

use softkin_sim::{default_design, latin_hypercube, thick_walls_design, Design, Rng};

/// The seeds pinned: zero, small, the demo-style 42 and the all-ones edge.
const SEEDS: [u64; 4] = [0, 1, 42, u64::MAX];

/// The first six `next_u64` outputs of each seed in [`SEEDS`].
const NEXT_U64: [[u64; 6]; 4] = [
    [
        0x99ec5f36cb75f2b4,
        0xbf6e1f784956452a,
        0x1a5f849d4933e6e0,
        0x6aa594f1262d2d2c,
        0xbba5ad4a1f842e59,
        0xffef8375d9ebcaca,
    ],
    [
        0xb3f2af6d0fc710c5,
        0x853b559647364cea,
        0x92f89756082a4514,
        0x642e1c7bc266a3a7,
        0xb27a48e29a233673,
        0x24c123126ffda722,
    ],
    [
        0x15780b2e0c2ec716,
        0x6104d9866d113a7e,
        0xae17533239e499a1,
        0xecb8ad4703b360a1,
        0xfde6dc7fe2ec5e64,
        0xc50da53101795238,
    ],
    [
        0x8f5520d52a7ead08,
        0xc476a018caa1802d,
        0x81de31c0d260469e,
        0xbf658d7e065f3c2f,
        0x913593fda1bca32a,
        0xbb535e93941ba525,
    ],
];

/// The first four `uniform` outputs of each seed in [`SEEDS`], as `f64::to_bits`.
const UNIFORM_BITS: [[u64; 4]; 4] = [
    [
        0x3fe33d8be6d96ebe, // 0.6012629994179048
        0x3fe7edc3ef092ac8, // 0.7477740925472398
        0x3fba5f849d4933e0, // 0.10301998939503632
        0x3fdaa9653c498b4a, // 0.4165890778296456
    ],
    [
        0x3fe67e55eda1f8e2, // 0.7029218331588505
        0x3fe0a76ab2c8e6c9, // 0.5204366199388569
        0x3fe25f12eac10548, // 0.5741057000197225
        0x3fd90b871ef099a8, // 0.39132860204190445
    ],
    [
        0x3fb5780b2e0c2ec0, // 0.08386297105988216
        0x3fd84136619b444e, // 0.3789802506626686
        0x3fe5c2ea66473c93, // 0.6800434110281394
        0x3fed9715a8e0766c, // 0.9246929453253876
    ],
    [
        0x3fe1eaa41aa54fd5, // 0.5598927040505212
        0x3fe88ed403195430, // 0.7674350796247662
        0x3fe03bc6381a4c08, // 0.5072966666942884
        0x3fe7ecb1afc0cbe7, // 0.7476433212926822
    ],
];

/// The first eight `below(10)` outputs of each seed in [`SEEDS`].
const BELOW_10: [[u64; 8]; 4] = [
    [6, 7, 1, 4, 7, 9, 4, 5],
    [7, 5, 5, 3, 6, 1, 0, 3],
    [0, 3, 6, 9, 9, 7, 7, 8],
    [5, 7, 5, 7, 5, 7, 3, 7],
];

/// `0..10` shuffled by a fresh generator of each seed in [`SEEDS`].
const SHUFFLE_10: [[usize; 10]; 4] = [
    [7, 8, 3, 1, 5, 4, 2, 0, 9, 6],
    [3, 6, 1, 5, 0, 9, 2, 8, 4, 7],
    [9, 1, 4, 2, 8, 7, 6, 5, 3, 0],
    [0, 7, 2, 1, 8, 3, 9, 4, 6, 5],
];

#[test]
fn splitmix_seeded_xoshiro256starstar_gives_the_pinned_u64s() {
    for (seed, want) in SEEDS.iter().zip(&NEXT_U64) {
        let mut rng = Rng::new(*seed);
        let got: Vec<u64> = (0..want.len()).map(|_| rng.next_u64()).collect();
        assert_eq!(got, want, "seed {seed}: wanted {want:x?}, got {got:x?}");
    }
}

#[test]
fn uniform_gives_the_pinned_doubles_bit_for_bit() {
    for (seed, want) in SEEDS.iter().zip(&UNIFORM_BITS) {
        let mut rng = Rng::new(*seed);
        let got: Vec<u64> = (0..want.len()).map(|_| rng.uniform().to_bits()).collect();
        assert_eq!(got, want, "seed {seed}: wanted {want:x?}, got {got:x?}");
    }
    // `uniform` is the top 53 bits of `next_u64` over 2^53.
    let mut a = Rng::new(42);
    let mut b = Rng::new(42);
    for _ in 0..100 {
        let u = a.uniform();
        assert_eq!(u, (b.next_u64() >> 11) as f64 / (1u64 << 53) as f64);
    }
}

#[test]
fn below_and_shuffle_give_the_pinned_integers_and_permutations() {
    for (i, seed) in SEEDS.iter().enumerate() {
        let mut rng = Rng::new(*seed);
        let got: Vec<u64> = (0..8).map(|_| rng.below(10)).collect();
        assert_eq!(got, BELOW_10[i], "seed {seed}: below(10)");
        let mut v: Vec<usize> = (0..10).collect();
        Rng::new(*seed).shuffle(&mut v);
        assert_eq!(v, SHUFFLE_10[i], "seed {seed}: shuffle of 0..10");
    }
}

#[test]
fn latin_hypercube_gives_the_pinned_points_bit_for_bit() {
    // Four cases over a pressure range [Pa], a symmetric range and a constant, seed 7.
    let ranges = [(0.0, 23e3), (-1.0, 1.0), (5.0, 5.0)];
    let want: [[u64; 3]; 4] = [
        // 22891.31191883588, 0.27068379926919195, 5.0
        [0x40d65ad3f67a6bc7, 0x3fd152e2245ac3ec, 0x4014000000000000],
        // 11447.446603290142, 0.8659291035228069, 5.0
        [0x40c65bb92a4beeb9, 0x3febb5b0f3891f2a, 0x4014000000000000],
        // 5018.450147784509, -0.03051720064219854, 5.0
        [0x40b39a733ce29cd5, 0xbf9f3fe6aae51500, 0x4014000000000000],
        // 11849.324457083694, -0.5595746191052973, 5.0
        [0x40c724a987cf49b6, 0xbfe1e80908175338, 0x4014000000000000],
    ];
    let got = latin_hypercube(4, &ranges, 7);
    assert_eq!(got.len(), want.len());
    for (i, (row, want)) in got.iter().zip(&want).enumerate() {
        let bits: Vec<u64> = row.iter().map(|x| x.to_bits()).collect();
        assert_eq!(
            bits,
            want,
            "case {i}: wanted {:?}, got {row:?}",
            want.map(f64::from_bits)
        );
    }
}

#[test]
fn fnv1a64_matches_the_published_test_vectors() {
    // From the FNV reference (Fowler, Noll, Vo; draft-eastlake-fnv): FNV-1a 64-bit.
    let fnv = softkin_sim::design::fnv1a64;
    assert_eq!(fnv(b""), "fnv1a64:cbf29ce484222325");
    assert_eq!(fnv(b"a"), "fnv1a64:af63dc4c8601ec8c");
    assert_eq!(fnv(b"foobar"), "fnv1a64:85944171f73967e8");
}

/// The `physics_hash` of every design file in `designs/`, by file name.
const DESIGN_HASHES: [(&str, &str); 6] = [
    ("bending-actuator.toml", "fnv1a64:85e38c277e31276d"),
    ("soft-bores.toml", "fnv1a64:9b7f6f6038e9b652"),
    ("soft-plain.toml", "fnv1a64:8950910e8d048fa8"),
    ("soft-reinforced.toml", "fnv1a64:7af459aa8e3d8ec8"),
    ("soft-slender.toml", "fnv1a64:5ab39020f394e886"),
    ("thick-walls.toml", "fnv1a64:41adbc7888e7c0cb"),
];

#[test]
fn the_built_in_designs_have_the_pinned_hashes() {
    assert_eq!(default_design().physics_hash(), DESIGN_HASHES[0].1);
    assert_eq!(thick_walls_design().physics_hash(), DESIGN_HASHES[5].1);
    // The built-in CalculiX reference belongs to the default design.
    let fea = softkin_sim::DEFAULT_FEA_DATASET_JSON;
    assert!(
        fea.contains(&format!("\"design_hash\":\"{}\"", DESIGN_HASHES[0].1)),
        "data/fea/bending-actuator.json should record the default design's hash"
    );
}

#[test]
fn every_design_file_has_its_pinned_hash() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    files.sort();
    let pinned: Vec<&str> = DESIGN_HASHES.iter().map(|(n, _)| *n).collect();
    assert_eq!(
        files, pinned,
        "a design file was added or removed: pin its hash here"
    );
    for (name, want) in DESIGN_HASHES {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let design = Design::from_toml_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(design.physics_hash(), want, "{name}");
    }
}
