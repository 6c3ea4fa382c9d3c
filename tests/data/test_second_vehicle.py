"""The second vehicle (tests/data/second_vehicle.py), a foreign simulator: its CSV datasets read back with
neurofuzzy's reader exactly as the script wrote them, its plant passes checks of its own physics in closed form,
and it runs as a command in a process where neurofuzzy and torch cannot be imported."""

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy.data.csv_format import read_csv_dataset

from tests.data import second_vehicle as sv

SCRIPT = Path(sv.__file__)
ARRAYS = ("states", "commands", "actuators")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    root = tmp_path_factory.mktemp("second") / "data"
    return root, sv.write_second_vehicle(root, seed=0)


@pytest.fixture(scope="module")
def truth(written):
    return written[1]


@pytest.fixture(scope="module")
def sets(written):
    root, _ = written
    return {name: read_csv_dataset(root / name) for name in sv.SPLITS}


def files(root):
    return {os.path.relpath(os.path.join(d, f), root): open(os.path.join(d, f), "rb").read()
            for d, _, names in os.walk(root) for f in names}


# ----------------------------------------------------------------------------------------- read by neurofuzzy
def test_every_split_reads_back_as_written(truth, sets):
    shapes = {"train": (6, 13), "holdout_vectors": (6, 5), "validation": (3, 10), "test": (3, 10)}
    for name, ms in sets.items():
        s = truth["splits"][name]
        M, W = shapes[name]
        assert ms.states.shape == (M, W, 401, 12) and ms.commands.shape == ms.actuators.shape == (M, W, 400, 3)
        assert ms.names == tuple(m["name"] for m in s["maneuvers"])
        assert ms.kinds == tuple(m["kind"] for m in s["maneuvers"])
        assert ms.info["csv"]["closed_loop"] == [m["closed_loop"] for m in s["maneuvers"]]
        assert ms.info["csv"]["vectors"] == s["vectors"] and ms.info["csv"]["actuators"] is True
        assert ms.roles == tuple(s["roles"]) and ms.nominal_index == 0 and ms.roles[0] == "nominal"
        assert ms.roles.count("vertex") == (0 if name == "holdout_vectors" else 8)
        assert ms.fuzzy == {"names": list(sv.FUZZY), **{k: [f[i] for f in sv.FUZZY.values()] for i, k in
                                                         enumerate(("lower", "nominal", "upper"))}}
        assert ms.vehicle == {} and ms.maneuvers == {} and not bool(ms.status.any())
        # every float as the script had it: its repr read back
        assert torch.equal(ms.t, torch.from_numpy(s["t"])) and torch.equal(ms.params, torch.from_numpy(s["params"]))
        for field in ARRAYS:
            assert torch.equal(getattr(ms, field), torch.from_numpy(s[field])), (name, field)
    assert sets["train"].info["csv"]["closed_loop"] == [True, False, False, False, False, True]
    assert sum(c for ms in sets.values() for c in ms.info["csv"]["closed_loop"]) == 2 + 2 + 1 + 1
    assert set(sets["train"].kinds).isdisjoint(sets["validation"].kinds[:2])  # rudder steps, multisine: new kinds
    assert set(sets["train"].names).isdisjoint(set(sets["validation"].names) | set(sets["test"].names))


def test_the_figures_are_those_of_the_data(truth, sets):
    """The spread (the inclusion's largest deviation from the nominal trajectory) recomputed from the read set."""
    for name, ms in sets.items():
        d = (ms.states - ms.states[:, :1]).abs().amax(dim=(1, 2))  # (maneuver, state)
        for i, m in enumerate(ms.names):
            assert list(truth["splits"][name]["spread"][m].values()) == d[i].tolist()
            assert truth["splits"][name]["spread"][m]["u"] > 0.05  # C_d sets the speed in every maneuver
    assert set(truth["splits"]["train"]["steady_turns"]) == {"turn_port"}
    assert set(truth["splits"]["test"]["steady_turns"]) == {"turn_starboard"}
    turn = truth["splits"]["test"]["steady_turns"]["turn_starboard"]
    assert all(0.05 < r < 0.5 for r in turn["r"]) and all(5.0 < rad < 30.0 for rad in turn["radius"])


def test_turning_circles_approach_their_steady_turn(truth):
    """The heading rate of the last recorded interval against the steady turn solved from ν̇ = 0. Loosened to
    1e-4 rad/s (0.1 % of the rate): 37 s after the rudder step the slowest (pitch) mode, τ ≈ 6 s, has not quite
    died out (the long run below checks the steady turn itself to 1e-8)."""
    for split, name in (("train", "turn_port"), ("test", "turn_starboard")):
        s = truth["splits"][split]
        i = [m["name"] for m in s["maneuvers"]].index(name)
        psi = s["states"][i, :, :, 5]
        rate = (psi[:, -1] - psi[:, -2]) / sv.RECORD_STEP
        np.testing.assert_allclose(rate, s["steady_turns"][name]["psi_rate"], rtol=0, atol=1e-4)


# ------------------------------------------------------------------------------------------ the plant's physics
@pytest.fixture(scope="module")
def long_runs():
    """120 s at constant commands from rest at the fins: rows 0-2 straight at 1000 rpm (C_d low, nominal, high;
    heading 0.4 rad), rows 3-5 a steady turn at δ_r = 12°, 1400 rpm."""
    lo, nom, hi = (np.array(v) for v in zip(*sv.FUZZY.values()))
    values = np.array([lo, nom, hi, lo, nom, hi])
    p = {k: values[:, i] for i, k in enumerate(sv.FUZZY)}
    x0 = np.zeros((6, 12))
    x0[:, 2], x0[:, 6], x0[:3, 5] = 10.0, 1.0, 0.4
    cmd = np.array([[0.0, 0.0, 1000.0]] * 3 + [[12 * sv.DEG, 0.0, 1400.0]] * 3)
    return p, x0, sv.simulate(p, x0, lambda t, x: cmd, records=1200)


def test_a_straight_run_settles_where_thrust_equals_drag(long_runs):
    """k_T n² = ½ ρ A C_d u², in closed form; the propeller torque heels it to z_g W sin φ = k_Q n²; nothing else
    moves: the track keeps its heading and depth. 120 s is 26 or more surge time constants: what is left of the
    transient is about 1e-11 of the speed."""
    p, x0, run = long_runs
    end = run["states"][:3, -1]
    V, W = sv.VEHICLE, sv.VEHICLE["m"] * sv.G
    u = 1000.0 * np.sqrt(V["k_T"] / (0.5 * sv.RHO * math.pi * V["D"] ** 2 / 4 * p["C_d"][:3]))
    np.testing.assert_allclose(end[:, 6], u, rtol=1e-10)
    np.testing.assert_allclose(sv.steady_speed(1000.0, p["C_d"][:3]), u, rtol=4e-16)  # the script's figure
    np.testing.assert_allclose(end[:, 3], np.arcsin(V["k_Q"] * 1000.0 ** 2 / (p["z_g"][:3] * W)), rtol=1e-9)
    assert np.all(end[:, [4, 7, 8, 10, 11]] == 0.0) and np.all(run["states"][:3, :, 2] == 10.0)
    track = run["states"][:3, -1, :2] - run["states"][:3, 0, :2]
    np.testing.assert_allclose(np.arctan2(track[:, 1], track[:, 0]), 0.4, rtol=0, atol=1e-14)
    assert np.all(u > 1.1) and np.all(u < 1.6)  # at 1000 rpm (about 2 m/s at 1500 rpm, its cruise)


def test_a_long_turn_is_the_solved_steady_turn(long_runs):
    """The integration (RK4, 120 s) and Newton on ν̇ = 0 (no integration) find the same steady turn; a positive
    rudder turns it to port."""
    p, _, run = long_runs
    end = run["states"][3:, -1]
    turn = sv.steady_turn({k: v[3:] for k, v in p.items()}, 12 * sv.DEG, 1400.0)
    for i, name in ((6, "u"), (7, "v"), (8, "w"), (3, "phi"), (4, "theta"), (11, "r")):
        np.testing.assert_allclose(end[:, i], turn[name], rtol=0, atol=1e-8, err_msg=name)
    assert all(r < 0 for r in turn["r"]) and np.all(np.diff(run["states"][3:, -10:, 5]) < 0)


def test_the_actuators_follow_their_lag_and_saturate():
    """From zero, a first-order lag of the saturated command: a(t) = c (1 − exp(−t/T)); the recorded mean over
    [t_k, t_k+1] is c (1 − T/Δ (exp(−t_k/T) − exp(−t_k+1/T))). δ_r = 0.1 rad is inside its range, δ_s = 0.6 rad
    and n = 2000 rpm beyond it (0.35 rad, 1600 rpm). Tolerance: RK4's error for h/T ≤ 0.1 is |h/T|⁵/120 ≈ 1e-7
    of the step per step, decaying with the lag."""
    A = sv.ACTUATORS
    p = {k: np.array([v[1]]) for k, v in sv.FUZZY.items()}
    x0 = np.zeros((1, 12))
    x0[0, 6] = 1.5
    cmd = np.array([[0.1, 0.6, 2000.0]])
    run = sv.simulate(p, x0, lambda t, x: cmd, records=30, act0=np.zeros((1, 3)))
    t, dt = run["t"], sv.RECORD_STEP
    for j, (c, T) in enumerate(((0.1, A["T_delta"]), (A["delta_max"], A["T_delta"]), (A["n_max"], A["T_n"]))):
        mean = c * (1.0 - T / dt * (np.exp(-t[:-1] / T) - np.exp(-t[1:] / T)))
        np.testing.assert_allclose(run["actuators"][0, :, j], mean, rtol=0, atol=1e-6 * c)
        assert np.all(np.abs(run["actuators"][0, :, j]) <= c)
    assert np.all(run["commands"][0] == cmd)  # the commands as given, before the saturation


def test_the_data_is_finite_and_flies_as_meant(truth):
    """No NaN; the closed-loop laws read the state (their commands differ between vectors, the schedules'
    do not); the depth autopilot reaches its depth; the commanded -25° turn is held at the rudder's -20°."""
    dmax = sv.ACTUATORS["delta_max"]
    for name, s in truth["splits"].items():
        for field in ARRAYS:
            assert np.isfinite(s[field]).all(), (name, field)
        assert np.abs(s["states"][..., 4]).max() < 0.4 and 0 < s["states"][..., 2].min()
        assert np.abs(s["actuators"][..., :2]).max() <= dmax and s["actuators"][..., 2].max() <= sv.ACTUATORS["n_max"]
        for i, m in enumerate(s["maneuvers"]):
            same = bool((s["commands"][i] == s["commands"][i, :1]).all())
            assert same != m["closed_loop"], (name, m["name"])
    train = truth["splits"]["train"]
    z = train["states"][5, :, -1, 2]
    np.testing.assert_allclose(z, 16.0, atol=0.5)  # depth_heading: to 16 m from 10 m, each vector at its pace
    test = truth["splits"]["test"]
    assert test["commands"][0, :, -1, 0].min() < -dmax and test["actuators"][0, :, -1, 0].max() == pytest.approx(-dmax)
    assert truth["vehicle"]["L"] == 2.2 and set(truth["actuators"]) == {"T_delta", "T_n", "delta_max", "n_max"}


# ------------------------------------------------------------------------------------------------ the command
def test_it_runs_as_a_command_without_neurofuzzy_or_torch(written, tmp_path):
    """``python tests/data/second_vehicle.py OUTDIR`` in a process where neither can be imported writes the same
    files, byte for byte, as the function; a non-empty OUTDIR is refused with one line."""
    root, _ = written
    out = tmp_path / "cmd"
    code = textwrap.dedent(f"""
        import runpy, sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("neurofuzzy", "torch"):
                    raise ImportError(name + " is blocked in this process")
        sys.meta_path.insert(0, Block())
        sys.argv = [{str(SCRIPT)!r}, {str(out)!r}]
        runpy.run_path(sys.argv[0], run_name="__main__")
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 4 and lines[0] == f"train: 6 maneuvers × 13 vectors, 400 steps of 0.1 s -> {out / 'train'}"
    assert files(out) == files(root)
    again = subprocess.run([sys.executable, str(SCRIPT), str(out)], capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "not an empty folder" in again.stderr
