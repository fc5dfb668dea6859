//! Errors on their way to Python: the one mapping of the core's errors to
//! `flexquant.errors`, the configs read from Python values, the GIL released
//! around a call, and Ctrl-C polled during long runs.

use fm_core::FmError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

/// An [`FmError`] (or a Python error raised inside a callback) on its way to Python.
pub(crate) enum PyFmError {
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
pub(crate) fn from_py<T: serde::de::DeserializeOwned>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<T> {
    from_py_fm(obj, what).map_err(|e| to_pyerr(py, e.into()))
}

/// Like [`from_py`], but hands back the [`FmError`] instead of raising it.
/// `what` is where the value sits in a scenario (`""` for a whole one).
pub(crate) fn from_py_fm<T: serde::de::DeserializeOwned>(
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> Result<T, FmError> {
    crate::strict::deserialize(obj, what)
}

/// The one place where fm_core errors become Python exceptions. The classes
/// live in `flexquant.errors` so that they can inherit from both the root
/// `FlexquantError` and the matching builtin (`ValueError`, ...).
pub(crate) fn to_pyerr(py: Python<'_>, e: PyFmError) -> PyErr {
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
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    f: impl Send + FnOnce() -> Result<T, PyFmError>,
) -> PyResult<T> {
    py.detach(f).map_err(|e| to_pyerr(py, e))
}

/// Cancel hook for long runs: re-attaches briefly and checks for signals
/// (Ctrl-C). The pending Python error is kept so that it is what the caller sees.
pub(crate) struct SignalWatch {
    pending: Mutex<Option<PyErr>>,
}

impl SignalWatch {
    pub(crate) fn new() -> Self {
        SignalWatch {
            pending: Mutex::new(None),
        }
    }

    pub(crate) fn poll(&self) -> bool {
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

    pub(crate) fn take(&self) -> Option<PyErr> {
        self.pending.lock().ok().and_then(|mut p| p.take())
    }
}

/// Why a run that may call Python laws stopped, as the user should meet it:
/// a Ctrl-C first, then the law's own exception (kept in `law`), then the
/// core's error; None when it did not stop.
pub(crate) fn stop_reason(
    py: Python<'_>,
    watch: &SignalWatch,
    law: &std::sync::Mutex<Option<PyErr>>,
    err: Option<fm_core::FmError>,
) -> Option<PyErr> {
    let err = err?;
    let own = law.lock().ok().and_then(|mut s| s.take());
    Some(
        watch
            .take()
            .or(own)
            .unwrap_or_else(|| to_pyerr(py, err.into())),
    )
}
