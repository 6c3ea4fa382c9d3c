"""``experiments/check_run.py``'s certificate of the information sets (``_certify``): every point inside its
minimum-trace ellipsoid and J1 bracketed within 2e-3 by weak duality, on clouds like the default run's (12 states
in tube half-widths, a few dozen to a few hundred vectors, images of a parameter grid, padded single-point and flat
clouds); a solver that stops at its iteration limit makes the row "unchecked" with the reason, never a traceback.
"""

import importlib.util
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import torch

from neurofuzzy.infosets import min_trace_ellipsoid

CHECK = Path(__file__).resolve().parents[1] / "experiments" / "check_run.py"
HARD = Path(__file__).with_name("check_run_hard_cloud.json")  # a cloud of the default run (see its "about")
LIMIT = 2e-3  # the bracket check_run asks of every ellipsoid
N = 12


def _check_run():
    spec = importlib.util.spec_from_file_location("check_run_under_test", CHECK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _grid_clouds(k: int, seed: int) -> torch.Tensor:
    """(3, 3^k, 12): a 3-point grid in k coefficients mapped smoothly into 12 states of unequal spread, as the
    inclusion's states at three times (the last flat: two states do not move, as y in a dive of the default run)."""
    g = torch.tensor(list(itertools.product([-1.0, 0.0, 1.0], repeat=k)), dtype=torch.float64)  # (vectors, k)
    gen = torch.Generator().manual_seed(seed)
    spread = 10.0 ** torch.linspace(-2.5, -0.5, N, dtype=torch.float64)  # (state,): ranges ~0.01 to ~1, as there
    M = torch.randn(k, N, generator=gen, dtype=torch.float64) * spread
    x = g @ M
    x = x + 0.2 * x.roll(1, dims=1) * x  # curved, as trajectories are in their coefficients
    offset = torch.randn(N, generator=gen, dtype=torch.float64)
    flat = x.clone()
    flat[:, [1, 8]] = 0.0
    return torch.stack([x + offset, 0.3 * x - offset, flat])


def _clouds() -> torch.Tensor:
    """Clouds of 27 to 243 vectors, one single point (padded) and one flat cloud, all padded to 243 rows by
    repeating points (repeats leave the minimum ellipsoid unchanged)."""
    gen = torch.Generator().manual_seed(7)
    parts = [_grid_clouds(3, 1), _grid_clouds(4, 2), _grid_clouds(5, 3)]
    skew = torch.randn(2, 45, N, generator=gen, dtype=torch.float64)
    parts.append(skew + 0.5 * skew ** 2)
    parts.append(torch.full((1, 60, N), 0.25, dtype=torch.float64))  # every vector at one state
    Q = max(p.shape[1] for p in parts)
    return torch.cat([p.repeat(1, -(-Q // p.shape[1]), 1)[:, :Q] for p in parts])


@pytest.fixture(scope="module")
def case():
    """(check_run module, clouds, ellipsoids) made as check_run makes them (v = 1, tol 1e-4, δ = 1e-3)."""
    X = _clouds()
    ones = torch.ones(N, dtype=torch.float64)
    E = min_trace_ellipsoid(X, ones, tol=1e-4, delta=1e-3 * ones, chunk_size=256)
    assert bool(E.padded.any()) and not bool(E.padded.all())
    return _check_run(), X, E


def test_clouds_like_the_default_runs_are_certified(case):
    cr, X, E = case
    inside, error, unchecked = cr._certify(X, E.center, E.shape, limit=LIMIT)
    assert unchecked == {}
    assert inside <= 1 + 1e-9 and 0.0 <= error <= LIMIT


def test_nnls_at_its_iteration_limit_falls_back_to_lsq_linear(case, monkeypatch):
    cr, X, E = case
    real, given, stopped = scipy.optimize.nnls, [], []

    def one_iteration(A, b, maxiter=None):  # scipy's own nnls, allowed one iteration: it hits its limit
        given.append((maxiter, A.shape[1]))
        try:
            return real(A, b, maxiter=1)
        except RuntimeError as exc:
            stopped.append(str(exc))
            raise

    monkeypatch.setattr(scipy.optimize, "nnls", one_iteration)
    inside, error, unchecked = cr._certify(X, E.center, E.shape, limit=LIMIT)
    assert len(stopped) == len(X) and "Maximum number of iterations" in stopped[0]  # a real limit, every cloud
    assert unchecked == {} and inside <= 1 + 1e-9 and error <= LIMIT  # lsq_linear's weights certify them all
    assert all(m >= 50 * columns for m, columns in given)  # far more than scipy's default 3 × columns


@pytest.mark.parametrize("cap", [None, 1])
def test_the_default_runs_cloud_that_stopped_nnls_is_certified(cap, monkeypatch):
    """The cloud on which check_run ended in "RuntimeError: Maximum number of iterations reached." (scipy's nnls
    at its default cap, on an AVX-512 machine): certified with scipy's default cap (None) and with one iteration,
    where lsq_linear takes over (whether the default cap suffices depends on the LAPACK kernels: either way)."""
    cr, data = _check_run(), json.loads(HARD.read_text())
    cloud, c, D = (torch.tensor(data[k], dtype=torch.float64)[None] for k in ("cloud", "center", "shape"))
    real = scipy.optimize.nnls
    monkeypatch.setattr(scipy.optimize, "nnls", lambda A, b, maxiter=None: real(A, b, maxiter=cap))
    inside, error, unchecked = cr._certify(cloud, c, D, limit=LIMIT)
    assert unchecked == {} and inside <= 1 + 1e-9 and error <= LIMIT  # measured 8.2e-5 both ways


def test_no_certificate_is_an_unchecked_row_with_the_reason(case, monkeypatch):
    cr, X, E = case

    def stopped(A, b, maxiter=None):
        raise RuntimeError("Maximum number of iterations reached.")

    def no_progress(A, b, **kw):  # lsq_linear at its cap with nothing to show
        return scipy.optimize.OptimizeResult(x=np.zeros(A.shape[1]), status=0,
                                             message="The maximum number of iterations is exceeded.")

    monkeypatch.setattr(scipy.optimize, "nnls", stopped)
    monkeypatch.setattr(scipy.optimize, "lsq_linear", no_progress)
    inside, error, unchecked = cr._certify(X, E.center, E.shape, limit=LIMIT)
    assert inside <= 1 + 1e-9  # containment needs no solver
    assert sum(unchecked.values()) == len(X)
    (reason,) = unchecked
    assert "nnls: Maximum number of iterations reached" in reason and "lsq_linear: The maximum number" in reason
    chk = cr.Checker(1e-6)
    cr._at_most_or_unchecked(chk, "information sets: |J1 / J1* − 1|, dual bracket", error, LIMIT, unchecked, len(X))
    (row,) = chk.rows
    assert chk.bad == 0 and row.startswith("--   information sets: |J1 / J1* − 1|, dual bracket")
    assert f"unchecked  {len(X)} of {len(X)} ellipsoids ({len(X)} × nnls: Maximum number" in row


def test_a_certified_bracket_is_an_at_most_row(case):
    cr, X, E = case
    chk = cr.Checker(1e-6)
    cr._at_most_or_unchecked(chk, "bracket", 1e-4, LIMIT, {}, len(X))
    cr._at_most_or_unchecked(chk, "bracket", 3e-3, LIMIT, {}, len(X))  # a certified but too loose J1: a mismatch
    assert [r[:3] for r in chk.rows] == ["ok ", "BAD"] and chk.bad == 1
