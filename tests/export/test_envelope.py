"""The predictor's training envelope: buffers, metadata, in_envelope / envelope_violations eager and scripted."""

import json
import math

import pytest
import torch

from neurofuzzy.export import FuzzyPredictor, load_predictor, save_program, save_torchscript
from tests.export.blocked import run_without_package
from tests.export.test_predictor import N_U, N_X, _inputs, _model

INF = math.inf


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _predictor(envelope=None) -> FuzzyPredictor:
    return FuzzyPredictor(_model(), fuzzy_lower=[0.8, 1.0, -0.2], fuzzy_nominal=[1.0, 2.0, 0.0],
                          fuzzy_upper=[1.1, 3.0, 0.1], state_names=["a", "b", "c", "d"], control_names=["u1", "u2"],
                          param_names=["k", "m", "c"], dt=0.5, epsilon_level=0.02, epsilon_star=0.05, rules=3,
                          envelope=envelope)


def _rollout_with_envelope():
    """A rollout, and an envelope that is exactly its range (so every point is inside, some on the boundary)."""
    x0, u, p = _inputs(b=3, t=9)
    with torch.no_grad():
        traj = _predictor().rollout(x0, u, p)  # (batch, time + 1, state)
    xs = traj[:, :-1]  # (batch, time, state): the state each control acts on
    env = {"state_lo": xs.amin((0, 1)).tolist(), "state_hi": xs.amax((0, 1)).tolist(),
           "control_lo": u.amin((0, 1)).tolist(), "control_hi": u.amax((0, 1)).tolist()}
    return _predictor(env), xs, u, p, x0


def test_trajectory_inside_is_all_true_and_one_control_outside_flags_exactly_its_times():
    pred, xs, u, _, _ = _rollout_with_envelope()
    assert pred.has_envelope
    inside = pred.in_envelope(xs, u)
    assert inside.dtype == torch.bool and inside.shape == (3, 9) and bool(inside.all())
    width = pred.control_hi[1] - pred.control_lo[1]
    moved = u.clone()
    moved[1, [2, 6], 1] = pred.control_hi[1] + 0.01 * width  # control u2 just above its range at two times
    expect = torch.ones(3, 9, dtype=torch.bool)
    expect[1, [2, 6]] = False
    assert torch.equal(pred.in_envelope(xs, moved), expect)
    viol = pred.envelope_violations(xs, moved)
    assert viol.shape == (3, 9, N_X + N_U)
    assert viol.nonzero().tolist() == [[1, 2, N_X + 1], [1, 6, N_X + 1]]  # only u2, only there
    # a margin of 2 % of the width takes the 1 % excursion back in; a negative margin pushes boundary points out
    assert bool(pred.in_envelope(xs, moved, 0.02).all())
    assert not bool(pred.in_envelope(xs, u, -0.01).all())
    nan = xs.clone()
    nan[0, 4, 0] = float("nan")
    assert torch.equal(pred.in_envelope(nan, u)[0], torch.arange(9) != 4)  # NaN is never inside


def test_scripted_saved_loaded_agrees_with_eager(tmp_path):
    pred, xs, u, _, _ = _rollout_with_envelope()
    moved = u.clone()
    moved[0, 3, 0] = pred.control_lo[0] - 1.0
    scripted, _ = load_predictor(save_torchscript(pred, tmp_path / "p.ts"))
    assert scripted.has_envelope and torch.equal(scripted.control_hi, pred.control_hi)
    for margin in (0.0, 0.1, -0.05):
        assert torch.equal(scripted.in_envelope(xs, moved, margin), pred.in_envelope(xs, moved, margin))
        assert torch.equal(scripted.envelope_violations(xs, moved, margin),
                           pred.envelope_violations(xs, moved, margin))
    assert torch.equal(scripted.in_envelope(xs, moved), pred.in_envelope(xs, moved))  # default margin
    # and in a process where neurofuzzy cannot be imported
    torch.save({"x": xs, "u": moved}, tmp_path / "inputs.pt")
    out = run_without_package("""
        import json, sys, torch
        m = torch.jit.load(sys.argv[1])
        d = torch.load(sys.argv[2], weights_only=True)
        print(json.dumps({"inside": m.in_envelope(d["x"], d["u"]).tolist(),
                          "margin": m.in_envelope(d["x"], d["u"], 0.5).tolist(),
                          "viol": m.envelope_violations(d["x"], d["u"]).tolist()}))
    """, str(tmp_path / "p.ts"), str(tmp_path / "inputs.pt"))
    assert out["inside"] == pred.in_envelope(xs, moved).tolist()
    assert out["margin"] == pred.in_envelope(xs, moved, 0.5).tolist()
    assert out["viol"] == pred.envelope_violations(xs, moved).tolist()


def test_rollout_is_unchanged_by_the_envelope():
    pred, _, _, p, x0 = _rollout_with_envelope()
    _, u, _ = _inputs(b=3, t=9)
    with torch.no_grad():
        assert torch.equal(pred.rollout(x0, u, p), _predictor().rollout(x0, u, p))
        assert pred.rollout(x0, u, p).shape == (3, 10, N_X)


def test_metadata_and_buffers_hold_the_envelope_with_inf_as_null(tmp_path):
    env = {"state_lo": [-1.0, -INF, 0.0, -2.0], "state_hi": [1.0, 2.0, INF, 2.0], "control_lo": [0.0, -1.0],
           "control_hi": [1.0, 1.0]}
    pred = _predictor(env)
    meta = json.loads(pred.metadata_json)
    assert meta["envelope"] == {"state_names": ["a", "b", "c", "d"], "control_names": ["u1", "u2"],
                                "state_lo": [-1.0, None, 0.0, -2.0], "state_hi": [1.0, 2.0, None, 2.0],
                                "control_lo": [0.0, -1.0], "control_hi": [1.0, 1.0]}
    assert "Infinity" not in pred.metadata_json  # strict JSON
    assert pred.state_lo.dtype == torch.float64 and pred.state_lo[1] == -INF and pred.state_hi[2] == INF
    assert set(pred.state_dict()) >= {"state_lo", "state_hi", "control_lo", "control_hi"}
    # a half-infinite range takes no margin (w = 0): c = 1e9 is inside, c = -0.5 is out whatever the margin
    x = torch.tensor([[[0.0, -1e9, 1e9, 0.0], [0.0, 0.0, -0.5, 0.0]]], dtype=torch.float64)
    u = torch.zeros(1, 2, 2, dtype=torch.float64)
    assert pred.in_envelope(x, u, 1.0).tolist() == [[True, False]]
    # the torch.export program (forward = rollout only) still exports and carries the envelope in its metadata
    program, pmeta = load_predictor(save_program(pred, tmp_path / "p.pt2", horizon=4))
    assert pmeta["envelope"] == meta["envelope"]
    x0, u4, p = _inputs(b=2, t=4)
    with torch.no_grad():
        assert torch.allclose(program(x0, u4, p), pred.rollout(x0, u4, p), rtol=0, atol=1e-12)


def test_without_an_envelope_everything_is_inside():
    pred = _predictor()
    assert not pred.has_envelope and json.loads(pred.metadata_json)["envelope"] is None
    assert bool((pred.state_lo == -INF).all() and (pred.control_hi == INF).all())
    x, u = 1e30 * torch.randn(2, 5, N_X, dtype=torch.float64), torch.randn(2, 5, N_U, dtype=torch.float64)
    assert bool(pred.in_envelope(x, u).all()) and bool(pred.in_envelope(x, u, 0.5).all())


@pytest.mark.parametrize("env,pattern", [
    ({"state_lo": [0] * 4, "state_hi": [1] * 4, "control_lo": [0] * 2}, r"missing \['control_hi'\]"),
    ({"state_lo": [0] * 4, "state_hi": [1] * 4, "control_lo": [0] * 2, "control_hi": [1] * 2, "x": [0]},
     r"unknown \['x'\]"),
    ({"state_lo": [0] * 3, "state_hi": [1] * 4, "control_lo": [0] * 2, "control_hi": [1] * 2},
     "state_lo/state_hi must each have 4 entries"),
    ({"state_lo": [0] * 4, "state_hi": [1] * 4, "control_lo": [0, 2], "control_hi": [1, 1]},
     r"control_lo exceeds control_hi for controls at indices \[1\]"),
    ({"state_lo": [0] * 4, "state_hi": [1, 1, float("nan"), 1], "control_lo": [0] * 2, "control_hi": [1] * 2},
     "contain NaN"),
])
def test_bad_envelopes_are_refused(env, pattern):
    with pytest.raises(ValueError, match=pattern):
        _predictor(env)


def test_shape_mismatch_is_refused_eager_and_scripted(tmp_path):
    pred, xs, u, _, _ = _rollout_with_envelope()
    traj = torch.cat([xs, xs[:, -1:]], dim=1)  # (batch, time + 1, state): a whole rollout, one too long
    with pytest.raises(ValueError, match=r"pass traj\[:, :-1\] and u"):
        pred.in_envelope(traj, u)
    scripted, _ = load_predictor(save_torchscript(pred, tmp_path / "p.ts"))
    with pytest.raises(torch.jit.Error, match=r"pass traj\[:, :-1\] and u"):  # what TorchScript makes of it
        scripted.in_envelope(traj, u)
    with pytest.raises(ValueError, match=r"x must have the predictor's 4 states last and u its 2 controls; got "
                                         r"\(3, 9, 2\) and \(3, 9, 2\)"):
        pred.in_envelope(xs[..., :2], u)
