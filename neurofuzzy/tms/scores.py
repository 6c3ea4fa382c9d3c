"""Judging a model of the controlled vehicle on one set of maneuvers: the tube of each maneuver and the ε-level.

A :class:`Split` is M maneuvers × W parameter vectors on the model's time grid (a
:class:`~neurofuzzy.data.maneuver_set.ManeuverSet` resampled), with D_add per maneuver by the run's tube rule

    D_add = diag(ε_add),  ε_add,i = max((k · d_i)², floor),   d_i = max_{w, τ} |x^w_i(τ) − x^nom_i(τ)|

(d_i the inclusion's largest deviation from its nominal trajectory in state i, for that maneuver) or by tolerances
the user states in physical units. The ε-level of a model on the split (eq. 7 as DESIGN.md reads it) is

    s = max_{m, w, τ} (x̂^{mw}(τ) − x^{mw}(τ))ᵀ D_add,m⁻¹ (x̂^{mw}(τ) − x^{mw}(τ)),

the model x̂ flown from the true x(0) by the same commands and the same p (:func:`neurofuzzy.tms.flight.fly`: an
open-loop maneuver replays its commands, a closed-loop one closes its control law around the model); every true
state of the split lies in the tube E(x̂^{mw}(τ), s · D_add,m) around the model's prediction. :class:`SplitScore` keeps s, its value per maneuver,
on the support's vertices alone, and the per-state worst deviations in physical units.

Shape:
    Split.data rows maneuver-major (m · W + w); eps_add (maneuver, state); predictions (batch, time, state)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch

from neurofuzzy.tms.data import TrajectoryData

__all__ = ["Split", "Splits", "SplitScore", "tube_rule", "score_predictions", "score_model"]


def tube_rule(states: torch.Tensor, ok: torch.Tensor, nominal_index: int, *, factor: float = 1.5,
              floor: float = 1e-4, tolerances: torch.Tensor | None = None) -> torch.Tensor:
    """ε_add per maneuver: states (maneuver, vector, time, state), ok (maneuver, vector) -> (maneuver, state).

    With ``tolerances`` (state,) (admissible errors in physical units) ε_add = tolerances² for every maneuver."""
    M = states.shape[0]
    if tolerances is not None:
        return tolerances.to(states.dtype).square().expand(M, states.shape[-1]).clone()
    dev = (states - states[:, nominal_index: nominal_index + 1]).abs()  # (maneuver, vector, time, state)
    dev = torch.where(ok[:, :, None, None], dev, torch.zeros_like(dev))
    return (factor * dev.amax(dim=(1, 2))).square().clamp_min(floor)


@dataclass(frozen=True, eq=False)
class Split:
    """One judging set (see the module docstring): its trajectories, each vector's role and each maneuver's D_add."""

    name: str
    data: TrajectoryData
    maneuver_names: tuple[str, ...]
    kinds: tuple[str, ...]
    roles: tuple[str, ...]
    eps_add: torch.Tensor
    ok: torch.Tensor
    nominal_index: int
    maneuvers: dict | None = None  # the ManeuverBatch table: the closed-loop maneuvers' laws are rebuilt from it

    @property
    def n_maneuvers(self) -> int:
        return len(self.maneuver_names)

    @property
    def n_vectors(self) -> int:
        return len(self.roles)

    def eps_add_rows(self) -> torch.Tensor:
        """(batch, state): each row's maneuver's ε_add."""
        return self.eps_add.repeat_interleave(self.n_vectors, 0)

    def nominal_rows(self) -> torch.Tensor:
        """(batch, time, state): the nominal-parameter trajectory of each row's maneuver (the nominal ODE)."""
        M, W = self.n_maneuvers, self.n_vectors
        s = self.data.states.reshape(M, W, *self.data.states.shape[1:])
        return s[:, self.nominal_index: self.nominal_index + 1].expand_as(s).reshape_as(self.data.states)


@dataclass(frozen=True, eq=False)
class Splits:
    """The four judging sets of a run (see :mod:`neurofuzzy.tms.selection` for their roles); ``splits["test"]``
    and iteration in that order for convenience."""

    train: Split
    holdout_vectors: Split
    validation: Split
    test: Split

    def __getitem__(self, name: str) -> Split:
        if name not in self.__dataclass_fields__:
            raise KeyError(f"no split {name!r}; the splits are {list(self.__dataclass_fields__)}")
        return getattr(self, name)

    def __iter__(self):
        return iter(getattr(self, n) for n in self.__dataclass_fields__)

    def items(self) -> tuple[tuple[str, Split], ...]:
        return tuple((n, getattr(self, n)) for n in self.__dataclass_fields__)

    def values(self) -> tuple[Split, ...]:
        return tuple(self)


@dataclass(frozen=True)
class SplitScore:
    """A model's ε-level on one split, and where it comes from."""

    epsilon: float
    per_maneuver: tuple[float, ...]
    vertices: float | None  # over the support's vertices only (None: the split has none)
    random: float | None  # over the random draws only
    worst_deviation: tuple[float, ...]  # (state,) max |x̂ − x| in physical units
    worst_at: tuple[str, str, float]  # (maneuver, role of the vector, time in s) of s
    rows: int

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "SplitScore":
        d = dict(d)
        for k in ("per_maneuver", "worst_deviation", "worst_at"):
            d[k] = tuple(d[k])
        return cls(**d)


def score_predictions(pred: torch.Tensor, split: Split) -> SplitScore:
    """The ε-level of predictions ``pred`` (batch, time, state) of ``split``'s rows (failed rows left out)."""
    true = split.data.states
    if pred.shape != true.shape:
        raise ValueError(f"predictions have shape {tuple(pred.shape)}, the split's trajectories {tuple(true.shape)}")
    err = pred.to(torch.float64) - true.to(torch.float64)  # a float32 model is judged against the float64 truth
    q = (err.square() / split.eps_add_rows().to(torch.float64)[:, None, :]).sum(-1)  # (batch, time)
    q = torch.nan_to_num(q, nan=float("inf"))
    ok = split.ok.reshape(-1)
    q = torch.where(ok[:, None], q, torch.zeros_like(q))
    M, W = split.n_maneuvers, split.n_vectors
    per_row = q.amax(1).reshape(M, W)  # (maneuver, vector)
    roles = torch.tensor([[r == "vertex" for r in split.roles]]).expand(M, W)
    rand = torch.tensor([[r == "random" for r in split.roles]]).expand(M, W)
    flat = int(q.reshape(-1).argmax())
    row, tau = divmod(flat, q.shape[1])
    worst = torch.where(ok[:, None, None], err.abs(), torch.zeros_like(err)).amax(dim=(0, 1))
    return SplitScore(
        epsilon=float(per_row.max()), per_maneuver=tuple(per_row.amax(1).tolist()),
        vertices=float(per_row[roles].max()) if bool(roles.any()) else None,
        random=float(per_row[rand].max()) if bool(rand.any()) else None,
        worst_deviation=tuple(worst.tolist()),
        worst_at=(split.maneuver_names[row // W], split.roles[row % W], float(split.data.t[tau])), rows=int(ok.sum()))


@torch.no_grad()
def score_model(model: Any, split: Split, *, chunk: int = 4096, dtype: torch.dtype | None = None,
                keep: list | None = None, replay: bool = False) -> SplitScore:
    """Fly ``model`` (:class:`~neurofuzzy.tms.flight.CommandModel`) through every row from its true x(0) by the
    commands (closed-loop maneuvers with their law around the model; ``replay``: every maneuver on its recorded
    commands) and score it; the model's inputs in ``dtype`` (default the split's), its predictions of the 12
    vehicle states judged against the split's own trajectories."""
    from neurofuzzy.tms.flight import fly

    pred = fly(model, split, dtype=dtype, chunk=chunk, replay=replay)[..., :12]
    if keep is not None:  # the caller wants the predictions too (e.g. for the information sets)
        keep.append(pred)
    return score_predictions(pred, split)
