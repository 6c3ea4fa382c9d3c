"""A run on a vehicle neurofuzzy does not model: the second vehicle (tests/data/second_vehicle.py, a numpy
"foreign simulator" with lagged, saturating actuators) written as CSV datasets and named in a [data] section; the
run's figures checked against the script's own truth, recomputed here in numpy from the truth dict (not with
neurofuzzy's scoring code): the splits, each maneuver's D_add by the documented spread rule, the nominal ODE
baseline's ε-levels, and the exported predictor.ts flown on the test maneuvers; the report says what came from
CSV and what a run without a simulator cannot do; experiments/check_run.py reproduces the run's claims.

Shape:
    truth states (maneuver, vector, time, state); commands (maneuver, vector, time - 1, control);
    eps_add (maneuver, state); on the model grid every K-th record (K = tms.dt / record step)
"""

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy.pipeline import RunConfig, run_pipeline
from neurofuzzy.pipeline.files import RUN_FILES
from neurofuzzy.utils import write_toml

from tests.data import second_vehicle as sv

ROOT = Path(__file__).resolve().parents[2]
VEHICLE_KEYS = ("L", "T_delta", "T_n", "delta_max", "n_max")
SPREAD_FACTOR, FLOOR = 1.5, 1e-4  # the [tube] defaults, written into the config below
K = 2  # tms.dt = 2 record steps (0.2 s): the states every second record, the commands averaged over two
# ε* = 1e4: on this data the Takagi–Sugeno candidate's selecting ε-levels are about 47 (train), 23 (holdout
# vectors) and 7.6e3 (validation: depth_change, a closed loop replayed on its recorded commands, drifts 0.87 m
# sideways where the inclusion does not spread, so y's ε_add is the floor 1e-4); at 1e4 it is adequate and exported
EPSILON_STAR = 1e4


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The second vehicle's four splits (seed 0) under root/data, a [data] run of one Takagi–Sugeno candidate on
    them (no baseline but the nominal ODE), and the module's checks on one torch thread: (root, truth, result,
    summary)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("second_vehicle_run")
    truth = sv.write_second_vehicle(root / "data", seed=0)
    vehicle = {"L": float(truth["vehicle"]["L"]), **{k: float(truth["actuators"][k]) for k in VEHICLE_KEYS[1:]}}
    config = {"description": "the second vehicle (tests/data/second_vehicle.py), read as a foreign simulator's files",
              "data": {**{name: f"data/{name}" for name in sv.SPLITS}, "vehicle": vehicle},
              "tube": {"spread_factor": SPREAD_FACTOR, "floor": FLOOR},
              "tms": {"takagi_sugeno": ["physical:1"], "refine_epochs": 5, "baselines": [],
                      "epsilon_star": EPSILON_STAR, "dt": K * truth["record_step"], "dtype": "float64",
                      "threads": 1, "seed": 0},
              "report": {"states": ["z", "psi"], "alphas": [0.0, 1.0]}}
    write_toml(config, root / "run.toml")
    try:
        result = run_pipeline(RunConfig.from_toml(root / "run.toml"), root / "run", progress=False, echo=None)
        yield root, truth, result, json.loads((root / "run" / RUN_FILES["summary"]).read_text())
    finally:
        torch.set_num_threads(threads)


# ------------------------------------------------------------------------------- the truth, recomputed in numpy
def on_grid(split: dict) -> tuple[np.ndarray, np.ndarray]:
    """The truth's states every K records and its commands averaged over each K: (M, W, T + 1, 12), (M, W, T, 3)."""
    c = split["commands"]
    n = c.shape[2] // K
    return split["states"][:, :, : n * K + 1: K], c[:, :, : n * K].reshape(*c.shape[:2], n, K, 3).mean(axis=3)


def spread_on_grid(split: dict) -> np.ndarray:
    """d_i = max over vectors and model times of |x_i − x_i,nominal|: (maneuver, state)."""
    x, _ = on_grid(split)
    nom = split["nominal_index"]
    return np.abs(x - x[:, nom:nom + 1]).max(axis=(1, 2))


def eps_add(split: dict) -> np.ndarray:
    """The [tube] spread rule on the model grid: max((k · d_i)², floor): (maneuver, state)."""
    return np.maximum((SPREAD_FACTOR * spread_on_grid(split)) ** 2, FLOOR)


def levels(pred: np.ndarray, true: np.ndarray, e: np.ndarray, roles: list) -> dict:
    """ε-levels of predictions (M, W, T + 1, 12) of the true states in the tubes e (M, 12): the max of
    (x̂ − x)ᵀ D_add⁻¹ (x̂ − x) per maneuver, over all, on the vertices, on the random draws; per state the worst
    |x̂ − x|."""
    q = ((pred - true) ** 2 / e[:, None, None, :]).sum(-1).max(axis=2)  # (maneuver, vector)
    role = np.array(roles)
    of = {r: q[:, role == r].max() if (role == r).any() else None for r in ("vertex", "random")}  # None: no such row
    return {"epsilon": q.max(), "per_maneuver": q.max(axis=1), "vertices": of["vertex"], "random": of["random"],
            "worst_deviation": np.abs(pred - true).max(axis=(0, 1, 2))}


def candidate(summary: dict, name: str) -> dict:
    return {c["name"]: c for c in summary["candidates"]}[name]


def assert_levels(claimed: dict, recomputed: dict, rtol: float) -> None:
    for key, want in recomputed.items():
        if want is None:  # a split without such vectors (train: no random draw; holdout_vectors: no vertex)
            assert claimed[key] is None, key
        else:
            np.testing.assert_allclose(claimed[key], want, rtol=rtol, atol=0, err_msg=key)


# ----------------------------------------------------------------------------------------------------- the tests
def test_the_splits_are_the_scripts(run):
    _, truth, _, summary = run
    for name in sv.SPLITS:
        s, got = truth["splits"][name], summary["splits"][name]
        assert got["maneuvers"] == [m["name"] for m in s["maneuvers"]]
        assert got["kinds"] == sorted({m["kind"] for m in s["maneuvers"]})  # the split's kinds, as a set
        assert got["vectors"] == len(s["vectors"]) and got["roles"] == dict(Counter(s["roles"]))
        assert got["steps"] == (len(s["t"]) - 1) // K and got["failed"] == 0
        assert got["dt"] == pytest.approx(K * truth["record_step"], rel=1e-12)
    assert summary["source"]["kind"] == "data"
    assert summary["source"]["folders"] == {n: str(Path(truth["splits"][n]["folder"]).resolve()) for n in sv.SPLITS}
    assert summary["param_names"] == list(truth["fuzzy"]) and summary["state_names"] == list(sv.STATES)


def test_each_maneuvers_tube_follows_the_spread_rule(run):
    _, truth, _, summary = run
    for name in sv.SPLITS:
        # the held-out vectors fly the training maneuvers in the training inclusion's tube (pipeline/simulate.py
        # make_splits: D_add of all of S_p, not the spread of its own four draws)
        want = eps_add(truth["splits"]["train" if name == "holdout_vectors" else name])
        # every step (a difference, abs, max, a product, a square) is one correctly rounded float64 operation in
        # numpy as in torch, and JSON keeps a float's repr: the same bits
        np.testing.assert_array_equal(np.array(summary["splits"][name]["eps_add"]), want, err_msg=name)
    for name in sv.SPLITS:  # the script's spread is over every record; the model grid keeps every K-th (these
        s = truth["splits"][name]  # smooth trajectories keep more than half of each spread on a 0.2 s grid)
        spread = np.array([[s["spread"][m["name"]][x] for x in sv.STATES] for m in s["maneuvers"]])
        assert (spread_on_grid(s) <= spread).all() and (spread_on_grid(s) >= 0.5 * spread).all(), name
    assert eps_add(truth["splits"]["test"]).min() == FLOOR  # a state that does not spread: the floor is used


def test_the_nominal_baseline_is_the_truths_nominal_trajectory_in_that_tube(run):
    _, truth, _, summary = run
    nominal = candidate(summary, "nominal ODE")["scores"]
    tubes = {name: eps_add(truth["splits"]["train" if name == "holdout_vectors" else name]) for name in sv.SPLITS}
    for name in sv.SPLITS:
        s = truth["splits"][name]
        x, _ = on_grid(s)
        pred = np.broadcast_to(x[:, s["nominal_index"]:s["nominal_index"] + 1], x.shape)
        want = levels(pred, x, tubes[name], s["roles"])
        # q sums 12 terms, in another order than torch's: a few ulps of s
        assert_levels(nominal[name], want, rtol=1e-13)
    assert nominal["test"]["epsilon"] == pytest.approx(3.18448, rel=1e-5)  # the figure this seed gives


def test_the_exported_predictor_flies_the_test_maneuvers_to_its_reported_levels(run):
    root, truth, result, summary = run
    assert result.selected is not None and summary["selected"] == result.selected.name == "TS physical C=1"
    chosen = candidate(summary, "TS physical C=1")
    assert chosen["adequate"] is True
    predictor = torch.jit.load(str(root / "run" / summary["predictor"]["torchscript"]))
    assert predictor.dt == pytest.approx(K * truth["record_step"], rel=1e-12)
    s = truth["splits"]["test"]
    x, u = on_grid(s)
    M, W = x.shape[:2]
    p = np.broadcast_to(s["params"][None], (M, W, s["params"].shape[1]))
    # every test maneuver from the true x(0) on its recorded commands, the closed loop (zigzag_10) included: the
    # data has no law table, so the run replays it on its commands too
    with torch.no_grad():
        flown = predictor.rollout(torch.from_numpy(x[:, :, 0].reshape(M * W, 12).copy()),
                                  torch.from_numpy(u.reshape(M * W, *u.shape[2:]).copy()),
                                  torch.from_numpy(p.reshape(M * W, -1).copy()))
    pred = flown[:, :, :12].numpy().reshape(x.shape)
    assert np.isfinite(pred).all()
    want = levels(pred, x, eps_add(s), s["roles"])
    # the run flies the same model (its TorchScript twin), maybe in other batch blocks: a rounding difference
    # grows over the 200 steps of a rollout; 1e-9 of s is far above that and far below any modelling difference
    assert_levels(chosen["scores"]["test"], want, rtol=1e-9)
    assert summary["final"]["epsilon_level"] == pytest.approx(want["epsilon"], rel=1e-9)
    assert predictor.epsilon_level == pytest.approx(want["epsilon"], rel=1e-9)
    # the verdict: per test maneuver the model's level over the nominal trajectory's (about 6.09 / 1.44 here)
    nominal = levels(np.broadcast_to(x[:, s["nominal_index"]:s["nominal_index"] + 1], x.shape), x, eps_add(s),
                     s["roles"])["per_maneuver"]
    ratio = (want["per_maneuver"] / nominal).max()
    assert summary["verdict"]["worst_ratio_to_nominal"] == pytest.approx(ratio, rel=1e-9)
    assert summary["verdict"]["useful"] is bool(ratio < 1 and want["epsilon"] < nominal.max())
    assert [m["closed_loop"] for m in s["maneuvers"]] == [False, True, False]


def test_the_report_says_what_came_from_csv_and_what_could_not_be_done(run):
    root, truth, _, summary = run
    report = (root / "run" / RUN_FILES["report"]).read_text()
    assert "read from CSV dataset folders" in report and "neurofuzzy's simulator is not used" in report
    for name in sv.SPLITS:
        assert f"`{name}` {Path(truth['splits'][name]['folder']).resolve()}" in report, name
    without = summary["source"]["without_a_simulator"]
    assert any("physics-structured" in w for w in without) and any("eq. 8" in w for w in without)
    assert any("nominal ODE" in w and "recorded trajectory" in w for w in without)
    for line in without:
        assert line in report, line
    # every split of the second vehicle has a closed loop: all four are named as replayed
    replayed = next(w for w in without if "replayed on their recorded commands" in w)
    closed = [n for n in sv.SPLITS if any(m["closed_loop"] for m in truth["splits"][n]["maneuvers"])]
    assert closed == list(sv.SPLITS) and ", ".join(closed) in replayed
    assert "sampled, not searched" in report


def test_check_run_reproduces_the_runs_claims(run):
    root = run[0]
    res = subprocess.run([sys.executable, str(ROOT / "experiments" / "check_run.py"), str(root / "run")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "BAD" not in res.stdout, res.stdout[-3000:] + res.stderr[-2000:]
