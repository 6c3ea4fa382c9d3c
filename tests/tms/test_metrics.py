"""ε-level, scenario bounds, proximity (eq. 8), losses (eq. 7), resampling and config, against hand references."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurofuzzy.tms import (TMSConfig, coverage, epsilon_level, fuzzy_proximity, resample_controls,
                            resample_states, scenario_epsilon, scenario_sample_size, tube_loss)


def test_epsilon_level_against_loops():
    rng = np.random.default_rng(0)
    pred, true = rng.normal(size=(4, 6, 3)), rng.normal(size=(4, 6, 3))
    eps_add = np.array([0.5, 2.0, 1.0])
    best, per = -1.0, []
    for w in range(4):
        sw = max(sum((pred[w, t, i] - true[w, t, i]) ** 2 / eps_add[i] for i in range(3)) for t in range(6))
        per.append(sw)
        best = max(best, sw)
    res = epsilon_level(torch.tensor(pred), torch.tensor(true), torch.tensor(eps_add))
    assert res.level == pytest.approx(best)
    np.testing.assert_allclose(res.per_trajectory.numpy(), per)
    np.testing.assert_allclose(res.worst_deviation.numpy(), np.abs(pred - true).max(axis=(0, 1)))
    np.testing.assert_allclose(res.worst_deviation_tube.numpy(), np.abs(pred - true).max(axis=(0, 1)) /
                               np.sqrt(eps_add))
    assert coverage(torch.tensor(per), sorted(per)[1]) == 0.5


@pytest.mark.parametrize("n, beta", [(10, 0.1), (100, 1e-3), (1000, 1e-6)])
def test_scenario_bound_closed_form_without_discards(n, beta):
    # d = 1, k = 0: (1 − ε)^N = β
    assert scenario_epsilon(n, beta) == pytest.approx(1 - beta ** (1 / n), rel=1e-9)
    eps = 0.05
    assert scenario_sample_size(eps, beta) == math.ceil(math.log(beta) / math.log(1 - eps))


def test_scenario_bound_with_discards_is_the_binomial_tail():
    n, k, beta = 200, 3, 1e-3
    eps = scenario_epsilon(n, beta, k=k)
    tail = sum(math.comb(n, i) * eps ** i * (1 - eps) ** (n - i) for i in range(k + 1))
    assert tail == pytest.approx(beta, rel=1e-6)
    assert eps > scenario_epsilon(n, beta)  # discarding costs confidence
    need = scenario_sample_size(0.1, beta, k=k)
    assert scenario_epsilon(need, beta, k=k) <= 0.1 < scenario_epsilon(need - 1, beta, k=k)


def test_fuzzy_proximity_alpha_cuts_by_hand():
    d = torch.tensor([0.9, 0.1, 0.3, 0.05, 0.6])
    mu = torch.tensor([0.0, 1.0, 0.5, 0.8, 0.2])
    prox = fuzzy_proximity(d, mu, epsilon_star=0.5, alphas=(0.0, 0.5, 1.0))
    assert prox.lower == pytest.approx((0.05, 0.05, 0.1)) and prox.upper == pytest.approx((0.9, 0.3, 0.1))
    # max Ẽ_0 = 0.9 > ε*, max Ẽ_0.5 = 0.3 ≤ ε*: sup{α: max > ε*} ∈ [0, 0.5) -> conservative N = 1 − 0.5
    assert prox.necessity == 0.5 and prox.possibility == 1.0
    assert fuzzy_proximity(d, mu, epsilon_star=1.0).necessity == 1.0
    assert fuzzy_proximity(d, mu, epsilon_star=0.01).necessity == 0.0
    assert fuzzy_proximity(d, mu, epsilon_star=0.01).possibility == 0.0


def test_fuzzy_proximity_possibility_never_below_necessity_when_high_cuts_are_unsampled():
    # held-out draws rarely reach membership 1 (the nominal is a training point): cuts above 0.6 hold no sample
    d = torch.tensor([0.1, 0.2, 0.15])
    mu = torch.tensor([0.1, 0.6, 0.3])
    prox = fuzzy_proximity(d, mu, epsilon_star=0.5, alphas=(0.0, 0.25, 0.5, 0.75, 1.0))
    assert prox.necessity == 1.0  # every cut's max (or its nesting bound) is within ε*
    assert prox.possibility == 1.0 >= prox.necessity


@settings(max_examples=50, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.1, 4), st.floats(0.1, 4), st.floats(0.05, 2))
def test_tube_penalty_is_zero_inside_and_positive_outside(e1, e2, d1, d2, eps_star):
    # eq. 7 around the prediction: the true state x = pred + e is inside the ε* tube iff q(e) <= ε*
    pred = torch.zeros(1, 2, 2, dtype=torch.float64)
    true = torch.tensor([[[0.0, 0.0], [e1, e2]]], dtype=torch.float64)
    inv_d = 1 / torch.tensor([d1, d2], dtype=torch.float64)
    parts = tube_loss(pred, true, inv_d, lam=2.0, epsilon_star=eps_star)
    q = e1 ** 2 / d1 + e2 ** 2 / d2
    assert float(parts["fit"]) == pytest.approx(q)
    assert float(parts["tube"]) == pytest.approx(max(0.0, q / eps_star - 1.0))
    assert float(parts["loss"]) == pytest.approx(q + 2.0 * max(0.0, q / eps_star - 1.0))
    if abs(q - eps_star) > 1e-9 * eps_star:  # on the surface itself the two roundings may disagree
        assert float(parts["violation_share"]) == (1.0 if q > eps_star else 0.0)
    # a perfect prediction costs nothing, whatever the nominal trajectory is
    assert float(tube_loss(true, true.clone(), inv_d, lam=2.0, epsilon_star=eps_star)["loss"]) == 0.0


def test_resampling_against_hand_values():
    t = torch.arange(0.0, 2.01, 0.1, dtype=torch.float64)
    states = torch.stack([3 * t + 1, t * 0 + 2], dim=-1)[None]  # linear in time: interpolation is exact
    t_new = torch.tensor([0.0, 0.25, 1.0, 1.95], dtype=torch.float64)
    np.testing.assert_allclose(resample_states(t, states, t_new)[0, :, 0].numpy(), 3 * t_new.numpy() + 1)
    u = torch.where(t[:-1] < 0.65, 1.0, -1.0)[None, :, None].to(torch.float64)  # +1 on [0, 0.7), then -1
    avg = resample_controls(t, u, torch.tensor([0.0, 0.5, 1.0, 1.5], dtype=torch.float64))
    np.testing.assert_allclose(avg[0, :, 0].numpy(), [1.0, (0.2 - 0.3) / 0.5, -1.0])  # interval means


def test_tms_config_toml_roundtrip_and_errors(tmp_path):
    cfg = TMSConfig(rules=(1, 3), epsilon_star=0.1, premise_states=(0, 2), train={"epochs": 7})
    cfg.to_toml(tmp_path / "c.toml")
    assert TMSConfig.from_toml(tmp_path / "c.toml") == cfg
    with pytest.raises(ValueError, match=r"unknown key\(s\) in \[tms\]: epsilon"):
        TMSConfig.from_dict({"epsilon": 0.1})
    with pytest.raises(ValueError, match="tms.epsilon_star must be > 0"):
        TMSConfig(epsilon_star=0.0)
    with pytest.raises(TypeError, match="tms.rules must be a list of integers"):
        TMSConfig(rules=(1, 2.5))
    with pytest.raises(ValueError, match="tms.abandon rung"):
        TMSConfig(abandon=((1.5, 3.0),))
    assert TMSConfig(train={"epochs": 100}, horizon_start=4, curriculum_fraction=0.5).horizon_at(50, 80) == 80
