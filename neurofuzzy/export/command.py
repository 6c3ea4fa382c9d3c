"""What the predictor needs of a model: the command-model interface, and an adapter for a model without actuators.

A **command model** (:class:`neurofuzzy.tms.flight.CommandModel`, e.g. :class:`~neurofuzzy.tms.PhysicsFuzzyModel`)
takes the commands and carries its actuators' positions as its last states, one per control: it has
``initial_state(x0, u0, p)`` (a vehicle-only x0 gets its actuators at sat(u0)), ``step``, ``rollout`` and an
``actuators`` block with ``limits(p)`` (the saturation of each command) and ``saturate(u, p)``.
:func:`is_command_model` tells one by that interface. Any other one-step model (``step(x, u, p)``,
``rollout(x0, u, p)``, x0 giving every state) is wrapped in :class:`PlainModel`, which offers the same interface
with no actuators: x0 gives every state and no command saturates.

Shape:
    x0 (batch, state), u0 (batch, control), p (batch, param); limits (batch, control)
"""

import math
from typing import Any, Dict, Final, Optional

import torch
from torch import nn

__all__ = ["is_command_model", "PlainModel", "actuator_metadata"]


def is_command_model(model: nn.Module) -> bool:
    """True for a model that takes commands and carries its actuators (see the module docstring)."""
    act = getattr(model, "actuators", None)
    return callable(getattr(model, "initial_state", None)) and callable(getattr(act, "limits", None)) \
        and callable(getattr(act, "saturate", None))


class NoActuators(nn.Module):
    """The actuator block of a model without actuators: no limits, nothing saturates."""

    n_controls: Final[int]

    def __init__(self, n_controls: int, dtype: torch.dtype) -> None:
        super().__init__()
        self.n_controls = int(n_controls)
        self.register_buffer("none", torch.zeros(0, dtype=dtype))  # carries the dtype for .to()

    def limits(self, p: torch.Tensor) -> torch.Tensor:
        return torch.full((p.shape[0], self.n_controls), math.inf, dtype=p.dtype, device=p.device)

    def saturate(self, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return u


class PlainModel(nn.Module):
    """A one-step model without actuators behind the command-model interface (see the module docstring)."""

    def __init__(self, model: nn.Module, n_controls: int, dtype: torch.dtype) -> None:
        super().__init__()
        self.model = model
        self.actuators = NoActuators(n_controls, dtype)

    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return x0

    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.model.step(x, u, p)

    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.model.rollout(x0, u, p)


def actuator_metadata(model: nn.Module, control_names: Any, state_names: Any) -> Optional[Dict[str, Any]]:
    """The actuators of a command model as plain JSON (None for a model without): their states, the law, each
    control's lag and saturation coefficients, the base vehicle's values and which of them are fuzzy (read from p)."""
    if not is_command_model(model):
        return None
    from neurofuzzy.tms.actuators import ACTUATOR_COEFFICIENTS

    act = model.actuators
    base = {c: float(v) for c, v in zip(ACTUATOR_COEFFICIENTS, act.base.tolist())}
    lag = [ACTUATOR_COEFFICIENTS[int(i)] for i in act.lag_of.tolist()]
    limit = [ACTUATOR_COEFFICIENTS[int(i)] for i in act.limit_of.tolist()]
    n_u = len(control_names)
    return {
        "states": list(state_names)[-n_u:],
        "law": "a' = (sat(c) - a) / T, sat(c) = clip(c, -limit, limit): the command c saturated, then a first-order "
               "lag; a command held over a step moves a exactly along a(s) = sat(c) + (a(0) - sat(c)) exp(-s/T)",
        "lag": dict(zip(control_names, lag)),
        "saturation": dict(zip(control_names, limit)),
        "coefficients": base,
        "fuzzy_coefficients": list(act.fuzzy_coefficients),
    }
