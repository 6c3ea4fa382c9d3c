"""Maneuvers registry and the depth-and-heading autopilot."""

import math

import pytest
import torch

from neurofuzzy.dynamics import (MANEUVERS, ControlSchedule, DepthHeadingAutopilot, make_maneuver,
                                 register_maneuver, remus100, simulate)

F64 = torch.float64


def test_registry_and_errors():
    assert {"constant", "turn_dive", "depth_heading"} <= set(MANEUVERS)
    t = torch.linspace(0, 1, 11, dtype=F64)
    with pytest.raises(ValueError, match=r"^unknown maneuver 'zigzag'; valid: constant, depth_heading, turn_dive$"):
        make_maneuver("zigzag", t)
    with pytest.raises(ValueError, match=r"maneuver 'constant' has no parameter\(s\) \['rpm'\]"):
        make_maneuver("constant", t, rpm=3)
    with pytest.raises(ValueError, match=r"maneuver 'depth_heading' has no parameter\(s\) \['K_q'\]"):
        make_maneuver("depth_heading", t, K_q=1.0)
    with pytest.raises(ValueError, match="already registered"):
        register_maneuver("constant", lambda t: None)
    with pytest.raises(ValueError, match="depth_steps must be a sequence of"):
        DepthHeadingAutopilot(depth_steps=5.0)
    with pytest.raises(ValueError, match=r"ControlSchedule commands must have shape"):
        ControlSchedule(torch.zeros(4, 2))


def test_turn_dive_commands():
    t = torch.arange(601, dtype=F64) * 0.1
    c = make_maneuver("turn_dive", t).commands
    n, dr, ds = c[:, 2], c[:, 0], c[:, 1]
    assert float(n[0]) == 800.0 and float(n[100]) == 1200.0 and float(n[99]) == 800.0  # rpm step at 10 s
    assert float(dr[39]) == 0.0 and dr[40] == pytest.approx(math.radians(10)) and dr[140] == pytest.approx(-dr[40])
    assert ds[160] == pytest.approx(math.radians(5)) and ds[360] == pytest.approx(-ds[160]) and float(ds[480]) == 0


def test_depth_heading_autopilot_tracks_steps():
    t = torch.arange(801, dtype=F64) * 0.05  # 40 s
    x0 = torch.zeros(12, dtype=F64)
    x0[6] = 1.5
    law = make_maneuver("depth_heading", t, depth_steps=((0.0, 0.0), (2.0, 5.0)), heading_steps=((0.0, 0.0),
                                                                                                 (10.0, 0.5)))
    traj = simulate(remus100(), x0, law, t)
    assert traj.status.tolist() == [0]
    z, psi = traj.states[0, :, 2], traj.states[0, :, 5]
    assert float(z[-1]) == pytest.approx(5.0, abs=0.3)
    assert float(psi[-1]) == pytest.approx(0.5, abs=0.02)
    assert float(traj.commands[0, 0, 2]) == 1000.0
    assert float(traj.actuators[0, :, 1].abs().max()) <= math.radians(15.0) + 1e-15
