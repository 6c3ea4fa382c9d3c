"""The exported predictor: eager vs TorchScript vs torch.export, in this process and in one without neurofuzzy."""

import json

import pytest
import torch

from neurofuzzy.export import FuzzyPredictor, box_points, load_predictor, save_program, save_torchscript
from neurofuzzy.tms import DynamicModelConfig, FuzzyDynamicModel
from tests.export.blocked import run_without_package

N_X, N_U, N_P = 4, 2, 3


def _model(seed: int = 0) -> FuzzyDynamicModel:
    torch.manual_seed(seed)
    model = FuzzyDynamicModel(DynamicModelConfig(n_states=N_X, n_controls=N_U, n_params=N_P, n_rules=3,
                                                 premise_states=(0, 1), dt=0.5), dtype=torch.float64)
    with torch.no_grad():  # a random, non-trivial map
        for prm in model.parameters():
            prm.copy_(0.3 * torch.randn_like(prm))
    return model


def _predictor() -> FuzzyPredictor:
    return FuzzyPredictor(_model(), fuzzy_lower=[0.8, 1.0, -0.2], fuzzy_nominal=[1.0, 2.0, 0.0],
                          fuzzy_upper=[1.1, 3.0, 0.1], state_names=["a", "b", "c", "d"], control_names=["u1", "u2"],
                          param_names=["k", "m", "c"], dt=0.5, epsilon_level=0.02, epsilon_star=0.05, rules=3)


def _inputs(b: int = 5, t: int = 7):
    g = torch.Generator().manual_seed(1)
    return (torch.randn(b, N_X, generator=g, dtype=torch.float64), torch.randn(b, t, N_U, generator=g,
            dtype=torch.float64), torch.tensor([1.0, 2.0, 0.0], dtype=torch.float64) + 0.05 * torch.randn(b, N_P,
            generator=g, dtype=torch.float64))


def test_box_points_centre_first_and_corners():
    pts = box_points(3)
    assert pts.shape == (9, 3)
    assert torch.equal(pts[0], torch.zeros(3))
    assert set(map(tuple, pts[1:].tolist())) == {(a, b, c) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)}


def test_alpha_points_lie_in_alpha_cuts_and_tubes_nest():
    pred = _predictor()
    alphas = torch.tensor([0.0, 0.5, 1.0], dtype=torch.float64)
    pts = pred.alpha_points(alphas)
    for i, a in enumerate(alphas.tolist()):
        lo, hi = pred.alpha_cut(a)
        assert bool((pts[i] >= lo - 1e-15).all() and (pts[i] <= hi + 1e-15).all())
        # corners reach the cut's end points
        assert torch.allclose(pts[i].amin(0), lo) and torch.allclose(pts[i].amax(0), hi)
    assert torch.allclose(pts[2], pred.fuzzy_nominal.expand_as(pts[2]))  # α = 1: the nominal only
    x0, u, _ = _inputs()
    lower, upper = pred.alpha_tube(x0, u, alphas)
    assert lower.shape == upper.shape == (5, 3, 8, N_X)
    assert bool((lower <= upper).all())
    # nested: a higher α never gives a wider band
    assert bool((lower[:, 1:] >= lower[:, :-1] - 1e-12).all() and (upper[:, 1:] <= upper[:, :-1] + 1e-12).all())
    # α = 1 collapses onto the nominal rollout
    nominal = pred.rollout(x0, u, pred.fuzzy_nominal.expand(5, N_P))
    assert torch.allclose(lower[:, 2], nominal) and torch.allclose(upper[:, 2], nominal)


def test_bad_fuzzy_specs_are_refused():
    with pytest.raises(ValueError, match="p' <= p0 <= p''"):
        FuzzyPredictor(_model(), fuzzy_lower=[1.2, 1, 0], fuzzy_nominal=[1, 2, 0], fuzzy_upper=[2, 3, 1],
                       state_names="abcd", control_names=["u1", "u2"], param_names="kmc", dt=0.5,
                       epsilon_level=0.0, epsilon_star=1.0, rules=3)
    with pytest.raises(ValueError, match="3 entries"):
        FuzzyPredictor(_model(), fuzzy_lower=[1, 1], fuzzy_nominal=[1, 2], fuzzy_upper=[2, 3],
                       state_names="abcd", control_names=["u1", "u2"], param_names="kmc", dt=0.5,
                       epsilon_level=0.0, epsilon_star=1.0, rules=3)


def test_files_load_without_the_package_and_equal_eager(tmp_path):
    pred = _predictor()
    ts = save_torchscript(pred, tmp_path / "p.ts")
    pt2 = save_program(pred, tmp_path / "p.pt2", horizon=7)
    x0, u, p = _inputs()
    alphas = torch.tensor([0.0, 0.5, 1.0], dtype=torch.float64)
    with torch.no_grad():
        eager = pred(x0, u, p)
        eager_step = pred.step(x0, u[:, 0], p)
        lo, hi = pred.alpha_tube(x0, u, alphas)
    # in this process
    scripted, ts_meta = load_predictor(ts)
    program, meta = load_predictor(pt2)
    with torch.no_grad():
        assert torch.equal(scripted.rollout(x0, u, p), eager)
        assert torch.allclose(program(x0, u, p), eager, rtol=0, atol=1e-12)
    assert ts_meta == pred.metadata() == json.loads(scripted.metadata_json)
    assert meta["export_horizon"] == 7 and meta["param_names"] == ["k", "m", "c"]
    assert json.loads(scripted.metadata_json)["fuzzy"]["m"] == [1.0, 2.0, 3.0]
    # in a process where neurofuzzy cannot be imported
    torch.save({"x0": x0, "u": u, "p": p, "alphas": alphas}, tmp_path / "inputs.pt")
    out = run_without_package("""
        import json, sys, torch
        ts, pt2, inputs, outp = sys.argv[1:5]
        d = torch.load(inputs, weights_only=True)
        m = torch.jit.load(ts)
        extra = {"metadata.json": ""}
        prog = torch.export.load(pt2, extra_files=extra)
        with torch.no_grad():
            r = m.rollout(d["x0"], d["u"], d["p"])
            s = m.step(d["x0"], d["u"][:, 0], d["p"])
            lo, hi = m.alpha_tube(d["x0"], d["u"], d["alphas"])
            e = prog.module()(d["x0"], d["u"], d["p"])
        torch.save({"r": r, "s": s, "lo": lo, "hi": hi, "e": e}, outp)
        print(json.dumps({"p_dim": m.p_dim, "dt": m.dt, "names": list(m.state_names),
                          "meta": json.loads(extra["metadata.json"])["epsilon_star"]}))
    """, str(ts), str(pt2), str(tmp_path / "inputs.pt"), str(tmp_path / "out.pt"))
    assert out == {"p_dim": 3, "dt": 0.5, "names": ["a", "b", "c", "d"], "meta": 0.05}
    res = torch.load(tmp_path / "out.pt", weights_only=True)
    assert torch.equal(res["r"], eager) and torch.equal(res["s"], eager_step)
    assert torch.equal(res["lo"], lo) and torch.equal(res["hi"], hi)
    assert torch.allclose(res["e"], eager, rtol=0, atol=1e-12)


def test_foreign_files_are_refused(tmp_path):
    bad = tmp_path / "bad.ts"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="bad.ts: not an exported predictor"):
        load_predictor(bad)
    bad.rename(tmp_path / "bad.pt2")
    with pytest.raises(ValueError, match="bad.pt2: not an exported predictor"):
        load_predictor(tmp_path / "bad.pt2")
    with pytest.raises(ValueError, match=r"unknown predictor file kind '\.pt'; expected \.ts .* or \.pt2"):
        load_predictor(tmp_path / "x.pt")
