//! Shared by the integration tests: the proptest configuration here, the
//! physics tests' configs ([`sim`], the only place they build a `SimConfig`),
//! the exact continuum frequencies ([`exact`]) and signal analysis ([`fit`]).

// Each test target uses a different subset of these helpers.
#![allow(dead_code)]

pub mod exact;
pub mod fit;
pub mod sim;

use proptest::prelude::ProptestConfig;

/// `cases` cases (or `PROPTEST_CASES` from the environment, for a deeper
/// search); a failure is reported with its shrunk input and not persisted
/// (regressions are kept as named unit tests beside the code instead).
pub fn config(cases: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(cases);
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(cases)
    }
}
