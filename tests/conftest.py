"""Shared test set-up: headless plotting, figure cleanup, markers."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

# Bounded example counts so CI time stays predictable; FLEXQUANT_HYPOTHESIS=dev for more.
settings.register_profile(
    "ci", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("dev", max_examples=300, deadline=None)
settings.load_profile(os.environ.get("FLEXQUANT_HYPOTHESIS", "ci"))


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")
