"""The baselines' structure chosen on the validation split: each baseline as strong as its kind allows.

Every choice is made by the validation key of :func:`validation_key`: the model flown through the validation
split from the commands (closed-loop maneuvers with their law around it, :func:`neurofuzzy.tms.scores.
score_model`) in the run's dtype, judged lexicographically by (diverged, median ε over maneuvers, ε-level):
a model that stays finite on every validation maneuver before one that does not, then the median of the
per-maneuver ε-levels, then the worst. The median first because with a handful of validation maneuvers the
ε-level (the worst of them) is one maneuver's figure: two checkpoints at 1.64 and 1.67 differ by nothing it can
resolve, while their medians (0.71 and 0.60) do.

- :func:`tune_arx`: the feature set (:data:`~neurofuzzy.tms.baseline_models.FEATURES`; by default
  :data:`ARX_FEATURES`) and the frame (known kinematics or learned heading-frame increments; by default
  :data:`ARX_FRAMES`) at a middle ridge, then the ridge λ over a log grid for the best structure (one Gram matrix
  for all of them).
- :func:`tune_mlp`: the width from a small grid after a quarter of the one-step warm start (none with one
  width), then the rollout epochs of the best width, stopped when validation stops improving (the state kept is
  the best validated checkpoint).

Shape:
    validation.data rows maneuver-major (m · W + w); weights (batch, 12)
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import torch

from neurofuzzy.tms.baseline_fit import MLPTrainer, MLPTraining, fit_arx_grid
from neurofuzzy.tms.baseline_models import ARXModel, MLPModel
from neurofuzzy.utils.threads import intra_op_threads

__all__ = ["Trial", "validation_key", "validation_scorer", "tune_arx", "tune_mlp", "ARX_FEATURES", "ARX_FRAMES",
           "ARX_RIDGES"]


@dataclass(frozen=True)
class Trial:
    """One structure tried on validation: its label, ε-level and median ε over the validation maneuvers."""

    label: str
    diverged: bool
    median: float
    epsilon: float

    @property
    def key(self) -> tuple[bool, float, float]:
        return (self.diverged, self.median, self.epsilon)


def validation_key(score: Any) -> tuple[bool, float, float]:
    """(diverged: some maneuver's ε-level is not finite, median over maneuvers of the per-maneuver ε-level,
    ε-level): smaller is better, lexicographically."""
    median = float(statistics.median(score.per_maneuver))
    return (not math.isfinite(score.epsilon), median, float(score.epsilon))


def validation_scorer(split: Any, dtype: torch.dtype) -> Callable[[Any], tuple[bool, float, float]]:
    """model -> :func:`validation_key` of the model (in ``dtype``) flown through ``split``."""
    # imported here: the package's import keeps neurofuzzy.tms.scores out (experiments/check_run.py checks that it
    # never loads the scoring code whose claims it recomputes)
    from neurofuzzy.tms.scores import score_model

    def key(model: Any) -> tuple[bool, float, float]:
        with intra_op_threads(split.data.n_batch):  # one thread for these small operations
            return validation_key(score_model(model, split, dtype=dtype))
    return key


def _fmt(x: float) -> str:
    return f"{x:.3g}"


#: the ARX grid of a run: the feature sets and the frame that have won on validation (the built-in run chose
#: physical_p with known kinematics among all three feature sets × both frames; linear and the heading frame lost
#: by factors of 3 to 30 in the median), and the ridges around the middle one
ARX_FEATURES = ("physical", "physical_p")
ARX_FRAMES = ("kinematic",)
ARX_RIDGES = (0.0, 1e-4, 1e-2)


def tune_arx(data: Any, validation: Any, *, vehicle: dict, param_names: Sequence[str] | None = None,
             features: Sequence[str] = ARX_FEATURES, frames: Sequence[str] = ARX_FRAMES,
             ridges: Sequence[float] = ARX_RIDGES, first_ridge: float = 1e-4,
             dtype: torch.dtype = torch.float32, max_rows: int = 100_000, seed: int = 0
             ) -> tuple[ARXModel, list[Trial], Trial]:
    """The ARX model whose feature set, frame and ridge score best on ``validation`` (module docstring): ->
    (model in ``dtype``, every trial, the chosen one). Every structure is fitted for every ridge from one pass
    over the rows (:func:`~neurofuzzy.tms.baseline_fit.fit_arx_grid`); the structures are compared at
    ``first_ridge`` (one of ``ridges``), then the ridges of the best."""
    ridges = list(ridges)
    if first_ridge not in ridges:
        raise ValueError(f"first_ridge {first_ridge:g} must be one of the ridges {ridges}")
    key = validation_scorer(validation, dtype)
    grid = fit_arx_grid(data, vehicle=vehicle, param_names=param_names, features=features, frames=frames,
                        ridges=ridges, max_rows=max_rows, seed=seed)
    trials: list[Trial] = []
    best: tuple | None = None  # (key, label, model, the structure's models by ridge)
    for feats in features:
        for frame in frames:
            by_ridge = {r: m.to(dtype) for r, m in zip(ridges, grid[(feats, frame)])}
            label = f"{feats}/{frame}/ridge {first_ridge:g}"
            k = key(by_ridge[first_ridge])
            trials.append(Trial(label, *k))
            if best is None or k < best[0]:
                best = (k, label, by_ridge[first_ridge], (feats, frame, by_ridge))
    feats, frame, by_ridge = best[3]
    for r, model in by_ridge.items():
        if r == first_ridge:
            continue
        label = f"{feats}/{frame}/ridge {r:g}"
        k = key(model)
        trials.append(Trial(label, *k))
        if k < best[0]:
            best = (k, label, model, best[3])
    k, label, model, _ = best
    return model, trials, Trial(label, *k)


def tune_mlp(data: Any, validation: Any, *, vehicle: dict, param_names: Sequence[str] | None = None,
             widths: Sequence[int] = (64, 128), features: str = "physical_p",
             schedule: MLPTraining | None = None, weights: torch.Tensor | None = None, seed: int = 0,
             dtype: torch.dtype = torch.float32, first_fraction: float = 0.25, trainers: list | None = None
             ) -> tuple[MLPModel, list[Trial], Trial]:
    """The MLP whose width and training length score best on ``validation``: -> (model in ``dtype``, every
    trial, the chosen one). Successive halving: every width trains the first ``first_fraction`` of the warm start
    and is validated; the best width goes on through the rest of the warm start and the rollouts, validated along
    the way (:class:`~neurofuzzy.tms.baseline_fit.MLPTraining`: the rollouts stop early when validation stops
    improving), and its best validated state is kept. A single width is not screened. ``trainers`` (a list) gets
    the chosen width's :class:`~neurofuzzy.tms.baseline_fit.MLPTrainer` (how far it ran)."""
    if not widths:
        raise ValueError("widths must name at least one hidden width")
    if not 0.0 < first_fraction <= 1.0:
        raise ValueError(f"first_fraction must be in (0, 1], got {first_fraction}")
    sched = schedule or MLPTraining()
    key = validation_scorer(validation, dtype)
    first = max(1, int(round(first_fraction * sched.warm_steps))) if sched.warm_steps else 0
    trials: list[Trial] = []
    best: tuple | None = None  # (key, width, trainer)
    shared = None
    for h in widths:
        trainer = MLPTrainer(data, vehicle=vehicle, param_names=param_names, hidden=int(h), features=features,
                             seed=seed, schedule=sched, weights=weights, dtype=dtype, warm_rows_from=shared)
        shared = trainer
        if len(widths) == 1:  # nothing to choose between: no screening validation
            best = (None, h, trainer)
            break
        trainer.warm_start(until=first)
        k = trainer.validate(key)
        trials.append(Trial(f"width {h}/{trainer.stage}", *k))
        if best is None or k < best[0]:
            best = (k, h, trainer)
    _, h, trainer = best
    del shared, best  # the other widths' trainers can go
    seen = len(trainer.history)
    trainer.warm_start(validate=key)
    trainer.rollouts(key)
    for stage, k in trainer.history[seen:]:
        trials.append(Trial(f"width {h}/{stage}", *k))
    if trainers is not None:
        trainers.append(trainer)
    k, stage, _ = trainer.best
    return trainer.model(), trials, Trial(f"width {h}/{stage}", *k)
