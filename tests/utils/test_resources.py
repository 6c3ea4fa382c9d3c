"""The memory estimate (hand-counted), the machine's available memory, and the refusal message."""

import pytest
import torch

from neurofuzzy.utils import (ResourceError, SimulationSize, available_memory_bytes, check_simulation_memory,
                              estimate_simulation_bytes)
from neurofuzzy.utils import resources as res


def test_estimate_counts_by_hand():
    # one call, shared schedule, every point kept: states 12 + actuators 3 + commands 3 = 18 values per trajectory
    # and time point, plus 8 state-sized temporaries of 15
    assert estimate_simulation_bytes(729, 1000) == 8 * 729 * (1001 * 18 + 8 * 15)
    assert estimate_simulation_bytes(729, 1000, dtype=torch.float32) == 4 * 729 * (1001 * 18 + 8 * 15)
    assert estimate_simulation_bytes(729, 1000, record_every=10) == 8 * 729 * (101 * 18 + 8 * 15)
    # a control law's commands count twice; 40 maneuvers 8 per call: a gathered copy of 40 · 101 · (12 + 3 + 3)
    got = estimate_simulation_bytes(81, 1000, maneuvers=40, per_call=8, record_every=10, control_law=True)
    assert got == 8 * 81 * (8 * (101 * 21 + 8 * 15) + 40 * 101 * 18)
    assert estimate_simulation_bytes(729, 10**7) == pytest.approx(1.05e12, rel=1e-3)  # a step of 1e-7 s over 1 s


@pytest.mark.parametrize("kw,match", [({"q": 0}, "q must be a positive integer"),
                                      ({"steps": 1.5}, "steps must be a positive integer"),
                                      ({"per_call": 3}, r"per_call must be an integer in \[1, maneuvers = 1\]"),
                                      ({"dtype": "int8"}, "dtype must be one of"),
                                      ({"record_every": 3}, "record_every must divide the number of steps N = 10")])
def test_bad_sizes(kw, match):
    with pytest.raises(ValueError, match=match):
        SimulationSize(**{"q": 9, "steps": 10, **kw})


def test_available_memory_reads_meminfo(monkeypatch, tmp_path):
    have = available_memory_bytes()
    total = None
    with open("/proc/meminfo") as fh:
        for line in fh:
            if line.startswith("MemTotal:"):
                total = int(line.split()[1]) * 1024
    assert have is not None and 0 < have <= total
    monkeypatch.setattr(res, "_meminfo_available", lambda: 8_000_000_000)
    monkeypatch.setattr(res, "_cgroup_available", lambda: 2_000_000_000)  # a container limit wins
    assert available_memory_bytes() == 2_000_000_000
    limit, usage = tmp_path / "limit", tmp_path / "usage"
    limit.write_text("max\n")
    usage.write_text("123\n")
    assert res._read_int(str(limit)) is None and res._read_int(str(usage)) == 123


def test_refusal_states_the_estimate_and_how_to_shrink():
    size = SimulationSize(q=729, steps=10**7)
    assert check_simulation_memory(SimulationSize(q=9, steps=100), available=10**9) == 8 * 9 * (101 * 18 + 120)
    with pytest.raises(ResourceError, match=r"^the simulation needs about 1\.05 TB of memory \(Q = 729 trajectories × "
                                            r"1 maneuver\(s\) × 10000000 steps, float64\) but 16 GB is available; "
                                            r"shrink it: fewer parameter points \(Q = 729\), a larger simulation step "
                                            r"\(N = 10000000 steps\), a larger record_every \(keeping 10000001 of 10000001 time points\), float32"):
        check_simulation_memory(size, available=16 * 10**9)
    big = SimulationSize(q=81, steps=10**6, maneuvers=40, per_call=8, record_every=10)
    with pytest.raises(ResourceError, match=r"8 per call.*fewer maneuvers per call \(8\), a larger record_every "
                                            r"\(keeping 100001 of 1000001 time points\)"):
        check_simulation_memory(big, available=10**9)
    with pytest.raises(ValueError, match="fraction"):
        check_simulation_memory(size, fraction=0.0)


_MEASURE = r"""
import resource, sys, tomllib
from tests.data.helpers import TINY_TOML
from neurofuzzy.data import SimulationConfig, simulate_dataset
from neurofuzzy.utils import estimate_simulation_bytes

def config(points, duration):
    d = tomllib.loads(TINY_TOML)
    d["sampling"]["points"], d["simulation"]["duration"], d["simulation"]["step"] = points, duration, 0.01
    return SimulationConfig.from_dict(d)

simulate_dataset(config(3, 1.0), progress=False)  # code paths warm, allocator settled
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
ds = simulate_dataset(config(int(sys.argv[1]), float(sys.argv[2])), progress=False)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(ds.states.shape[0], ds.steps, peak - base, estimate_simulation_bytes(ds.states.shape[0], ds.steps))
"""


@pytest.mark.slow
def test_estimate_matches_the_measured_peak():
    """The estimate against the peak resident memory of a real simulation (Q = 961, N = 2000: about 277 MB)."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", _MEASURE, "30", "20"], capture_output=True, text=True, timeout=600,
                         cwd=root, check=True).stdout.split()
    q, n, measured, estimate = map(int, out)
    assert (q, n) == (961, 2000)
    assert 0.9 < measured / estimate < 1.2, (measured, estimate)  # the rest: allocator slack, temporaries
