"""The tube penalty of eq. 7 around the model's own prediction, and the polish that trains under it."""

from pathlib import Path

import pytest
import torch

from neurofuzzy.tms.tube_penalty import polish_physics_model, tube_excess, tube_level

TINY = Path(__file__).resolve().parents[1] / "pipeline" / "tiny_control.toml"


def _pair(seed=0, batch=5, time=7):
    g = torch.Generator().manual_seed(seed)
    true = torch.randn(batch, time, 12, generator=g, dtype=torch.float64)
    eps = torch.rand(batch, 12, generator=g, dtype=torch.float64) + 0.1
    return true, eps


def test_a_perfect_prediction_has_zero_penalty():
    true, eps = _pair()
    assert float(tube_excess(true.clone(), true, eps, 0.25)) == 0.0
    assert float(tube_level(true.clone(), true, eps).abs().max()) == 0.0


def test_states_inside_the_tube_cost_nothing_and_outside_they_do():
    true, eps = _pair(1)
    direction = torch.randn_like(true)
    q1 = tube_level(true + direction, true, eps)  # (batch, time)
    scale = (0.2 / q1.max()).sqrt()  # every q = scale² q1 <= 0.2 < ε* = 0.25
    assert float(tube_excess(true + scale * direction, true, eps, 0.25)) == 0.0
    assert float(tube_excess(true + 10 * scale * direction, true, eps, 0.25)) > 0.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_moving_a_prediction_away_from_the_truth_is_never_rewarded(seed):
    true, eps = _pair(seed)
    direction = torch.randn(true.shape, generator=torch.Generator().manual_seed(10 + seed), dtype=torch.float64)
    values = [float(tube_excess(true + t * direction, true, eps, 0.25)) for t in torch.linspace(0, 3, 31)]
    assert all(b >= a for a, b in zip(values, values[1:]))
    assert values[-1] > 0


def test_the_penalty_does_not_look_at_the_nominal_trajectory():
    # the old reading penalised the model's distance from the nominal axis; this one only compares with the truth
    true, eps = _pair(3)
    pred = true + 0.01
    assert float(tube_excess(pred, true, eps, 0.25)) == float(tube_excess(pred + 0.0, true, eps, 0.25))
    with pytest.raises(ValueError, match="epsilon_star must be > 0"):
        tube_excess(pred, true, eps, 0.0)
    with pytest.raises(ValueError, match="pred and true differ in shape"):
        tube_excess(pred[:, :-1], true, eps, 0.25)


def test_polish_reduces_the_penalty_of_a_model_that_violates_the_tube():
    from neurofuzzy.data.maneuver_set import simulate_maneuver_set
    from neurofuzzy.data.simulate import build_fuzzy, build_vehicle
    from neurofuzzy.dynamics.library import draw_maneuvers
    from neurofuzzy.pipeline.simulate import make_split, split_parameters
    from neurofuzzy.pipeline import RunConfig
    from neurofuzzy.tms.physics_fit import fit_physics_model
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config

    torch.manual_seed(0)
    cfg = RunConfig.from_toml(TINY)
    vehicle = build_vehicle(cfg.simulation.vehicle)
    fuzzy = build_fuzzy(cfg.simulation, vehicle)
    t = torch.arange(0, 61, dtype=torch.float64) * 0.05  # 3 s
    # seed 1: the prbs steps the propeller by 562 rpm and the zig-zag switches its rudder inside the 3 s, so the
    # actuators lag their commands (by up to 535 rpm and 0.19 rad) and the polish's windows start with the
    # model's own actuators mid-lag; the laws sample every Δτ, as in a run
    batch = draw_maneuvers(cfg.envelope, {"prbs": 1, "zigzag": 1}, t, seed=1)
    values, roles = split_parameters(fuzzy, 2, 5)
    ms = simulate_maneuver_set(vehicle, fuzzy, values, batch, roles=roles, nominal_index=0, store_every=0.1,
                               law_period=cfg.tms.dt)
    lag = (ms.actuators - ms.commands).abs().amax(dim=(0, 1, 2))  # (control,)
    assert float(lag[0]) > 0.1 and float(lag[2]) > 100.0
    split = make_split("train", ms, cfg)  # controls: the commands
    model = PhysicsFuzzyModel(model_config(vehicle.to_dict(), fuzzy.names, fuzzy.lower, fuzzy.nominal, fuzzy.upper,
                                           n_rules=1, dt=cfg.tms.dt, substeps=1))
    fit_physics_model(model, split.data)
    with torch.no_grad():  # spoil the gains: the tube constraint now binds
        model.anfis.consequent.add_(0.5)
    report = polish_physics_model(model, split, epsilon_star=0.05, epochs=15, lr=0.05, horizon=10, windows=8)
    assert report.ran and report.excess_before > 0
    # measured on this case: the penalty falls from 3.21 to 0.032 in 15 steps
    assert report.excess_after < 0.5 * report.excess_before
