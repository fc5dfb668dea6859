//! Small conversions between numpy arrays, Python values and the core's types.

use fm_core::beam::Discretization;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use crate::errors::{from_py, to_pyerr};

pub(crate) fn vec1<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

/// The `discretization` argument ("finite_difference" or "hermite"; None is the default).
pub(crate) fn discretization_arg(
    py: Python<'_>,
    d: Option<&Bound<'_, PyAny>>,
) -> PyResult<Discretization> {
    match d {
        None => Ok(Discretization::default()),
        Some(d) => from_py(py, d, "discretization"),
    }
}

/// An owned copy of a 1-D array (contiguous or not).
pub(crate) fn to_vec(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

pub(crate) fn checked_input(
    py: Python<'_>,
    u: &PyReadonlyArray1<'_, f64>,
    name: &str,
) -> PyResult<Vec<f64>> {
    let v = to_vec(u);
    fm_core::error::check::all_finite(name, &v).map_err(|e| to_pyerr(py, e.into()))?;
    Ok(v)
}

pub(crate) fn matrix<'py>(py: Python<'py>, m: &fm_core::lti::Matrix) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)])
        .into_pyarray(py)
        .into_any()
}

pub(crate) fn ser<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}
