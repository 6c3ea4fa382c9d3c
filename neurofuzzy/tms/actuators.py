"""The actuators inside every model of the controlled vehicle: commands in, fin angles and propeller speed out.

The vehicle's actuators (``shared/reference/remus100.md``, "Actuators"; :mod:`neurofuzzy.dynamics.actuators`)
saturate the command and follow it with a first-order lag,

    a' = (sat(c) − a) / T,   sat(c) = clip(c, −[δ_max, δ_max, n_max], [δ_max, δ_max, n_max]),
    T = [T_δ, T_δ, T_n],

so a command c held over a model step of length h moves them exactly along

    a(s) = s_c + (a(0) − s_c) e^{−s/T},   s_c = sat(c),   0 ≤ s ≤ h,

with the mean over the step ā = s_c + (a(0) − s_c) (T/h)(1 − e^{−h/T}). The models carry a in their state
(columns 12-14, :data:`ACTUATOR_STATE_NAMES`): what a user gives them is the commands, the control u of eq. 1, and
nothing the simulator keeps inside. Any of T_delta, T_n, delta_max, n_max may be a fuzzy parameter: it is then read
from p, exactly (no secants), else it is the base vehicle's value.

Shape:
    c, a (batch, control); p (batch, param); coefficients (batch, 4) [T_delta, T_n, delta_max, n_max];
    commands (batch, time, control) -> track (batch, time + 1, control)
"""

from typing import Any, Dict, List, Sequence

import torch
from torch import nn

__all__ = ["ActuatorLags", "ACTUATOR_COEFFICIENTS", "ACTUATOR_STATE_NAMES", "MODEL_STATE_NAMES", "check_rollout_inputs"]

ACTUATOR_COEFFICIENTS = ("T_delta", "T_n", "delta_max", "n_max")
VEHICLE_STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
#: the actuator positions the models carry after the 12 vehicle states (fin angles in rad, propeller in rpm)
ACTUATOR_STATE_NAMES = ("actual_delta_r", "actual_delta_s", "actual_n")
MODEL_STATE_NAMES = VEHICLE_STATE_NAMES + ACTUATOR_STATE_NAMES


class ActuatorLags(nn.Module):
    """Saturation and first-order lags of the three actuators (see the module docstring); TorchScript-ready."""

    def __init__(self, vehicle: Dict[str, Any], param_names: Sequence[str], *, dtype: torch.dtype = torch.float64
                 ) -> None:
        super().__init__()
        from neurofuzzy.dynamics import Vehicle

        veh = Vehicle.from_dict(vehicle)
        names = [str(n) for n in param_names]
        base = [float(veh[c]) for c in ACTUATOR_COEFFICIENTS]
        # column j of cat([p, base]) for coefficient j: its place in p when it is fuzzy, else its fixed value
        pick = [names.index(c) if c in names else len(names) + j for j, c in enumerate(ACTUATOR_COEFFICIENTS)]
        self.fuzzy_coefficients: List[str] = [c for c in ACTUATOR_COEFFICIENTS if c in names]
        self.register_buffer("base", torch.tensor(base, dtype=dtype))
        self.register_buffer("pick", torch.tensor(pick, dtype=torch.long))
        self.register_buffer("lag_of", torch.tensor([0, 0, 1], dtype=torch.long))  # T_delta, T_delta, T_n
        self.register_buffer("limit_of", torch.tensor([2, 2, 3], dtype=torch.long))  # delta_max, delta_max, n_max

    def extra_repr(self) -> str:
        return f"fuzzy={self.fuzzy_coefficients}"

    def coefficients(self, p: torch.Tensor) -> torch.Tensor:
        """[T_delta, T_n, delta_max, n_max] per vehicle (batch, 4)."""
        return torch.cat([p, self.base.to(p.dtype).expand(p.shape[0], 4)], 1).index_select(1, self.pick)

    def limits(self, p: torch.Tensor) -> torch.Tensor:
        """[delta_max, delta_max, n_max] (batch, control)."""
        return self.coefficients(p).index_select(1, self.limit_of)

    def lags(self, p: torch.Tensor) -> torch.Tensor:
        """[T_delta, T_delta, T_n] (batch, control), s."""
        return self.coefficients(p).index_select(1, self.lag_of)

    def saturate(self, c: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """sat(c): c (batch, control) or (batch, time, control)."""
        lim = self.limits(p)
        if c.dim() == 3:
            lim = lim.unsqueeze(1)
        return torch.maximum(torch.minimum(c, lim), -lim)

    def start(self, c0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The actuators of a vehicle trimmed on its first command: sat(c0) (batch, control)."""
        return self.saturate(c0, p)

    def complete(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Every model's ``initial_state``: x0 (batch, 15) as given, or x0 (batch, 12) with the actuators at
        sat(u0) -> (batch, 15)."""
        if x0.shape[1] == 15:  # the 12 vehicle states and the 3 actuators (a literal: TorchScript reads no globals)
            return x0
        return torch.cat([x0, self.start(u0, p)], dim=1)

    def decay(self, p: torch.Tensor, s: float) -> torch.Tensor:
        """e^{−s/T} (batch, control)."""
        return torch.exp(-s / self.lags(p))

    def mean_factor(self, p: torch.Tensor, h: float) -> torch.Tensor:
        """(T/h)(1 − e^{−h/T}) (batch, control): ā = s_c + (a(0) − s_c) · this."""
        T = self.lags(p)
        return (T / h) * (-torch.expm1(-h / T))

    def track(self, commands: torch.Tensor, p: torch.Tensor, h: float, a0: torch.Tensor) -> torch.Tensor:
        """The actuator positions at the start of every step and after the last, commands held over each step of
        length ``h``: commands (batch, time, control), a0 (batch, control) -> (batch, time + 1, control)."""
        decay = self.decay(p, h)
        a = a0
        out = [a0]
        for k in range(commands.shape[1]):
            s = self.saturate(commands[:, k], p)
            a = s + (a - s) * decay
            out.append(a)
        return torch.stack(out, 1)

    def means(self, commands: torch.Tensor, p: torch.Tensor, h: float, a0: torch.Tensor) -> torch.Tensor:
        """The actuator positions averaged over each step (batch, time, control) (what a model that holds its
        inputs over a step takes for the actuators)."""
        tr = self.track(commands, p, h, a0)
        s = self.saturate(commands, p)
        return s + (tr[:, :-1] - s) * self.mean_factor(p, h)[:, None, :]


def check_rollout_inputs(x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor, n_params: int) -> None:
    """Eager-only shape checks of a command model's ``rollout`` (x0 with 12 or 15 columns, u the commands)."""
    if x0.dim() != 2 or x0.shape[1] not in (len(VEHICLE_STATE_NAMES), len(MODEL_STATE_NAMES)):
        raise ValueError(f"x0 must have shape (batch, 12) or (batch, 15), got {tuple(x0.shape)}")
    b = x0.shape[0]
    if u.dim() != 3 or u.shape[0] != b or u.shape[2] != 3 or u.shape[1] < 1:
        raise ValueError(f"u must have shape (batch, time, control) with batch {b}, time >= 1 and 3 commands, got "
                         f"{tuple(u.shape)}")
    if tuple(p.shape) != (b, n_params):
        raise ValueError(f"p must have shape (batch, param) = {(b, n_params)}, got {tuple(p.shape)}")
