"""The C kernel (simulate's default engine) against the tensor path, record_every, and the thread choice."""

import math

import pytest
import torch

from neurofuzzy.dynamics import (STATUS_NONFINITE, STATUS_OK, STATUS_PITCH_SINGULAR, Terms, make_maneuver, remus100,
                                 simulate)
from neurofuzzy.dynamics.kernel import load_kernel

F64 = torch.float64

pytestmark = pytest.mark.skipif(load_kernel() is None, reason="no C compiler: simulate runs the tensor path")


def _random_case(Q: int, steps: int, seed: int):
    """Q vehicles with random coefficients (+-20 % around REMUS 100), random initial states and per-vehicle random
    piecewise-constant commands (some beyond the saturation limits)."""
    g = torch.Generator().manual_seed(seed)
    nominal = remus100()
    names = ("B", "z_g", "C_d", "T_surge", "T_yaw", "CL_delta_r", "CL_delta_s", "D_decay", "K_T0", "e_oswald")
    over = {n: nominal[n] * (0.8 + 0.4 * torch.rand(Q, generator=g, dtype=F64)) for n in names}
    x0 = 0.2 * torch.randn(Q, 12, generator=g, dtype=F64)
    x0[:, 6] += 1.5
    t = torch.arange(steps + 1, dtype=F64) * 0.05
    hold = torch.randint(0, 4, (steps + 1,), generator=g).cumsum(0) // 10  # switching every ~6 steps
    levels = torch.randn(Q, int(hold.max()) + 1, 3, generator=g, dtype=F64)
    levels[..., :2] *= 0.4  # rad, some beyond delta_max = 0.26
    levels[..., 2] = 1700.0 * levels[..., 2]  # rpm, some beyond n_max and negative
    return remus100(**over), x0, levels[:, hold], t


@pytest.mark.parametrize("terms", [Terms(), Terms.conservative(), Terms(hull=False), Terms(actuation=False)])
def test_kernel_equals_tensor_path(terms):
    vehicle, x0, controls, t = _random_case(13, 60, seed=1)
    ref = simulate(vehicle, x0, controls, t, compile=False, terms=terms)
    new = simulate(vehicle, x0, controls, t, compile="kernel", terms=terms)
    assert int((ref.status == STATUS_OK).sum()) >= 10  # (without damping one may pitch up to the limit)
    assert new.status.tolist() == ref.status.tolist()
    # same terms, only the order of a few floating-point sums differs
    torch.testing.assert_close(new.states, ref.states, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(new.actuators, ref.actuators, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(new.commands, ref.commands, rtol=0, atol=0)


def test_kernel_status_codes_and_freezing_equal_tensor_path():
    vehicle, x0, controls, t = _random_case(9, 40, seed=2)
    x0[1, 4] = math.radians(84.9)  # pitches past the limit within a few steps
    x0[2, 4] = math.radians(86.0)  # starts beyond it
    x0[3, 6] = 1e200  # overflows
    ref = simulate(vehicle, x0, controls, t, compile=False)
    new = simulate(vehicle, x0, controls, t, compile="kernel")
    assert new.status.tolist() == ref.status.tolist()
    assert {int(new.status[1]), int(new.status[2]), int(new.status[3])} <= {STATUS_PITCH_SINGULAR, STATUS_NONFINITE}
    assert new.fail_index.tolist() == ref.fail_index.tolist()
    torch.testing.assert_close(new.states, ref.states, rtol=1e-12, atol=1e-12)


def test_kernel_closed_loop_equals_tensor_path():
    t = torch.arange(81, dtype=F64) * 0.05
    z_g = torch.tensor([0.015, 0.02, 0.03])
    law = make_maneuver("depth_heading", t, depth_steps=((0.0, 5.0),), heading_steps=((0.0, 0.3),))
    ref = simulate(remus100(z_g=z_g), torch.tensor([0.0] * 6 + [1.5] + [0.0] * 5, dtype=F64), law, t,
                   compile=False)
    new = simulate(remus100(z_g=z_g), torch.tensor([0.0] * 6 + [1.5] + [0.0] * 5, dtype=F64), law, t)
    torch.testing.assert_close(new.states, ref.states, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(new.commands, ref.commands, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("engine", ["kernel", False])
def test_record_every_keeps_the_subgrid(engine):
    vehicle, x0, controls, t = _random_case(5, 60, seed=3)
    x0[4, 4] = math.radians(84.9)
    full = simulate(vehicle, x0, controls, t, compile=engine)
    sub = simulate(vehicle, x0, controls, t, compile=engine, record_every=4)
    torch.testing.assert_close(sub.t, full.t[::4], rtol=0, atol=0)
    torch.testing.assert_close(sub.states, full.states[:, ::4], rtol=0, atol=0)
    torch.testing.assert_close(sub.actuators, full.actuators[:, ::4], rtol=0, atol=0)
    torch.testing.assert_close(sub.commands, full.commands[:, ::4], rtol=0, atol=0)
    assert sub.status.tolist() == full.status.tolist()
    # the first recorded index at or after the first state that could not be computed
    expect = [-1 if f < 0 else -(-f // 4) for f in full.fail_index.tolist()]
    assert sub.fail_index.tolist() == expect


def test_record_every_must_divide_the_steps():
    vehicle, x0, controls, t = _random_case(2, 10, seed=4)
    with pytest.raises(ValueError, match=r"record_every must be a positive integer that divides .* N = 10, got 3"):
        simulate(vehicle, x0, controls, t, record_every=3)


def test_kernel_threads_give_identical_results():
    vehicle, x0, controls, t = _random_case(101, 30, seed=5)
    one = simulate(vehicle, x0, controls, t, threads=1)
    two = simulate(vehicle, x0, controls, t, threads=2)
    torch.testing.assert_close(two.states, one.states, rtol=0, atol=0)


def test_kernel_refuses_what_it_cannot_run():
    vehicle, x0, controls, t = _random_case(2, 10, seed=6)
    with pytest.raises(ValueError, match=r"compile='kernel' cannot run: it integrates with rk4 only"):
        simulate(vehicle, x0, controls, t, method="euler", compile="kernel")
    with pytest.raises(ValueError, match=r"compile='kernel' cannot run: it computes in float64 only"):
        simulate(vehicle, x0.float(), controls.float(), t, dtype=torch.float32, compile="kernel")
    with pytest.raises(ValueError, match=r"compile must be 'auto', False, True or 'kernel', got 'fast'"):
        simulate(vehicle, x0, controls, t, compile="fast")
