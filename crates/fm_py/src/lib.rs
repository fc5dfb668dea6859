//! Python bindings of fm_core. Glue only: convert inputs, call fm_core,
//! convert outputs. Configs cross the boundary as plain dicts (deserialised by
//! serde through pythonize); errors are mapped to Python in exactly one place,
//! [`PyFmError`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use fm_core::batch::{self, Engine};
use fm_core::beam::Discretization;
use fm_core::control::{Law, LawController, Measurement, Profile, MEASURED, N_MEASURED};
use fm_core::sweep::{SampleResult, SampleStatus};
use fm_core::{
    FmError, MetricSettings, Plant, Shape, SimConfig, SimOutput, Simulation, StepMetrics,
};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyList, PyTuple};

/// An [`FmError`] (or a Python error raised inside a callback) on its way to Python.
enum PyFmError {
    Fm(FmError),
    Py(PyErr),
}

impl From<FmError> for PyFmError {
    fn from(e: FmError) -> Self {
        PyFmError::Fm(e)
    }
}

impl From<PyErr> for PyFmError {
    fn from(e: PyErr) -> Self {
        PyFmError::Py(e)
    }
}

/// Deserialises a config dict; a malformed field is reported with its dotted path.
fn from_py<T: serde::de::DeserializeOwned>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<T> {
    from_py_fm(obj, what).map_err(|e| to_pyerr(py, e.into()))
}

/// Like [`from_py`], but hands back the [`FmError`] instead of raising it.
/// `what` is where the value sits in a scenario (`""` for a whole one).
fn from_py_fm<T: serde::de::DeserializeOwned>(
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> Result<T, FmError> {
    strict::deserialize(obj, what)
}

mod strict;

/// The one place where fm_core errors become Python exceptions. The classes
/// live in `flexquant.errors` so that they can inherit from both the root
/// `FlexquantError` and the matching builtin (`ValueError`, ...).
fn to_pyerr(py: Python<'_>, e: PyFmError) -> PyErr {
    let e = match e {
        PyFmError::Py(e) => return e,
        PyFmError::Fm(e) => e,
    };
    let build = || -> PyResult<PyErr> {
        let errors = py.import("flexquant.errors")?;
        let info = PyDict::new(py);
        let class = match &e {
            FmError::InvalidParameter {
                name,
                value,
                reason,
            } => {
                info.set_item("name", name)?;
                info.set_item("value", value)?;
                info.set_item("reason", reason)?;
                "InvalidParameterError"
            }
            FmError::UnstableStep { dt, dt_max } => {
                info.set_item("name", "dt")?;
                info.set_item("dt", dt)?;
                info.set_item("dt_max", dt_max)?;
                "UnstableStepError"
            }
            FmError::Diverged { t, step, .. } => {
                info.set_item("t", t)?;
                info.set_item("step", step)?;
                "DivergedError"
            }
            FmError::OutputTooLarge {
                bytes_needed,
                bytes_limit,
            } => {
                info.set_item("bytes_needed", bytes_needed)?;
                info.set_item("bytes_limit", bytes_limit)?;
                "OutputTooLargeError"
            }
            FmError::OutOfMemory {
                what,
                bytes_needed,
                bytes_limit,
                ..
            } => {
                info.set_item("what", what)?;
                info.set_item("bytes_needed", bytes_needed)?;
                info.set_item("bytes_limit", bytes_limit)?;
                "OutOfMemoryError"
            }
            FmError::ControllerFailed { t, .. } => {
                info.set_item("t", t)?;
                "ControllerError"
            }
            FmError::Cancelled { t } => {
                info.set_item("t", t)?;
                "CancelledError"
            }
        };
        let cls = errors.getattr(class)?;
        let exc = cls.call((e.to_string(),), Some(&info))?;
        Ok(PyErr::from_value(exc))
    };
    build().unwrap_or_else(|err| err)
}

/// Runs `f` with the GIL released and converts its error.
fn detached<T: Send>(
    py: Python<'_>,
    f: impl Send + FnOnce() -> Result<T, PyFmError>,
) -> PyResult<T> {
    py.detach(f).map_err(|e| to_pyerr(py, e))
}

/// Cancel hook for long runs: re-attaches briefly and checks for signals
/// (Ctrl-C). The pending Python error is kept so that it is what the caller sees.
struct SignalWatch {
    pending: Mutex<Option<PyErr>>,
}

impl SignalWatch {
    fn new() -> Self {
        SignalWatch {
            pending: Mutex::new(None),
        }
    }

    fn poll(&self) -> bool {
        Python::attach(|py| match py.check_signals() {
            Ok(()) => false,
            Err(e) => {
                if let Ok(mut p) = self.pending.lock() {
                    *p = Some(e);
                }
                true
            }
        })
    }

    fn take(&self) -> Option<PyErr> {
        self.pending.lock().ok().and_then(|mut p| p.take())
    }
}

/// A control law written in Python, run by the core's [`LawController`]
/// (closed implicitly like the built-in laws, its states advanced by the
/// core): `command(values, x) -> float` and, with states,
/// `rates(values, x) -> sequence of floats`, where `values` is the
/// measurement in the order of `fm_core::control::MEASURED` (after `t` and
/// `theta_d`) followed by the control period and the deflection profile (a
/// numpy array when the law asks for it with `profile`, else None), and `x`
/// the states, a tuple.
/// An exception raised in either is kept for the caller.
struct PyLaw {
    command: Py<PyAny>,
    rates: Option<Py<PyAny>>,
    names: Vec<String>,
    initial: Vec<f64>,
    /// The control period the law is told (dt when closed implicitly).
    ts: f64,
    /// Whether the command reads the deflection profile.
    profile: bool,
    error: std::sync::Arc<Mutex<Option<PyErr>>>,
}

impl PyLaw {
    /// (values, x) as Python tuples.
    fn args<'py>(
        &self,
        py: Python<'py>,
        m: &Measurement,
        x: &[f64],
        profile: Option<Profile<'_>>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyTuple>)> {
        let mut v: Vec<Bound<'py, PyAny>> = Vec::with_capacity(N_MEASURED + 2);
        for value in m.values().into_iter().chain([self.ts]) {
            v.push(PyFloat::new(py, value).into_any());
        }
        v.push(match profile {
            Some(p) => p.values().collect::<Vec<f64>>().into_pyarray(py).into_any(),
            None => py.None().into_bound(py),
        });
        Ok((PyTuple::new(py, v)?, PyTuple::new(py, x)?))
    }

    /// The command, with the profile when the law reads it.
    fn call(
        &self,
        m: &Measurement,
        x: &[f64],
        profile: Option<Profile<'_>>,
    ) -> fm_core::FmResult<f64> {
        Python::attach(|py| -> PyResult<f64> {
            let args = self.args(py, m, x, profile)?;
            self.command.bind(py).call1(args)?.extract::<f64>()
        })
        .map_err(|e| self.failed(m.t, e))
    }

    /// Keeps the Python error for the caller; the core sees a failed controller.
    fn failed(&self, t: f64, e: PyErr) -> FmError {
        let message = Python::attach(|py| e.value(py).to_string());
        if let Ok(mut slot) = self.error.lock() {
            *slot = Some(e);
        }
        FmError::ControllerFailed { t, message }
    }
}

impl Law for PyLaw {
    fn state_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn initial(&self) -> Vec<f64> {
        self.initial.clone()
    }

    fn command(&self, m: &Measurement, x: &[f64]) -> fm_core::FmResult<f64> {
        self.call(m, x, None)
    }

    fn reads_profile(&self) -> bool {
        self.profile
    }

    fn command_with(
        &self,
        m: &Measurement,
        x: &[f64],
        profile: Profile<'_>,
    ) -> fm_core::FmResult<f64> {
        self.call(m, x, Some(profile))
    }

    fn rates(&self, m: &Measurement, x: &[f64], out: &mut [f64]) -> fm_core::FmResult<()> {
        let Some(rates) = &self.rates else {
            out.fill(0.0);
            return Ok(());
        };
        let r = Python::attach(|py| -> PyResult<Vec<f64>> {
            let args = self.args(py, m, x, None)?;
            let r: Vec<f64> = rates.bind(py).call1(args)?.extract()?;
            if r.len() != out.len() {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "the law's rates returned {} values for {} states",
                    r.len(),
                    out.len()
                )));
            }
            Ok(r)
        })
        .map_err(|e| self.failed(m.t, e))?;
        out.copy_from_slice(&r);
        Ok(())
    }
}

fn vec1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

/// The recorded signals as arrays, walking the core's signal table: a scalar
/// signal is 1-D (n_t,), a vector signal (n_t, components), a profile
/// (n_t, N+1) or (n_t, 0) when not stored.
fn output_to_dict<'py>(py: Python<'py>, o: SimOutput) -> PyResult<Bound<'py, PyDict>> {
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
    for (s, v) in o.into_columns() {
        let array = match s.shape {
            Shape::Scalar | Shape::EnergyBalance => vec1(py, v),
            Shape::Vector => rows_of(v, s.components.len())?,
            Shape::Profile => {
                let cols = if v.is_empty() { 0 } else { nodes };
                rows_of(v, cols)?
            }
        };
        d.set_item(s.name, array)?;
    }
    Ok(d)
}

/// The core's table of recorded signals: a list of dicts with `name`,
/// `unit`, `doc`, `shape` ("scalar", "vector", "profile", "energy_balance"),
/// `components` (names of a vector's values), `nan_without_controller` and
/// `nan_without_sensors`.
#[pyfunction]
fn signals(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    ser(py, &fm_core::SIGNALS)
}

/// The core's table of measured signals (`fm_core::control::MEASURED`): a
/// list of dicts with `name`, `unit`, `doc` and `held`, in the order a
/// Python law's measurement takes them (after `t` and `theta_d`).
#[pyfunction]
fn measured(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    ser(py, &MEASURED)
}

/// A preset of `fm_core::presets` as the dict form of `SimConfig`: `family`
/// "paper" or "quanser", `method` "proposed", "pid", "adaptive" or "none".
#[pyfunction]
fn preset<'py>(py: Python<'py>, family: &str, method: &str) -> PyResult<Bound<'py, PyAny>> {
    let cfg = fm_core::presets::preset(family, method).map_err(|e| to_pyerr(py, e.into()))?;
    ser(py, &cfg)
}

/// Runs one simulation. `config` is the dict form of `fm_core::SimConfig`;
/// `command`, if given, replaces the configured controller by a Python law
/// (see [`PyLaw`]) with the `rates` of its `states` (name, initial value),
/// reading the deflection profile when `profile` is true.
#[pyfunction]
#[pyo3(signature = (config, command=None, rates=None, states=Vec::new(), profile=false))]
fn simulate<'py>(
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
            let (names, initial) = states.into_iter().unzip();
            let law = PyLaw {
                command,
                rates,
                names,
                initial,
                ts: cfg.ts.unwrap_or(cfg.dt),
                profile,
                error: cb_error.clone(),
            };
            Simulation::with_controller(&cfg, Box::new(LawController::new(law)))
        }
        None => Simulation::new(&cfg),
    }
    .map_err(|e| to_pyerr(py, e.into()))?;
    let watch = SignalWatch::new();
    let (out, err) = py.detach(|| sim.run_keep(&|| watch.poll()));
    let err = match (
        watch.take(),
        cb_error.lock().ok().and_then(|mut s| s.take()),
        err,
    ) {
        (_, _, None) => return output_to_dict(py, out),
        (Some(e), _, _) | (None, Some(e), _) => e,
        (None, None, Some(e)) => to_pyerr(py, e.into()),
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
fn natural_frequencies<'py>(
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
fn explicit_dt_max(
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

/// The `discretization` argument ("finite_difference" or "hermite"; None is the default).
fn discretization_arg(py: Python<'_>, d: Option<&Bound<'_, PyAny>>) -> PyResult<Discretization> {
    match d {
        None => Ok(Discretization::default()),
        Some(d) => from_py(py, d, "discretization"),
    }
}

/// An owned copy of a 1-D array (contiguous or not).
fn to_vec(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

fn checked_input(py: Python<'_>, u: &PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<Vec<f64>> {
    let v = to_vec(u);
    fm_core::error::check::all_finite(name, &v).map_err(|e| to_pyerr(py, e.into()))?;
    Ok(v)
}

/// Runs the actuator chain of a (partial) scenario dict over a sequence of
/// commands, state carried along from the chain's initial state; returns the
/// quantizer outputs v and the hub torques tau. Errors name the stage's
/// fields (`quantizer.u_min`, `dead_zone.l2`, ...); a non-finite input is
/// named `name`.
#[pyfunction]
#[pyo3(signature = (config, u, name="u"))]
fn actuate<'py>(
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

/// The configuration schema (`fm_core::sim::catalog`): for every slot of a
/// scenario and every kind it takes, the doc, the fields (name, doc, rule)
/// and the defaults as a dict.
#[pyfunction]
fn schema(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let out = PyList::empty(py);
    for e in fm_core::sim::catalog() {
        let d = PyDict::new(py);
        d.set_item("slot", e.slot)?;
        d.set_item("kind", e.kind)?;
        d.set_item("doc", e.doc)?;
        let fields = PyList::empty(py);
        for f in e.fields {
            let fd = PyDict::new(py);
            fd.set_item("name", f.name)?;
            fd.set_item("doc", f.doc)?;
            fd.set_item("rule", ser(py, &f.rule)?)?;
            fd.set_item("allowed", f.rule.describe())?;
            fields.append(fd)?;
        }
        d.set_item("fields", fields)?;
        let all = ser(py, &e.default)?;
        let default = if e.slot.is_empty() {
            all
        } else {
            all.get_item(e.slot)?
        };
        d.set_item("default", default)?;
        out.append(d)?;
    }
    Ok(out)
}

/// Reads a (possibly partial) scenario dict, missing keys at their
/// defaults, and returns it complete and normalised: every value of the
/// type its field takes (or an error naming the user's dotted path). With
/// `ranges`, also checks every field's allowed values.
#[pyfunction]
#[pyo3(signature = (config, ranges=false))]
fn check<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    ranges: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg: SimConfig = from_py(py, config, "")?;
    if ranges {
        fm_core::schema::Params::validate(&cfg, "").map_err(|e| to_pyerr(py, e.into()))?;
    }
    ser(py, &cfg)
}

/// Checks a whole scenario dict as a run would before it starts
/// (`SimConfig::validate`: every field's rule, the initial state on the grid,
/// the step count, `ts`, an open-loop series' coverage, the output budget),
/// without running it.
#[pyfunction]
fn validate(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<()> {
    let cfg: SimConfig = from_py(py, config, "")?;
    cfg.validate().map_err(|e| to_pyerr(py, e.into()))
}

/// The number of instants a run of a scenario dict records
/// (`SimConfig::layout`), after the checks of [`validate`].
#[pyfunction]
fn recorded_instants(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<usize> {
    let cfg: SimConfig = from_py(py, config, "")?;
    cfg.layout()
        .map(|l| l.records)
        .map_err(|e| to_pyerr(py, e.into()))
}

fn matrix<'py>(py: Python<'py>, m: &fm_core::lti::Matrix) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)])
        .into_pyarray(py)
        .into_any()
}

/// The plant of a scenario dict (its plant, grid, discretisation and drive
/// stage) as an LTI system (`fm_core::lti::of_config`): a dict of the matrices `a`, `b`, `c`,
/// `d`, `mass`, `damping`, `stiffness`, `forces` and the names `states`,
/// `inputs`, `outputs`. `outputs` None: `fm_core::lti::default_outputs`;
/// `profile` None: a uniform disturbance of 1 N/m per unit input.
#[pyfunction]
#[pyo3(signature = (config, outputs=None, profile=None))]
fn lti<'py>(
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
fn grid(py: Python<'_>, n_nodes: usize, length: f64) -> PyResult<Bound<'_, PyAny>> {
    fm_core::beam::check_nodes(n_nodes).map_err(|e| to_pyerr(py, e.into()))?;
    Ok(vec1(py, fm_core::beam::grid(n_nodes, length)))
}

fn ser<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

fn put_metrics(d: &Bound<'_, PyDict>, m: &StepMetrics) -> PyResult<()> {
    for (k, v) in StepMetrics::KEYS.iter().zip(m.values()) {
        d.set_item(*k, v)?;
    }
    Ok(())
}

/// Table I metrics of recorded signals (`fm_core::metrics::step_metrics`).
#[pyfunction]
#[pyo3(signature = (
    t,
    theta,
    tip,
    theta_d,
    settle_band = MetricSettings::DEFAULT.settle_band,
    steady_window_s = MetricSettings::DEFAULT.steady_window_s,
))]
fn step_metrics<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    theta: PyReadonlyArray1<'py, f64>,
    tip: PyReadonlyArray1<'py, f64>,
    theta_d: f64,
    settle_band: f64,
    steady_window_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let s = MetricSettings {
        settle_band,
        steady_window_s,
    };
    let (t, theta, tip) = (to_vec(&t), to_vec(&theta), to_vec(&tip));
    let m = detached(py, || {
        Ok(fm_core::metrics::step_metrics(
            &t, &theta, &tip, theta_d, &s,
        )?)
    })?;
    let d = PyDict::new(py);
    put_metrics(&d, &m)?;
    d.set_item("settle_band", settle_band)?;
    d.set_item("steady_window_s", steady_window_s)?;
    Ok(d)
}

/// First recorded time after which |y - target| <= band |target| holds to the end
/// (`fm_core::metrics::settling_time`); NaN if never.
#[pyfunction]
fn settling_time(
    py: Python<'_>,
    t: PyReadonlyArray1<'_, f64>,
    y: PyReadonlyArray1<'_, f64>,
    target: f64,
    band: f64,
) -> PyResult<f64> {
    let (t, y) = (to_vec(&t), to_vec(&y));
    if t.len() != y.len() {
        let e = FmError::invalid(
            "y",
            format!("{} values", y.len()),
            format!("must have one value per instant of t ({})", t.len()),
        );
        return Err(to_pyerr(py, e.into()));
    }
    Ok(fm_core::metrics::settling_time(&t, &y, target, band))
}

fn sample_to_dict<'py>(
    py: Python<'py>,
    r: SampleResult,
    keep_trajectory: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("index", r.index)?;
    let cancelled = r.status.is_cancelled();
    let (status, reason, t_div) = match r.status {
        SampleStatus::Ok => ("ok", String::new(), f64::NAN),
        SampleStatus::Diverged { t } => (
            "diverged",
            format!("simulation diverged at t = {t:.6} s"),
            t,
        ),
        SampleStatus::Invalid { reason } => ("invalid", reason, f64::NAN),
        SampleStatus::Failed { reason } if cancelled => ("cancelled", reason, f64::NAN),
        SampleStatus::Failed { reason } => ("failed", reason, f64::NAN),
    };
    d.set_item("status", status)?;
    d.set_item("reason", reason)?;
    d.set_item("t_diverged", t_div)?;
    put_metrics(&d, &r.metrics.unwrap_or(StepMetrics::NAN))?;
    if keep_trajectory {
        let tr = r.trajectory.unwrap_or_default();
        d.set_item("t", vec1(py, tr.t))?;
        d.set_item("theta", vec1(py, tr.theta))?;
        d.set_item("tip", vec1(py, tr.tip))?;
    }
    Ok(d)
}

/// Runs many configurations in parallel and reduces each to its Table I
/// metrics. A malformed or rejected config is a sample with status "invalid",
/// never an exception. Ctrl-C stops the batch promptly and raises
/// KeyboardInterrupt with `.partial` = the per-sample dicts (unfinished ones
/// with status "cancelled"). `engine` is "dense" (every sample as `simulate`
/// runs it, bit for bit) or "modal" (`fm_core::batch`: the exact step in the
/// plant's eigenbasis where it applies, the dense path elsewhere).
#[pyfunction]
#[pyo3(signature = (
    configs,
    settle_band = MetricSettings::DEFAULT.settle_band,
    steady_window_s = MetricSettings::DEFAULT.steady_window_s,
    keep_trajectory = false,
    threads = None,
    engine = "dense",
))]
#[allow(clippy::too_many_arguments)]
fn simulate_batch<'py>(
    py: Python<'py>,
    configs: Vec<Bound<'py, PyAny>>,
    settle_band: f64,
    steady_window_s: f64,
    keep_trajectory: bool,
    threads: Option<usize>,
    engine: &str,
) -> PyResult<Bound<'py, PyList>> {
    let engine = Engine::from_name(engine).map_err(|e| to_pyerr(py, e.into()))?;
    let settings = MetricSettings {
        settle_band,
        steady_window_s,
    };
    settings.validate().map_err(|e| to_pyerr(py, e.into()))?;
    if threads == Some(0) {
        return Err(to_pyerr(
            py,
            FmError::invalid("threads", 0, "must be >= 1 (or None for all cores)").into(),
        ));
    }
    let cfgs: Vec<Result<SimConfig, FmError>> = configs.iter().map(|c| from_py_fm(c, "")).collect();
    let watch = SignalWatch::new();
    let cancel = AtomicBool::new(false);
    let results = py.detach(|| {
        let done = AtomicBool::new(false);
        let waiter = std::thread::current();
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r =
                    batch::run_batch(&cfgs, &settings, keep_trajectory, threads, engine, &|| {
                        cancel.load(Ordering::Relaxed)
                    });
                done.store(true, Ordering::Release);
                waiter.unpark();
                r
            });
            // Signals are only delivered on the calling (main) thread: poll here.
            while !done.load(Ordering::Acquire) {
                std::thread::park_timeout(Duration::from_millis(20));
                if !cancel.load(Ordering::Relaxed) && watch.poll() {
                    cancel.store(true, Ordering::Relaxed);
                }
            }
            worker.join()
        })
    });
    let results = results
        .map_err(|_| PyRuntimeError::new_err("simulate_batch: the batch worker panicked"))?;
    let list = PyList::empty(py);
    for r in results {
        list.append(sample_to_dict(py, r, keep_trajectory)?)?;
    }
    if let Some(err) = watch.take() {
        err.value(py).setattr("partial", &list)?;
        return Err(err);
    }
    Ok(list)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(natural_frequencies, m)?)?;
    m.add_function(wrap_pyfunction!(explicit_dt_max, m)?)?;
    m.add_function(wrap_pyfunction!(actuate, m)?)?;
    m.add_function(wrap_pyfunction!(schema, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(recorded_instants, m)?)?;
    m.add_function(wrap_pyfunction!(grid, m)?)?;
    m.add_function(wrap_pyfunction!(measured, m)?)?;
    m.add_function(wrap_pyfunction!(lti, m)?)?;
    m.add_function(wrap_pyfunction!(step_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(settling_time, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    m.add("METRIC_DEFAULTS", ser(m.py(), &MetricSettings::DEFAULT)?)?;
    m.add_function(wrap_pyfunction!(signals, m)?)?;
    m.add_function(wrap_pyfunction!(preset, m)?)?;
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
