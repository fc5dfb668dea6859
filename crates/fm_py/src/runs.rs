//! One run and what answers from one scenario: the simulation, the mode
//! frequencies, the explicit step's limit, the chain alone, the LTI export,
//! the grid.

use fm_core::{Plant, Shape, SimConfig, SimOutput, Simulation};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::sync::Mutex;

use crate::convert::{checked_input, discretization_arg, matrix, ser, to_vec, vec1};
use crate::errors::{detached, from_py, stop_reason, to_pyerr, SignalWatch};
use crate::laws::PyLaw;

/// The recorded signals as arrays, walking the core's signal table: a scalar
/// signal is 1-D (n_t,), a profile (n_t, N+1) or (n_t, 0) when not stored;
/// the declared outputs under "outputs", as a list of (output, array) with
/// the output a dict of name, unit and doc.
pub(crate) fn output_to_dict<'py>(
    py: Python<'py>,
    mut o: SimOutput,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rows = o.t.len();
    let nodes = o.n_nodes + 1;
    d.set_item("n_steps", o.n_steps)?;
    d.set_item("n_updates", o.n_updates)?;
    d.set_item("n_switches", o.n_switches)?;
    d.set_item("dt", o.dt)?;
    d.set_item("ts", o.ts)?;
    d.set_item("command_unit", o.command_unit)?;
    let rows_of = |v: Vec<f64>, cols: usize| -> PyResult<Bound<'py, PyAny>> {
        Ok(Array2::from_shape_vec((rows, cols), v)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?
            .into_pyarray(py)
            .into_any())
    };
    let declared = PyList::empty(py);
    for (info, values) in o.outputs.iter().zip(std::mem::take(&mut o.output_values)) {
        declared.append((ser(py, info)?, vec1(py, values)))?;
    }
    d.set_item("outputs", declared)?;
    for (s, v) in o.into_columns() {
        let array = match s.shape {
            Shape::Scalar | Shape::EnergyBalance => vec1(py, v),
            Shape::Profile => {
                let cols = if v.is_empty() { 0 } else { nodes };
                rows_of(v, cols)?
            }
        };
        d.set_item(s.name, array)?;
    }
    Ok(d)
}

/// Runs one simulation. `config` is the dict form of `fm_core::SimConfig`;
/// `command`, if given, replaces the configured controller by a Python law
/// (see [`PyLaw`]) with the `rates` of its `states` (name, initial value),
/// reading the deflection profile when `profile` is true.
#[pyfunction]
#[pyo3(signature = (config, command=None, rates=None, states=Vec::new(), profile=false))]
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    command: Option<Py<PyAny>>,
    rates: Option<Py<PyAny>>,
    states: Vec<(String, f64)>,
    profile: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg: SimConfig = from_py(py, config, "")?;
    let cb_error = std::sync::Arc::new(Mutex::new(None));
    let mut sim = match command {
        Some(command) => {
            let law = (command, rates, states, profile);
            let ts = cfg.ts.unwrap_or(cfg.dt);
            Simulation::with_controller(&cfg, PyLaw::controller(law, ts, &cb_error))
        }
        None => Simulation::new(&cfg),
    }
    .map_err(|e| to_pyerr(py, e.into()))?;
    let watch = SignalWatch::new();
    let (out, err) = py.detach(|| sim.run_keep(&|| watch.poll()));
    let Some(err) = stop_reason(py, &watch, &cb_error, err) else {
        return output_to_dict(py, out);
    };
    // What was recorded before the stop travels with the exception.
    err.value(py).setattr("partial", output_to_dict(py, out)?)?;
    Err(err)
}

/// First `count` flexible-mode angular frequencies (rad/s) of the grid
/// (dense solve on small grids, shift-invert Lanczos on the banded operators
/// otherwise; see `fm_core::modes::natural_frequencies`).
#[pyfunction]
#[pyo3(signature = (plant, n_nodes, count=5, clamped_hub=false, discretization=None))]
pub(crate) fn natural_frequencies<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    n_nodes: usize,
    count: usize,
    clamped_hub: bool,
    discretization: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let plant: Plant = from_py(py, plant, "plant")?;
    let kind = discretization_arg(py, discretization)?;
    let w = detached(py, || {
        Ok(fm_core::modes::natural_frequencies(
            &plant,
            n_nodes,
            kind,
            count,
            clamped_hub,
        )?)
    })?;
    Ok(vec1(py, w))
}

/// Stability limit 2/omega_max of the explicit scheme on a grid, from the
/// certified upper bound of omega_max (`fm_core::modes::omega_max`): never
/// above the true limit, below it by at most 5e-11 relative.
#[pyfunction]
#[pyo3(signature = (plant, n_nodes, discretization=None))]
pub(crate) fn explicit_dt_max(
    py: Python<'_>,
    plant: &Bound<'_, PyAny>,
    n_nodes: usize,
    discretization: Option<&Bound<'_, PyAny>>,
) -> PyResult<f64> {
    let plant: Plant = from_py(py, plant, "plant")?;
    let kind = discretization_arg(py, discretization)?;
    detached(py, || {
        let beam = fm_core::beam::Beam::new(&plant, n_nodes, kind)?;
        Ok(fm_core::integrate::explicit::CentralDifference::dt_max(
            &beam,
        )?)
    })
}

/// Runs the actuator chain of a (partial) scenario dict over a sequence of
/// commands, state carried along from the chain's initial state; returns the
/// quantizer outputs v and the hub torques tau. Errors name the stage's
/// fields (`quantizer.u_min`, `dead_zone.l2`, ...); a non-finite input is
/// named `name`.
#[pyfunction]
#[pyo3(signature = (config, u, name="u"))]
pub(crate) fn actuate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    u: PyReadonlyArray1<'py, f64>,
    name: &str,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let cfg: SimConfig = from_py(py, config, "")?;
    let mut chain =
        fm_core::actuator::ActuatorChain::new(&cfg.actuator().map_err(|e| to_pyerr(py, e.into()))?)
            .map_err(|e| to_pyerr(py, e.into()))?;
    let u = checked_input(py, &u, name)?;
    let (v, tau): (Vec<f64>, Vec<f64>) = u
        .iter()
        .map(|&x| {
            let o = chain.apply(x);
            (o.v, o.tau)
        })
        .unzip();
    Ok((vec1(py, v), vec1(py, tau)))
}

/// The plant of a scenario dict (its plant, grid, discretisation and drive
/// stage) as an LTI system (`fm_core::lti::of_config`): a dict of the matrices `a`, `b`, `c`,
/// `d`, `mass`, `damping`, `stiffness`, `forces` and the names `states`,
/// `inputs`, `outputs`. `outputs` None: `fm_core::lti::default_outputs`;
/// `profile` None: a uniform disturbance of 1 N/m per unit input.
#[pyfunction]
#[pyo3(signature = (config, outputs=None, profile=None))]
pub(crate) fn lti<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    outputs: Option<Vec<String>>,
    profile: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg: SimConfig = from_py(py, config, "")?;
    let profile = profile.map(|p| to_vec(&p));
    let outputs = outputs.unwrap_or_else(fm_core::lti::default_outputs);
    let sys = detached(py, || {
        Ok(fm_core::lti::of_config(&cfg, profile.as_deref(), &outputs)?)
    })?;
    let d = PyDict::new(py);
    for (name, m) in [
        ("a", &sys.a),
        ("b", &sys.b),
        ("c", &sys.c),
        ("d", &sys.d),
        ("mass", &sys.mass),
        ("damping", &sys.damping),
        ("stiffness", &sys.stiffness),
        ("forces", &sys.forces),
    ] {
        d.set_item(name, matrix(py, m))?;
    }
    d.set_item("states", sys.states)?;
    d.set_item("inputs", sys.inputs)?;
    d.set_item("outputs", sys.outputs)?;
    Ok(d)
}

/// Node coordinates z_i = i L / N of the grid (`fm_core::beam::grid`), after
/// the grid's size is checked.
#[pyfunction]
pub(crate) fn grid(py: Python<'_>, n_nodes: usize, length: f64) -> PyResult<Bound<'_, PyAny>> {
    fm_core::beam::check_nodes(n_nodes).map_err(|e| to_pyerr(py, e.into()))?;
    Ok(vec1(py, fm_core::beam::grid(n_nodes, length)))
}
