"""Flying a model of the controlled vehicle through a split's maneuvers, from the commands only.

Every model of the target model space has one interface (:class:`CommandModel`): a state of 15 columns (the 12
vehicle states, then the 3 actuator positions it carries itself), ``initial_state(x0, u0, p)`` (the actuators of a
12-column x0 at the first saturated command), ``step(x, u, p)`` and ``rollout(x0, u, p)`` with u the **commands**.

- An open-loop maneuver replays its commands (the split's ``data.controls``: the commands averaged over each model
  step) through ``rollout``.
- A closed-loop maneuver (a zig-zag on heading, the depth/heading autopilot) is flown with its own control law
  **closed around the model**: at every model step the law reads the model's predicted state and actuators and
  gives the next command, as a user's autopilot flies the predictor. The law is rebuilt from the split's maneuver
  table (:meth:`~neurofuzzy.dynamics.library.ManeuverBatch.law`); the simulator's laws sample every Δτ, so truth and
  model see the same law at the same rate.

``replay=True`` flies every maneuver open loop on its recorded commands (what a closed-loop maneuver's recorded
commands alone give; no report prints it yet). Eq. 7's polish trains on windows of the recorded commands through
``rollout`` (a window needs no law) and judges its result by the flight above.

Shape:
    predictions (batch, time, 15) in the split's row order (m · W + w); commands (batch, time - 1, control)
"""

from __future__ import annotations

from typing import Any, Protocol

import torch

__all__ = ["CommandModel", "fly", "fly_data", "model_tracks", "closed_loop_laws"]


class CommandModel(Protocol):
    """What every model class offers to the scoring, eq. 8, the information sets and the export."""

    n_states: int  # 15

    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor: ...

    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor: ...

    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor: ...


def closed_loop_laws(maneuvers: dict | None, n_vectors: int) -> list[tuple[torch.Tensor, Any]]:
    """(rows, law) for the closed-loop maneuvers of a maneuver table (:meth:`ManeuverBatch.to_dict`) flown by
    ``n_vectors`` vectors each, rows maneuver-major: rows (n,) long, law(t, x (n, 12), actuators (n, 3)) ->
    commands (n, 3). Empty when there are none, or no table (``None`` or ``{}``: data from outside, whose
    closed-loop maneuvers are replayed on their recorded commands)."""
    from neurofuzzy.dynamics.library import ManeuverBatch

    if not maneuvers:
        return []
    batch = ManeuverBatch.from_dict(maneuvers)
    closed = [m for m, c in enumerate(batch.closed_loop) if c]
    if not closed:
        return []
    rows = (torch.tensor(closed)[:, None] * n_vectors + torch.arange(n_vectors)).reshape(-1)
    return [(rows, batch.subset(closed).law(n_vectors))]


def _fly_joint(model: Any, laws: list, t: torch.Tensor, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor
               ) -> torch.Tensor:
    """Every row in one batch of ``step`` calls: the rows of each law get its commands, computed from the model's
    predicted state at every step (the first with the actuators at zero: they start at that command), the other
    rows their recorded commands ``u``: -> (batch, time, 15). One batch costs what one open-loop rollout costs."""
    c = u[:, 0].clone()
    for rows, law in laws:
        c[rows] = law(float(t[0]), x0[rows, :12], torch.zeros_like(x0[rows, :3])).to(c.dtype)
    x = model.initial_state(x0, c, p)
    xs = [x]
    for k in range(t.numel() - 1):
        if k:
            c = u[:, k].clone()
            for rows, law in laws:
                c[rows] = law(float(t[k]), x[rows, :12], x[rows, 12:15]).to(c.dtype)
        x = model.step(x, c, p)
        xs.append(x)
    return torch.stack(xs, 1)


@torch.no_grad()
def fly(model: Any, split: Any, *, dtype: torch.dtype | None = None, chunk: int = 4096, replay: bool = False
        ) -> torch.Tensor:
    """Every row of ``split`` flown by ``model`` from its true x(0) (12 states) and parameters, from the commands
    (see the module docstring): -> (batch, time, 15) in ``dtype`` (default the split's)."""
    return fly_data(model, split.data, None if replay else split.maneuvers, split.n_vectors, dtype=dtype,
                    chunk=chunk)


@torch.no_grad()
def fly_data(model: Any, data: Any, maneuvers: dict | None, n_vectors: int, *, dtype: torch.dtype | None = None,
             chunk: int = 4096) -> torch.Tensor:
    """:func:`fly` on a :class:`~neurofuzzy.tms.data.TrajectoryData` of M maneuvers × ``n_vectors`` rows
    (maneuver-major) and its maneuver table (``None``: every row open loop on its recorded commands)."""
    dtype = dtype or data.states.dtype
    x0, u, p = data.states[:, 0].to(dtype), data.controls.to(dtype), data.params.to(dtype)
    laws = closed_loop_laws(maneuvers, n_vectors)
    if laws:  # the laws need the model's state at every step: all rows fly together, step by step
        return _fly_joint(model, laws, data.t, x0, u, p).to(dtype)
    out = torch.empty(data.n_batch, data.n_steps + 1, 15, dtype=dtype)
    for a in range(0, data.n_batch, chunk):
        out[a:a + chunk] = model.rollout(x0[a:a + chunk], u[a:a + chunk], p[a:a + chunk]).to(dtype)
    return out


def model_tracks(actuators: Any, data: Any, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The model's own actuator positions along ``data``'s recorded commands, from the first command:
    ((batch, time, 15) the states with those actuator columns, (batch, time - 1, control) their mean over each
    step). What a model identified from commands sees where the simulator's actuators are not given."""
    u, p = data.controls, data.params
    a0 = actuators.start(u[:, 0], p)
    track = actuators.track(u, p, dt, a0)
    return torch.cat([data.states, track.to(data.states.dtype)], -1), actuators.means(u, p, dt, a0)
