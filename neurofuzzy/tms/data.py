"""Containers of plain tensors that the target model space trains on: trajectories and the tube.

Shape:
    t:        (time,)                 time stamps t_0 .. t_N, strictly increasing (s)
    states:   (batch, time, state)    x^w(t_τ), one row per parameter vector w = 1..Q
    controls: (batch, time - 1, control)  u^w(τ) acting on [t_τ, t_{τ+1}); (batch, time, control) is accepted and
              its last sample dropped
    params:   (batch, param)          p^w
    membership: (batch,) or None      μ(p^w) = min_i μ_{p̃_i}(p^w_i), the degree of each vector in the fuzzy p̃
    tube.axis: (time, state)          central axis x*(τ) (the nominal trajectory); tube.eps_add: (state,)

The tube of eq. 7 is E_τ(x*(τ), D_add) = {x : (x − x*(τ))ᵀ D_add⁻¹ (x − x*(τ)) ≤ 1}, D_add = diag(ε_add), so the
semi-axes of the tube are √ε_add (the paper's d_i^add are *squared* half-widths).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import torch

__all__ = ["TrajectoryData", "check_model_data"]


@dataclass(frozen=True, eq=False)
class TrajectoryData:
    """A batch of trajectories with their controls and parameter vectors (see the module docstring for shapes)."""

    t: torch.Tensor
    states: torch.Tensor
    controls: torch.Tensor
    params: torch.Tensor
    state_names: tuple[str, ...] = ()
    control_names: tuple[str, ...] = ()
    param_names: tuple[str, ...] = ()
    membership: torch.Tensor | None = None
    nominal_index: int | None = None

    def __post_init__(self) -> None:
        t, x, u, p = self.t, self.states, self.controls, self.params
        for name, v, dim in (("t", t, 1), ("states", x, 3), ("controls", u, 3), ("params", p, 2)):
            if not isinstance(v, torch.Tensor):
                raise TypeError(f"TrajectoryData.{name} must be a torch.Tensor, got {type(v).__name__}")
            if v.dim() != dim:
                raise ValueError(f"TrajectoryData.{name} must have {dim} dimensions, got shape {tuple(v.shape)}")
            if not v.is_floating_point():
                raise TypeError(f"TrajectoryData.{name} must be floating point, got {v.dtype}")
            if not bool(torch.isfinite(v).all()):
                raise ValueError(f"TrajectoryData.{name} contains NaN or inf; clean the data first")
        q, n1 = x.shape[0], x.shape[1]
        if n1 < 2 or t.shape[0] != n1:
            raise ValueError(f"t has {t.shape[0]} samples but states have {n1} time steps (need >= 2, equal)")
        if bool((t[1:] <= t[:-1]).any()):
            raise ValueError("t must be strictly increasing")
        if u.shape[0] != q or p.shape[0] != q:
            raise ValueError(f"states, controls and params must share the batch size; got {q}, {u.shape[0]}, "
                             f"{p.shape[0]}")
        if u.shape[1] == n1:
            object.__setattr__(self, "controls", u[:, :-1])
        elif u.shape[1] != n1 - 1:
            raise ValueError(f"controls must have {n1 - 1} (or {n1}) time steps, got {u.shape[1]}")
        if self.membership is not None and tuple(self.membership.shape) != (q,):
            raise ValueError(f"membership must have shape ({q},), got {tuple(self.membership.shape)}")
        for name, names, n in (("state_names", self.state_names, x.shape[2]),
                               ("control_names", self.control_names, u.shape[2]),
                               ("param_names", self.param_names, p.shape[1])):
            if names and len(names) != n:
                raise ValueError(f"{name} has {len(names)} names for {n} columns")
            object.__setattr__(self, name, tuple(names))

    @property
    def n_batch(self) -> int:
        return self.states.shape[0]

    @property
    def n_steps(self) -> int:
        return self.states.shape[1] - 1

    @property
    def n_states(self) -> int:
        return self.states.shape[2]

    @property
    def n_controls(self) -> int:
        return self.controls.shape[2]

    @property
    def n_params(self) -> int:
        return self.params.shape[1]

    def to(self, dtype: torch.dtype) -> "TrajectoryData":
        m = None if self.membership is None else self.membership.to(dtype)
        return replace(self, t=self.t.to(dtype), states=self.states.to(dtype), controls=self.controls.to(dtype),
                       params=self.params.to(dtype), membership=m)

    def subset(self, index: Sequence[int] | torch.Tensor) -> "TrajectoryData":
        idx = torch.as_tensor(index, dtype=torch.long)
        m = None if self.membership is None else self.membership[idx]
        return replace(self, states=self.states[idx], controls=self.controls[idx], params=self.params[idx],
                       membership=m, nominal_index=None)


def check_model_data(data: TrajectoryData, n_params: int, dt: float) -> None:
    """The identification data a command model of the vehicle needs: 12 states, 3 commands, ``n_params``
    parameters, on the model's step ``dt`` (ValueError saying what differs)."""
    if data.n_params != n_params or data.n_states != 12 or data.n_controls != 3:
        raise ValueError(f"data has (states, controls, params) = ({data.n_states}, {data.n_controls}, "
                         f"{data.n_params}); the model needs (12, 3, {n_params})")
    step = float(data.t[1] - data.t[0])
    if abs(step - dt) > 1e-6 * dt:
        raise ValueError(f"data step {step:g} s differs from the model step {dt:g} s; resample the data")
