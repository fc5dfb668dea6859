//! Python bindings of fm_core. Glue only: convert inputs, call fm_core,
//! convert outputs. Configs cross the boundary as plain dicts (deserialised by
//! serde through pythonize); errors are mapped to Python in exactly one place,
//! [`PyFmError`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use fm_core::actuator::{DeadZone, DeadZoneConfig, QuantizerConfig};
use fm_core::beam::Discretization;
use fm_core::control::{ControlSignals, Controller, Measurement};
use fm_core::sweep::{run_batch, SampleResult, SampleStatus};
use fm_core::{FmError, MetricSettings, Plant, SimConfig, SimOutput, Simulation, StepMetrics};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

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
fn from_py_fm<T: serde::de::DeserializeOwned>(
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> Result<T, FmError> {
    let mut de = pythonize::Depythonizer::from_object(obj);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let name = if path == "." {
            what.to_string()
        } else {
            format!("{what}.{path}")
        };
        let name = name.trim_start_matches("config.").to_string();
        FmError::invalid(name, "(given)", e.into_inner().to_string())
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
        ("u_d_mean", o.u_d_mean),
        ("v_mean", o.v_mean),
        ("tau_mean", o.tau_mean),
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

/// Stability limit 2/omega_max of the explicit scheme on a grid.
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
    // The default grid and step, whose accuracy the core's tests verify
    // (crates/fm_core/tests/physics_modes.rs).
    let run = SimConfig::paper(C::None, Default::default());
    put("n_nodes", &run.n_nodes)?;
    put("discretization", &run.discretization)?;
    put("dt", &run.dt)?;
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

fn put_metrics(d: &Bound<'_, PyDict>, m: &StepMetrics) -> PyResult<()> {
    for (k, v) in StepMetrics::KEYS.iter().zip(m.values()) {
        d.set_item(*k, v)?;
    }
    Ok(())
}

/// Table I metrics of recorded signals (`fm_core::metrics::step_metrics`).
#[pyfunction]
#[pyo3(signature = (t, theta, tip, theta_d, settle_band=0.02, steady_window_s=1.0))]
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
/// with status "cancelled").
#[pyfunction]
#[pyo3(signature = (configs, settle_band=0.02, steady_window_s=1.0, keep_trajectory=false, threads=None))]
fn simulate_batch<'py>(
    py: Python<'py>,
    configs: Vec<Bound<'py, PyAny>>,
    settle_band: f64,
    steady_window_s: f64,
    keep_trajectory: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyList>> {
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
    let cfgs: Vec<Result<SimConfig, FmError>> =
        configs.iter().map(|c| from_py_fm(c, "config")).collect();
    let watch = SignalWatch::new();
    let cancel = AtomicBool::new(false);
    let results = py.detach(|| {
        let done = AtomicBool::new(false);
        let waiter = std::thread::current();
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r = run_batch(&cfgs, &settings, keep_trajectory, threads, &|| {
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
    m.add_function(wrap_pyfunction!(quantize, m)?)?;
    m.add_function(wrap_pyfunction!(dead_zone, m)?)?;
    m.add_function(wrap_pyfunction!(paper_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(step_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(settling_time, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("TABLE1_KEYS", StepMetrics::KEYS.to_vec())?;
    Ok(())
}
