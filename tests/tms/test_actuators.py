"""The actuators inside the models (neurofuzzy.tms.actuators): given the same commands as the simulator, the model's
actuator states follow the simulator's (lag and saturation), and a model flown from the commands reproduces the
vehicle; a closed-loop maneuver flown with its law around the model matches the simulator's closed loop."""

import math

import pytest
import torch

from neurofuzzy.dynamics import remus100, simulate
from neurofuzzy.dynamics.library import Envelope, draw_maneuvers
from neurofuzzy.tms.actuators import MODEL_STATE_NAMES, ActuatorLags
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config

F64 = torch.float64
H, DT = 0.02, 0.1  # simulation step, model step (s)


def _commands(n: int) -> torch.Tensor:
    """(1, n, 3) commands on the model grid that go beyond every saturation (15 deg fins, 1525 rpm) and back."""
    c = torch.zeros(1, n, 3, dtype=F64)
    c[0, :, 2] = 1000.0
    c[0, 20:, 0] = math.radians(25.0)  # rudder beyond delta_max
    c[0, 60:, 0] = -math.radians(5.0)
    c[0, 30:, 1] = -math.radians(40.0)  # stern plane far beyond
    c[0, 70:, 1] = math.radians(3.0)
    c[0, 40:, 2] = 2500.0  # rpm beyond n_max
    c[0, 80:, 2] = 700.0
    return c


def _simulate(vehicle, x0, commands_model_grid):
    """The simulator on h = 0.02 s with each model-step command held over its five simulation steps."""
    n = commands_model_grid.shape[1]
    k = round(DT / H)
    fine = commands_model_grid[0].repeat_interleave(k, 0)  # (n k, 3)
    fine = torch.cat([fine, fine[-1:]], 0)  # the schedule's last sample (held after the end)
    t = torch.arange(n * k + 1, dtype=F64) * H
    traj = simulate(vehicle, x0, fine, t)
    return traj.states[:, ::k], traj.actuators[:, ::k]


def test_actuator_states_follow_the_simulators_lag_and_saturation():
    vehicle = remus100()
    lags = ActuatorLags(vehicle.to_dict(), ("C_d",))
    c = _commands(100)
    x0 = torch.zeros(1, 12, dtype=F64)
    x0[0, 2], x0[0, 6] = 10.0, 1.3
    _, act = _simulate(vehicle, x0, c)
    p = torch.tensor([[0.42]], dtype=F64)
    track = lags.track(c, p, DT, lags.start(c[:, 0], p))  # (1, 101, 3)
    lim = torch.tensor([math.radians(15.0), math.radians(15.0), 1525.0], dtype=F64)
    assert bool((track.abs() <= lim + 1e-12).all()), "the model's actuators never pass the saturation"
    assert float(track[0, 55, 0]) == pytest.approx(math.radians(15.0), rel=1e-6)  # held at the limit
    # from 1000 rpm toward n_max = 1525 (not the 2500 commanded) with T_n = 1 s: 1.9 s after the step at 4 s
    assert float(track[0, 59, 2]) == pytest.approx(1525.0 - 525.0 * math.exp(-1.9), rel=1e-12)
    # the simulator integrates the same lag by RK4 at h/T = 0.2 (fins) and 0.02 (propeller): its local error
    # per step is about (h/T)^5 / 120 of the step's change, so the two agree to ~1e-5 of each range
    scale = torch.tensor([math.radians(15.0), math.radians(15.0), 1525.0], dtype=F64)
    assert float(((track - act) / scale).abs().max()) < 1e-4


def test_a_fuzzy_lag_is_read_from_p():
    vehicle = remus100()
    lags = ActuatorLags(vehicle.to_dict(), ("C_d", "T_n"))
    c = torch.full((2, 30, 3), 1200.0, dtype=F64)
    c[..., :2] = 0.0
    p = torch.tensor([[0.42, 0.5], [0.42, 2.0]], dtype=F64)
    a0 = torch.zeros(2, 3, dtype=F64)
    track = lags.track(c, p, DT, a0)
    t = DT * torch.arange(31, dtype=F64)
    expect = 1200.0 * (1 - torch.exp(-t[None] / torch.tensor([[0.5], [2.0]], dtype=F64)))
    torch.testing.assert_close(track[..., 2], expect, rtol=1e-12, atol=1e-9)


def test_model_from_commands_reproduces_the_simulator():
    """The secant physics (exact for C_d) driven by the commands only: the vehicle's states and its actuators
    within what Δτ = 0.1 s allows (a few mm over 10 s), the command saturated as the vehicle saturates it."""
    vehicle = remus100()
    model = PhysicsFuzzyModel(model_config(vehicle.to_dict(), ["C_d"], [0.36], [0.42], [0.48]))
    c = _commands(100)
    x0 = torch.zeros(1, 12, dtype=F64)
    x0[0, 2], x0[0, 6] = 10.0, 1.3
    states, act = _simulate(vehicle, x0, c)
    pred = model.rollout(x0, c, torch.tensor([[0.42]], dtype=F64)).detach()
    assert pred.shape == (1, 101, len(MODEL_STATE_NAMES))
    scale = torch.tensor([math.radians(15.0), math.radians(15.0), 1525.0], dtype=F64)
    assert float(((pred[..., 12:] - act) / scale).abs().max()) < 1e-4
    err = (pred[..., :12] - states).abs().amax(dim=(0, 1))
    assert float(err[:3].max()) < 0.02, err  # metres over 10 s
    assert float(err[3:6].max()) < 2e-3, err  # rad


def test_closed_loop_law_around_the_model_matches_the_simulators_closed_loop():
    """A zig-zag and a depth/heading autopilot sampling every Δτ: the simulator flies them, the model flies them
    with the law reading its own predicted states (neurofuzzy.tms.flight.fly_data); the two agree as open-loop
    flights do (the law adds no error of its own when truth and model sample it at the same instants)."""
    from neurofuzzy.data.maneuver_set import simulate_maneuver_set
    from neurofuzzy.fuzzy import FuzzyVector, TriangularFuzzyNumber
    from neurofuzzy.tms.data import TrajectoryData
    from neurofuzzy.tms.flight import fly_data

    vehicle = remus100()
    t = torch.arange(0, 20.0 + 1e-9, H, dtype=F64)
    batch = draw_maneuvers(Envelope(), {"zigzag": 1, "depth_heading": 1}, t, seed=4)
    assert batch.closed_loop == (True, True)
    fv = FuzzyVector({"C_d": TriangularFuzzyNumber(0.36, 0.42, 0.48)})
    P = torch.tensor([[0.42], [0.36], [0.48]], dtype=F64)
    ms = simulate_maneuver_set(vehicle, fv, P, batch, roles=("nominal", "vertex", "vertex"), nominal_index=0,
                               law_period=DT)
    tt, states, cmd = ms.on_model_grid(DT)
    data = TrajectoryData(t=tt, states=states.reshape(6, -1, 12), controls=cmd.reshape(6, -1, 3),
                          params=P.repeat(2, 1))
    model = PhysicsFuzzyModel(model_config(vehicle.to_dict(), ["C_d"], [0.36], [0.42], [0.48]))
    closed = fly_data(model, data, ms.maneuvers, 3)
    replay = fly_data(model, data, None, 3)
    err_closed = (closed[..., :12] - data.states).abs().amax(dim=(0, 1))
    err_replay = (replay[..., :12] - data.states).abs().amax(dim=(0, 1))
    assert float(err_closed[:3].max()) < 0.02, err_closed
    assert float(err_closed[5]) < 2e-3, err_closed  # heading, rad
    assert float(err_replay[:3].max()) < 0.02, err_replay
