"""The compiled physics predictor (neurofuzzy.export.compiled) equals the torch model it was generated from.

Two models: the default fuzzy vector (z_g nonlinear in the forces, C_d, CL_δs, CL_δr linear; one knot per side) and
one with fuzzy actuator coefficients (T_n, δ_max: read from p) and two knots per side. Random states, commands
beyond the saturation, p on the knots, inside and outside the support; the loader in a process where neurofuzzy
cannot be imported. Skipped without a C compiler."""

from __future__ import annotations

import ctypes
import math

import pytest
import torch

from neurofuzzy.dynamics import remus100
from neurofuzzy.export.compiled import compile_physics_predictor, load_compiled_predictor
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config
from tests.export.blocked import run_without_package

F64 = torch.float64
RTOL, ATOL = 1e-10, 1e-11
DELTA_MAX = remus100()["delta_max"]
DEFAULT = dict(names=("z_g", "C_d", "CL_delta_s", "CL_delta_r"), lower=(0.016, 0.357, 0.63, 0.45),
               nominal=(0.02, 0.42, 0.7, 0.5), upper=(0.024, 0.483, 0.77, 0.55))
ACTUATED = dict(names=("z_g", "C_d", "CL_delta_r", "T_n", "delta_max"), lower=(0.016, 0.357, 0.45, 0.8, 0.9 * DELTA_MAX),
                nominal=(0.02, 0.42, 0.5, 1.0, DELTA_MAX), upper=(0.024, 0.483, 0.55, 1.3, 1.1 * DELTA_MAX), knots=2)


def _model(spec: dict) -> PhysicsFuzzyModel:
    return PhysicsFuzzyModel(model_config(vehicle=remus100().to_dict(), n_rules=1, dt=0.1, **spec))


@pytest.fixture(scope="module", params=["default", "actuated"])
def compiled(request, tmp_path_factory):
    """(model, the loaded compiled predictor, its path)."""
    model = _model(DEFAULT if request.param == "default" else ACTUATED)
    path = compile_physics_predictor(model, tmp_path_factory.mktemp(request.param) / "predictor.so", verbose=False)
    if path is None:
        pytest.skip("no working C compiler")
    return model, load_compiled_predictor(path), path


def _inputs(model: PhysicsFuzzyModel, b: int, t: int, seed: int = 0):
    """x (b, 15), commands (b, t, 3) partly beyond the saturation, p: knots, inside and outside the support."""
    g = torch.Generator().manual_seed(seed)
    span = torch.tensor([5, 5, 5, 0.5, 0.5, 3.1, 1.0, 0.3, 0.3, 0.5, 0.5, 0.5, 0.3, 0.3, 0.0], dtype=F64)
    x = (2 * torch.rand(b, 15, generator=g, dtype=F64) - 1) * span
    x[:, 6] += 1.3
    x[:, 14] = 1500.0 * torch.rand(b, generator=g, dtype=F64)
    u = (2 * torch.rand(b, t, 3, generator=g, dtype=F64) - 1) * torch.tensor([0.5, 0.5, 1.0], dtype=F64)
    u[..., 2] = -300.0 + 2100.0 * torch.rand(b, t, generator=g, dtype=F64)  # -300 ... 1800 rpm, n_max 1525
    ph = model.physics
    dev = 3.2 * torch.rand(b, model.n_params, generator=g, dtype=F64) - 1.6  # δ in [-1.6, 1.6]
    knots = torch.tensor([-1.0, -0.5, 0.0, 0.5, 1.0, -1.0, 1.0, 0.0, -0.25], dtype=F64)[:b, None]
    dev[:knots.shape[0]] = knots  # rows on the knots (the segments' ends)
    p = ph.p_nominal + torch.where(dev >= 0, dev * ph.p_up, dev * ph.p_down)
    return x, u, p


def test_rollout_equals_the_torch_model(compiled):
    model, pred, _ = compiled
    x, u, p = _inputs(model, 24, 30)
    with torch.no_grad():
        for x0 in (x, x[:, :12]):
            torch.testing.assert_close(pred.rollout(x0, u, p), model.rollout(x0, u, p), rtol=RTOL, atol=ATOL)


def test_step_equals_the_torch_model(compiled):
    model, pred, _ = compiled
    x, u, p = _inputs(model, 40, 1, seed=1)
    with torch.no_grad():
        for x0 in (x, x[:, :12]):
            torch.testing.assert_close(pred.step(x0, u[:, 0], p), model.step(x0, u[:, 0], p), rtol=RTOL, atol=ATOL)


def test_substeps_and_threads(tmp_path):
    """substeps = 3 (the actuator decays and RK4 steps of Δτ/3) and the batch split over threads."""
    model = PhysicsFuzzyModel(model_config(vehicle=remus100().to_dict(), n_rules=1, dt=0.2, substeps=3, **DEFAULT))
    path = compile_physics_predictor(model, tmp_path / "sub.so", verbose=False)
    if path is None:
        pytest.skip("no working C compiler")
    x, u, p = _inputs(model, 37, 12, seed=2)
    with torch.no_grad():
        ref = model.rollout(x[:, :12], u, p)
    for threads in (1, 3):
        got = load_compiled_predictor(path, threads=threads).rollout(x[:, :12], u, p)
        torch.testing.assert_close(got, ref, rtol=RTOL, atol=ATOL)


def test_loads_without_neurofuzzy(compiled, tmp_path):
    """The loader written beside the library, in a process where neurofuzzy cannot be imported."""
    model, _, path = compiled
    x, u, p = _inputs(model, 9, 20, seed=3)
    with torch.no_grad():
        ref = {"rollout": model.rollout(x[:, :12], u, p), "step": model.step(x, u[:, 0], p)}
    torch.save({"x": x, "u": u, "p": p, **ref}, tmp_path / "case.pt")
    out = run_without_package("""
        import importlib.util, json, sys
        import torch
        spec = importlib.util.spec_from_file_location("loader", sys.argv[1])
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        pred = mod.load_compiled_predictor(sys.argv[2])
        case = torch.load(sys.argv[3], weights_only=True)
        roll = pred.rollout(case["x"][:, :12], case["u"], case["p"])
        step = pred.step(case["x"], case["u"][:, 0], case["p"])
        rel = lambda a, b: float(((a - b).abs() / (b.abs() + 1e-6)).max())
        print(json.dumps({"rollout": rel(roll, case["rollout"]), "step": rel(step, case["step"]),
                          "shape": list(roll.shape), "names": pred.metadata["param_names"]}))
    """, str(path.with_name(f"{path.stem}_loader.py")), str(path), str(tmp_path / "case.pt"))
    assert out["shape"] == [9, 21, 15]
    assert out["names"] == list(model.config.param_names)
    assert out["rollout"] < 1e-10 and out["step"] < 1e-10, out


def test_metadata_and_bad_inputs(compiled):
    model, pred, path = compiled
    meta = pred.metadata
    assert meta["param_names"] == list(model.config.param_names) and meta["dt"] == model.dt
    assert meta["n_states"] == 15 and meta["knots"] == model.config.knots
    x, u, p = _inputs(model, 3, 2)
    with pytest.raises(ValueError, match=r"p must have shape"):
        pred.rollout(x, u, p[:, :-1])
    with pytest.raises(ValueError, match=r"u must have shape"):
        pred.rollout(x, u[:, :0], p)
    lib = ctypes.CDLL(str(path))
    lib.nf_rollout.argtypes = [ctypes.c_int64] * 3 + [ctypes.c_void_p] * 4
    out = torch.empty(3, 3, 15, dtype=F64)
    assert lib.nf_rollout(3, 2, 13, x.data_ptr(), u.data_ptr(), p.data_ptr(), out.data_ptr()) == -1
    assert lib.nf_n_params() == model.n_params


def test_nan_parameters_give_nan_rows(compiled):
    model, pred, _ = compiled
    x, u, p = _inputs(model, 2, 3)
    p[1, 0] = math.nan
    got = pred.rollout(x, u, p)
    assert torch.isfinite(got[0]).all() and torch.isnan(got[1, 1:]).any()


def test_refuses_active_rules_and_other_models(tmp_path):
    model = _model(DEFAULT)
    with torch.no_grad():
        model.anfis.consequent.add_(1e-3)
    with pytest.raises(ValueError, match="without active rules"):
        compile_physics_predictor(model, tmp_path / "ruled.so")
    with pytest.raises(ValueError, match="PhysicsFuzzyModel"):
        compile_physics_predictor(torch.nn.Linear(2, 2), tmp_path / "linear.so")
    assert not (tmp_path / "ruled.so").exists()


def test_without_a_compiler(tmp_path, monkeypatch):
    """As the kernels: no build gives None, or a clear error when the caller requires it."""
    monkeypatch.setenv("NEUROFUZZY_NO_KERNEL", "1")
    model = _model(DEFAULT)
    assert compile_physics_predictor(model, tmp_path / "p.so") is None
    with pytest.raises(RuntimeError, match="C compiler"):
        compile_physics_predictor(model, tmp_path / "p.so", required=True)


def test_predict_runs_its_rollouts_on_the_compiled_predictor_beside_the_ts(tmp_path):
    """``neurofuzzy predict RUN_DIR`` with predictor_compiled.so beside predictor.ts rolls out (the main rollout
    and the α-tube) on the compiled predictor and says so; the table equals the one from predictor.ts alone to
    rounding."""
    import dataclasses
    import subprocess
    import sys

    import numpy as np

    from neurofuzzy.dynamics import CONTROL_NAMES
    from neurofuzzy.export import FuzzyPredictor, save_torchscript
    from neurofuzzy.tms.actuators import MODEL_STATE_NAMES

    model = _model(DEFAULT)
    model = PhysicsFuzzyModel(dataclasses.replace(model.config, rules_active=False))
    pred = FuzzyPredictor(model, fuzzy_lower=DEFAULT["lower"], fuzzy_nominal=DEFAULT["nominal"],
                          fuzzy_upper=DEFAULT["upper"], state_names=MODEL_STATE_NAMES, control_names=CONTROL_NAMES,
                          param_names=DEFAULT["names"], dt=0.1, epsilon_level=0.01, epsilon_star=0.25,
                          rules=1).eval()
    run, alone = tmp_path / "run", tmp_path / "alone"
    run.mkdir(), alone.mkdir()
    save_torchscript(pred, run / "predictor.ts")
    save_torchscript(pred, alone / "predictor.ts")
    if compile_physics_predictor(model, run / "predictor_compiled.so", verbose=False) is None:
        pytest.skip("no working C compiler")
    lines = ["time,delta_r,delta_s,n"] + [f"{k / 10:g},{0.1 if k > 20 else 0.0},-0.05,1100" for k in range(60)]
    (tmp_path / "c.csv").write_text("\n".join(lines + ["6,0,0,0"]) + "\n")

    def predict(src, out):
        done = subprocess.run([sys.executable, "-m", "neurofuzzy", "predict", str(src), str(tmp_path / "c.csv"),
                               "--x0", "z=10,u=1.3", "--alpha", "0,1", "--out", str(out)],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        return done.stdout, np.genfromtxt(out, delimiter=",", names=True)

    said, fast = predict(run, tmp_path / "a.csv")
    plain, slow = predict(alone / "predictor.ts", tmp_path / "b.csv")
    assert "rollouts on predictor_compiled.so" in said and "compiled" not in plain
    assert fast.dtype.names == slow.dtype.names
    for name in fast.dtype.names:
        assert np.allclose(fast[name], slow[name], rtol=1e-10, atol=1e-9), name
