"""The report's figures draw whatever a run's summary holds: a scale of complexity with no adequate candidate at any
ε, and candidates whose rollouts all diverged, give a figure (not a matplotlib error)."""

import pytest

from neurofuzzy.pipeline.figures import complexity_figure
from neurofuzzy.tms.selection import SPLITS


def _candidate(name: str, flops: float, eps, status: str = "inadequate") -> dict:
    return {"name": name, "kind": "candidate", "status": status, "cost": {"flops": flops},
            "scores": {s: {"epsilon": eps} for s in SPLITS}}


def _summary(candidates: list, selected=None) -> dict:
    rows = [{"epsilon": e, "selected": selected} for e in (0.05, 1.0, 1000.0)]
    return {"candidates": candidates + [{"name": "nominal ODE", "kind": "baseline", "status": "baseline",
                                         "scores": {s: {"epsilon": 3.0} for s in SPLITS}}],
            "selected": selected, "epsilon_star": 0.25, "scale_of_complexity": rows}


@pytest.mark.parametrize("eps", [5000.0, None])  # inadequate everywhere; every rollout diverged (null ε)
def test_a_scale_with_no_adequate_candidate_is_drawn(tmp_path, eps):
    path = complexity_figure(_summary([_candidate("TS linear C=1", 900, eps), _candidate("TS physical C=1", 2800,
                                                                                           eps)]), tmp_path / "c.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_selected_candidate_is_drawn(tmp_path):
    summary = _summary([_candidate("TS linear C=1", 900, 300.0), _candidate("physics C=1", 9600, 0.01, "adequate")],
                       selected="physics C=1")
    assert complexity_figure(summary, tmp_path / "c.png").stat().st_size > 10_000
