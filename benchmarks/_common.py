"""What the benchmarks share: the machine's load, a busy core on demand, medians, and test clouds.

Benchmarks import only the package and this file (never ``tests``). Every figure is a median of repeats, a ratio
is taken between medians measured in the same run, and the load is printed before and after (other jobs share
this machine: timings are noisy, so repeat a run before trusting a difference of less than ~30 %).
"""

from __future__ import annotations

import contextlib
import os
import statistics
import subprocess
import sys
import time
from typing import Callable, Iterator

import torch

__all__ = ["load_line", "busy_core", "timed", "timed_cpu", "heavy_skewed_clouds", "ts_candidates", "ts_inputs"]


def load_line() -> str:
    """``uptime``'s load averages and the CPU count, one line."""
    try:
        one, five, fifteen = os.getloadavg()
        return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} (1, 5, 15 min) on {os.cpu_count()} CPUs"
    except OSError:
        return f"load average unknown, {os.cpu_count()} CPUs"


@contextlib.contextmanager
def busy_core(enabled: bool = True) -> Iterator[None]:
    """Keep one core busy with another process (``python -c "while True: pass"``) inside the block."""
    if not enabled:
        yield
        return
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    time.sleep(0.5)
    try:
        yield
    finally:
        proc.kill()  # only the process started here, by its handle
        proc.wait()


def timed(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[float, list[float]]:
    """Median wall time of ``repeats`` calls after ``warmup`` calls, and all the times."""
    return timed_cpu(fn, repeats, warmup)[:2]


def timed_cpu(fn: Callable[[], object], repeats: int, warmup: int = 1) -> tuple[float, list[float], float]:
    """As :func:`timed`, plus the median CPU time of this process per call (all its threads): on a shared machine
    the CPU time shows the cost of the work itself, the wall time also the wait for a core."""
    for _ in range(warmup):
        fn()
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), walls, statistics.median(cpus)


def heavy_skewed_clouds(T: int, Q: int, n: int, seed: int = 0) -> torch.Tensor:
    """T clouds of Q points in n-D, skewed and heavy-tailed: per coordinate a split Student-t with 3 degrees of
    freedom (scale 1.8 above zero, 0.6 below: skewness and kurtosis far from a Gaussian's), then a random linear map
    and shift per cloud.  Shape: (time, batch, state)."""
    gen = torch.Generator().manual_seed(seed)
    z = torch.randn(T, Q, n, generator=gen, dtype=torch.float64)
    chi2 = torch.distributions.Gamma(torch.tensor(1.5, dtype=torch.float64), torch.tensor(0.5, dtype=torch.float64))
    torch.manual_seed(seed)
    t3 = z / (chi2.sample((T, Q, n)) / 3.0).sqrt()
    skewed = torch.where(t3 > 0, 1.8 * t3, 0.6 * t3)
    A = torch.randn(T, n, n, generator=gen, dtype=torch.float64)
    shift = 3 * torch.randn(T, 1, n, generator=gen, dtype=torch.float64)
    return skewed @ A + shift




def ts_candidates(run) -> list[tuple[str, str]]:
    """(name, checkpoint) of every Takagi–Sugeno candidate in a run folder's ``summary.json``."""
    import json
    from pathlib import Path

    summary = json.loads((Path(run) / "summary.json").read_text())
    return [(c["name"], c["checkpoint"]) for c in summary["candidates"]
            if c.get("model_class") == "TakagiSugenoModel" and c.get("checkpoint")]


def ts_inputs(model, b: int, steps: int = 600) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The Takagi–Sugeno benchmarks' maneuver for b vehicles at the nominal parameters: constant commands from
    rest at the cruise speed (u = 1.5 m/s; rudder 0.05 rad, stern planes 0.03 rad, propeller 1200 rpm)."""
    x0 = torch.zeros(b, 12, dtype=torch.float64)
    x0[:, 6] = 1.5
    u = torch.zeros(b, steps, 3, dtype=torch.float64)
    u[..., 0], u[..., 1], u[..., 2] = 0.05, 0.03, 1200.0
    return x0, u, model.p_nominal.expand(b, -1).clone()
