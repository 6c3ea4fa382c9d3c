"""Controls: a sampled command schedule (open loop) and a batched depth-and-heading autopilot (closed loop).

Both are accepted by :func:`neurofuzzy.dynamics.simulate`. A schedule holds commanded [delta_r, delta_s, n]
(rad, rad, rpm) at sample times, zero-order held; a control law is any callable
``law(t: float, x: (batch, 12), actuators: (batch, 3)) -> (batch, 3)`` of batched torch code, evaluated at the
start of each step and held over it.

:class:`DepthHeadingAutopilot` (stateless PD loops, so it can be evaluated at any step without memory)::

    theta_d = clip(-K_z (z_d - z), +-theta_max)                 depth -> pitch reference (nose down to dive)
    delta_s = -Kp_theta (theta_d - theta) + Kd_theta q           stern plane (delta_s > 0 pitches nose down)
    delta_r =  Kp_psi wrap(psi_d - psi) - Kd_psi r               rudder (delta_r > 0 turns to starboard)
    n = n_ref

z_d(t), psi_d(t) are piecewise-constant reference steps. With no integral action a vehicle that is not
neutrally buoyant keeps a small depth offset.

Shape:
    schedule ``commands`` ``(time, control)`` or ``(batch, time, control)``; law input ``x``
    ``(batch, state)``, ``actuators`` ``(batch, control)``, output ``(batch, control)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

__all__ = ["ControlSchedule", "DepthHeadingAutopilot", "step_reference"]


@dataclass(frozen=True, eq=False)
class ControlSchedule:
    """Commanded [delta_r, delta_s, n] at times ``t`` (seconds, increasing), zero-order held.

    ``commands`` is ``(N+1, 3)`` or ``(Q, N+1, 3)``; ``t`` ``(N+1,)``, or ``None`` meaning "the simulation's t".
    """

    commands: torch.Tensor
    t: torch.Tensor | None = None

    def __post_init__(self) -> None:
        c = torch.as_tensor(self.commands)
        if not c.is_floating_point():
            c = c.to(torch.float64)
        if c.ndim not in (2, 3) or c.shape[-1] != 3:
            raise ValueError(f"ControlSchedule commands must have shape (N+1, 3) or (Q, N+1, 3), "
                             f"got {tuple(c.shape)}")
        if not bool(torch.isfinite(c).all()):
            raise ValueError("ControlSchedule commands contain NaN or inf")
        object.__setattr__(self, "commands", c)
        if self.t is not None:
            t = torch.as_tensor(self.t, dtype=torch.float64)
            if t.ndim != 1 or t.numel() != c.shape[-2]:
                raise ValueError(f"ControlSchedule t must have shape ({c.shape[-2]},) to match the commands, "
                                 f"got {tuple(t.shape)}")
            if t.numel() > 1 and not bool((t[1:] > t[:-1]).all()):
                raise ValueError("ControlSchedule t must be strictly increasing")
            object.__setattr__(self, "t", t)

    @property
    def batch_size(self) -> int | None:
        return self.commands.shape[0] if self.commands.ndim == 3 else None

    def sample(self, t: torch.Tensor) -> torch.Tensor:
        """Commands at times ``t`` by zero-order hold (the last sample at or before each time; the first before
        the schedule starts).  Shape: (time,) -> (time, 3) or (Q, time, 3)."""
        t = torch.as_tensor(t, dtype=torch.float64)
        if self.t is None:
            if t.numel() != self.commands.shape[-2]:
                raise ValueError(f"controls have {self.commands.shape[-2]} time points but t has {t.numel()}")
            return self.commands
        idx = (torch.searchsorted(self.t, t, right=True) - 1).clamp(min=0)
        return self.commands.index_select(-2, idx)


def step_reference(steps: tuple[tuple[float, float], ...], t: float) -> float:
    """Value of a piecewise-constant reference ``((t_0, v_0), (t_1, v_1), ...)`` at time ``t`` (v_0 before t_0)."""
    value = steps[0][1]
    for t_i, v_i in steps:
        if t >= t_i:
            value = v_i
    return value


def _check_steps(name: str, steps) -> tuple[tuple[float, float], ...]:
    try:
        out = tuple((float(a), float(b)) for a, b in steps)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of (time, value) pairs, got {steps!r}") from None
    if not out or any(not (math.isfinite(a) and math.isfinite(b)) for a, b in out):
        raise ValueError(f"{name} must be a non-empty sequence of finite (time, value) pairs, got {steps!r}")
    if any(b[0] < a[0] for a, b in zip(out, out[1:])):
        raise ValueError(f"{name} times must be non-decreasing, got {out}")
    return out


@dataclass(frozen=True)
class DepthHeadingAutopilot:
    """Batched closed-loop law following depth (m, z down) and heading (rad) reference steps at ``n`` rpm."""

    depth_steps: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    heading_steps: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    n: float = 1000.0
    K_z: float = 0.1
    theta_max: float = math.radians(30.0)
    Kp_theta: float = 2.0
    Kd_theta: float = 1.0
    Kp_psi: float = 2.0
    Kd_psi: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "depth_steps", _check_steps("depth_steps", self.depth_steps))
        object.__setattr__(self, "heading_steps", _check_steps("heading_steps", self.heading_steps))
        for name in ("n", "K_z", "theta_max", "Kp_theta", "Kd_theta", "Kp_psi", "Kd_psi"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"DepthHeadingAutopilot.{name} must be a finite number, got {value!r}")
        if not 0 < self.theta_max < math.pi / 2:
            raise ValueError(f"theta_max must be in (0, pi/2), got {self.theta_max}")

    def __call__(self, t: float, x: torch.Tensor, actuators: torch.Tensor) -> torch.Tensor:
        """Commands [delta_r, delta_s, n].  Shape: (batch, 12), (batch, 3) -> (batch, 3)."""
        z, theta, psi, q, r = x[:, 2], x[:, 4], x[:, 5], x[:, 10], x[:, 11]
        z_d, psi_d = step_reference(self.depth_steps, t), step_reference(self.heading_steps, t)
        theta_d = torch.clamp(-self.K_z * (z_d - z), -self.theta_max, self.theta_max)
        delta_s = -self.Kp_theta * (theta_d - theta) + self.Kd_theta * q
        e_psi = torch.remainder(psi_d - psi + math.pi, 2 * math.pi) - math.pi
        delta_r = self.Kp_psi * e_psi - self.Kd_psi * r
        return torch.stack([delta_r, delta_s, torch.full_like(z, float(self.n))], -1)
