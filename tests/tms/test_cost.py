"""The complexity functional (neurofuzzy.tms.cost) and the scale of complexity (neurofuzzy.tms.selection): counted
flops against hand counts that are independent of the counter, the order they give, and the scale of complexity
against its definition on made-up ε-levels."""

import math

import pytest
import torch

from neurofuzzy.dynamics import remus100
from neurofuzzy.tms.cost import count_flops, model_cost
from neurofuzzy.tms.model_classes import MODEL_CLASSES, model_class_name, model_from_payload, register_model_class
from neurofuzzy.tms.scores import SplitScore
from neurofuzzy.tms.selection import SELECTING, SPLITS, CandidateResult, complexity_order, scale_of_complexity, select
from neurofuzzy.tms.takagi_sugeno import TakagiSugenoConfig, TakagiSugenoModel

NAMES = ("z_g", "C_d", "CL_delta_s", "CL_delta_r")
LOWER, NOMINAL, UPPER = (0.016, 0.357, 0.63, 0.45), (0.02, 0.42, 0.7, 0.5), (0.024, 0.483, 0.77, 0.55)


def _ts(**kw) -> TakagiSugenoModel:
    return TakagiSugenoModel(TakagiSugenoConfig(vehicle=remus100().to_dict(), param_names=NAMES, lower=LOWER,
                                                nominal=NOMINAL, upper=UPPER, **kw))


class _Affine(torch.nn.Module):
    """x(τ+1) = x + (A x) (15 × 15), a model whose cost is known: 2·15·15 for the product, 15 for the add."""

    n_states = 15

    def __init__(self):
        super().__init__()
        self.register_buffer("a", torch.eye(15, dtype=torch.float64) * 1e-3)

    def step(self, x, u, p):
        return x + x @ self.a

    def rollout(self, x0, u, p):
        xs = [x0]
        for _ in range(u.shape[1]):
            xs.append(self.step(xs[-1], None, p))
        return torch.stack(xs, 1)


def test_counted_flops_of_a_known_map():
    assert count_flops(_Affine(), LOWER, UPPER) == 2 * 15 * 15 + 15


@pytest.mark.parametrize("kw", [dict(features="linear", n_rules=1), dict(features="physical", n_rules=1),
                                dict(features="physical", n_rules=3), dict(features="physical", n_rules=2,
                                                                           premise_states=("u", "r"))])
def test_counted_flops_equal_the_takagi_sugeno_hand_count(kw):
    """The dispatch counter and the class's own count of its operations (written from the code, by hand) agree:
    an integer per vehicle, independent of the batch, in training mode and at inference (eval mode: the loop's
    matrix from its cache, built by the first call)."""
    model = _ts(**kw)
    assert count_flops(model, LOWER, UPPER) == model.flops_per_step() == count_flops(model, LOWER, UPPER, batch=3)
    model.eval()
    assert count_flops(model, LOWER, UPPER) == model.flops_per_step()


def test_cost_grows_with_rules_and_regressors_and_is_measured_beside():
    costs = [count_flops(_ts(features=f, n_rules=c), LOWER, UPPER)
             for f, c in (("linear", 1), ("physical", 1), ("physical", 2), ("physical", 4))]
    assert costs == sorted(costs) and len(set(costs)) == 4
    cost = model_cost(_ts(features="linear", n_rules=1), LOWER, UPPER)
    assert set(cost) == {"flops", "us_b1", "us_b256"} and cost["us_b1"] > 0 and cost["us_b256"] > 0


def _result(name: str, flops: float, levels: dict, rules: int = 1, eps_star: float = 0.25) -> CandidateResult:
    scores = {s: SplitScore(levels.get(s, 0.0), (levels.get(s, 0.0),), None, None, (0.0,) * 12, ("m", "r", 0.0), 1)
              for s in SPLITS}
    ok = all(scores[s].epsilon <= eps_star for s in SELECTING)
    return CandidateResult(name, "candidate", rules, 10, scores, ok, "adequate" if ok else "inadequate",
                           cost={"flops": flops})


def test_the_scale_of_complexity_is_the_cheapest_adequate_candidate_at_each_epsilon():
    cheap = _result("cheap", 1000, {"train": 3.0, "holdout_vectors": 1.0, "validation": 7.0})
    mid = _result("mid", 5000, {"train": 0.5, "holdout_vectors": 0.4, "validation": 0.9, "test": 99.0})
    dear = _result("dear", 20000, {"train": 0.01, "holdout_vectors": 0.02, "validation": 0.001})
    lost = _result("lost", 10, {"train": math.inf, "holdout_vectors": 1.0, "validation": 1.0})
    results = [dear, lost, mid, cheap]
    assert [results[i].name for i in complexity_order(results)] == ["lost", "cheap", "mid", "dear"]
    rows = scale_of_complexity(results, (0.001, 0.05, 0.5, 0.9, 1.0, 7.0, 1e6))
    assert [r["selected"] for r in rows] == [None, "dear", "dear", "mid", "mid", "cheap", "cheap"]
    assert results[select(results)].name == "dear"  # at ε* = 0.25 only the dearest is adequate
    assert mid.selecting_level() == 0.9 and math.isinf(lost.selecting_level())  # the test split does not select


def test_model_class_registry():
    assert set(MODEL_CLASSES) == {"PhysicsFuzzyModel", "TakagiSugenoModel", "ARXModel", "MLPModel"}
    model = _ts(features="physical", n_rules=2)
    back = model_from_payload(model.checkpoint_payload())
    assert type(back) is TakagiSugenoModel and back.config == model.config
    assert model_class_name({"model_kind": "physics"}) == "PhysicsFuzzyModel"  # an earlier release's payload
    with pytest.raises(ValueError, match="unknown model class 'GRU'.*valid: \\['ARXModel'"):
        model_from_payload({"model_class": "GRU"})
    with pytest.raises(ValueError, match="already registered"):
        register_model_class("ARXModel", lambda: object)
