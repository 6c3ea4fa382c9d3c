"""ARX and MLP baselines from the commands: the command interface, exact recovery of known systems, the known
kinematics against closed forms, the choice on validation, divergence, TorchScript and checkpoints."""

import math
from dataclasses import replace
import subprocess
import sys

import numpy as np
import pytest
import torch

from neurofuzzy.dynamics import remus100
from neurofuzzy.pipeline.config import TMSConfig
from neurofuzzy.tms import TrajectoryData
from neurofuzzy.tms.baselines import (REGRESSOR_STATES, ARXModel, BaselineConfig, MLPModel, MLPTraining,
                                      baseline_from_payload, divergence, fit_arx, fit_baseline, fit_mlp, init_mlp,
                                      tune_arx, tune_mlp)
from neurofuzzy.tms.baseline_fit import MLPTrainer, fit_arx_grid
from neurofuzzy.tms.scores import Split, Splits, score_model
from neurofuzzy.tms.selection import SPLITS
from neurofuzzy.train import load_checkpoint, save_checkpoint

DT = 0.1
F64 = torch.float64
VEHICLE = remus100().to_dict()
NAMES = ("z_g", "C_d")  # two fuzzy coefficients that are not actuator coefficients: the lags are the vehicle's
T_LAG = np.array([0.1, 0.1, 1.0])  # REMUS 100: T_delta, T_delta, T_n (s)
LIMIT = np.array([math.radians(15.0), math.radians(15.0), 1525.0])  # delta_max, delta_max, n_max


# --- references, written apart from the code under test -------------------------------------------------------
def _ref_actuators(c):
    """The actuators along commands c (batch, time, 3) held over each step, from sat(c(0)): (track (batch,
    time + 1, 3), mean over each step (batch, time, 3)), by the closed form of a first-order lag."""
    s = np.clip(c, -LIMIT, LIMIT)
    e = np.exp(-DT / T_LAG)
    a = np.zeros((c.shape[0], c.shape[1] + 1, 3))
    a[:, 0] = s[:, 0]
    for k in range(c.shape[1]):
        a[:, k + 1] = s[:, k] + (a[:, k] - s[:, k]) * e
    mean = s + (a[:, :-1] - s) * (T_LAG / DT) * (1.0 - e)
    return a, mean


def _rotation(phi, theta, psi):
    """R_zyx = Rz(ψ) Ry(θ) Rx(φ) and T_zyx (Fossen), as matrix products."""
    cx, sx, cy, sy, cz, sz = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    t = np.array([[1, sx * sy / cy, cx * sy / cy], [0, cx, -sx], [0, sx / cy, cx / cy]])
    return rz @ ry @ rx, t


def _ref_eta_dot(eta, nu):
    out = np.zeros_like(eta)
    for i in range(eta.shape[0]):
        r, t = _rotation(*eta[i, 3:6])
        out[i, :3], out[i, 3:] = r @ nu[i, :3], t @ nu[i, 3:]
    return out


def _truth(frame, n_params=2, seed=0):
    """A known map of the increments, linear in s = [φ, θ, u, v, w, p, q, r], ā and p (physical units): Δν
    (kinematic frame: 6 rows) or Δʰ with [Δx, Δy] in the heading frame (12 rows). Stable: ν contracts to a
    cruise at u ≈ 1.5 m/s, φ and θ are pulled back by their rates."""
    rng = np.random.default_rng(seed)
    rows = 6 if frame == "kinematic" else 12
    nu0 = 0 if frame == "kinematic" else 6  # the row of Δu
    a = 0.01 * rng.standard_normal((rows, 8))
    for j in range(6):
        a[nu0 + j, 2 + j] -= 0.2  # Δν_j = −0.2 ν_j + ...
    a[nu0 + 3, 0] -= 0.05  # Δp pulled by φ
    a[nu0 + 4, 1] -= 0.05  # Δq pulled by θ
    if frame == "heading":
        a[0, 2] += DT  # Δx_heading ≈ u dt
        a[3, 5] += DT  # Δφ ≈ p dt
        a[4, 6] += DT
        a[3, 0] -= 0.1  # φ and θ contract too
        a[4, 1] -= 0.1
        a[5, 7] += DT  # Δψ ≈ r dt
    b = 0.02 * rng.standard_normal((rows, 3))
    b[:, 2] = 2e-5 * rng.standard_normal(rows)  # the propeller in rpm
    c = 0.02 * rng.standard_normal((rows, n_params))
    d = 0.005 * rng.standard_normal(rows)
    d[nu0] += 0.3  # the cruise
    d[nu0 + 5] += 0.003  # a slow turn: the heading sweeps a range
    return frame, a, b, c, d


def _ref_step(truth, x, a_mean, p):
    frame, a, b, c, d = truth
    inc = x[:, list(REGRESSOR_STATES)] @ a.T + a_mean @ b.T + p @ c.T + d
    if frame == "kinematic":
        nu1 = x[:, 6:] + inc
        k0 = _ref_eta_dot(x[:, :6], x[:, 6:])
        k1 = _ref_eta_dot(x[:, :6] + DT * k0, nu1)
        return np.concatenate([x[:, :6] + 0.5 * DT * (k0 + k1), nu1], axis=1)
    cs, sn = np.cos(x[:, 5]), np.sin(x[:, 5])
    dx, dy = cs * inc[:, 0] - sn * inc[:, 1], sn * inc[:, 0] + cs * inc[:, 1]
    return x + np.concatenate([dx[:, None], dy[:, None], inc[:, 2:]], axis=1)


def _commands(rng, q, steps):
    """Piecewise-constant commands, fins beyond their 15° saturation at times, 600-1500 rpm."""
    hold = 4
    c = np.zeros((q, steps, 3))
    for k0 in range(0, steps, hold):
        c[:, k0:k0 + hold, :2] = rng.uniform(-0.35, 0.35, (q, 1, 2))
        c[:, k0:k0 + hold, 2] = rng.uniform(600, 1500, (q, 1))
    return c


def _data(truth, q=6, steps=80, seed=1):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, (q, truth[3].shape[1]))
    c = _commands(rng, q, steps)
    _, a_mean = _ref_actuators(c)
    x = np.zeros((q, steps + 1, 12))
    x[:, 0, 6] = 1.5
    for _ in range(200):  # start trimmed on the first command (as the actuators do): no start-up transient
        x[:, 0] = _ref_step(truth, x[:, 0], a_mean[:, 0], p)
    x[:, 0, :3] = rng.uniform(-5, 5, (q, 3))
    x[:, 0, 5] = rng.uniform(-math.pi, math.pi, q)
    for k in range(steps):
        x[:, k + 1] = _ref_step(truth, x[:, k], a_mean[:, k], p)
    return TrajectoryData(*(torch.tensor(v) for v in (DT * np.arange(steps + 1), x, c, p)), param_names=NAMES)


def _split(data, name="validation", n_vectors=2):
    """A hand-built open-loop split (no maneuver table) of ``data``'s rows, maneuver-major."""
    m = data.n_batch // n_vectors
    return Split(name=name, data=data, maneuver_names=tuple(f"m#{i}" for i in range(m)), kinds=("prbs",) * m,
                 roles=("nominal",) + ("random",) * (n_vectors - 1), eps_add=torch.full((m, 12), 1e-2, dtype=F64),
                 ok=torch.ones(data.n_batch, dtype=torch.bool), nominal_index=0)


@pytest.fixture(scope="module")
def kinematic():
    truth = _truth("kinematic")
    return truth, _data(truth)


@pytest.fixture(scope="module")
def heading():
    truth = _truth("heading")
    return truth, _data(truth)


def _arx(data, frame="kinematic", ridge=0.0):
    return fit_arx(data, vehicle=VEHICLE, features="linear", frame=frame, ridge=ridge)


# --- the command interface --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["arx", "mlp"])
def test_the_command_interface(kinematic, kind):
    _, data = kinematic
    model = _arx(data) if kind == "arx" else init_mlp(data, vehicle=VEHICLE, hidden=8, seed=2)
    assert model.n_states == 15
    x0, p = data.states[:3, 0], data.params[:3]
    u = data.controls[:3].clone()
    u[:, 0] = torch.tensor([0.5, -0.4, 2000.0], dtype=F64)  # beyond every saturation
    with torch.no_grad():
        x15 = model.initial_state(x0, u[:, 0], p)
        torch.testing.assert_close(x15[:, 12:], torch.tensor(LIMIT * [1, -1, 1]).expand(3, 3), rtol=0, atol=1e-12)
        assert torch.equal(model.initial_state(x15, u[:, 0], p), x15)  # a 15-column state is taken as given
        y = model.rollout(x0, u, p)
        assert y.shape == (3, data.n_steps + 1, 15) and torch.equal(y[:, 0], x15)
        torch.testing.assert_close(model.rollout(x15, u, p), y, rtol=0, atol=0)
        k = 37  # the 15 columns carry everything: a rollout resumed from step k continues the same trajectory
        torch.testing.assert_close(model.rollout(y[:, k], u[:, k:], p), y[:, k:], rtol=0, atol=0)
        torch.testing.assert_close(model.step(y[:, k], u[:, k], p), y[:, k + 1], rtol=0, atol=0)
    track, _ = _ref_actuators(u.numpy())  # the actuators move exactly along their saturated lags
    np.testing.assert_allclose(y[:, :, 12:].numpy(), track, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("frame", ["kinematic", "heading"])
def test_arx_recovers_a_known_system_from_the_commands(frame, kinematic, heading):
    truth, data = kinematic if frame == "kinematic" else heading
    model = _arx(data, frame=frame)  # no ridge: the rank-revealing solve, exact up to rounding
    assert model.num_parameters() == (6 if frame == "kinematic" else 12) * (8 + 3 + 2 + 1)
    with torch.no_grad():
        y = model.rollout(data.states[:, 0], data.controls, data.params)
    # 80 steps of a contracting map: the float64 solve's rounding (1e-13 relative), amplified by the rollout
    torch.testing.assert_close(y[..., :12], data.states, rtol=0, atol=1e-8)


@pytest.mark.parametrize("kind", ["arx", "mlp"])
def test_heading_and_translation_invariance(heading, kinematic, kind):
    if kind == "arx":
        data = heading[1]
        model = _arx(data, frame="heading")
    else:  # an untrained network: 40 steps, before it leaves its divergence box
        data = kinematic[1]
        model = init_mlp(data, vehicle=VEHICLE, hidden=8)
    x0, u, p = data.states[:2, 0], data.controls[:2, :40], data.params[:2]
    alpha, shift = 2.1, (30.0, -12.0, 5.0)

    def moved(traj):
        c, s = math.cos(alpha), math.sin(alpha)
        out = traj.clone()
        out[..., 0] = c * traj[..., 0] - s * traj[..., 1] + shift[0]
        out[..., 1] = s * traj[..., 0] + c * traj[..., 1] + shift[1]
        out[..., 2] = traj[..., 2] + shift[2]
        out[..., 5] = traj[..., 5] + alpha
        return out

    with torch.no_grad():
        ref = model.rollout(x0, u, p)
        torch.testing.assert_close(model.rollout(moved(x0), u, p), moved(ref), rtol=0, atol=1e-9)
    assert torch.isfinite(ref).all()
    assert float((ref[:, :, :2] - ref[:, :1, :2]).abs().max()) > 3.0  # the vehicle did move


# --- the known kinematics ---------------------------------------------------------------------------------------
def _coasting(dt):
    """An MLP whose network gives Δν = 0: the body velocities stay as they are; only the kinematics moves it."""
    model = MLPModel(BaselineConfig(vehicle=VEHICLE, param_names=("z_g",), hidden=4, dt=dt), dtype=F64)
    with torch.no_grad():
        model.net[-1].weight.zero_()
        model.net[-1].bias.zero_()
    return model


def _coast(model, x0, steps):
    u = torch.zeros(x0.shape[0], steps, 3, dtype=F64)
    with torch.no_grad():
        return model.rollout(x0, u, torch.zeros(x0.shape[0], 1, dtype=F64))[..., :12]


def test_mlp_kinematics_is_exact_on_a_straight_line():
    x0 = torch.tensor([[1.0, -2.0, 10.0, 0.1, -0.3, 2.5, 1.4, 0.2, -0.1, 0, 0, 0]], dtype=F64)
    y = _coast(_coasting(DT), x0, 300)
    r, _ = _rotation(0.1, -0.3, 2.5)
    t = DT * np.arange(301)
    line = x0[0, :3].numpy() + t[:, None] * (r @ x0[0, 6:9].numpy())  # η̇ = R ν, constant
    # the trapezoid integrates a constant rate exactly: only the sum's rounding, ~1e-15 of the 60 m travelled
    np.testing.assert_allclose(y[0, :, :3].numpy(), line, rtol=0, atol=1e-11)
    torch.testing.assert_close(y[0, :, 3:], x0[0, 3:].expand(301, 9), rtol=0, atol=0)


def test_mlp_kinematics_follows_a_circle_to_second_order():
    u, r, psi0, steps_s = 1.5, 0.12, 0.4, 60.0
    x0 = torch.tensor([[0.0, 0.0, 5.0, 0.0, 0.0, psi0, u, 0, 0, 0, 0, r]], dtype=F64)
    errors = []
    for dt in (0.1, 0.05):
        n = int(round(steps_s / dt))
        y = _coast(_coasting(dt), x0, n)[0].numpy()
        t = dt * np.arange(n + 1)
        psi = psi0 + r * t  # ψ̇ = r exactly, so the trapezoid is exact in ψ
        np.testing.assert_allclose(y[:, 5], psi, rtol=0, atol=1e-12)
        circle = np.stack([(u / r) * (np.sin(psi) - np.sin(psi0)), -(u / r) * (np.cos(psi) - np.cos(psi0))], 1)
        err = np.abs(y[:, :2] - circle).max()
        # the trapezoid's chord of each arc of angle rΔτ is short by u Δτ (rΔτ)²/12 at most: summed over the steps
        assert err <= u * steps_s * (r * dt) ** 2 / 12 + 1e-12
        errors.append(err)
        np.testing.assert_allclose(y[:, 2], 5.0, rtol=0, atol=1e-12)
    assert 3.5 < errors[0] / errors[1] < 4.5  # second order in Δτ


# --- the choice on validation -------------------------------------------------------------------------------
def test_tune_arx_picks_the_structure_and_ridge_that_validate_best(heading):
    truth, data = heading
    validation = _split(_data(truth, q=4, seed=7))  # other trajectories of the same system
    model, trials, chosen = tune_arx(data, validation, vehicle=VEHICLE, features=("linear",),
                                     frames=("kinematic", "heading"), ridges=(1e-9, 10.0), first_ridge=1e-9,
                                     dtype=F64)
    labels = [t.label for t in trials]
    assert labels == ["linear/kinematic/ridge 1e-09", "linear/heading/ridge 1e-09", "linear/heading/ridge 10"]
    by = {t.label: t for t in trials}
    assert chosen == by["linear/heading/ridge 1e-09"]  # the true frame, and no heavy shrinkage
    assert chosen.epsilon < 1e-6 < by["linear/kinematic/ridge 1e-09"].epsilon
    assert chosen.epsilon < by["linear/heading/ridge 10"].epsilon
    assert model.config.frame == "heading" and model.config.features == "linear"
    assert score_model(model, validation).epsilon == pytest.approx(chosen.epsilon, rel=1e-9)


def test_tune_mlp_keeps_the_best_validated_width_and_epoch(kinematic):
    truth, data = kinematic
    validation = _split(_data(truth, q=4, seed=8))
    sched = MLPTraining(warm_steps=160, batch=64, warm_rows=2000, warm_validate_every=80, epochs=4,
                        steps_per_epoch=1, windows=8, horizon_start=2, horizon_end=8, validate_every=2, patience=0)
    model, trials, chosen = tune_mlp(data, validation, vehicle=VEHICLE, widths=(2, 12), schedule=sched, dtype=F64)
    assert [t.label for t in trials[:2]] == ["width 2/warm 40", "width 12/warm 40"]  # a quarter of the warm start
    width = min(trials[:2], key=lambda t: t.key).label.split("/")[0]
    assert [t.label for t in trials[2:]] == [f"{width}/warm {n}" for n in (80, 160)] + \
        [f"{width}/warm 160/rollout {n}" for n in (2, 4)]
    assert chosen.key == min(t.key for t in trials if t.label.startswith(width + "/"))
    assert chosen in trials and model.config.hidden == int(width.split()[1])
    assert score_model(model, validation).epsilon == pytest.approx(chosen.epsilon, rel=1e-9)


def test_arx_grid_equals_separate_fits(heading):
    _, data = heading
    grid = fit_arx_grid(data, vehicle=VEHICLE, features=("linear", "physical_p"), frames=("kinematic", "heading"),
                        ridges=(0.0, 1e-3))
    assert sorted(grid) == sorted((f, fr) for f in ("linear", "physical_p") for fr in ("kinematic", "heading"))
    x0, u, p = data.states[:, 0], data.controls, data.params
    for (feats, frame), models in grid.items():
        for ridge, m in zip((0.0, 1e-3), models):
            ref = fit_arx(data, vehicle=VEHICLE, features=feats, frame=frame, ridge=ridge)
            assert m.config == ref.config
            for k, v in ref.state_dict().items():  # ridge 0 on these 480 rows is ill-conditioned: its rounding grows
                torch.testing.assert_close(m.state_dict()[k], v, rtol=1e-9 if ridge else 1e-4, atol=1e-9 if ridge else 1e-5)
            with torch.no_grad():
                torch.testing.assert_close(m.rollout(x0, u, p), ref.rollout(x0, u, p), rtol=0, atol=1e-6,
                                           equal_nan=True)  # a diverged fit diverges alike


def test_mlp_rollouts_stop_when_validation_stops_improving(kinematic):
    truth, data = kinematic
    validation = _split(_data(truth, q=4, seed=8))
    sched = MLPTraining(warm_steps=160, batch=64, warm_rows=2000, warm_validate_every=160, epochs=8, windows=8,
                        horizon_start=2, horizon_end=8, validate_every=2, rollout_lr=10.0)  # the rollouts ruin it
    key = lambda m: tuple(score_model(m, validation).__dict__[k] for k in ("epsilon",))  # noqa: E731
    trainer = MLPTrainer(data, vehicle=VEHICLE, hidden=8, schedule=sched, dtype=F64)
    trainer.warm_start(validate=key)
    trainer.rollouts(key)
    assert trainer.stopped_early and trainer.epochs_done == 2
    assert [s for s, _ in trainer.history] == ["warm 160", "warm 160/rollout 2"]
    assert trainer.best[1] == "warm 160"
    again = MLPTrainer(data, vehicle=VEHICLE, hidden=8, schedule=replace(sched, patience=0), dtype=F64)
    again.warm_start(validate=key)
    again.rollouts(key)
    assert not again.stopped_early and again.epochs_done == 8 and len(again.history) == 5


def test_mlp_training_is_deterministic_and_lowers_the_error(kinematic):
    _, data = kinematic
    sched = MLPTraining(warm_steps=200, batch=64, warm_rows=2000, epochs=3, steps_per_epoch=2, windows=8,
                        horizon_start=2, horizon_end=10, start_fraction=0.5)
    start = init_mlp(data, vehicle=VEHICLE, hidden=8, seed=3)
    a = fit_mlp(data, vehicle=VEHICLE, hidden=8, seed=3, schedule=sched, dtype=F64)
    b = fit_mlp(data, vehicle=VEHICLE, hidden=8, seed=3, schedule=sched, dtype=F64)
    for x, y in zip(a.state_dict().values(), b.state_dict().values()):
        assert torch.equal(x, y)
    split = _split(data)
    assert score_model(a, split).epsilon < 0.5 * score_model(start, split).epsilon


# --- divergence ---------------------------------------------------------------------------------------------
def test_a_diverged_rollout_is_nan_from_the_step_it_left_the_box_and_reported(kinematic):
    _, data = kinematic
    model = _arx(data)
    u_true = data.states[..., 6]  # (batch, time)
    bound = 0.5 * float(u_true[:, 0].max() + u_true.max())  # above every start, below the fastest row's peak
    over = u_true > bound  # the model reproduces the truth (1e-8) until it leaves the box
    assert 0 < int(over.any(1).sum()) < data.n_batch
    with torch.no_grad():
        model.bound_high[6] = bound
        pred = model.rollout(data.states[:, 0], data.controls, data.params)[..., :12]
    bad = ~torch.isfinite(pred).all(-1)  # (batch, time)
    first = {}
    for row in range(data.n_batch):
        if bool(over[row].any()):
            k = int(over[row].float().argmax())
            assert bad[row, k:].all() and not bad[row, :k].any()  # NaN from that step on, finite before
            first[row] = k
        else:
            assert not bad[row].any()
    row = min(first, key=lambda r: (first[r], r))
    msg = divergence(pred, _split(data))
    assert msg == f"t = {first[row] * DT:.1f} s on m#{row // 2} ({len(first)} of {data.n_batch} rows)"
    model_split = _split(data)
    assert math.isinf(score_model(model, model_split).epsilon)
    assert divergence(data.states, model_split) is None


# --- the pipeline's entry point -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def splits(kinematic):
    truth, data = kinematic
    parts = {"train": _split(data, "train"), "holdout_vectors": _split(_data(truth, q=4, seed=5), "holdout_vectors"),
             "validation": _split(_data(truth, q=4, seed=6)), "test": _split(_data(truth, q=4, seed=9), "test")}
    return Splits(**parts)


def test_fit_baseline_says_how_it_was_tuned_and_round_trips(splits, tmp_path):
    data = splits["train"].data
    base = {"vehicle": VEHICLE, "names": NAMES}
    tms = TMSConfig(mlp_epochs=2, dtype="float64")
    res, model = fit_baseline("arx", data, splits, n_parameters=100, tms=tms, base=base)
    assert res.name == "ARX" and res.kind == "baseline" and set(res.scores) == set(SPLITS)
    assert res.message.startswith("ARX: ridge ") and "chosen on validation" in res.message
    assert "among 4" in res.message and "diverged" not in res.message  # 2 feature sets at the middle ridge, 2 more ridges
    assert "; test: median ε " in res.message and "(nominal ODE " in res.message
    assert res.scores["test"].epsilon < 1e-6  # the linear kinematic system is in its model class
    # the default schedule, sized to the data: 480 one-step rows get the floor of 200 warm-start steps
    mres, mlp = fit_baseline("mlp", data, splits, n_parameters=100, tms=tms, base=base, mlp_widths=(3,))
    assert mres.name == "MLP" and "known kinematics" in mres.message and "width 3" in mres.message
    assert "of 200 one-step warm-start steps then" in mres.message and "of 2 rollout epochs" in mres.message
    assert "the selected candidate has 100" in mres.message
    x0, u, p = splits["test"].data.states[:, 0], splits["test"].data.controls, splits["test"].data.params
    for m in (model, mlp):
        save_checkpoint(tmp_path / "ck.pt", m.checkpoint_payload(), kind="model")
        again = baseline_from_payload(load_checkpoint(tmp_path / "ck.pt", kind="model"))
        assert type(again) is type(m) and again.config == m.config
        with torch.no_grad():
            assert torch.equal(again.rollout(x0, u, p), m.rollout(x0, u, p))
    with pytest.raises(ValueError, match=r"unknown baseline 'gru'; valid: \['arx', 'mlp'\]"):
        fit_baseline("gru", data, splits, n_parameters=1, tms=tms, base=base)


# --- TorchScript and checkpoints ----------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["arx", "mlp"])
def test_scripted_matches_eager_and_payload_round_trips(kinematic, tmp_path, kind):
    _, data = kinematic
    if kind == "arx":
        model = fit_arx(data, vehicle=VEHICLE, features="physical_p", ridge=1e-6)
    else:
        model = init_mlp(data, vehicle=VEHICLE, hidden=6, seed=1, features="physical")
    x0, u, p = data.states[:3, 0], data.controls[:3, :20], data.params[:3]
    with torch.no_grad():
        y = model.rollout(x0, u, p)
        s = torch.jit.script(model)
        torch.testing.assert_close(s.rollout(x0, u, p), y, rtol=0, atol=0)
        torch.testing.assert_close(s.step(y[:, 5], u[:, 5], p), model(y[:, 5], u[:, 5], p), rtol=0, atol=0)
        torch.testing.assert_close(s.initial_state(x0, u[:, 0], p), y[:, 0], rtol=0, atol=0)
    s.save(str(tmp_path / "m.pt"))
    torch.save((x0, u, p, y), tmp_path / "io.pt")
    code = ("import sys, torch; sys.modules['neurofuzzy'] = None\n"
            f"m = torch.jit.load(r'{tmp_path / 'm.pt'}'); x0, u, p, y = torch.load(r'{tmp_path / 'io.pt'}')\n"
            "assert torch.equal(m.rollout(x0, u, p), y)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    cls = ARXModel if kind == "arx" else MLPModel
    torch.save(model.checkpoint_payload(), tmp_path / "payload.pt")
    again = cls.from_payload(torch.load(tmp_path / "payload.pt", weights_only=True))
    third = baseline_from_payload(model.checkpoint_payload())
    for m in (again, third):
        assert m.config == model.config and m.num_parameters() == model.num_parameters()
        with torch.no_grad():
            assert torch.equal(m.rollout(x0, u, p), y)


def test_bad_inputs_raise_clear_errors(kinematic):
    _, data = kinematic
    with pytest.raises(ValueError, match=r"horizon_end must be <= 80"):
        fit_mlp(data, vehicle=VEHICLE, schedule=MLPTraining(horizon_end=81))
    with pytest.raises(ValueError, match=r"weights must have shape \(batch, 12\) = \(6, 12\)"):
        fit_mlp(data, vehicle=VEHICLE, weights=torch.ones(6, 11))
    small = TrajectoryData(data.t, data.states[:, :, :4], data.controls, data.params)
    with pytest.raises(ValueError, match=r"the baselines need the AUV layout of 12 states .* got 4 states"):
        _arx(small)
    t = data.t.clone()
    t[3] += 0.05
    with pytest.raises(ValueError, match="time grid t is not uniform; resample it first"):
        _arx(TrajectoryData(t, data.states, data.controls, data.params, param_names=NAMES))
    with pytest.raises(ValueError, match=r"give one name per fuzzy parameter of the data: 2 columns in p, 1 names"):
        fit_arx(data, vehicle=VEHICLE, param_names=("z_g",))
    with pytest.raises(ValueError, match="ridges must be >= 0"):
        _arx(data, ridge=-1.0)
    with pytest.raises(ValueError, match=r"unknown features 'cubic'; valid: \['linear', 'physical', 'physical_p'\]"):
        BaselineConfig(vehicle=VEHICLE, param_names=NAMES, features="cubic")
    with pytest.raises(ValueError, match=r"unknown frame 'body'; valid: \['kinematic', 'heading'\]"):
        BaselineConfig(vehicle=VEHICLE, param_names=NAMES, frame="body")
    model = _arx(data)
    x, u, p = data.states[:2, 0], data.controls[:2], data.params[:2]
    with pytest.raises(ValueError, match=r"x0 must have shape \(batch, 12\) or \(batch, 15\), got \(2, 11\)"):
        model.rollout(x[:, :11], u, p)
    with pytest.raises(ValueError, match=r"u must have shape \(batch, time, control\) with batch 2"):
        model.rollout(x, u[:, 0], p)
    with pytest.raises(ValueError, match=r"p must have shape \(batch, param\) = \(2, 2\), got \(2, 3\)"):
        model.rollout(x, u, torch.zeros(2, 3, dtype=F64))
    with pytest.raises(ValueError, match="the payload holds a 'ARXModel', not a MLPModel"):
        MLPModel.from_payload(model.checkpoint_payload())
    with pytest.raises(ValueError, match="unknown baseline model class 'GRU'"):
        baseline_from_payload({"model_class": "GRU"})
    with pytest.raises(ValueError, match="an ARX model has no hidden layer"):
        ARXModel(BaselineConfig(vehicle=VEHICLE, param_names=NAMES, hidden=4))
    with pytest.raises(ValueError, match="dt must be > 0"):
        BaselineConfig(vehicle=VEHICLE, param_names=NAMES, dt=0.0)
