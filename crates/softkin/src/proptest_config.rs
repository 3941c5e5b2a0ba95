//! The property tests' configuration, one for the crate's unit tests and its integration tests
//! (which include this file by path).
//!
//! An ordinary `cargo test` runs every property test from a fixed seed with the case count the
//! test names, so the suite gives the same verdict on every machine and every run. The committed
//! regression files (`<test file>.proptest-regressions` beside the test's source file) replay
//! their cases first; an ordinary run reads them and never writes into the source tree.
//!
//! `SOFTKIN_PROPTEST_CASES=N` runs the same tests with fresh random seeds and N cases each
//! (README, "Property tests with fresh seeds"); a failure found then is written to the
//! regression file, to be committed with its fix.

use proptest::test_runner::{
    Config, FailurePersistence, FileFailurePersistence, PersistedSeed, RngSeed,
};
use std::any::Any;

/// The seed of an ordinary run.
const SEED: u64 = 0x5eed_50f7_c1e5;

/// The environment variable that asks for fresh seeds and its number of cases.
const FRESH_CASES: &str = "SOFTKIN_PROPTEST_CASES";

/// The configuration of a property test of `cases` cases: a fixed seed and read-only
/// regression files, or fresh seeds with writable ones under `SOFTKIN_PROPTEST_CASES`.
pub fn config(cases: u32) -> Config {
    let fresh = std::env::var(FRESH_CASES)
        .ok()
        .and_then(|v| v.trim().parse::<u32>().ok())
        .filter(|&n| n > 0);
    let files = FileFailurePersistence::WithSource("proptest-regressions");
    match fresh {
        Some(n) => Config {
            cases: n,
            // A test that assumes (prop_assume!) rejects a share of its inputs in any run.
            max_global_rejects: n.max(1024),
            rng_seed: RngSeed::Random,
            failure_persistence: Some(Box::new(files)),
            ..Config::default()
        },
        None => Config {
            cases,
            rng_seed: RngSeed::Fixed(SEED),
            failure_persistence: Some(Box::new(ReadOnly(files))),
            ..Config::default()
        },
    }
}

/// Regression files that are replayed but never written.
#[derive(Debug, Clone, PartialEq)]
struct ReadOnly(FileFailurePersistence);

impl FailurePersistence for ReadOnly {
    fn load_persisted_failures2(&self, source_file: Option<&'static str>) -> Vec<PersistedSeed> {
        self.0.load_persisted_failures2(source_file)
    }

    fn save_persisted_failure2(
        &mut self,
        _source_file: Option<&'static str>,
        _seed: PersistedSeed,
        _shrunken_value: &dyn std::fmt::Debug,
    ) {
    }

    fn box_clone(&self) -> Box<dyn FailurePersistence> {
        Box::new(self.clone())
    }

    fn eq(&self, other: &dyn FailurePersistence) -> bool {
        other
            .as_any()
            .downcast_ref::<ReadOnly>()
            .is_some_and(|o| o == self)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}
