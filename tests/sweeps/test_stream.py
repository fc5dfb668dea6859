"""Sweeps streamed to Parquet (``sweep(out=...)``): the rows are written as
the chunks finish, a bounded number held at a time, and the file holds the
same frame an in-memory sweep returns, also after a Ctrl-C or an error."""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from flexquant import scenarios
from flexquant import sweeps as sw
from flexquant.errors import InvalidParameterError
from interrupt import interrupt_chunk

# A random axis, a grid axis with an invalid value (rows "invalid") and a
# choice: every column type a sweep writes.
SPACE = {
    "controller.kp": ("uniform", 10.0, 30.0),
    "plant.EI": [0.157, -1.0],
    "quantizer.eps": ("choice", [0.3, 0.5]),
}


def _pid() -> fq.Scenario:
    return scenarios.paper("pid").replace(t_end=0.2)


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert a.attrs == b.attrs


@pytest.mark.parametrize("keep_trajectory", [False, True])
def test_a_streamed_sweep_is_the_in_memory_sweep(tmp_path, monkeypatch, keep_trajectory):
    monkeypatch.setattr(sw.sinks, "STREAM_ROWS", 5)
    kw = dict(n=9, seed=3, chunk_size=4, progress=False, keep_trajectory=keep_trajectory)
    ref = fq.sweep(_pid(), SPACE, **kw)
    out = tmp_path / "rows.parquet"
    got = fq.sweep(_pid(), SPACE, out=out, **kw)
    assert set(ref["status"]) == {"ok", "invalid"}
    if keep_trajectory:
        for k in ("t", "theta", "tip"):
            for a, b in zip(ref[k], got[k], strict=True):
                assert (a is None and b is None) or np.array_equal(a, b)
        ref, got = ref.drop(columns=["t", "theta", "tip"]), got.drop(columns=["t", "theta", "tip"])
    _same(ref, got)
    # 18 rows, in groups of STREAM_ROWS or more (a chunk of 4 at a time) but
    # the last.
    meta = pq.ParquetFile(out).metadata
    sizes = [meta.row_group(i).num_rows for i in range(meta.num_row_groups)]
    assert sum(sizes) == 18 and len(sizes) >= 2, sizes
    assert all(5 <= k < 5 + 4 for k in sizes[:-1]), sizes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows.parquet"]  # no temporary left


def test_a_streamed_sweep_holds_at_most_a_row_group_in_memory(tmp_path, monkeypatch):
    monkeypatch.setattr(sw.sinks, "STREAM_ROWS", 6)
    held: list[int] = []
    real = sw.sinks.Stream.add

    def add(self, params, rows):
        real(self, params, rows)
        held.append(len(self.pending[1]))

    monkeypatch.setattr(sw.sinks.Stream, "add", add)
    df = fq.sweep(_pid(), SPACE, n=10, chunk_size=4, progress=False, out=tmp_path / "r.parquet")
    assert len(df) == 20 and list(df["sample"]) == list(range(20))
    assert len(held) == 5 and max(held) < 6 + 4, held


def test_ctrl_c_keeps_the_finished_rows_in_the_file(tmp_path, monkeypatch):
    monkeypatch.setattr(sw.sinks, "STREAM_ROWS", 4)
    interrupt_chunk(monkeypatch, sw, which=3, keep=1)
    out = tmp_path / "r.parquet"
    space = {"controller.kp": ("uniform", 10.0, 30.0)}
    with pytest.warns(RuntimeWarning, match="interrupted"):
        df = fq.sweep(_pid(), space, n=20, chunk_size=4, progress=False, out=out)
    assert df.attrs["interrupted"] is True
    assert list(df["sample"]) == list(range(9)) and (df["status"] == "ok").all()
    _same(df, sw.load_parquet(out))
    full = fq.sweep(_pid(), space, n=20, chunk_size=4, progress=False)
    head = full.iloc[:9].copy()
    head.attrs = dict(df.attrs)
    _same(df, head)


def test_an_error_keeps_the_finished_rows_and_names_itself(tmp_path, monkeypatch):
    monkeypatch.setattr(sw.sinks, "STREAM_ROWS", 4)
    real = sw.execute.run_batch
    calls = {"n": 0}

    def failing_third_chunk(configs, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise MemoryError("no room for the chunk")
        return real(configs, *args, **kwargs)

    monkeypatch.setattr(sw.execute, "run_batch", failing_third_chunk)
    out = tmp_path / "r.parquet"
    with pytest.raises(MemoryError):
        fq.sweep(
            _pid(), {"controller.kp": [10.0, 20.0]}, n=6, chunk_size=4, progress=False, out=out
        )
    df = sw.load_parquet(out)
    assert len(df) == 8 and (df["status"] == "ok").all()
    assert df.attrs["interrupted"] is True
    assert df.attrs["error"] == "MemoryError: no room for the chunk"


def test_certificates_are_streamed_with_their_rows(tmp_path, monkeypatch):
    monkeypatch.setattr(sw.sinks, "STREAM_ROWS", 2)
    sc = scenarios.paper("proposed").replace(t_end=0.05)
    space = {"controller.k": [5.0, 10.0, 14.0], "controller.k_theta": [20.0, 40.0]}
    ref = fq.sweep(sc, space, certify=True, progress=False)
    got = fq.sweep(sc, space, certify=True, progress=False, out=tmp_path / "c.parquet")
    _same(ref, got)
    assert "certified" in got.columns


def test_out_must_name_a_parquet_file(tmp_path):
    with pytest.raises(InvalidParameterError, match=r"`out`.*\.parquet") as e:
        fq.sweep(_pid(), {"controller.kp": [10.0]}, progress=False, out=tmp_path / "r.csv")
    assert e.value.name == "out"
    with pytest.raises(InvalidParameterError, match="`out`") as e:
        fq.sweep(_pid(), {"controller.kp": [10.0]}, progress=False, out=tmp_path / "r.txt")


def test_an_empty_stream_still_has_its_columns(tmp_path, monkeypatch):
    def interrupted_at_once(configs, *args, **kwargs):
        exc = KeyboardInterrupt()
        exc.partial = [sw.execute.nan_result("cancelled", "interrupted") for _ in configs]
        raise exc

    monkeypatch.setattr(sw.execute, "run_batch", interrupted_at_once)
    out = tmp_path / "r.parquet"
    with pytest.warns(RuntimeWarning, match="interrupted"):
        df = fq.sweep(_pid(), {"controller.kp": [10.0, 20.0]}, progress=False, out=out)
    assert len(df) == 0 and {"sample", "controller.kp", "status"} <= set(df.columns)
    assert df.attrs["interrupted"] is True and not math.isnan(df.attrs["seed"])
