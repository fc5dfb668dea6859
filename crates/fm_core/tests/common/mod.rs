//! Shared by the proptest targets.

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
