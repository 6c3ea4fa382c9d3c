"""simulate(): batching, controls, actuators, dtypes, status codes and bad input."""

import math

import pytest
import torch

from neurofuzzy.dynamics import (INTEGRATORS, STATUS_NONFINITE, STATUS_OK, STATUS_PITCH_SINGULAR, ControlSchedule,
                                 SimulationError, make_maneuver, remus100, simulate)

F64 = torch.float64


def _grid(T, h):
    return torch.arange(round(T / h) + 1, dtype=F64) * h


def _x0(Q=None, u=1.5):
    x0 = torch.zeros(12, dtype=F64)
    x0[6] = u
    return x0 if Q is None else x0.expand(Q, 12).clone()


def test_batched_equals_looped():
    Q = 4
    over = dict(B=torch.tensor([300.0, 304.4, 306.0, 302.0]), z_g=torch.tensor([0.01, 0.02, 0.03, 0.025]),
                C_d=torch.tensor([0.35, 0.42, 0.5, 0.45]), T_surge=torch.tensor([10.0, 20.0, 30.0, 15.0]),
                CL_delta_s=torch.tensor([0.5, 0.7, 0.9, 0.6]))
    t = _grid(4.0, 0.02)
    x0 = _x0(Q)
    x0[:, 5] = torch.tensor([0.0, 0.3, -0.2, 1.0])
    base = make_maneuver("turn_dive", t, t_rudder=1.0, t_n=2.0, stern_times=(0.5, 2.5, 3.5)).commands
    controls = base.expand(Q, -1, -1).clone()
    controls[:, :, 2] *= torch.tensor([0.8, 1.0, 1.1, 1.3])[:, None]
    batched = simulate(remus100(**over), x0, controls, t)
    for j in range(Q):
        single = simulate(remus100(**{k: float(v[j]) for k, v in over.items()}), x0[j], controls[j], t)
        torch.testing.assert_close(batched.states[j], single.states[0], rtol=0, atol=1e-12)
        torch.testing.assert_close(batched.actuators[j], single.actuators[0], rtol=0, atol=1e-12)
    assert batched.states.shape == (Q, t.numel(), 12) and batched.commands.shape == (Q, t.numel(), 3)
    assert batched.status.dtype == torch.int8 and batched.method == "rk4"


def test_closed_loop_batched_equals_looped():
    t = _grid(2.0, 0.05)
    z_g = torch.tensor([0.015, 0.03])
    law = make_maneuver("depth_heading", t, depth_steps=((0.0, 5.0),), heading_steps=((0.0, 0.3),))
    batched = simulate(remus100(z_g=z_g), _x0(), law, t)
    for j in range(2):
        single = simulate(remus100(z_g=float(z_g[j])), _x0(), law, t)
        torch.testing.assert_close(batched.states[j], single.states[0], rtol=0, atol=1e-12)
        torch.testing.assert_close(batched.commands[j], single.commands[0], rtol=0, atol=1e-12)


def test_law_equals_schedule_and_schedule_resampling():
    t = _grid(1.0, 0.05)
    cmd = torch.tensor([0.1, -0.05, 900.0], dtype=F64)
    a = simulate(remus100(), _x0(), cmd.expand(t.numel(), 3), t)
    b = simulate(remus100(), _x0(), lambda tk, x, act: cmd.expand(x.shape[0], 3), t)
    torch.testing.assert_close(a.states, b.states, rtol=0, atol=0)
    # a schedule with its own (coarser) times is zero-order held onto t
    sched = ControlSchedule(torch.stack([cmd, cmd * 2]), t=torch.tensor([0.0, 0.5], dtype=F64))
    c = simulate(remus100(), _x0(), sched, t)
    assert torch.equal(c.commands[0, 9], cmd) and torch.equal(c.commands[0, 10], cmd * 2)  # t[10] = 0.5 s


def test_actuator_lag_and_saturation_against_exponential():
    t = _grid(3.0, 0.02)
    cmd = torch.tensor([math.radians(30.0), 0.1, 1200.0], dtype=F64)  # rudder command beyond 15 deg
    traj = simulate(remus100(), _x0(), cmd.expand(t.numel(), 3), t, actuator0=torch.tensor([0.0, 0.0, 200.0],
                                                                                              dtype=F64))
    act = traj.actuators[0]
    ref_n = 1200.0 + (200.0 - 1200.0) * torch.exp(-t / 1.0)
    ref_dr = math.radians(15.0) * (1 - torch.exp(-t / 0.1))
    torch.testing.assert_close(act[:, 2], ref_n, rtol=0, atol=1e-6)  # RK4 h = 0.02 on a lag of 1 s: error ~1e-9
    torch.testing.assert_close(act[:, 0], ref_dr, rtol=0, atol=2e-6)  # lag of 0.1 s: h lambda = -0.2
    assert float(act[:, 0].max()) <= math.radians(15.0)
    # without actuator0 the actuators start at the (saturated) first command
    assert simulate(remus100(), _x0(), cmd.expand(t.numel(), 3), t).actuators[0, 0, 0] == math.radians(15.0)


@pytest.mark.parametrize("method", sorted(INTEGRATORS))
def test_every_integrator_runs_and_agrees(method):
    t = _grid(2.0, 0.05)
    controls = make_maneuver("constant", t, delta_r=0.1, delta_s=0.05, n=1000.0)
    traj = simulate(remus100(), _x0(), controls, t, method=method)
    ref = simulate(remus100(), _x0(), controls, _grid(2.0, 0.0125))
    tol = {"euler": 5e-2}.get(method, 1e-5)
    torch.testing.assert_close(traj.states[0, -1], ref.states[0, -1], rtol=0, atol=tol)
    assert traj.method == method and int(traj.status[0]) == STATUS_OK


def test_float32_runs_close_to_float64_and_no_silent_mixing():
    t = _grid(2.0, 0.02)
    c64 = make_maneuver("turn_dive", t, t_rudder=0.5)
    a = simulate(remus100(), _x0(), c64, t)
    b = simulate(remus100(), _x0().float(), c64, t, dtype=torch.float32)
    assert b.states.dtype == torch.float32
    torch.testing.assert_close(b.states.double(), a.states, rtol=1e-4, atol=1e-4)
    with pytest.raises(ValueError, match=r"x0 is torch.float32 but the simulation dtype is torch.float64"):
        simulate(remus100(), _x0().float(), c64, t)
    with pytest.raises(ValueError, match="dtype must be torch.float64 or torch.float32"):
        simulate(remus100(), _x0(), c64, t, dtype=torch.float16)


def test_pitch_singularity_status_and_strict():
    t = _grid(1.0, 0.01)
    x0 = _x0(2)
    x0[1, 4], x0[1, 10] = math.radians(80.0), 1.0  # pitching up at 1 rad/s through 85 deg
    controls = torch.zeros(t.numel(), 3, dtype=F64)
    traj = simulate(remus100(), x0, controls, t)
    assert traj.status.tolist() == [STATUS_OK, STATUS_PITCH_SINGULAR]
    k = int(traj.fail_index[1])
    assert 0 < k < t.numel() and int(traj.fail_index[0]) == -1
    assert bool(torch.isfinite(traj.states).all())
    assert torch.equal(traj.states[1, k:], traj.states[1, k - 1].expand(t.numel() - k, 12))  # frozen
    assert float(traj.states[1, k - 1, 4].abs()) < math.radians(85.0)
    with pytest.raises(SimulationError, match=r"trajectory 1 became pitch singular at t = 0\.\d+ s \(time index \d+\)"):
        simulate(remus100(), x0, controls, t, strict=True)
    x0[0, 4] = math.radians(89.0)  # beyond the limit from the start
    assert int(simulate(remus100(), x0, controls, t).fail_index[0]) == 0


def test_nonfinite_blow_up_status():
    t = _grid(0.2, 0.02)
    x0 = _x0(3)
    x0[2, 6] = 1e155  # u^2 overflows to inf in the first stage
    traj = simulate(remus100(), x0, torch.zeros(t.numel(), 3, dtype=F64), t)
    assert traj.status.tolist() == [STATUS_OK, STATUS_OK, STATUS_NONFINITE]
    assert int(traj.fail_index[2]) == 1 and bool(torch.isfinite(traj.states).all())
    assert traj.summary() == {"ok": 2, "non-finite": 1, "pitch singular": 0}
    with pytest.raises(SimulationError, match=r"trajectory 2 became non-finite at t = 0\.02 s \(time index 1\)"):
        simulate(remus100(), x0, torch.zeros(t.numel(), 3, dtype=F64), t, strict=True)


@pytest.mark.parametrize("x0, controls, t, match", [
    ("nan_x0", None, None, r"x0 contains NaN or inf"),
    (torch.zeros(11, dtype=F64), None, None, r"x0 must have shape \(12,\) or \(Q, 12\)"),
    (None, torch.zeros(11, 2, dtype=F64), None, r"controls must have shape \(N\+1, 3\) or \(Q, N\+1, 3\)"),
    (None, torch.zeros(10, 3, dtype=F64), None, r"controls have 10 time points but t has 11"),
    (None, "nan_controls", None, r"controls contains NaN or inf"),
    (None, None, torch.tensor([0.0, 0.1, 0.1]), r"t must be strictly increasing"),
    (None, None, torch.tensor([0.0]), r"t must have shape \(N\+1,\) with N >= 1"),
    (torch.zeros(3, 12, dtype=F64), torch.zeros(2, 11, 3, dtype=F64), None, r"batch sizes disagree"),
])
def test_bad_input(x0, controls, t, match):
    tt = _grid(1.0, 0.1) if t is None else t
    if isinstance(x0, str):
        x0 = _x0()
        x0[3] = float("nan")
    if isinstance(controls, str):
        controls = torch.zeros(tt.numel(), 3, dtype=F64)
        controls[4, 1] = float("nan")
    x0 = _x0() if x0 is None else x0
    controls = torch.zeros(tt.numel(), 3, dtype=F64) if controls is None else controls
    with pytest.raises(ValueError, match=match):
        simulate(remus100(), x0, controls, tt)


def test_bad_options():
    t = _grid(1.0, 0.1)
    c = torch.zeros(t.numel(), 3, dtype=F64)
    with pytest.raises(ValueError, match=r"^unknown integration method 'rk3'; valid: dopri5, euler, rk4, rk5$"):
        simulate(remus100(), _x0(), c, t, method="rk3")
    with pytest.raises(ValueError, match=r"batch sizes disagree: \{'vehicle': 2, 'x0': 3\}"):
        simulate(remus100(C_d=torch.tensor([0.4, 0.5])), _x0(3), c, t)
    with pytest.raises(ValueError, match=r"control law must return shape \(1, 3\) or \(3,\)"):
        simulate(remus100(), _x0(), lambda tk, x, a: torch.zeros(2, 2, dtype=F64), t)
    with pytest.raises(TypeError, match="vehicle must be a Vehicle"):
        simulate({"L": 1.6}, _x0(), c, t)
