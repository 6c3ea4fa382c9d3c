"""The memory estimate (hand-counted), the machine's available memory, and the refusal message."""

import pytest
import torch

from neurofuzzy.utils import (ResourceError, SimulationSize, available_memory_bytes, check_simulation_memory,
                              estimate_simulation_bytes)
from neurofuzzy.utils import resources as res


def test_estimate_counts_by_hand():
    # one call, every step stored: states 12 + actuators 3 + commands 3 + schedule and saturated copy 6 = 24 values
    # per trajectory and step, plus 8 state-sized RK4 temporaries of 15
    assert estimate_simulation_bytes(729, 1000) == 8 * 729 * (1001 * 24 + 8 * 15)
    assert estimate_simulation_bytes(729, 1000, dtype=torch.float32) == 4 * 729 * (1001 * 24 + 8 * 15)
    # 40 maneuvers, 8 per call, one step in 10 stored: a separate stored copy of 40 · 101 · (12 + 3 + 3)
    got = estimate_simulation_bytes(81, 1000, maneuvers=40, per_call=8, record_every=10)
    assert got == 8 * 81 * (8 * (1001 * 24 + 8 * 15) + 40 * 101 * 18)
    assert estimate_simulation_bytes(729, 10**7) == pytest.approx(1.4e12, rel=1e-3)  # a step of 1e-7 s over 1 s


@pytest.mark.parametrize("kw,match", [({"q": 0}, "q must be a positive integer"),
                                      ({"steps": 1.5}, "steps must be a positive integer"),
                                      ({"per_call": 3}, r"per_call must be an integer in \[1, maneuvers = 1\]"),
                                      ({"dtype": "int8"}, "dtype must be one of")])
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
    assert check_simulation_memory(SimulationSize(q=9, steps=100), available=10**9) == 8 * 9 * (101 * 24 + 120)
    with pytest.raises(ResourceError, match=r"^the simulation needs about 1\.4 TB of memory \(Q = 729 trajectories × "
                                            r"1 maneuver\(s\) × 10000000 steps, float64\) but 16 GB is available; "
                                            r"shrink it: fewer parameter points \(Q = 729\), a larger simulation step "
                                            r"\(N = 10000000 steps\), float32"):
        check_simulation_memory(size, available=16 * 10**9)
    big = SimulationSize(q=81, steps=10**6, maneuvers=40, per_call=8, record_every=10)
    with pytest.raises(ResourceError, match=r"8 per call.*fewer maneuvers per call \(8\), a larger record_every "
                                            r"\(10: 100001 stored steps\)"):
        check_simulation_memory(big, available=10**9)
    with pytest.raises(ValueError, match="fraction"):
        check_simulation_memory(size, fraction=0.0)
