"""The result of :func:`neurofuzzy.dynamics.simulate`.

Shape:
    ``t`` ``(time,)`` float64; ``states`` ``(batch, time, state)`` with state = 12 in the order of
    :data:`STATE_NAMES`; ``commands`` and ``actuators`` ``(batch, time, control)`` in the order of
    :data:`CONTROL_NAMES`; ``status`` ``(batch,)`` int8; ``fail_index`` ``(batch,)`` int64.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from neurofuzzy.dynamics.status import STATUS_NAMES, STATUS_OK

__all__ = ["Trajectory", "STATE_NAMES", "CONTROL_NAMES"]

STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
CONTROL_NAMES: tuple[str, ...] = ("delta_r", "delta_s", "n")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Q simulated trajectories on one time grid.

    ``commands`` are the commanded values as given (or as the control law returned them, before saturation);
    ``actuators`` the actual fin angles and propeller speed (after saturation and lag). ``status`` holds a code
    of :mod:`neurofuzzy.dynamics.status` per trajectory; a failed trajectory's values from ``fail_index`` on
    repeat its last valid ones (``fail_index`` is -1 for a trajectory that is ok). With ``simulate(...,
    record_every=k)`` every field holds the kept time points t_0, t_k, ... only, and ``fail_index`` counts on
    that subgrid (the first kept point at or after the failure).
    """

    t: torch.Tensor
    states: torch.Tensor
    commands: torch.Tensor
    actuators: torch.Tensor
    status: torch.Tensor
    fail_index: torch.Tensor
    method: str

    @property
    def batch_size(self) -> int:
        return self.states.shape[0]

    @property
    def ok(self) -> torch.Tensor:
        """``(batch,)`` bool: the trajectories that finished with ``STATUS_OK``."""
        return self.status == STATUS_OK

    def state(self, name: str) -> torch.Tensor:
        """One state component by name.  Shape: (batch, time)."""
        if name not in STATE_NAMES:
            raise ValueError(f"unknown state {name!r}; valid names are {list(STATE_NAMES)}")
        return self.states[..., STATE_NAMES.index(name)]

    def summary(self) -> dict[str, int]:
        """How many trajectories have each status, by name."""
        return {STATUS_NAMES[k]: int((self.status == k).sum()) for k in STATUS_NAMES}
