"""Figures show what was computed: surfaces without aliasing, the result's
panels, the paper figures' ranges and labels, the sweep plots."""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pytest
from flexquant import plotting


@pytest.fixture(scope="module")
def free_run():
    # 2 s of the uncontrolled paper run: 1001 instants, 17 nodes, ~10 tip periods.
    return fq.simulate(fq.scenarios.paper("none").replace(t_end=2.0))


def _vertices_z(surf):
    # matplotlib keeps a surface's polygons as (faces, 4, 3) vertex arrays.
    return surf._faces[..., 2]


def test_surface_draws_every_recorded_instant_and_holds_the_extremes(free_run):
    r = free_run
    surf = plotting.surface(r, r.alpha)
    n_t, n_z = r.alpha.shape
    # One face per pair of neighbouring instants and nodes: nothing was skipped
    # (matplotlib's default draws at most 50 x 50).
    assert len(surf.get_array()) == (n_t - 1) * (n_z - 1)
    z = _vertices_z(surf)
    assert z.max() == r.alpha.max()
    assert z.min() == r.alpha.min()


def test_surface_colours_are_centred_on_zero(free_run):
    surf = plotting.surface(free_run, free_run.kappa)
    lo, hi = surf.norm.vmin, surf.norm.vmax
    assert lo == -hi and hi == np.abs(free_run.kappa).max()


def test_a_long_record_is_decimated_keeping_every_nodes_envelope(free_run):
    r = free_run
    t, f = plotting.envelope_rows(r.t, r.alpha, max_rows=100)
    assert len(t) <= 100 and f.shape == (len(t), r.alpha.shape[1])
    np.testing.assert_array_equal(f.max(axis=0), r.alpha.max(axis=0))
    np.testing.assert_array_equal(f.min(axis=0), r.alpha.min(axis=0))
    assert np.all(np.diff(t) >= 0)
    # Each bin's two rows bracket every instant of the bin: the tip's fast
    # oscillation is a band, not slow humps.
    tip_lo, tip_hi = f[0::2, -1], f[1::2, -1]
    edges = np.linspace(0, len(r.t), len(tip_lo) + 1).astype(int)
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        seg = r.alpha[a:b, -1]
        assert tip_lo[k] == seg.min() and tip_hi[k] == seg.max()
    drawn = plotting.surface(r, r.alpha, max_rows=100)
    assert _vertices_z(drawn).max() == r.alpha.max()
    assert _vertices_z(drawn).min() == r.alpha.min()


def test_a_short_record_is_not_decimated(free_run):
    t, f = plotting.envelope_rows(free_run.t, free_run.alpha)
    assert t is free_run.t and f is free_run.alpha


def test_a_brief_spike_does_not_set_the_range_and_is_named():
    import matplotlib.pyplot as plt

    t = np.linspace(0.0, 10.0, 5001)
    y = 0.5 * np.sin(30 * t)
    y[0] = 24.0  # the proposed law's first command
    fig, ax = plt.subplots()
    ax.plot(t, y)
    plotting._robust_ylim(ax, y, unit="N m")
    lo, hi = ax.get_ylim()
    assert hi < 1.0 and lo < -0.5 < 0.5 < hi  # the bulk is inside, the spike is not
    assert any("24 N m at t = 0 s" in txt.get_text() for txt in ax.texts)
    # Without a spike the range is matplotlib's own.
    fig, ax = plt.subplots()
    ax.plot(t, y[1:].tolist() + [0.0])
    before = ax.get_ylim()
    plotting._robust_ylim(ax, np.asarray(y[1:]), unit="N m")
    assert ax.get_ylim() == before and not ax.texts


def test_the_baseline_is_named_without_the_paper_in_hand():
    assert plotting.METHOD_STYLE["adaptive"]["label"] == "adaptive baseline"
