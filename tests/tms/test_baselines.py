"""ARX and MLP baselines: exact recovery of a known heading-frame linear system, invariances, training, export."""

import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from neurofuzzy.tms import TrajectoryData
from neurofuzzy.tms.baselines import (REGRESSOR_STATES, ARXModel, BaselineConfig, MLPModel, fit_arx, fit_mlp,
                                      init_mlp, mlp_width)
from neurofuzzy.train import load_checkpoint, save_checkpoint

DT = 0.1


def _truth(n_params=2, seed=0):
    """A known ARX system in physical units: Δʰ = A s + B u + C p + d, s = [φ, θ, u, v, w, p, q, r] (8 states),
    Δʰ the increment with [Δx, Δy] in the heading frame. The 8 dynamic states are stable (I + A_ss contracts);
    x, y, z, ψ are driven by them and never fed back."""
    rng = np.random.default_rng(seed)
    a = 0.02 * rng.standard_normal((12, 8))
    a[np.array(REGRESSOR_STATES)] += -0.2 * np.eye(8)  # s(τ+1) = (I + A_ss) s + ...: contracting
    a[0, 2] += DT  # Δx_heading ≈ u dt
    a[5, 7] += DT  # Δψ ≈ r dt
    b = 0.05 * rng.standard_normal((12, 3))
    c = 0.05 * rng.standard_normal((12, n_params))
    d = 0.01 * rng.standard_normal(12)
    d[5] += 0.03  # the vehicle keeps turning, so the heading (and the rotation) sweeps a range
    return a, b, c, d


def _ref_step(truth, x, u, p):
    """The known system's step (numpy, float64), written apart from the code under test."""
    a, b, c, d = truth
    dh = x[:, list(REGRESSOR_STATES)] @ a.T + u @ b.T + p @ c.T + d  # (batch, 12), xy in the heading frame
    cs, sn = np.cos(x[:, 5]), np.sin(x[:, 5])
    dx = cs * dh[:, 0] - sn * dh[:, 1]
    dy = sn * dh[:, 0] + cs * dh[:, 1]
    return x + np.concatenate([dx[:, None], dy[:, None], dh[:, 2:]], axis=1)


def _data(truth, q=6, steps=80, seed=1, const_rpm=False):
    rng = np.random.default_rng(seed)
    n_params = truth[2].shape[1]
    p = rng.uniform(-1, 1, (q, n_params))
    u = rng.uniform(-1, 1, (q, steps, 3))
    if const_rpm:
        u[:, :, 2] = 0.5
    x = np.zeros((q, steps + 1, 12))
    x[:, 0] = rng.uniform(-1, 1, (q, 12))
    x[:, 0, list(REGRESSOR_STATES)] *= 0.2  # near the steady spread: no transient beyond the 6σ state clamp
    x[:, 0, 5] = rng.uniform(-math.pi, math.pi, q)
    for k in range(steps):
        x[:, k + 1] = _ref_step(truth, x[:, k], u[:, k], p)
    t = DT * np.arange(steps + 1)
    return TrajectoryData(*(torch.tensor(v) for v in (t, x, u, p)))


@pytest.fixture(scope="module")
def linear():
    truth = _truth()
    return truth, _data(truth)


@pytest.mark.parametrize("ridge, const_rpm, tol", [
    # the relative ridge λ = 1e-8 · mean diag ΦᵀΦ biases Θ by ~1e-8 / λ_min(ΦᵀΦ / N) ≈ 2e-6 (λ_min ≈ 0.005 here:
    # sway is weakly excited), times s_Δ ≈ 0.1 in physical units
    (1e-8, False, 1e-6),
    (0.0, False, 1e-10),  # no ridge: only the float64 solve's rounding is left
    (0.0, True, 1e-10),  # a constant control (rpm): singular normal equations, min-norm least squares
])
def test_arx_recovers_known_linear_system(ridge, const_rpm, tol):
    truth = _truth()
    data = _data(truth, const_rpm=const_rpm)
    model = fit_arx(data, ridge=ridge)
    assert model.dt == pytest.approx(DT) and model.num_parameters() == 12 * (8 + 3 + 2 + 1)
    rng = np.random.default_rng(5)  # new points inside the data's range (where the map is linear, κ and b unmet)
    x = data.states[:, 1:].reshape(-1, 12).numpy()[rng.choice(6 * 80, 100)]
    x[:, :3] += rng.uniform(-50, 50, (100, 3))  # anywhere, any heading: the map does not read them
    x[:, 5] = rng.uniform(-4, 4, 100)
    u = rng.uniform(-1, 1, (100, 3))
    if const_rpm:
        u[:, 2] = 0.5
    p = rng.uniform(-1, 1, (100, 2))
    got = model.step(*(torch.tensor(v) for v in (x, u, p))).detach().numpy()
    np.testing.assert_allclose(got, _ref_step(truth, x, u, p), rtol=0, atol=tol)
    with torch.no_grad():
        roll = model.rollout(data.states[:, 0], data.controls, data.params)
    torch.testing.assert_close(roll, data.states, rtol=0, atol=10 * tol)  # 80 steps accumulate the error


def _rotate(traj, alpha, shift):
    """The same motion seen after turning the world by α about the origin and translating it by ``shift``."""
    c, s = math.cos(alpha), math.sin(alpha)
    out = traj.clone()
    out[..., 0] = c * traj[..., 0] - s * traj[..., 1] + shift[0]
    out[..., 1] = s * traj[..., 0] + c * traj[..., 1] + shift[1]
    out[..., 2] = traj[..., 2] + shift[2]
    out[..., 5] = traj[..., 5] + alpha
    return out


@pytest.mark.parametrize("kind", ["arx", "mlp"])
def test_heading_and_translation_invariance(linear, kind):
    _, data = linear
    model = fit_arx(data) if kind == "arx" else init_mlp(data, n_parameters=300)
    x0, u, p = data.states[:2, 0], data.controls[:2], data.params[:2]
    alpha, shift = 2.1, (30.0, -12.0, 5.0)
    with torch.no_grad():
        ref = model.rollout(x0, u, p)
        moved = model.rollout(_rotate(x0, alpha, shift), u, p)
    torch.testing.assert_close(moved, _rotate(ref, alpha, shift), rtol=0, atol=1e-9)
    assert float((ref[:, :, :2] - ref[:, :1, :2]).abs().max()) > 0.3  # the vehicle did move


def _one_step_mse(model, data):
    with torch.no_grad():
        x, xn = data.states[:, :-1].reshape(-1, 12), data.states[:, 1:].reshape(-1, 12)
        u = data.controls.reshape(-1, 3)
        p = data.params[:, None].expand(-1, data.n_steps, -1).reshape(-1, data.n_params)
        return float(((model.step(x, u, p) - xn) / (xn - x).std(0)).square().mean())


def test_mlp_trains_and_its_rollouts_stay_finite(linear):
    _, data = linear
    # 480 one-step rows: an epoch is 2 Adam steps here
    kw = {"n_parameters": 400, "seed": 3, "epochs": 100, "rollout_epochs": 2, "horizon": 10}
    start = init_mlp(data, n_parameters=400, seed=3)
    model = fit_mlp(data, **kw)
    assert model.config.hidden == mlp_width(8 + 3 + 2, 400) == 10
    assert model.num_parameters() == 10 * 10 + (13 + 14) * 10 + 12 == 382  # h² + (n_inputs + 14) h + 12
    torch.testing.assert_close(start.dx_scale, model.dx_scale, rtol=0, atol=0)
    assert _one_step_mse(model, data) < 0.5 * _one_step_mse(start, data)
    with torch.no_grad():
        y = model.rollout(data.states[:, 0], data.controls, data.params)
        y_start = start.rollout(data.states[:, 0], data.controls, data.params)
    assert torch.isfinite(y).all()
    assert float((y - data.states).square().mean()) < float((y_start - data.states).square().mean())
    again = fit_mlp(data, **kw)  # deterministic for a seed
    for a, b in zip(model.state_dict().values(), again.state_dict().values()):
        assert torch.equal(a, b)


def test_increments_are_bounded_whatever_the_weights(linear):
    _, data = linear
    model = init_mlp(data, n_parameters=200)
    with torch.no_grad():
        for w in model.parameters():
            w.mul_(1e4)
        x0 = data.states[:2, 0]
        y = model.rollout(x0, 1e6 * torch.ones(2, 300, 3, dtype=torch.float64), data.params[:2])
    assert torch.isfinite(y).all()
    bound = 300 * (model.dx_mean.abs() + model.increment_bound * model.dx_scale)  # per heading-frame state
    dxy = (y[:, -1, :2] - x0[:, :2]).norm(dim=1)
    assert (dxy <= bound[:2].norm() + 1e-9).all()
    assert ((y[:, -1, 2:] - x0[:, 2:]).abs() <= bound[2:] + 1e-9).all()


@pytest.mark.parametrize("kind", ["arx", "mlp"])
def test_scripted_matches_eager_and_payload_round_trips(linear, tmp_path, kind):
    _, data = linear
    model = fit_arx(data) if kind == "arx" else init_mlp(data, n_parameters=300, seed=1)
    cls = ARXModel if kind == "arx" else MLPModel
    x0, u, p = data.states[:3, 0], data.controls[:3, :20], data.params[:3]
    with torch.no_grad():
        y = model.rollout(x0, u, p)
        s = torch.jit.script(model)
        torch.testing.assert_close(s.rollout(x0, u, p), y, rtol=0, atol=0)
        torch.testing.assert_close(s.step(x0, u[:, 0], p), model(x0, u[:, 0], p), rtol=0, atol=0)
    s.save(str(tmp_path / "m.pt"))
    torch.save((x0, u, p, y), tmp_path / "io.pt")
    code = ("import sys, torch; sys.modules['neurofuzzy'] = None\n"
            f"m = torch.jit.load(r'{tmp_path / 'm.pt'}'); x0, u, p, y = torch.load(r'{tmp_path / 'io.pt'}')\n"
            "assert torch.equal(m.rollout(x0, u, p), y)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    torch.save(model.checkpoint_payload(), tmp_path / "payload.pt")
    again = cls.from_payload(torch.load(tmp_path / "payload.pt", weights_only=True))
    save_checkpoint(tmp_path / "ck.pt", model.checkpoint_payload(), kind="model")
    third = cls.from_payload(load_checkpoint(tmp_path / "ck.pt", kind="model"))
    for m in (again, third):
        assert m.config == model.config and m.num_parameters() == model.num_parameters()
        with torch.no_grad():
            assert torch.equal(m.rollout(x0, u, p), y)


def test_mlp_width_is_closest_parameter_count():
    for target in (1, 50, 210, 840, 3360, 10_000):
        h = mlp_width(15, target)
        count = lambda k: k * k + 29 * k + 12  # noqa: E731  (n_inputs = 15)
        assert h >= 1 and all(abs(count(h) - target) <= abs(count(k) - target) for k in range(1, 200))


def test_bad_inputs_raise_clear_errors(linear):
    _, data = linear
    with pytest.raises(ValueError, match=r"n_parameters must be >= 1, got 0"):
        fit_mlp(data, n_parameters=0)
    with pytest.raises(ValueError, match=r"n_parameters must be >= 1, got -5"):
        init_mlp(data, n_parameters=-5)
    with pytest.raises(ValueError, match=r"horizon must be in \[1, 80\]"):
        fit_mlp(data, n_parameters=100, horizon=81)
    small = TrajectoryData(data.t, data.states[:, :, :4], data.controls, data.params)
    with pytest.raises(ValueError, match=r"the baselines need the AUV layout of 12 states .* got 4 states"):
        fit_arx(small)
    t = data.t.clone()
    t[3] += 0.05
    with pytest.raises(ValueError, match="time grid t is not uniform; resample it first"):
        fit_arx(TrajectoryData(t, data.states, data.controls, data.params))
    with pytest.raises(ValueError, match="ridge must be >= 0"):
        fit_arx(data, ridge=-1.0)
    model = fit_arx(data)
    x, u, p = data.states[:2, 0], data.controls[:2], data.params[:2]
    with pytest.raises(ValueError, match=r"x must have shape \(batch, 12\), got \(2, 11\)"):
        model.step(x[:, :11], u[:, 0], p)
    with pytest.raises(ValueError, match=r"u must have shape \(batch, time, control\) with batch 2"):
        model.rollout(x, u[:, 0], p)
    with pytest.raises(ValueError, match=r"p must have shape \(batch, param\) = \(2, 2\), got \(2, 3\)"):
        model.step(x, u[:, 0], torch.zeros(2, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="the payload holds a 'ARXModel', not a MLPModel"):
        MLPModel.from_payload(model.checkpoint_payload())
    with pytest.raises(ValueError, match="an ARX model has no hidden layer"):
        ARXModel(BaselineConfig(n_params=2, hidden=4))
    with pytest.raises(ValueError, match="dt must be > 0"):
        BaselineConfig(n_params=2, dt=0.0)
