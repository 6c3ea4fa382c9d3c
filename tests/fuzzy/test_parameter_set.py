"""Parameter sets S_p: grid size Q = Π M_i, the nominal row, the α-cut box, Sobol/LHS/random, seeding, refusal."""

import itertools
import json
import math

import numpy as np
import pytest
import torch
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from neurofuzzy.fuzzy import SAMPLERS, FuzzyVector, ParameterSet, TriangularFuzzyNumber, parameter_set

SPEC = {"B": (298.3, 304.4, 320.0), "z_g": (0.015, 0.02, 0.03), "C_d": (0.378, 0.42, 0.462),
        "T_surge": (18.0, 20.0, 22.0)}


@pytest.fixture
def fv():
    return FuzzyVector({k: TriangularFuzzyNumber(*v) for k, v in SPEC.items()})


def in_box(values, lo, hi):
    return bool(((values >= lo) & (values <= hi)).all())


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_grid_is_product_of_axes(fv, alpha):
    points = {"B": 3, "z_g": 5, "C_d": 1, "T_surge": 3}
    ps = parameter_set(fv, method="grid", points=points, alpha=alpha)
    assert len(ps) == math.prod(points.values()) == 45 and ps.points == (3, 5, 1, 3)
    assert ps.values.shape == (45, 4) and ps.values.dtype == torch.float64
    lo, hi = fv.alpha_cut(alpha)
    assert in_box(ps.values, lo, hi)
    assert torch.equal(ps.values[ps.nominal_index], fv.nominal)
    assert ps.membership[ps.nominal_index] == 1.0 and ps.membership.shape == (45,)
    # an independent reference: itertools.product over hand-made axes (nominal in the middle of odd counts)
    axes = []
    for (name, (_low, n, _up)), a_lo, a_hi in zip(SPEC.items(), lo.tolist(), hi.tolist()):
        m = points[name]
        k = (m - 1) // 2
        left = [a_lo + j * (n - a_lo) / k for j in range(k)] if k else []
        right = [n + j * (a_hi - n) / k for j in range(1, k + 1)] if k else []
        axes.append(left + [n] + right)
    reference = np.array(list(itertools.product(*axes)))
    np.testing.assert_allclose(ps.values.numpy(), reference, rtol=1e-14)
    assert ps.nominal_index == list(itertools.product(*axes)).index(tuple(v[1] for v in SPEC.values()))


def test_grid_three_points_are_the_triangle_vertices(fv):
    ps = parameter_set(fv, points=3)
    assert len(ps) == 3 ** 4 and ps.nominal_index == (3 ** 4 - 1) // 2
    for i, (low, n, up) in enumerate(SPEC.values()):
        assert sorted(set(ps.values[:, i].tolist())) == [low, n, up]
        # each value appears Q / 3 times
        assert (ps.values[:, i] == n).sum() == 27


def test_grid_even_counts_insert_the_nominal_and_crisp_collapses():
    fv = FuzzyVector({"a": [0.0, 0.3, 1.0], "b": [2.0, 2.0, 2.0], "c": [0.0, 0.0, 1.0]})
    ps = parameter_set(fv, points=4)
    assert ps.points == (5, 1, 4)  # 4 even points + nominal; crisp -> 1; one-sided -> nominal is an end point
    assert len(ps) == 20
    assert sorted(set(ps.values[:, 0].tolist())) == pytest.approx([0.0, 0.3, 1 / 3, 2 / 3, 1.0])
    assert sorted(set(ps.values[:, 2].tolist())) == pytest.approx([0.0, 1 / 3, 2 / 3, 1.0])
    assert torch.equal(ps.values[ps.nominal_index], fv.nominal)
    assert len(parameter_set(fv, points=3, alpha=1.0)) == 1


def test_oversized_grid_is_refused_with_q(fv):
    with pytest.raises(ValueError, match=r"9 x 9 x 9 x 9 points would give Q = 6561 parameter vectors, "
                                         r"more than max_size = 5000.*'sobol' or 'lhs'"):
        parameter_set(fv, points=9, max_size=5000)
    assert len(parameter_set(fv, points=9, max_size=6561)) == 6561  # exactly at the limit is allowed
    with pytest.raises(ValueError, match=r"points = 1000000 for parameter 'B' alone gives Q >= 1000000"):
        parameter_set(fv, points={"B": 10 ** 6, "z_g": 1, "C_d": 1, "T_surge": 1})


@pytest.mark.parametrize("method", ["sobol", "lhs", "random"])
def test_sampled_sets_sizes_bounds_and_seeds(fv, method):
    for alpha in (0.0, 0.3):
        ps = parameter_set(fv, method=method, n=64, alpha=alpha, seed=7)
        lo, hi = fv.alpha_cut(alpha)
        assert len(ps) == 65 and ps.nominal_index == 0 and ps.n == 64 and ps.points is None
        assert torch.equal(ps.values[0], fv.nominal)
        assert in_box(ps.values, lo, hi)
        # the samples fill the box (not stuck at one corner): each coordinate spans most of its interval
        span = (ps.values[1:].amax(0) - ps.values[1:].amin(0)) / (hi - lo)
        assert bool((span > 0.8).all())
    again = parameter_set(fv, method=method, n=64, seed=7)
    other = parameter_set(fv, method=method, n=64, seed=8)
    assert torch.equal(again.values, parameter_set(fv, method=method, n=64, seed=7).values)
    assert not torch.equal(again.values, other.values)


def test_lhs_is_stratified(fv):
    ps = parameter_set(fv, method="lhs", n=50, seed=3)
    lo, hi = fv.lower, fv.upper
    strata = torch.floor((ps.values[1:] - lo) / (hi - lo) * 50).clamp(max=49)
    for i in range(len(fv)):  # one sample in each of the 50 strata of every parameter
        assert sorted(strata[:, i].long().tolist()) == list(range(50))


def test_argument_errors(fv):
    with pytest.raises(ValueError, match=r"unknown sampling method 'halton'; "
                                         r"valid: grid, lhs, random, sobol$"):
        parameter_set(fv, method="halton")
    with pytest.raises(ValueError, match="method 'sobol' needs n"):
        parameter_set(fv, method="sobol")
    with pytest.raises(ValueError, match="n is not used by method 'grid'"):
        parameter_set(fv, n=10)
    with pytest.raises(ValueError, match="points for parameter 'B' must be an integer >= 1, got 0"):
        parameter_set(fv, points=0)
    with pytest.raises(ValueError, match=r"missing \['T_surge'\]"):
        parameter_set(fv, points={"B": 3, "z_g": 3, "C_d": 3})
    with pytest.raises(ValueError, match="Q = 11 parameter vectors, more than max_size = 10"):
        parameter_set(fv, method="lhs", n=10, max_size=10)
    with pytest.raises(ValueError, match=r"alpha must lie in \[0, 1\]"):
        parameter_set(fv, alpha=2.0)


def test_overrides_round_trip_and_validation(fv):
    ps = parameter_set(fv, points=3)
    ov = ps.overrides()
    assert list(ov) == list(fv.names)
    assert all(v.shape == (81,) and v.dtype == torch.float64 for v in ov.values())
    assert torch.equal(torch.stack(list(ov.values()), dim=1), ps.values)
    back = ParameterSet.from_dict(json.loads(json.dumps(ps.to_dict())))
    assert torch.equal(back.values, ps.values) and back.nominal_index == ps.nominal_index
    assert (back.method, back.alpha, back.points, back.seed) == (ps.method, ps.alpha, ps.points, ps.seed)
    assert torch.equal(back.membership, ps.membership)
    with pytest.raises(ValueError, match="not the nominal vector"):
        ParameterSet(fv, ps.values, 0)
    with pytest.raises(ValueError, match=r"shape \(Q >= 1, 4\)"):
        ParameterSet(fv, ps.values[:, :2], 0)
    sub = ps.subset([0, ps.nominal_index, 80])
    assert len(sub) == 3 and sub.nominal_index == 1


def test_registry_keys_all_include_the_nominal(fv):
    for name in SAMPLERS:
        kwargs = {"points": 3} if name == "grid" else {"n": 8}
        ps = parameter_set(fv, method=name, **kwargs)
        assert torch.equal(ps.values[ps.nominal_index], fv.nominal), name


# ----------------------------------------------------------------------------- hypothesis and the registry
@st.composite
def fuzzy_vectors(draw):
    n_p = draw(st.integers(1, 4))
    numbers = {}
    for i in range(n_p):
        a, b, c = sorted(draw(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3, unique=True)))
        # sides narrower than ~1e-9 of the values are below what a float64 grid can split into distinct points
        # (hypothesis found <0, 1000 − 1e-13, 1000>: two grid points round together and the membership of the
        # upper end rounds to 0); the properties below are about resolvable intervals
        tiny = 1e-9 * max(1.0, abs(a), abs(c))
        assume(b - a > tiny and c - b > tiny)
        numbers[f"p{i}"] = TriangularFuzzyNumber(a, b, c)
    return FuzzyVector(numbers)


@settings(max_examples=60, deadline=None)
@given(fuzzy_vectors(), st.data(), st.floats(0.0, 0.99))
def test_grid_properties(fv, data, alpha):
    points = {k: data.draw(st.sampled_from([1, 3, 5])) for k in fv.names}
    ps = parameter_set(fv, points=points, alpha=alpha)
    assert len(ps) == math.prod(points.values())  # odd counts, non-degenerate intervals: exactly Π M_i
    lo, hi = fv.alpha_cut(alpha)
    assert in_box(ps.values, lo, hi)
    assert torch.equal(ps.values[ps.nominal_index], fv.nominal)
    assert ps.membership[ps.nominal_index] == 1.0
    assert bool((ps.membership >= alpha - 1e-9).all())  # every point lies in the α-cut
    assert len(torch.unique(ps.values, dim=0)) == len(ps)  # no duplicates


def test_register_sampler():
    from neurofuzzy.fuzzy import register_sampler

    @register_sampler("corners_test")
    def corners(fv, alpha, *, points, n, seed, max_size):
        lo, hi = fv.alpha_cut(alpha)
        return torch.stack([fv.nominal, lo, hi]), 0, None

    try:
        fv = FuzzyVector({"a": [0.0, 1.0, 2.0]})
        ps = parameter_set(fv, method="corners_test")
        assert ps.values[:, 0].tolist() == [1.0, 0.0, 2.0] and ps.method == "corners_test"
        with pytest.raises(ValueError, match="already registered"):
            register_sampler("corners_test", lambda *a, **k: None)
    finally:
        SAMPLERS.unregister("corners_test")
