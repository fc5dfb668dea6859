//! The core's tables and checks: signals, measured values, presets, the
//! configuration schema, and a scenario checked without running it.

use fm_core::control::MEASURED;
use fm_core::schema::Params;
use fm_core::twolink::{ArmControllerConfig, Joint, TwoLinkConfig};
use fm_core::SimConfig;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::ser;
use crate::errors::{from_py, to_pyerr};

/// The core's table of recorded signals: a list of dicts with `name`,
/// `unit`, `doc` and `shape` ("scalar", "profile", "energy_balance"); the
/// outputs a run's components declare come with each run.
#[pyfunction]
pub(crate) fn signals(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    ser(py, &fm_core::SIGNALS)
}

/// The core's table of measured signals (`fm_core::control::MEASURED`): a
/// list of dicts with `name`, `unit`, `doc` and `held`, in the order a
/// Python law's measurement takes them (after `t` and `theta_d`).
#[pyfunction]
pub(crate) fn measured(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    ser(py, &MEASURED)
}

/// A preset of `fm_core::presets` as the dict form of `SimConfig`: `family`
/// "paper" or "quanser", `method` "proposed", "pid", "adaptive" or "none".
#[pyfunction]
pub(crate) fn preset<'py>(
    py: Python<'py>,
    family: &str,
    method: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = fm_core::presets::preset(family, method).map_err(|e| to_pyerr(py, e.into()))?;
    ser(py, &cfg)
}

/// The configuration schema (`fm_core::sim::catalog`): for every slot of a
/// scenario and every kind it takes, the doc, the fields (name, doc, rule)
/// and the defaults as a dict.
#[pyfunction]
pub(crate) fn schema(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let out = PyList::empty(py);
    for e in fm_core::sim::catalog() {
        let all = ser(py, &e.default)?;
        let default = if e.slot.is_empty() {
            all
        } else {
            all.get_item(e.slot)?
        };
        out.append(entry(py, e.slot, e.kind, e.doc, e.fields, default)?)?;
    }
    // The two-link arm's own components (`fm_core::twolink`): the arm, one
    // joint and the kinds of law across both; their slots hold the single
    // link's components.
    let arm = TwoLinkConfig::default();
    let own = [
        (
            TWOLINK,
            TwoLinkConfig::DOC,
            TwoLinkConfig::FIELDS,
            ser(py, &arm)?,
        ),
        (JOINT, Joint::DOC, Joint::FIELDS, ser(py, &arm.joints[0])?),
    ];
    for (slot, doc, fields, default) in own {
        out.append(entry(py, slot, "", doc, fields, default)?)?;
    }
    for info in ArmControllerConfig::catalog() {
        let default = ser(py, &info.default)?;
        out.append(entry(
            py,
            ARM_CONTROLLER,
            info.kind,
            info.doc,
            info.fields,
            default,
        )?)?;
    }
    Ok(out)
}

/// The slot names of the two-link arm, of one of its joints and of its law
/// across both.
const TWOLINK: &str = "twolink";
const JOINT: &str = "joint";
const ARM_CONTROLLER: &str = "arm_controller";

fn entry<'py>(
    py: Python<'py>,
    slot: &str,
    kind: &str,
    doc: &str,
    fields: &[fm_core::schema::FieldInfo],
    default: Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("slot", slot)?;
    d.set_item("kind", kind)?;
    d.set_item("doc", doc)?;
    let list = PyList::empty(py);
    for f in fields {
        let fd = PyDict::new(py);
        fd.set_item("name", f.name)?;
        fd.set_item("doc", f.doc)?;
        fd.set_item("rule", ser(py, &f.rule)?)?;
        fd.set_item("allowed", f.rule.describe())?;
        list.append(fd)?;
    }
    d.set_item("fields", list)?;
    d.set_item("default", default)?;
    Ok(d)
}

/// Reads a (possibly partial) scenario dict, missing keys at their
/// defaults, and returns it complete and normalised: every value of the
/// type its field takes (or an error naming the user's dotted path). With
/// `ranges`, also checks every field's allowed values.
#[pyfunction]
#[pyo3(signature = (config, ranges=false))]
pub(crate) fn check<'py>(
    py: Python<'py>,
    config: &Bound<'py, PyAny>,
    ranges: bool,
) -> PyResult<Bound<'py, PyAny>> {
    // `{"twolink": table}`, `{"joint": table}` and `{"arm_controller":
    // table}` are the two-link arm's components; any other dict is (part of) a single-link scenario.
    if let Ok(d) = config.cast::<PyDict>() {
        if d.len() == 1 {
            if let Some(table) = d.get_item(TWOLINK)? {
                let arm: TwoLinkConfig = from_py(py, &table, "")?;
                return one(
                    py,
                    TWOLINK,
                    &arm,
                    ranges.then(|| Params::validate(&arm, "")),
                );
            }
            if let Some(table) = d.get_item(JOINT)? {
                let joint: Joint = from_py(py, &table, JOINT)?;
                let checked = ranges.then(|| Params::validate(&joint, JOINT));
                return one(py, JOINT, &joint, checked);
            }
            if let Some(table) = d.get_item(ARM_CONTROLLER)? {
                let law: ArmControllerConfig = from_py(py, &table, ARM_CONTROLLER)?;
                return one(
                    py,
                    ARM_CONTROLLER,
                    &law,
                    ranges.then(|| law.validate(ARM_CONTROLLER)),
                );
            }
        }
    }
    let cfg: SimConfig = from_py(py, config, "")?;
    if ranges {
        fm_core::schema::Params::validate(&cfg, "").map_err(|e| to_pyerr(py, e.into()))?;
    }
    ser(py, &cfg)
}

/// `{slot: value}` normalised, after the result of its rules' check (None:
/// not asked).
fn one<'py, T: serde::Serialize>(
    py: Python<'py>,
    slot: &str,
    value: &T,
    checked: Option<fm_core::FmResult<()>>,
) -> PyResult<Bound<'py, PyAny>> {
    if let Some(r) = checked {
        r.map_err(|e| to_pyerr(py, e.into()))?;
    }
    let d = PyDict::new(py);
    d.set_item(slot, ser(py, value)?)?;
    Ok(d.into_any())
}

/// Checks a whole scenario dict as a run would before it starts
/// (`SimConfig::validate`: every field's rule, the initial state on the grid,
/// the step count, `ts`, an open-loop series' coverage, the output budget),
/// without running it.
#[pyfunction]
pub(crate) fn validate(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<()> {
    let cfg: SimConfig = from_py(py, config, "")?;
    cfg.validate().map_err(|e| to_pyerr(py, e.into()))
}

/// The number of instants a run of a scenario dict records
/// (`SimConfig::layout`), after the checks of [`validate`].
#[pyfunction]
pub(crate) fn recorded_instants(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<usize> {
    let cfg: SimConfig = from_py(py, config, "")?;
    cfg.layout()
        .map(|l| l.records)
        .map_err(|e| to_pyerr(py, e.into()))
}

/// A controller dict's law restated as an expression law
/// (`ControllerKind::restated`), as the dict of an `expression` controller;
/// None for a kind without a restatement.
#[pyfunction]
pub(crate) fn restated<'py>(
    py: Python<'py>,
    controller: &Bound<'py, PyAny>,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let c: fm_core::control::ControllerConfig = from_py(py, controller, "controller")?;
    c.validate("controller")
        .map_err(|e| to_pyerr(py, e.into()))?;
    let e = c
        .restated()
        .map(fm_core::control::ControllerConfig::Expression);
    e.map(|e| ser(py, &e)).transpose()
}
