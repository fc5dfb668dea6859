//! Python bindings of fm_core. Glue only: convert inputs, call fm_core,
//! convert outputs. Configs cross the boundary as plain dicts (deserialised by
//! serde through pythonize); errors are mapped to Python in exactly one place,
//! [`PyFmError`].

use std::sync::Mutex;

use fm_core::actuator::{DeadZone, DeadZoneConfig, QuantizerConfig};
use fm_core::control::{ControlSignals, Controller, Measurement};
use fm_core::{FmError, Plant, SimConfig, SimOutput, Simulation};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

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
    let mut de = pythonize::Depythonizer::from_object(obj);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let name = if path == "." {
            what.to_string()
        } else {
            format!("{what}.{path}")
        };
        let name = name.trim_start_matches("config.").to_string();
        to_pyerr(
            py,
            FmError::invalid(name, "(given)", e.into_inner().to_string()).into(),
        )
    })
}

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

/// A controller written in Python: `callback(t, theta, theta_dot, tip, theta_d, ts) -> float`,
/// called once per control update with the GIL re-acquired.
struct PyController {
    callback: Py<PyAny>,
    reset: Option<Py<PyAny>>,
    error: std::sync::Arc<Mutex<Option<PyErr>>>,
}

impl Controller for PyController {
    fn update(&mut self, m: &Measurement, ts: f64) -> fm_core::FmResult<ControlSignals> {
        let res = Python::attach(|py| -> PyResult<f64> {
            let args = PyTuple::new(py, [m.t, m.theta, m.theta_dot, m.tip, m.theta_d, ts])?;
            self.callback.bind(py).call1(args)?.extract::<f64>()
        });
        match res {
            Ok(u_d) => Ok(ControlSignals {
                u_d,
                u_a: f64::NAN,
                estimates: [f64::NAN; 4],
            }),
            Err(e) => {
                let message = Python::attach(|py| e.value(py).to_string());
                if let Ok(mut slot) = self.error.lock() {
                    *slot = Some(e);
                }
                Err(FmError::ControllerFailed { t: m.t, message })
            }
        }
    }

    fn reset(&mut self) {
        if let Some(r) = &self.reset {
            let res = Python::attach(|py| r.bind(py).call0().map(|_| ()));
            if let (Err(e), Ok(mut slot)) = (res, self.error.lock()) {
                *slot = Some(e);
            }
        }
    }
}

fn vec1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

fn output_to_dict<'py>(py: Python<'py>, o: SimOutput) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rows = o.t.len();
    let cols = o.n_nodes + 1;
    d.set_item("n_steps", o.n_steps)?;
    d.set_item("n_updates", o.n_updates)?;
    d.set_item("n_switches", o.n_switches)?;
    d.set_item("dt", o.dt)?;
    d.set_item("ts", o.ts)?;
    let est: Vec<f64> = o.estimates.iter().flatten().copied().collect();
    let est = Array2::from_shape_vec((rows, 4), est)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    d.set_item("estimates", est.into_pyarray(py))?;
    let alpha = if o.alpha.is_empty() {
        Array2::zeros((rows, 0))
    } else {
        Array2::from_shape_vec((rows, cols), o.alpha)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?
    };
    d.set_item("alpha", alpha.into_pyarray(py))?;
    for (k, v) in [
        ("t", o.t),
        ("theta", o.theta),
        ("theta_dot", o.theta_dot),
        ("tip", o.tip),
        ("energy", o.energy),
        ("tau", o.tau),
        ("u_d", o.u_d),
        ("v", o.v),
        ("theta_n", o.theta_n),
        ("u_a", o.u_a),
        ("work_tau", o.work_tau),
        ("work_damping", o.work_damping),
        ("work_disturbance", o.work_disturbance),
    ] {
        d.set_item(k, vec1(py, v))?;
    }
    Ok(d)
}

/// Runs one simulation. `config` is the dict form of `fm_core::SimConfig`;
/// `callback`, if given, replaces the configured controller (see `PyController`).
#[pyfunction]
#[pyo3(signature = (config, callback=None, reset=None))]
fn simulate<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    callback: Option<Py<PyAny>>,
    reset: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg: SimConfig = from_py(py, config, "config")?;
    let cb_error = std::sync::Arc::new(Mutex::new(None));
    let mut sim = match callback {
        Some(callback) => {
            let ctl = PyController {
                callback,
                reset,
                error: cb_error.clone(),
            };
            Simulation::with_controller(&cfg, Box::new(ctl))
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

/// First `count` flexible-mode angular frequencies (rad/s) of the grid.
#[pyfunction]
#[pyo3(signature = (plant, n_nodes, count=5, clamped_hub=false))]
fn natural_frequencies<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    n_nodes: usize,
    count: usize,
    clamped_hub: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let plant: Plant = from_py(py, plant, "plant")?;
    let w = detached(py, || {
        Ok(fm_core::modes::natural_frequencies(
            &plant,
            n_nodes,
            count,
            clamped_hub,
        )?)
    })?;
    Ok(vec1(py, w))
}

/// Stability limit 2/omega_max of the explicit scheme on a grid.
#[pyfunction]
fn explicit_dt_max(py: Python<'_>, plant: &Bound<'_, PyAny>, n_nodes: usize) -> PyResult<f64> {
    let plant: Plant = from_py(py, plant, "plant")?;
    detached(py, || {
        let beam = fm_core::beam::Beam::new(&plant, n_nodes)?;
        Ok(fm_core::integrate::explicit::CentralDifference::dt_max(
            &beam,
        )?)
    })
}

fn checked_input(py: Python<'_>, u: &PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = u.as_array().iter().copied().collect();
    fm_core::error::check::all_finite(name, &v).map_err(|e| to_pyerr(py, e.into()))?;
    Ok(v)
}

/// Runs a quantizer over a sequence (state carried along, starting from output 0).
#[pyfunction]
fn quantize<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    u: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg: QuantizerConfig = from_py(py, config, "quantizer")?;
    let mut q = cfg.build("quantizer").map_err(|e| to_pyerr(py, e.into()))?;
    let u = checked_input(py, &u, "u")?;
    let out: Array1<f64> = u.iter().map(|&x| q.apply(x)).collect();
    Ok(out.into_pyarray(py).into_any())
}

/// Applies a dead zone elementwise.
#[pyfunction]
fn dead_zone<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    v: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg: DeadZoneConfig = from_py(py, config, "dead_zone")?;
    let dz = DeadZone::new(&cfg, "dead_zone").map_err(|e| to_pyerr(py, e.into()))?;
    let v = checked_input(py, &v, "v")?;
    let out: Array1<f64> = v.iter().map(|&x| dz.apply(x)).collect();
    Ok(out.into_pyarray(py).into_any())
}

/// The paper's defaults as fm_core holds them (used to check the Python layer agrees).
#[pyfunction]
fn paper_defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    use fm_core::control::ControllerConfig as C;
    let d = PyDict::new(py);
    let put = |k: &str, v: &dyn erased::Ser| -> PyResult<()> { d.set_item(k, v.to_py(py)?) };
    put("plant", &Plant::paper())?;
    put("proposed", &C::paper_proposed())?;
    put("pid", &C::paper_pid())?;
    put("adaptive", &C::paper_adaptive())?;
    put(
        "disturbance",
        &fm_core::disturbance::DisturbanceConfig::paper(),
    )?;
    put("quantizer", &QuantizerConfig::default())?;
    put("dead_zone", &DeadZoneConfig::SIMULATION)?;
    Ok(d)
}

mod erased {
    use pyo3::prelude::*;
    /// Object-safe "serialise to a Python object".
    pub trait Ser {
        fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
    }
    impl<T: serde::Serialize> Ser for T {
        fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
            pythonize::pythonize(py, self)
                .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
        }
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(natural_frequencies, m)?)?;
    m.add_function(wrap_pyfunction!(explicit_dt_max, m)?)?;
    m.add_function(wrap_pyfunction!(quantize, m)?)?;
    m.add_function(wrap_pyfunction!(dead_zone, m)?)?;
    m.add_function(wrap_pyfunction!(paper_defaults, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
