//! A control law written in Python, run by the core.

use fm_core::control::{Controller, Law, LawController, Measurement, Profile, N_MEASURED};
use fm_core::FmError;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyFloat, PyTuple};
use std::sync::Mutex;

/// A control law written in Python, run by the core's [`LawController`]
/// (closed implicitly like the built-in laws, its states advanced by the
/// core): `command(values, x) -> float` and, with states,
/// `rates(values, x) -> sequence of floats`, where `values` is the
/// measurement in the order of `fm_core::control::MEASURED` (after `t` and
/// `theta_d`) followed by the control period and the deflection profile (a
/// numpy array when the law asks for it with `profile`, else None), and `x`
/// the states, a tuple.
/// An exception raised in either is kept for the caller.
pub(crate) struct PyLaw {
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

/// A law written in Python as the glue receives it: (command, rates,
/// states as (name, initial value), whether it reads the profile).
pub(crate) type PyLawParts = (Py<PyAny>, Option<Py<PyAny>>, Vec<(String, f64)>, bool);

impl PyLaw {
    /// The law of `command` and `rates` with its `states` (name, initial
    /// value), told the control period `ts`, run by a [`LawController`]; an
    /// exception it raises is kept in `error`.
    pub(crate) fn controller(
        (command, rates, states, profile): PyLawParts,
        ts: f64,
        error: &std::sync::Arc<Mutex<Option<PyErr>>>,
    ) -> Box<dyn Controller> {
        let (names, initial) = states.into_iter().unzip();
        Box::new(LawController::new(PyLaw {
            command,
            rates,
            names,
            initial,
            ts,
            profile,
            error: error.clone(),
        }))
    }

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
