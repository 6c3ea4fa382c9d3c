"""The scale of complexity and the complexity principle, on maneuvers and parameter vectors kept apart.

Every candidate and every baseline gets one :class:`CandidateResult`: its ε-level (:mod:`neurofuzzy.tms.scores`)
on each split

- ``train``: the training maneuvers × all of S_p (every grid point, the support's vertices included);
- ``holdout_vectors``: the training maneuvers × parameter vectors drawn from the support (not in S_p), judged in
  the training inclusion's tube (D_add of the training split: all of S_p, the vertices included);
- ``validation``: maneuvers drawn from the envelope with another seed × the support's vertices and random draws;
- ``test``: maneuvers drawn with a third seed × vertices and random draws: never used to train or to select.

**Selection rule.** Candidates are ordered by complexity: the floating-point operations of one vehicle-step,
counted (:func:`neurofuzzy.tms.cost.count_flops`: the same on every run and machine), then rules, then parameters.
A candidate is *adequate* when its ε-level is ≤ ε* on ``train``, ``holdout_vectors`` and ``validation``
(:data:`SELECTING`); the selected model is the first adequate one. Its figure on ``test`` (:data:`REPORTING`) is the
one reported for it, and the only one a statement about new maneuvers rests on.

**Scale of complexity** (the paper's {a : s(a/a⁰) ≤ ε}, ε ∈ (0, ∞)): for each ε of :data:`SCALE_EPSILONS` the
simplest candidate adequate at ε* = ε (:func:`scale_of_complexity`): what each ε* buys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

from neurofuzzy.tms.scores import SplitScore

__all__ = ["CandidateResult", "SELECTING", "REPORTING", "SPLITS", "SCALE_EPSILONS", "is_adequate", "select",
           "complexity_order", "scale_of_complexity"]

SELECTING = ("train", "holdout_vectors", "validation")
REPORTING = "test"
SPLITS = SELECTING + (REPORTING,)
#: the ε of the scale of complexity: 0.05 to 1000 in a 1-2-5 series
SCALE_EPSILONS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0)


@dataclass(frozen=True)
class CandidateResult:
    """One row of the scale of complexity: a fuzzy candidate (``kind="candidate"``) or a baseline."""

    name: str
    kind: str  # "candidate" | "baseline"
    rules: int | None
    parameters: int
    scores: dict[str, SplitScore] = field(default_factory=dict)
    adequate: bool | None = None  # candidates only: ε ≤ ε* on every selecting split
    status: str = ""  # "adequate" | "inadequate" | "failed" | "baseline"
    fit_s: float = 0.0
    eval_s: float = 0.0
    message: str = ""
    model_class: str = ""  # the registered class (neurofuzzy.tms.model_classes), "" without a model
    checkpoint: str = ""  # its file under checkpoints/ without ".pt"
    cost: dict[str, float] = field(default_factory=dict)  # flops (counted), us_b1, us_b256 (measured) per vehicle-step

    @property
    def flops(self) -> float:
        """Counted floating-point operations per vehicle-step (inf when not counted: ordered last)."""
        return float(self.cost.get("flops", math.inf))

    def selecting_level(self) -> float:
        """The largest ε-level over the selecting splits (inf when one is missing or not finite): the candidate
        is adequate at every ε* at least this."""
        levels = [self.epsilon(s) for s in SELECTING]
        return max(levels) if all(math.isfinite(v) for v in levels) else math.inf

    def epsilon(self, split: str) -> float:
        s = self.scores.get(split)
        return math.nan if s is None else s.epsilon

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "rules": self.rules, "parameters": self.parameters,
                "scores": {k: v.to_json() for k, v in self.scores.items()}, "adequate": self.adequate,
                "status": self.status, "fit_s": self.fit_s, "eval_s": self.eval_s, "message": self.message,
                "model_class": self.model_class, "checkpoint": self.checkpoint, "cost": dict(self.cost)}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "CandidateResult":
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown candidate result key(s) {unknown}; valid: {sorted(known)}")
        d = dict(d)
        d["scores"] = {k: SplitScore.from_json(v) for k, v in d.get("scores", {}).items()}
        return cls(**d)


def is_adequate(scores: dict[str, SplitScore], epsilon_star: float) -> bool:
    """ε ≤ ε* on every selecting split (a missing split or a NaN is not adequate)."""
    return all(s in scores and scores[s].epsilon <= epsilon_star for s in SELECTING)


def complexity_order(results: Sequence[CandidateResult]) -> list[int]:
    """Indices of the candidates, simplest first: counted flops per vehicle-step, then rules, then parameters."""
    return sorted((i for i, r in enumerate(results) if r.kind == "candidate"),
                  key=lambda i: (results[i].flops, results[i].rules or 0, results[i].parameters))


def select(results: Sequence[CandidateResult]) -> int | None:
    """Index of the first adequate candidate in complexity order (:func:`complexity_order`), or None."""
    return next((i for i in complexity_order(results) if results[i].adequate), None)


def scale_of_complexity(results: Sequence[CandidateResult], epsilons: Sequence[float] = SCALE_EPSILONS
                        ) -> list[dict[str, Any]]:
    """``[{"epsilon": ε, "selected": name or None}, ...]``: for each ε the simplest candidate whose ε-level is ≤ ε
    on every selecting split (None: none is)."""
    order = complexity_order(results)
    rows = []
    for eps in epsilons:
        pick = next((results[i].name for i in order if results[i].selecting_level() <= float(eps)), None)
        rows.append({"epsilon": float(eps), "selected": pick})
    return rows
