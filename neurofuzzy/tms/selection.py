"""The scale of complexity and the complexity principle, on maneuvers and parameter vectors kept apart.

Every candidate and every baseline gets one :class:`CandidateResult`: its ε-level (:mod:`neurofuzzy.tms.scores`)
on each split

- ``train``: the training maneuvers × all of S_p (every grid point, the support's vertices included);
- ``holdout_vectors``: the training maneuvers × parameter vectors drawn from the support (not in S_p), judged in
  the training inclusion's tube (D_add of the training split: all of S_p, the vertices included);
- ``validation``: maneuvers drawn from the envelope with another seed × the support's vertices and random draws;
- ``test``: maneuvers drawn with a third seed × vertices and random draws: never used to train or to select.

**Selection rule.** Candidates are ordered by complexity (rules, then parameters). A candidate is *adequate* when
its ε-level is ≤ ε* on ``train``, ``holdout_vectors`` and ``validation`` (:data:`SELECTING`); the selected model is
the first adequate one. Its figure on ``test`` (:data:`REPORTING`) is the one reported for it, and the only one a
statement about new maneuvers rests on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

from neurofuzzy.tms.scores import SplitScore

__all__ = ["CandidateResult", "SELECTING", "REPORTING", "SPLITS", "is_adequate", "select"]

SELECTING = ("train", "holdout_vectors", "validation")
REPORTING = "test"
SPLITS = SELECTING + (REPORTING,)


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

    def epsilon(self, split: str) -> float:
        s = self.scores.get(split)
        return math.nan if s is None else s.epsilon

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "rules": self.rules, "parameters": self.parameters,
                "scores": {k: v.to_json() for k, v in self.scores.items()}, "adequate": self.adequate,
                "status": self.status, "fit_s": self.fit_s, "eval_s": self.eval_s, "message": self.message}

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


def select(results: Sequence[CandidateResult]) -> int | None:
    """Index of the first adequate candidate in complexity order (rules, then parameters), or None."""
    order = sorted((i for i, r in enumerate(results) if r.kind == "candidate"),
                   key=lambda i: (results[i].rules or 0, results[i].parameters))
    return next((i for i in order if results[i].adequate), None)
