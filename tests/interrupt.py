"""Sending Ctrl-C to a child process once it has done some work: by its CPU
time, not by wall time, so that a loaded machine does not send it before the
work it is meant to interrupt has started."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from typing import Any


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` [s] (Linux /proc)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def interrupt_after_cpu(proc: subprocess.Popen[str], cpu: float, timeout: float = 60) -> float:
    """Waits until ``proc`` has used ``cpu`` seconds of CPU (or ``timeout``
    seconds of wall time have passed), sends SIGINT and returns the
    ``time.perf_counter()`` at which it was sent."""
    deadline = time.monotonic() + timeout
    while cpu_seconds(proc.pid) < cpu and time.monotonic() < deadline:
        time.sleep(0.02)
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    return sent


def interrupt_chunk(monkeypatch: Any, sw: Any, which: int, keep: int) -> None:
    """Makes the sweep's ``which``-th chunk (from 1) stop as a Ctrl-C in the
    core stops it: its first ``keep`` runs finished, the rest "cancelled",
    all of them on the KeyboardInterrupt as ``exc.partial``."""
    real = sw.execute.run_batch
    calls = {"n": 0}

    def run(configs: Any, *args: Any, **kwargs: Any) -> Any:
        calls["n"] += 1
        out = real(configs, *args, **kwargs)
        if calls["n"] == which:
            for r in out[keep:]:
                r.update(sw.execute.nan_result("cancelled", "interrupted"))
            exc = KeyboardInterrupt()
            exc.partial = out  # type: ignore[attr-defined]
            raise exc
        return out

    monkeypatch.setattr(sw.execute, "run_batch", run)
