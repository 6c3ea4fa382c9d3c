"""Eq. 8 by the extension principle: α-cuts of r(p̃) searched over each α-cut box (not filtered from samples)."""

import itertools

import pytest
import torch

from neurofuzzy.fuzzy import FuzzyVector, TriangularFuzzyNumber, extend
from neurofuzzy.tms.proximity import degrees, proximity_by_extension

FV = FuzzyVector({"a": TriangularFuzzyNumber(1.0, 2.0, 4.0), "b": TriangularFuzzyNumber(-1.0, 0.0, 0.5),
                  "c": TriangularFuzzyNumber(0.2, 0.3, 0.9)})
ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)


def _cut(alpha):
    lo, nom, hi = (torch.as_tensor(v, dtype=torch.float64) for v in (FV.lower, FV.nominal, FV.upper))
    return lo + alpha * (nom - lo), hi - alpha * (hi - nom)


def test_a_distance_monotone_in_each_parameter_has_its_cuts_at_known_vertices():
    # r(p) = (2 a − 3 b + 0.5 c)²/10 + 0.01 a: increasing in a and c, decreasing in b over the support (2a − 3b +
    # 0.5c > 0 there), so min r is at (a_lo, b_hi, c_lo) and max r at (a_hi, b_lo, c_hi) of every α-cut box
    def r(p):
        return (2 * p[:, 0] - 3 * p[:, 1] + 0.5 * p[:, 2]).square() / 10 + 0.01 * p[:, 0]

    prox = proximity_by_extension(r, FV, 5.0, ALPHAS)
    for a, lo, hi in zip(prox.alphas, prox.lower, prox.upper):
        (l0, l1, l2), (h0, h1, h2) = _cut(a)[0].tolist(), _cut(a)[1].tolist()
        want_lo = float(r(torch.tensor([[l0, h1, l2]], dtype=torch.float64)))
        want_hi = float(r(torch.tensor([[h0, l1, h2]], dtype=torch.float64)))
        assert lo == pytest.approx(want_lo, abs=1e-6) and hi == pytest.approx(want_hi, abs=1e-6)
    assert all(v == v for v in prox.lower + prox.upper)  # no empty (NaN) cut


def test_the_pattern_search_finds_an_interior_maximum_the_grid_misses():
    # r peaks at p* = (2.6, -0.3, 0.55), inside the α = 0 box but on no point of its 3-grid
    peak = torch.tensor([2.6, -0.3, 0.55], dtype=torch.float64)

    def r(p):
        return torch.exp(-((p - peak) / torch.tensor([0.4, 0.3, 0.2], dtype=torch.float64)).square().sum(1))

    _, _, hi_grid = extend(r, FV, (0.0,), points=3, refine=0)
    _, _, hi = extend(r, FV, (0.0,), points=3, refine=4)
    assert float(hi_grid[0]) < 0.1  # measured 0.0081
    assert float(hi[0]) > 0.97 and float(hi[0]) <= 1.0 + 1e-12  # measured 0.985


def test_cuts_are_nested_and_at_least_the_vertex_values():
    def r(p):
        return torch.sin(3 * p[:, 0]) + p[:, 1] * p[:, 2]

    prox = proximity_by_extension(r, FV, 0.5, ALPHAS)
    for i in range(len(ALPHAS) - 1):
        assert prox.lower[i] <= prox.lower[i + 1] + 1e-15 and prox.upper[i] >= prox.upper[i + 1] - 1e-15
    for a, lo, hi in zip(prox.alphas, prox.lower, prox.upper):
        box_lo, box_hi = _cut(a)
        corners = torch.tensor([[box_lo[i] if s == 0 else box_hi[i] for i, s in enumerate(c)]
                                for c in itertools.product((0, 1), repeat=3)], dtype=torch.float64)
        vals = r(corners)
        assert hi >= float(vals.max()) - 1e-12 and lo <= float(vals.min()) + 1e-12


def test_necessity_and_possibility_from_the_cuts():
    alphas = (0.0, 0.5, 1.0)
    assert degrees(alphas, [0.1, 0.1, 0.1], [0.2, 0.15, 0.1], 0.25) == (1.0, 1.0)  # within ε* on the whole support
    assert degrees(alphas, [0.1, 0.12, 0.15], [0.4, 0.2, 0.15], 0.25) == (0.5, 1.0)  # the support's edge exceeds
    assert degrees(alphas, [0.3, 0.4, 0.5], [0.6, 0.5, 0.5], 0.25) == (0.0, 0.0)  # not even at the nominal


def test_extend_rejects_bad_arguments():
    with pytest.raises(ValueError, match="refine must be >= 0"):
        extend(lambda p: p[:, 0], FV, refine=-1)
    with pytest.raises(ValueError, match="refine needs a scalar f"):
        extend(lambda p: p, FV, refine=1)
    with pytest.raises(ValueError, match="at least one alpha"):
        extend(lambda p: p[:, 0], FV, alphas=())
