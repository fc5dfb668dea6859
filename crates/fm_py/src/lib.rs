//! Python bindings of fm_core. Glue only: convert inputs, call fm_core,
//! convert outputs. Configs cross the boundary as plain dicts (deserialised by
//! serde through pythonize, `strict`); errors are mapped to Python in
//! exactly one place, `errors::PyFmError`. One file a concern: `errors`,
//! `convert`, `laws` (a law written in Python), `runs` (one scenario),
//! `schema` (the core's tables and checks), `batches` (metrics and
//! batches), `twolink` (the two-link arm); this file registers them.

mod batches;
mod convert;
mod errors;
mod laws;
mod runs;
mod schema;
mod strict;
mod twolink;

use fm_core::{MetricSettings, StepMetrics};
use pyo3::prelude::*;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(runs::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::simulate_two_link, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_signals, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_reserved, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::validate_two_link, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_preset, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_linear, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::simulate_two_link_batch, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(twolink::two_link_frequencies, m)?)?;
    m.add_function(wrap_pyfunction!(runs::natural_frequencies, m)?)?;
    m.add_function(wrap_pyfunction!(runs::explicit_dt_max, m)?)?;
    m.add_function(wrap_pyfunction!(runs::actuate, m)?)?;
    m.add_function(wrap_pyfunction!(schema::schema, m)?)?;
    m.add_function(wrap_pyfunction!(schema::check, m)?)?;
    m.add_function(wrap_pyfunction!(schema::validate, m)?)?;
    m.add_function(wrap_pyfunction!(schema::recorded_instants, m)?)?;
    m.add_function(wrap_pyfunction!(schema::restated, m)?)?;
    m.add_function(wrap_pyfunction!(runs::grid, m)?)?;
    m.add_function(wrap_pyfunction!(schema::measured, m)?)?;
    m.add_function(wrap_pyfunction!(runs::lti, m)?)?;
    m.add_function(wrap_pyfunction!(batches::step_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(batches::settling_time, m)?)?;
    m.add_function(wrap_pyfunction!(batches::simulate_batch, m)?)?;
    m.add(
        "METRIC_DEFAULTS",
        convert::ser(m.py(), &MetricSettings::DEFAULT)?,
    )?;
    m.add_function(wrap_pyfunction!(schema::signals, m)?)?;
    m.add_function(wrap_pyfunction!(schema::preset, m)?)?;
    m.add("PRESET_FAMILIES", fm_core::presets::FAMILIES.to_vec())?;
    m.add("PRESET_METHODS", fm_core::presets::METHODS.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("TABLE1_KEYS", StepMetrics::KEYS.to_vec())?;
    m.add("MIN_NODES", fm_core::beam::MIN_NODES)?;
    m.add("COMMAND_UNIT", fm_core::signals::COMMAND_UNIT)?;
    // Largest grid (intervals) of every entry point, eigen-solves included.
    m.add("MAX_NODES", fm_core::beam::MAX_NODES)?;
    m.add(
        "MAX_EXPRESSION_DEPTH",
        fm_core::control::MAX_EXPRESSION_DEPTH,
    )?;
    Ok(())
}
