"""Integrators: orders on a linear ODE (scipy expm reference), and RK4 convergence on a 60 s turn-and-dive."""

import numpy as np
import pytest
import scipy.integrate
import torch

from neurofuzzy.dynamics import INTEGRATORS, get_integrator, make_maneuver, register_integrator, remus100, simulate
from neurofuzzy.dynamics.actuators import actuator_limits, saturate
from neurofuzzy.dynamics.forces import strip_positions
from neurofuzzy.dynamics.params import pack
from neurofuzzy.dynamics.rhs import rhs
from tests.dynamics.problems import linear_problem

F64 = torch.float64


def _solve_linear(integrator, h, T=2.0):
    A, y0, exact = linear_problem()
    At = torch.tensor(A)
    f = lambda y: At @ y  # noqa: E731
    y = torch.tensor(y0).unsqueeze(1)  # (state, batch=1)
    for _ in range(round(T / h)):
        y = integrator.advance(f, y, h)
    return float(np.abs(y[:, 0].numpy() - exact(T)).max())


@pytest.mark.parametrize("name, order", [("euler", 1), ("rk4", 4), ("rk5", 5)])
def test_fixed_step_order_on_linear_ode(name, order):
    e1, e2 = _solve_linear(get_integrator(name), 0.02), _solve_linear(get_integrator(name), 0.01)
    assert np.log2(e1 / e2) == pytest.approx(order, abs=0.15)


def test_dopri5_meets_its_tolerance_at_requested_times():
    A, y0, exact = linear_problem()
    At = torch.tensor(A)
    dopri = get_integrator("dopri5")
    y, h = torch.tensor(y0).unsqueeze(1), 0.1
    active = torch.ones(1, dtype=torch.bool)
    for _ in range(4):  # four output intervals of 0.5 s
        y, h, _ = dopri.advance(lambda z: At @ z, y, 0.5, h, active)
    assert float(np.abs(y[:, 0].numpy() - exact(2.0)).max()) < 1e-6


def test_registry_errors():
    with pytest.raises(ValueError, match=r"^unknown integration method 'rk9'; valid: dopri5, euler, rk4, rk5$"):
        get_integrator("rk9")
    with pytest.raises(ValueError, match="already registered"):
        register_integrator("rk4", INTEGRATORS["rk4"])
    with pytest.raises(TypeError, match="FixedStep or Adaptive"):
        register_integrator("mine", object())


def _turn_dive(h, T=60.0):
    t = torch.arange(round(T / h) + 1, dtype=F64) * h
    x0 = torch.zeros(12, dtype=F64)
    x0[6] = 1.5
    return t, x0, make_maneuver("turn_dive", t)


def test_rk4_convergence_on_turn_dive():
    """Halving h shrinks the change by 2^4; the h = 0.02 s run agrees with scipy DOP853 to its predicted
    error."""
    runs = {}
    for h in (0.08, 0.04, 0.02):
        t, x0, controls = _turn_dive(h)
        runs[h] = simulate(remus100(), x0, controls, t).states[0]
    s = runs[0.02]
    # the maneuver excites surge, heave, pitch and yaw
    for i, amp in ((6, 0.3), (8, 0.01), (10, 0.01), (11, 0.05)):
        assert float(s[:, i].max() - s[:, i].min()) > amp
    d1 = (runs[0.08] - runs[0.04][::2]).abs().max()
    d2 = (runs[0.04] - runs[0.02][::2]).abs().max()
    factor = float(d1 / d2)
    print(f"RK4 step-halving factor on the 60 s turn-and-dive (h = 0.08, 0.04, 0.02 s): {factor:.2f} "
          f"(theory 16, observed order {np.log2(factor):.2f})")
    # Wider than 16 +- 3: at h = 0.08 s the fin lag (h lambda = -0.8) leaves a visible h^5 term; the measured
    # factor
    # was 20.5 here and 18.4 one halving further (0.04, 0.02, 0.01 s), approaching 16 as h -> 0.
    assert 14.0 < factor < 24.0

    # scipy DOP853 reference, segment by segment between command switches, over the first 20 s
    k20 = round(20.0 / 0.02)
    t, x0, controls = _turn_dive(0.02, T=20.0)
    v = remus100()
    p, xi = pack(v, 1), strip_positions()
    cmd = saturate(controls.commands.T.unsqueeze(-1), actuator_limits(p).unsqueeze(1))[..., 0]  # (3, time)
    switches = [0] + [k for k in range(1, t.numel()) if not torch.equal(cmd[:, k], cmd[:, k - 1])] + [t.numel() - 1]
    y = np.concatenate([x0.numpy(), cmd[:, 0].numpy()])
    for a, b in zip(switches[:-1], switches[1:]):
        c = cmd[:, a:a + 1]
        f = lambda _t, z: rhs(torch.from_numpy(z).unsqueeze(1), c, p, xi)[:, 0].numpy()  # noqa: E731
        y = scipy.integrate.solve_ivp(f, (float(t[a]), float(t[b])), y, method="DOP853", rtol=1e-12,
                                      atol=1e-12).y[:, -1]
    err = np.abs(s[k20].numpy() - y[:12]).max()
    richardson = float((runs[0.04][k20 // 2] - s[k20]).abs().max()) / 15
    print(f"RK4 h = 0.02 s vs DOP853 at 20 s: {err:.2e} (Richardson estimate {richardson:.2e})")
    assert err < 3 * richardson + 1e-10
