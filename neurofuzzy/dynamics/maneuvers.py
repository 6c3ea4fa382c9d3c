"""Named maneuvers: ``make_maneuver(name, t, **params)`` returns controls that ``simulate`` accepts.

Schedules carry their sample times ``t``, so they can drive a simulation on another grid (zero-order hold).

Registered:

- ``constant`` (delta_r=0, delta_s=0, n=1000): fixed commands, a :class:`ControlSchedule`.
- ``turn_dive``: excites surge, heave, pitch and yaw together: an rpm step ``n0 -> n1`` at ``t_n``, a rudder
  zig-zag of +-``rudder_deg`` (half-period ``rudder_half_period``, from ``t_rudder``) and stern-plane steps
  ``stern_deg`` at the times ``stern_times`` with alternating sign (0 after the last), a
  :class:`ControlSchedule`.
  The default switching times (4, 10, 14, 16, 24, ... s) lie on grids of h = 0.1, 0.08, 0.04, 0.02 s, so
  step-halving studies see the same commands.
- ``depth_heading``: closed loop, a :class:`DepthHeadingAutopilot` following ``depth_steps`` and
``heading_steps``
  at ``n`` rpm (remaining keywords are autopilot gains).

``register_maneuver(name, factory)`` adds one; ``factory(t, **params)``.

Shape:
    ``t`` ``(time,)``; schedules hold ``(time, control)`` commands.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import fields
from typing import Callable

import torch

from neurofuzzy.utils.registry import Registry

from neurofuzzy.dynamics.controls import ControlSchedule, DepthHeadingAutopilot

__all__ = ["MANEUVERS", "make_maneuver", "register_maneuver"]

MANEUVERS = Registry("maneuver", check=callable, expected="a callable factory(t, **params)")
_EPS = 1e-9  # s


def register_maneuver(name: str, factory: Callable, *, overwrite: bool = False) -> Callable:
    """Register ``factory(t, **params) -> controls`` under ``name``."""
    return MANEUVERS.register(name, factory, overwrite=overwrite)


def make_maneuver(name: str, t, **params):
    """Controls of the maneuver ``name`` on the time grid ``t``; unknown names or parameters raise
    ValueError."""
    factory = MANEUVERS.get(name)
    sig = inspect.signature(factory)
    if not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        valid = [p for p in sig.parameters if p != "t"]
        unknown = sorted(set(params) - set(valid))
        if unknown:
            raise ValueError(f"maneuver {name!r} has no parameter(s) {unknown}; valid parameters are {valid}")
    t = torch.as_tensor(t, dtype=torch.float64)
    if t.ndim != 1 or t.numel() < 2:
        raise ValueError(f"maneuver time grid t must have shape (N+1,) with N >= 1, got {tuple(t.shape)}")
    return factory(t, **params)


def _constant(t: torch.Tensor, delta_r: float = 0.0, delta_s: float = 0.0, n: float = 1000.0) -> ControlSchedule:
    cmd = torch.tensor([delta_r, delta_s, n], dtype=torch.float64)
    return ControlSchedule(cmd.expand(t.numel(), 3).clone(), t=t)


def _turn_dive(t: torch.Tensor, n0: float = 800.0, n1: float = 1200.0, t_n: float = 10.0,
               rudder_deg: float = 10.0, rudder_half_period: float = 10.0, t_rudder: float = 4.0,
               stern_deg: float = 5.0, stern_times: tuple[float, ...] = (16.0, 36.0, 48.0)) -> ControlSchedule:
    te = t + _EPS  # a switching time within _EPS of a grid point counts as on it (k h is not exact in binary)
    n = torch.where(te >= t_n, n1, n0)
    k = torch.floor((te - t_rudder) / rudder_half_period)
    zig = torch.where(torch.remainder(k, 2) == 0, 1.0, -1.0)
    delta_r = torch.where(te >= t_rudder, math.radians(rudder_deg) * zig, 0.0)
    delta_s = torch.zeros_like(t)
    times = sorted(float(s) for s in stern_times)
    for i, t_i in enumerate(times):
        sign = 0.0 if i == len(times) - 1 else (1.0 if i % 2 == 0 else -1.0)
        delta_s = torch.where(te >= t_i, sign * math.radians(stern_deg), delta_s)
    return ControlSchedule(torch.stack([delta_r, delta_s, n], -1), t=t)


def _depth_heading(t: torch.Tensor, depth_steps=((0.0, 0.0), (5.0, 10.0)), heading_steps=((0.0, 0.0), (20.0, 0.5)),
                   n: float = 1000.0, **gains) -> DepthHeadingAutopilot:
    valid = [f.name for f in fields(DepthHeadingAutopilot) if f.name not in ("depth_steps", "heading_steps", "n")]
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise ValueError(f"maneuver 'depth_heading' has no parameter(s) {unknown}; valid parameters are "
                         f"{['depth_steps', 'heading_steps', 'n', *valid]}")
    return DepthHeadingAutopilot(depth_steps=depth_steps, heading_steps=heading_steps, n=n, **gains)


register_maneuver("constant", _constant)
register_maneuver("turn_dive", _turn_dive)
register_maneuver("depth_heading", _depth_heading)
