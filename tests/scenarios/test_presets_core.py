"""The core's presets (fm_core::presets, `_core.preset`) run directly and
through the Python layer (flexquant.scenarios: dict -> Scenario -> core
dict): the same runs, bit for bit, so the round trip through the typed
mirrors loses nothing."""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pytest
from flexquant import _core, scenarios
from flexquant.errors import DivergedError, InvalidParameterError

CASES = [("paper", m) for m in scenarios.METHODS] + [("quanser", m) for m in scenarios.METHODS]


def _core_run(family: str, method: str) -> dict:
    try:
        return _core.simulate(_core.preset(family, method))
    except DivergedError as exc:
        return exc.partial


def _python_run(family: str, method: str):
    try:
        return fq.simulate(getattr(scenarios, family)(method))
    except DivergedError as exc:
        return exc.partial


def _bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize(("family", "method"), CASES)
def test_core_preset_is_the_python_scenario_bit_for_bit(family: str, method: str) -> None:
    core = _core_run(family, method)
    py = _python_run(family, method)
    assert len(core["t"]) == len(py.t) > 0
    for name in ("t", "tip", "theta", "tau"):
        np.testing.assert_array_equal(_bits(core[name]), _bits(getattr(py, name)), err_msg=name)


def test_presets_name_their_families_and_methods() -> None:
    assert tuple(_core.PRESET_METHODS) == scenarios.METHODS
    assert set(_core.PRESET_FAMILIES) == {"paper", "quanser", "rig", "rig_volts"}
    with pytest.raises(InvalidParameterError) as e:
        _core.preset("paper", "lqr")
    assert e.value.name == "method"
    assert "proposed, pid, adaptive, none" in str(e.value)
    with pytest.raises(InvalidParameterError) as e:
        _core.preset("lab", "pid")
    assert e.value.name == "family"
    assert "paper, quanser" in str(e.value)
