"""The Takagi–Sugeno model of the controlled vehicle (neurofuzzy.tms.takagi_sugeno, takagi_sugeno_fit) against
independent references: the interface every model class has, TorchScript in a process without neurofuzzy, the
closed-form kinematics of a straight run and of a level turn, consequents recovered by least squares from data a
known C = 2 model made, the checkpoint, and the symmetries of the kinematics.

The fuzzy vector is the default config's (z_g [0.016, 0.02, 0.024], C_d 0.42 ± 15 %, CL_δs 0.7 ± 10 %,
CL_δr 0.5 ± 10 %); float64 unless a test says otherwise.
"""

import io
import math

import pytest
import torch

from neurofuzzy.dynamics import remus100
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.takagi_sugeno import TakagiSugenoConfig, TakagiSugenoModel
from neurofuzzy.tms.takagi_sugeno_fit import fit_takagi_sugeno
from neurofuzzy.utils.jit import quiet_jit
from tests.export.blocked import run_without_package

F64 = torch.float64
NAMES = ("z_g", "C_d", "CL_delta_s", "CL_delta_r")
LOWER, NOMINAL, UPPER = (0.016, 0.357, 0.63, 0.45), (0.02, 0.42, 0.7, 0.5), (0.024, 0.483, 0.77, 0.55)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _config(**kw) -> TakagiSugenoConfig:
    return TakagiSugenoConfig(vehicle=remus100().to_dict(), param_names=NAMES, lower=LOWER, nominal=NOMINAL,
                              upper=UPPER, **kw)


def _params(b: int, g: torch.Generator) -> torch.Tensor:
    lo, hi = torch.tensor(LOWER, dtype=F64), torch.tensor(UPPER, dtype=F64)
    return lo + (hi - lo) * torch.rand(b, 4, generator=g, dtype=F64)


def _states(b: int, g: torch.Generator) -> torch.Tensor:
    """(b, 12) vehicle states inside the envelope: any position and heading, small roll, moderate pitch."""
    r = lambda lo, hi: lo + (hi - lo) * torch.rand(b, generator=g, dtype=F64)  # noqa: E731
    return torch.stack([r(-50, 50), r(-50, 50), r(0, 30), r(-0.05, 0.05), r(-0.4, 0.4), r(-3, 3), r(1.0, 2.2),
                        r(-0.1, 0.1), r(-0.1, 0.1), r(-0.05, 0.05), r(-0.1, 0.1), r(-0.2, 0.2)], 1)


def _commands(b: int, steps: int, g: torch.Generator) -> torch.Tensor:
    """(b, steps, 3) commands, some beyond the fins' and the propeller's saturation."""
    r = lambda lo, hi: lo + (hi - lo) * torch.rand(b, steps, generator=g, dtype=F64)  # noqa: E731
    return torch.stack([r(-0.4, 0.4), r(-0.3, 0.3), r(600, 1700)], -1)


def _trained(n_rules: int = 2, seed: int = 0, features: str = "physical", dtype=F64) -> TakagiSugenoModel:
    """A model with non-trivial premises and small random consequents: the regressors normalised by their spread
    over random states, so that each rule moves ν by about 10⁻⁴ a step (a slowly drifting, not a fitted, model)."""
    model = TakagiSugenoModel(_config(n_rules=n_rules, features=features))
    g = torch.Generator().manual_seed(seed)
    x, u, p = _states(500, g), _commands(500, 1, g)[:, 0], _params(500, g)
    with torch.no_grad():
        f = model.regressors_of(model.initial_state(x, u, p), model.actuators.saturate(u, p), p)
        model.f_mean.copy_(f.mean(0))
        model.f_scale.copy_(f.std(0).clamp_min(1e-9))
        model.f_mean[0], model.f_scale[0] = 0.0, 1.0  # the constant word
        model.theta.copy_(torch.randn(model.theta.shape, generator=g, dtype=F64) / model.theta.shape[0] ** 0.5)
        model.d_scale.fill_(1e-4)
        model.z_mean.copy_(torch.tensor([1.5, 0.0, 0.0, 1100.0]))
        model.z_scale.copy_(torch.tensor([0.4, 0.2, 0.1, 250.0]))
        model.centres.copy_(torch.randn(model.centres.shape, generator=g, dtype=F64))
        model.log_sigma.copy_(0.3 * torch.randn(model.log_sigma.shape, generator=g, dtype=F64))
    return model.to(dtype)


# --- the interface ------------------------------------------------------------------------------------------
def test_rollout_and_step_shapes_from_12_and_15_columns():
    model = _trained()
    g = torch.Generator().manual_seed(1)
    x0, u, p = _states(5, g), _commands(5, 7, g), _params(5, g)
    with torch.no_grad():
        out = model.rollout(x0, u, p)
        assert out.shape == (5, 8, 15)
        s = model.actuators.saturate(u[:, 0], p)
        torch.testing.assert_close(out[:, 0], torch.cat([x0, s], 1), rtol=0, atol=0)  # trimmed on sat(u0)
        torch.testing.assert_close(model.rollout(torch.cat([x0, s], 1), u, p), out, rtol=0, atol=0)
        # step by step (what a closed-loop law closes around) is the rollout
        x = model.initial_state(x0, u[:, 0], p)
        for k in range(7):
            x = model.step(x, u[:, k], p)
            torch.testing.assert_close(x, out[:, k + 1], rtol=0, atol=1e-12)
        assert model.step(x0, u[:, 0], p).shape == (5, 15)
    assert model.n_states == 15
    assert model.num_parameters() == model.theta.numel() + 2 * model.centres.numel()
    assert TakagiSugenoModel(_config(n_rules=1)).num_parameters() == TakagiSugenoModel(_config()).theta.numel()
    with pytest.raises(ValueError, match=r"x0 must have shape \(batch, 12\) or \(batch, 15\)"):
        model.rollout(x0[:, :6], u, p)


def test_rollout_gradients_are_the_step_by_step_gradients():
    """Training differentiates through ``rollout_unmarked``: its loss and gradients (consequents, premises) are those
    of the same steps taken one ``transition`` at a time, to rounding."""
    model = _trained(n_rules=2, seed=17)
    g = torch.Generator().manual_seed(18)
    x0, u, p = _states(4, g), _commands(4, 12, g), _params(4, g)
    learned = [model.theta, model.centres, model.log_sigma]
    loss = model.rollout_unmarked(x0, u, p)[..., :12].square().sum()
    grads = torch.autograd.grad(loss, learned)
    x, xs = model.initial_state(x0, u[:, 0], p), []
    for k in range(12):
        x = model.transition(x, u[:, k], p)
        xs.append(x[:, :12])
    again = torch.stack(xs, 1).square().sum() + model.initial_state(x0, u[:, 0], p)[:, :12].square().sum()
    torch.testing.assert_close(loss, again, rtol=1e-13, atol=0)
    for a, b in zip(grads, torch.autograd.grad(again, learned)):
        assert bool(a.abs().max() > 0)
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-9 * float(b.abs().max()))


def test_the_actuators_follow_their_saturated_lags():
    """The actuator columns are the exact lag of the saturated command (ActuatorLags.track)."""
    model = _trained()
    g = torch.Generator().manual_seed(2)
    x0, u, p = _states(3, g), _commands(3, 30, g), _params(3, g)
    with torch.no_grad():
        out = model.rollout(x0, u, p)
        track = model.actuators.track(u, p, 0.1, model.actuators.start(u[:, 0], p))
    torch.testing.assert_close(out[..., 12:], track, rtol=1e-12, atol=1e-9)
    assert bool((out[..., 12:14].abs() <= math.radians(15.0) + 1e-12).all())  # REMUS 100: δ_max = 15°


def test_bad_configs_say_what_is_wrong():
    with pytest.raises(ValueError, match="unknown features 'cubic'"):
        _config(features="cubic")
    with pytest.raises(ValueError, match="premise_states must be distinct names"):
        _config(premise_states=("psi",))
    with pytest.raises(ValueError, match="n_rules must be >= 1"):
        _config(n_rules=0)
    with pytest.raises(ValueError, match="unknown Takagi-Sugeno config key"):
        TakagiSugenoConfig.from_dict({**_config().to_dict(), "rules": 3})


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_torchscript_equals_eager(dtype):
    model = _trained(n_rules=4, seed=3, dtype=dtype)
    g = torch.Generator().manual_seed(4)
    x0, u, p = (v.to(dtype) for v in (_states(6, g), _commands(6, 40, g), _params(6, g)))
    with quiet_jit():
        sm = torch.jit.script(model)
    with torch.no_grad():
        eager, scripted = model.rollout(x0, u, p), sm.rollout(x0, u, p)
        step_e, step_s = model.step(x0, u[:, 0], p), sm.step(x0, u[:, 0], p)
    assert scripted.dtype == dtype
    # the same operations in the same order: identical, up to the interpreter's kernel choice (a few ulps)
    tol = 8 * torch.finfo(dtype).eps
    torch.testing.assert_close(scripted, eager, rtol=tol, atol=tol * 100)
    torch.testing.assert_close(step_s, step_e, rtol=tol, atol=tol * 100)


def test_torchscript_file_runs_without_the_package(tmp_path):
    model = _trained(n_rules=2, seed=5)
    g = torch.Generator().manual_seed(6)
    x0, u, p = _states(3, g), _commands(3, 20, g), _params(3, g)
    with quiet_jit():
        torch.jit.save(torch.jit.script(model), str(tmp_path / "m.ts"))
    torch.save({"x": x0, "u": u, "p": p}, tmp_path / "inputs.pt")
    out = run_without_package("""
        import json, sys, torch
        m = torch.jit.load(sys.argv[1])
        d = torch.load(sys.argv[2], weights_only=True)
        with torch.no_grad():
            torch.save(m.rollout(d["x"], d["u"], d["p"]), sys.argv[3])
        print(json.dumps({"dt": m.dt, "rules": m.n_rules, "states": m.n_states}))
    """, str(tmp_path / "m.ts"), str(tmp_path / "inputs.pt"), str(tmp_path / "out.pt"))
    assert out == {"dt": 0.1, "rules": 2, "states": 15}
    with torch.no_grad():
        torch.testing.assert_close(torch.load(tmp_path / "out.pt", weights_only=True), model.rollout(x0, u, p),
                                   rtol=1e-13, atol=1e-12)


def _nan_equal(a: torch.Tensor, b: torch.Tensor) -> bool:
    return bool(torch.equal(a.isnan(), b.isnan()) and torch.equal(a.nan_to_num(0.0), b.nan_to_num(0.0)))


def test_step_is_the_rollout_of_one_step_and_inference_reads_a_fresh_cached_matrix():
    """What a closed loop calls (``step``, its own one-step path) gives the rollout's bits; inference (eval mode,
    no gradient) reads the loop's matrix from a cache that follows every change of the weights, and gives the
    bits that rebuilding the matrix (training mode) gives."""
    model = _trained(n_rules=3, seed=21).eval()
    g = torch.Generator().manual_seed(22)
    x0, u, p = _states(7, g), _commands(7, 30, g), _params(7, g)
    x0[0, 6] = 40.0  # one vehicle far outside the divergence box: NaN from its first step on
    with torch.no_grad():
        model.bound_high[6] = 30.0  # u
        roll = model.rollout(x0, u, p)
        x, steps = model.initial_state(x0, u[:, 0], p), []
        for k in range(30):
            x = model.step(x, u[:, k], p)
            steps.append(x)
        assert model.loop_cache.numel() > 0
        assert _nan_equal(torch.stack(steps, 1), roll[:, 1:])
        assert bool(roll[0, 1:, :12].isnan().all()) and bool(roll[1:].isfinite().all())
        model.train()
        assert _nan_equal(model.rollout(x0, u, p), roll)
        model.eval()
        model.theta.mul_(3.0)  # in place, in eval mode: the cache is rebuilt
        changed = model.rollout(x0, u, p)
        model.train()
        assert _nan_equal(model.rollout(x0, u, p), changed) and not _nan_equal(changed, roll)
    # with a gradient wanted for the weights the matrix is built anew, so the gradient reaches them
    model.eval()
    model.rollout_unmarked(x0[1:], u[1:], p[1:]).square().sum().backward()
    assert model.theta.grad is not None and bool(model.theta.grad.abs().max() > 0)


@pytest.mark.parametrize("n_rules,features", [(1, "physical"), (3, "physical"), (2, "linear")])
def test_a_large_batch_multiplies_the_words_without_padding_to_the_same_bits(n_rules, features):
    """From ``grouped_batch`` vehicles on, inference multiplies the loop's words factor by factor in place instead
    of a product over padded factors: the same bits as the padded form (what a gradient or a small batch runs),
    eager and scripted, in ``rollout`` and in ``step``; the words of the loop have at most three factors."""
    model = _trained(n_rules=n_rules, seed=31, features=features).eval()
    assert model.loop_factors == 3 and model.loop_prefix[0] == model.n_loop
    b = model.grouped_batch + 5
    g = torch.Generator().manual_seed(32)
    x0, u, p = _states(b, g), _commands(b, 40, g), _params(b, g)
    padded = model.rollout(x0, u, p.clone().requires_grad_()).detach()  # a gradient wanted: the padded form
    with torch.no_grad():
        assert model._grouped(b, x0, u, p) and not model._grouped(b - 6, x0, u, p)
        grouped = model.rollout(x0, u, p)
        assert _nan_equal(grouped, padded) and bool(grouped.isfinite().all())
        with quiet_jit():
            scripted = torch.jit.script(model)
        assert _nan_equal(scripted.rollout(x0, u, p), padded)
        x = model.initial_state(x0, u[:, 0], p)
        assert _nan_equal(model.step(x, u[:, 0], p), padded[:, 1])


def test_predictor_files_of_a_takagi_sugeno_model(tmp_path):
    """The run's predictor of a Takagi–Sugeno model: ``.ts`` (reading the scripted cache) and ``.pt2`` (one step,
    the divergence mark without a data-dependent branch) loaded without neurofuzzy equal the eager predictor."""
    from neurofuzzy.dynamics import CONTROL_NAMES
    from neurofuzzy.export import FuzzyPredictor, save_predictor
    from neurofuzzy.tms.actuators import MODEL_STATE_NAMES

    model = _trained(n_rules=2, seed=23).eval()
    with torch.no_grad():
        model.bound_high[6] = 30.0  # u
    pred = FuzzyPredictor(model, fuzzy_lower=LOWER, fuzzy_nominal=NOMINAL, fuzzy_upper=UPPER,
                          state_names=MODEL_STATE_NAMES, control_names=CONTROL_NAMES, param_names=NAMES, dt=0.1,
                          epsilon_level=0.1, epsilon_star=0.25, rules=2).eval()
    ts, pt2 = save_predictor(pred, tmp_path / "p.ts", tmp_path / "p.pt2")
    g = torch.Generator().manual_seed(24)
    x0, u, p = _states(4, g), _commands(4, 25, g), _params(4, g)
    x15 = model.initial_state(x0, u[:, 0], p)
    x15[0, 6] = 40.0  # outside the divergence box: its step is NaN
    with torch.no_grad():
        roll, step = pred.rollout(x0, u, p), pred.step(x15, u[:, 0], p)
    assert bool(step[0, :12].isnan().all()) and bool(step[1:].isfinite().all())
    torch.save({"x0": x0, "u": u, "p": p, "x15": x15}, tmp_path / "inputs.pt")
    out = run_without_package("""
        import json, sys, torch
        d = torch.load(sys.argv[3], weights_only=True)
        m = torch.jit.load(sys.argv[1])
        prog = torch.export.load(sys.argv[2]).module()
        with torch.no_grad():
            r, s = m.rollout(d["x0"], d["u"], d["p"]), m.step(d["x15"], d["u"][:, 0], d["p"])
            e = prog(d["x15"], d["u"][:, 0], d["p"])
        torch.save({"r": r, "s": s, "e": e}, sys.argv[4])
        print(json.dumps({"cached": int(m.model.loop_cache.numel())}))
    """, str(ts), str(pt2), str(tmp_path / "inputs.pt"), str(tmp_path / "out.pt"))
    assert out["cached"] > 0
    res = torch.load(tmp_path / "out.pt", weights_only=True)
    assert _nan_equal(res["r"], roll) and _nan_equal(res["s"], step)
    torch.testing.assert_close(res["e"], step, rtol=0, atol=1e-12, equal_nan=True)


def test_checkpoint_round_trip():
    model = _trained(n_rules=4, seed=7)
    with torch.no_grad():
        model.bound_low.copy_(-torch.arange(12, dtype=F64) - 5)
        model.increment_high.fill_(0.5)
    buf = io.BytesIO()
    torch.save(model.checkpoint_payload(), buf)
    buf.seek(0)
    back = TakagiSugenoModel.from_payload(torch.load(buf, weights_only=True))
    g = torch.Generator().manual_seed(8)
    x0, u, p = _states(4, g), _commands(4, 25, g), _params(4, g)
    with torch.no_grad():
        torch.testing.assert_close(back.rollout(x0, u, p), model.rollout(x0, u, p), rtol=0, atol=0, equal_nan=True)
    assert back.config == model.config
    with pytest.raises(ValueError, match="holds a 'ARXModel'"):
        TakagiSugenoModel.from_payload({**model.checkpoint_payload(), "model_class": "ARXModel"})


# --- the known structure ------------------------------------------------------------------------------------
def _kinematic_only(n_rules: int = 1) -> TakagiSugenoModel:
    """Θ = 0 and m_Δ = 0: the body velocities never change; what moves is the kinematics."""
    return TakagiSugenoModel(_config(n_rules=n_rules))


def test_straight_run_at_any_attitude_is_exact():
    """ν constant with p = q = r = 0: the Euler angles stay, and the position moves along R_zyx(η) ν exactly."""
    model = _kinematic_only()
    g = torch.Generator().manual_seed(9)
    x0 = _states(6, g)
    x0[:, 9:12] = 0.0
    u, p = _commands(6, 100, g), _params(6, g)
    with torch.no_grad():
        out = model.rollout(x0, u, p)
    phi, th, psi = x0[:, 3], x0[:, 4], x0[:, 5]
    cf, sf, ct, st, cp, sp = phi.cos(), phi.sin(), th.cos(), th.sin(), psi.cos(), psi.sin()
    R = torch.stack([torch.stack([cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st], -1),
                     torch.stack([sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf], -1),
                     torch.stack([-st, ct * sf, ct * cf], -1)], 1)  # Fossen (2.18), retyped
    t = torch.arange(101, dtype=F64) * 0.1
    expect = x0[:, None, :3] + t[None, :, None] * (R @ x0[:, 6:9, None]).transpose(1, 2)
    torch.testing.assert_close(out[..., :3], expect, rtol=0, atol=1e-11)  # 100 steps of |x| ≤ 100 m: rounding
    torch.testing.assert_close(out[..., 3:12], x0[:, None, 3:12].expand(-1, 101, -1), rtol=0, atol=1e-14)


def test_level_turn_follows_the_circle():
    """φ = θ = 0, constant u and r: ψ = ψ0 + r t exactly, and the midpoint rule's chords (length uΔτ, along the
    heading at mid-step) lie on a circle of radius (u/r) / sinc(rΔτ/2) through x0, within (rΔτ)²/24 · u/r of the
    true circle."""
    model = _kinematic_only()
    b, n = 4, 600
    x0 = torch.zeros(b, 12, dtype=F64)
    x0[:, :3] = torch.tensor([[1.0, -2.0, 5.0]])
    x0[:, 5] = torch.tensor([0.3, -1.0, 2.0, 0.0], dtype=F64)
    x0[:, 6] = torch.tensor([1.2, 1.5, 2.0, 1.0], dtype=F64)
    x0[:, 11] = torch.tensor([0.1, -0.2, 0.3, 0.05], dtype=F64)
    u = torch.zeros(b, n, 3, dtype=F64)
    u[..., 2] = 1200.0
    p = torch.tensor([NOMINAL] * b, dtype=F64)
    with torch.no_grad():
        out = model.rollout(x0, u, p)
    t = torch.arange(n + 1, dtype=F64) * 0.1
    U, r, psi0 = x0[:, 6:7], x0[:, 11:12], x0[:, 5:6]
    torch.testing.assert_close(out[..., 5], psi0 + r * t, rtol=0, atol=1e-12)
    psi = psi0 + r * t
    h = 0.1
    scale = 1.0 / torch.sinc(r * h / (2 * math.pi))  # torch.sinc(x) = sin(πx)/(πx)
    # the chord polygon of the midpoint rule: Σ_k h U (cos, sin)(ψ0 + (k + ½) r h) in closed form
    x = x0[:, :1] + (U / r) * scale * (torch.sin(psi) - torch.sin(psi0))
    y = x0[:, 1:2] - (U / r) * scale * (torch.cos(psi) - torch.cos(psi0))
    torch.testing.assert_close(out[..., 0], x, rtol=0, atol=1e-9)  # 600 steps' rounding on ~10 m
    torch.testing.assert_close(out[..., 1], y, rtol=0, atol=1e-9)
    torch.testing.assert_close(out[..., 2], x0[:, 2:3].expand(-1, n + 1), rtol=0, atol=0)


def test_translation_and_heading_invariance():
    """Shifting the start by (dx, dy, dz) and turning it by α about the vertical shifts and turns the whole
    trajectory; the body velocities, roll, pitch and actuators are unchanged."""
    model = _trained(n_rules=4, seed=10)
    g = torch.Generator().manual_seed(11)
    x0, u, p = _states(5, g), _commands(5, 60, g), _params(5, g)
    alpha, shift = 0.7, torch.tensor([3.0, -4.0, 2.5], dtype=F64)
    moved = x0.clone()
    c, s = math.cos(alpha), math.sin(alpha)
    moved[:, 0], moved[:, 1] = c * x0[:, 0] - s * x0[:, 1] + shift[0], s * x0[:, 0] + c * x0[:, 1] + shift[1]
    moved[:, 2] = x0[:, 2] + shift[2]
    moved[:, 5] = x0[:, 5] + alpha
    with torch.no_grad():
        a, b = model.rollout(x0, u, p), model.rollout(moved, u, p)
    torch.testing.assert_close(b[..., 3:5], a[..., 3:5], rtol=0, atol=1e-12)
    torch.testing.assert_close(b[..., 6:], a[..., 6:], rtol=0, atol=1e-12)
    torch.testing.assert_close(b[..., 5], a[..., 5] + alpha, rtol=0, atol=1e-12)
    torch.testing.assert_close(b[..., 0], c * a[..., 0] - s * a[..., 1] + shift[0], rtol=0, atol=1e-10)
    torch.testing.assert_close(b[..., 1], s * a[..., 0] + c * a[..., 1] + shift[1], rtol=0, atol=1e-10)
    torch.testing.assert_close(b[..., 2], a[..., 2] + shift[2], rtol=0, atol=1e-12)


# --- identification -----------------------------------------------------------------------------------------
def _one_step_data(model: TakagiSugenoModel, b: int, g: torch.Generator) -> TrajectoryData:
    """b one-step trajectories of ``model`` from random states and commands (each trimmed on its command)."""
    x0, u, p = _states(b, g), _commands(b, 1, g), _params(b, g)
    with torch.no_grad():
        x1 = model.step(x0, u[:, 0], p)[:, :12]
    return TrajectoryData(t=torch.tensor([0.0, 0.1], dtype=F64), states=torch.stack([x0, x1], 1), controls=u,
                          params=p)


@pytest.mark.parametrize("features", ["linear", "physical"])
def test_least_squares_recovers_a_known_two_rule_system(features):
    """Data made by a known C = 2 model: with its premises given (``init=None``), one-step least squares finds its
    step map; with the linear regressors (eq. 2 word for word, independent on these data) its consequents too.
    (The physical words are nearly collinear on a few thousand random states: the map is identified, not every
    coefficient.)"""
    truth = _trained(n_rules=2, seed=12, features=features)
    g = torch.Generator().manual_seed(13)
    data = _one_step_data(truth, 3000, g)
    fitted = TakagiSugenoModel(truth.config)
    with torch.no_grad():
        for name in ("z_mean", "z_scale", "centres", "log_sigma"):
            getattr(fitted, name).copy_(getattr(truth, name))
    left = fit_takagi_sugeno(fitted, data, ridge=0.0, init=None)
    assert left < 1e-6  # the increments are the model class's own: nothing is left but rounding
    test = _one_step_data(truth, 200, torch.Generator().manual_seed(14))
    with torch.no_grad():
        x0, u, p = test.states[:, 0], test.controls[:, 0], test.params
        # |Δν| ~ 1e-4 a step on velocities ~ 1 and positions ~ 50: the map to 1e-6 of the increments
        torch.testing.assert_close(fitted.step(x0, u, p), truth.step(x0, u, p), rtol=0, atol=1e-10)
        if features == "linear":  # each rule's consequents in physical units (the normalisations differ)
            a, b = fitted.step_matrix()[:, 2:14], truth.step_matrix()[:, 2:14]  # columns: logits (2), Δν (2 × 6)
            torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-6 * float(b.abs().max()))


def test_the_fit_sets_the_boxes_and_two_rules_beat_one_on_a_two_rule_system():
    """With k-means premises, two rules explain the increments of a known C = 2 system better than one, and every
    box (increments, divergence) contains the data it was made from."""
    truth = TakagiSugenoModel(_config(n_rules=2, features="linear", premise_states=("u",)))
    g = torch.Generator().manual_seed(15)
    with torch.no_grad():  # a slow and a fast regime of surge speed, each with its own local linear model
        truth.theta.copy_(torch.randn(truth.theta.shape, generator=g, dtype=F64) / 4.0)
        truth.f_scale.copy_(torch.tensor([1.0, 0.03, 0.2, 0.35, 0.06, 0.06, 0.03, 0.06, 0.12, 0.2, 0.15, 300.0,
                                          0.6, 0.6, 0.6, 0.6], dtype=F64))  # spreads of (1, φ, θ, u..r, ā, p̄)
        truth.d_scale.fill_(1e-3)
        truth.z_mean.fill_(1.6)
        truth.z_scale.fill_(0.35)
        truth.centres.copy_(torch.tensor([[-1.0], [1.0]], dtype=F64))
        truth.log_sigma.fill_(math.log(0.4))
    data = _one_step_data(truth, 2000, torch.Generator().manual_seed(16))
    left = {}
    for c in (1, 2):
        fitted = TakagiSugenoModel(_config(n_rules=c, features="linear", premise_states=("u",)))
        left[c] = fit_takagi_sugeno(fitted, data, ridge=1e-9)
    assert left[2] < 0.7 * left[1]
    dnu = data.states[:, 1, 6:] - data.states[:, 0, 6:]
    assert bool((dnu >= fitted.increment_low).all() and (dnu <= fitted.increment_high).all())
    veh = data.states.reshape(-1, 12)
    assert bool((veh >= fitted.bound_low).all() and (veh <= fitted.bound_high).all())
    assert torch.isinf(fitted.bound_low[[0, 1, 2, 5]]).all()  # positions and heading are never bounded


def test_the_scoring_flies_a_scripted_twin_with_the_same_bits():
    """``fast_model`` gives an eval-mode model's TorchScript twin (a snapshot: what the scoring, eq. 8 and the
    information sets fly, cheaper a step) and its rollouts and steps are the eager model's bits, call after call
    (TorchScript's executor optimises a method after its first calls); a model in training mode is flown as is."""
    from neurofuzzy.export.compiled import fast_model

    model = _trained(n_rules=2, seed=25)
    assert fast_model(model) is model
    model.eval()
    twin = fast_model(model)
    assert isinstance(twin, torch.jit.ScriptModule)
    g = torch.Generator().manual_seed(26)
    x0, u, p = _states(9, g), _commands(9, 40, g), _params(9, g)
    with torch.no_grad():
        want, x = model.rollout(x0, u, p), model.initial_state(x0, u[:, 0], p)
        for _ in range(4):
            assert _nan_equal(twin.rollout(x0, u, p), want)
            assert torch.equal(twin.step(x, u[:, 0], p), model.step(x, u[:, 0], p))


def test_the_refinements_flight_twin_follows_the_parametrized_model():
    """The refinement's no-gradient flights (its check, the held-out curve) run on a TorchScript twin that reads the
    model's current values, its consequents parametrized or not: the model's own rollout's bits after every change."""
    from torch.nn.utils import parametrize

    from neurofuzzy.tms.takagi_sugeno_fit import FlightTwin

    class _Doubled(torch.nn.Module):
        def forward(self, v):
            return 2.0 * v

        def right_inverse(self, v):
            return 0.5 * v

    model = _trained(n_rules=2, seed=27)
    parametrize.register_parametrization(model, "theta", _Doubled())
    twin = FlightTwin(model)
    g = torch.Generator().manual_seed(28)
    x0, u, p = _states(5, g), _commands(5, 30, g), _params(5, g)
    for _ in range(2):
        with torch.no_grad():
            want = model.rollout(x0, u, p)
            assert _nan_equal(twin.rollout(x0, u, p), want)
            model.parametrizations.theta.original.mul_(1.5)
            model.centres.add_(0.1)
