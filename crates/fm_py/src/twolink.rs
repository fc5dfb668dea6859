//! The two-link arm (`fm_core::twolink`): one run, its signal table and
//! its natural frequencies about a configuration.

use std::sync::{Arc, Mutex};

use fm_core::twolink::{JointLaws, TwoLinkConfig, TwoLinkOutput};
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::batches::{batch_settings, status_dict, watched};
use crate::convert::{matrix, ser, vec1};
use crate::errors::{detached, from_py, from_py_fm, stop_reason, to_pyerr, SignalWatch};
use crate::laws::{PyLaw, PyLawParts};

/// A run's record as arrays: `t`, `signals` (a list of (signal, array),
/// the signal a dict of name, unit and doc), `profiles` (two arrays
/// (n_t, N+1), or (n_t, 0) without profiles), `nodes`, and the counts.
fn output_to_dict(py: Python<'_>, o: TwoLinkOutput) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let rows = o.t.len();
    d.set_item("n_steps", o.n_steps)?;
    d.set_item("dt", o.dt)?;
    d.set_item("ts", o.ts)?;
    let signals = PyList::empty(py);
    for (info, values) in o.signals.iter().zip(o.values) {
        signals.append((ser(py, info)?, vec1(py, values)))?;
    }
    d.set_item("signals", signals)?;
    let profiles = PyList::empty(py);
    for (p, z) in o.profiles.into_iter().zip(&o.nodes) {
        let cols = if p.is_empty() { 0 } else { z.len() };
        let a = Array2::from_shape_vec((rows, cols), p)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        profiles.append(a.into_pyarray(py))?;
    }
    d.set_item("profiles", profiles)?;
    let nodes = PyList::empty(py);
    for z in o.nodes {
        nodes.append(vec1(py, z))?;
    }
    d.set_item("nodes", nodes)?;
    d.set_item("t", vec1(py, o.t))?;
    Ok(d)
}

/// Runs the arm of the dict form of `fm_core::twolink::TwoLinkConfig`;
/// `laws`, if given, holds per joint a law written in Python (see
/// [`PyLaw`]) or None, run in place of the joint's controller (which must
/// be none). A run stopped early raises with what it recorded as
/// `partial`.
#[pyfunction]
#[pyo3(signature = (config, laws=None))]
pub(crate) fn simulate_two_link<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    laws: Option<[Option<PyLawParts>; 2]>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg: TwoLinkConfig = from_py(py, config, "")?;
    let cb_error = Arc::new(Mutex::new(None));
    let built: JointLaws = laws
        .unwrap_or_default()
        .map(|law| law.map(|law| PyLaw::controller(law, cfg.ts, &cb_error)));
    let watch = SignalWatch::new();
    let (out, err) = py.detach(|| fm_core::twolink::run_with(&cfg, built, &|| watch.poll()));
    let Some(err) = stop_reason(py, &watch, &cb_error, err) else {
        return output_to_dict(py, out);
    };
    err.value(py).setattr("partial", output_to_dict(py, out)?)?;
    Err(err)
}

/// The two-link preset (`fm_core::presets::two_link`) for the method named
/// `method` ("proposed", "pid", "adaptive" or "none"), as a dict.
#[pyfunction]
pub(crate) fn two_link_preset<'py>(py: Python<'py>, method: &str) -> PyResult<Bound<'py, PyAny>> {
    let cfg = fm_core::presets::Method::parse(method)
        .and_then(fm_core::presets::two_link)
        .map_err(|e| to_pyerr(py, e.into()))?;
    ser(py, &cfg)
}

/// Checks an arm's dict as a run would before it starts
/// (`TwoLinkConfig::validate`), without running it.
#[pyfunction]
pub(crate) fn validate_two_link(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<()> {
    let cfg: TwoLinkConfig = from_py(py, config, "")?;
    cfg.validate().map_err(|e| to_pyerr(py, e.into()))
}

/// The arm's linear model about the elbow angle `theta_2`
/// (`TwoLinkConfig::linearised`): a dict of `mass`, `damping`,
/// `stiffness`, `forces` (arrays), `coordinates` (names of Q) and
/// `positions` (a list of (name, row)).
#[pyfunction]
pub(crate) fn two_link_linear<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    theta_2: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg: TwoLinkConfig = from_py(py, config, "")?;
    let lin = detached(py, || Ok(cfg.linearised(theta_2)?))?;
    let d = PyDict::new(py);
    d.set_item("mass", matrix(py, &lin.mass))?;
    d.set_item("damping", matrix(py, &lin.damping))?;
    d.set_item("stiffness", matrix(py, &lin.stiffness))?;
    d.set_item("forces", matrix(py, &lin.forces))?;
    d.set_item("coordinates", lin.coordinates)?;
    let rows = PyList::empty(py);
    for (name, row) in lin.positions {
        rows.append((name, vec1(py, row)))?;
    }
    d.set_item("positions", rows)?;
    Ok(d)
}

/// Runs many arm configurations in parallel (`fm_core::twolink::batch`),
/// each reduced to each joint's Table I metrics (`{metric}_{joint}`) and,
/// with `keep_trajectory`, the signals of `TRAJECTORY` as arrays; a
/// malformed or rejected config is a sample with status "invalid". Ctrl-C
/// stops the batch and raises with `.partial` = the rows.
#[pyfunction]
#[pyo3(signature = (
    configs,
    settle_band = fm_core::MetricSettings::DEFAULT.settle_band,
    steady_window_s = fm_core::MetricSettings::DEFAULT.steady_window_s,
    keep_trajectory = false,
    threads = None,
))]
pub(crate) fn simulate_two_link_batch<'py>(
    py: Python<'py>,
    configs: Vec<Bound<'py, PyAny>>,
    settle_band: f64,
    steady_window_s: f64,
    keep_trajectory: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyList>> {
    let settings = batch_settings(py, settle_band, steady_window_s, threads)?;
    let cfgs: Vec<Result<TwoLinkConfig, fm_core::FmError>> =
        configs.iter().map(|c| from_py_fm(c, "")).collect();
    let (rows, interrupted) = watched(py, |cancel| {
        fm_core::twolink::batch::run_batch(&cfgs, &settings, keep_trajectory, threads, cancel)
    })?;
    let names = fm_core::twolink::batch::metric_names();
    let list = PyList::empty(py);
    for r in rows {
        let d = status_dict(py, r.index, r.status)?;
        let values = r.metrics.map(|m| [m[0].values(), m[1].values()].concat());
        for (k, name) in names.iter().enumerate() {
            d.set_item(name, values.as_ref().map_or(f64::NAN, |v| v[k]))?;
        }
        if keep_trajectory {
            let mut columns = r.trajectory.into_iter();
            for name in fm_core::twolink::batch::TRAJECTORY {
                d.set_item(name, vec1(py, columns.next().unwrap_or_default()))?;
            }
        }
        list.append(d)?;
    }
    if let Some(err) = interrupted {
        err.value(py).setattr("partial", &list)?;
        return Err(err);
    }
    Ok(list)
}

/// The signals an arm's batch keeps of each sample with `keep_trajectory`
/// (`fm_core::twolink::batch::TRAJECTORY`).
#[pyfunction]
pub(crate) fn two_link_trajectory() -> Vec<&'static str> {
    fm_core::twolink::batch::TRAJECTORY.to_vec()
}

/// The metric columns of an arm's batch row, in order.
#[pyfunction]
pub(crate) fn two_link_metrics() -> Vec<String> {
    fm_core::twolink::batch::metric_names()
}

/// The arm's signal table (`fm_core::twolink::SIGNALS`), without the
/// controllers' outputs.
#[pyfunction]
pub(crate) fn two_link_signals(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    ser(py, &*fm_core::twolink::SIGNALS)
}

/// Names a recorded output of the arm cannot take besides its table's
/// (`fm_core::twolink::run::RESERVED`: the result's own fields).
#[pyfunction]
pub(crate) fn two_link_reserved() -> Vec<&'static str> {
    fm_core::twolink::run::RESERVED.to_vec()
}

/// Natural frequencies \[rad/s\] of the arm of `config`, straight and at
/// rest with the elbow at `theta_2`: joints held (`locked`) or free.
#[pyfunction]
#[pyo3(signature = (config, theta_2, locked=true))]
pub(crate) fn two_link_frequencies<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    theta_2: f64,
    locked: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg: TwoLinkConfig = from_py(py, config, "")?;
    let w = detached(py, || {
        cfg.validate()?;
        let arm = cfg.arm()?;
        Ok(arm.frequencies(theta_2, locked)?)
    })?;
    Ok(vec1(py, w))
}
