"""Actuator saturation and first-order lags (``shared/reference/remus100.md``, "Actuators").

Commands a_c = [delta_r,c, delta_s,c, n_c] are clipped to |delta| <= delta_max (15 deg) and |n| <= n_max
(1525 rpm); the actual values follow a' = (sat(a_c) - a) / T with T = T_delta (0.1 s) for the fins and T_n
(1.0 s) for the propeller. Because the lag tracks a clipped target, actual values that start inside the limits
stay inside them. The lag states are integrated together with the vehicle state (rows 12-14 of the augmented
state in :mod:`neurofuzzy.dynamics.rhs`), so a Runge-Kutta method keeps its order.

Shape:
    ``limits`` is ``(control, batch)``; commands ``(..., control, batch)``.
"""

from __future__ import annotations

import torch

from neurofuzzy.dynamics.params import VehicleParams

__all__ = ["actuator_limits", "saturate"]


def actuator_limits(p: VehicleParams) -> torch.Tensor:
    """Saturation limits [delta_max, delta_max, n_max] per vehicle.  Shape: (control, batch)."""
    return torch.stack([p.delta_max, p.delta_max, p.n_max], 0)


def saturate(commands: torch.Tensor, limits: torch.Tensor) -> torch.Tensor:
    """Clip commands to [-limits, limits] (NaN stays NaN, to be reported by the status check)."""
    return torch.maximum(torch.minimum(commands, limits), -limits)
