import math

import pytest
import torch

from neurofuzzy.infosets import ELLIPSOID_METHODS, default_v, get_ellipsoid_method, j1, min_trace_cvxpy, min_trace_ellipsoid
from tests.infosets.problems import grid_cloud, skewed_cloud
from tests.infosets.test_mvee import np_mahalanobis


@pytest.mark.parametrize("n,Q", [(3, 81), (6, 81), (12, 81)])
def test_j1_matches_cvxpy(n, Q):
    X = skewed_cloud(1, Q, n, seed=10 + n)
    v = default_v(X)
    E = min_trace_ellipsoid(X, v)
    c, S = min_trace_cvxpy(X[0], v.numpy())
    ref = j1(torch.from_numpy(S), v)
    assert abs(float(j1(E.shape, v) / ref) - 1) < 1e-3
    assert np_mahalanobis(X[0], E.center[0], E.shape[0]).max() <= 1 + 1e-6


@pytest.mark.slow
def test_j1_matches_cvxpy_large():
    X = grid_cloud(301, n=12)[200:201]
    v = default_v(X)
    E = min_trace_ellipsoid(X, v)
    c, S = min_trace_cvxpy(X[0], v.numpy())
    assert abs(float(j1(E.shape, v) / j1(torch.from_numpy(S), v)) - 1) < 1e-3


def test_flat_circle_known_answer():
    R, d = 2.0, 1e-3
    a = torch.linspace(0, 2 * math.pi, 64, dtype=torch.float64)[:-1]
    X = torch.stack([R * a.cos(), R * a.sin(), torch.zeros_like(a)], -1).unsqueeze(0)
    E = min_trace_ellipsoid(X, v=torch.ones(3), delta=d, tol=1e-7)
    torch.testing.assert_close(E.shape[0, :2, :2], R * R * torch.eye(2, dtype=torch.float64), rtol=0, atol=1e-5)
    assert abs(float(E.shape[0, 2, 2]) / d ** 2 - 1) < 1e-3
    assert E.padded.all()


def test_single_point_and_bad_v():
    X = torch.full((2, 5, 3), 7.0, dtype=torch.float64)
    E = min_trace_ellipsoid(X, delta=0.1)
    torch.testing.assert_close(E.shape, 0.01 * torch.eye(3, dtype=torch.float64).expand(2, 3, 3), rtol=1e-4, atol=0)
    with pytest.raises(ValueError, match="v must be finite and positive"):
        min_trace_ellipsoid(X, v=[1.0, -1.0, 1.0])


@pytest.mark.parametrize("name", sorted(ELLIPSOID_METHODS))
def test_registry_methods_contain_points(name):
    X = skewed_cloud(3, 40, 4, seed=2)
    E = get_ellipsoid_method(name)(X)
    assert (E.mahalanobis(X) <= 1 + 1e-9).all() and E.method == name


def test_unknown_method():
    with pytest.raises(ValueError, match=r"^unknown ellipsoid method 'x'; valid: mintrace, mvee$"):
        get_ellipsoid_method("x")


def test_j1_formula():
    S = torch.tensor([[[4.0, 1.0], [1.0, 9.0]]], dtype=torch.float64)
    assert float(j1(S, [2.0, 3.0])) == pytest.approx(2.0)


def test_newton_steps_cut_iterations_not_accuracy():
    """The support Newton step is an accelerator: Frank-Wolfe alone reaches the same J1 (both within tol of the
    optimum), in several times the iterations; a tight tolerance then agrees with cvxpy to ~1e-6."""
    X = grid_cloud(61, n=12)[20::10]  # 5 clouds of 729 points in 12-D, padded and not
    v = default_v(X)
    fw = min_trace_ellipsoid(X, v, newton_every=0)
    nt = min_trace_ellipsoid(X, v)
    # each J1 is within tol = 1e-4 of the optimum (from above), so they may differ by about that; measured 9.2e-5
    torch.testing.assert_close(j1(nt.shape, v), j1(fw.shape, v), rtol=3e-4, atol=0)
    # measured: median 142 iterations with Newton steps, 495 without
    assert float(nt.iterations.double().median()) < 0.5 * float(fw.iterations.double().median())
    Y = skewed_cloud(1, 81, 12, seed=22)
    w = default_v(Y)
    tight = min_trace_ellipsoid(Y, w, tol=1e-7)
    _, S = min_trace_cvxpy(Y[0], w.numpy())
    assert abs(float(j1(tight.shape, w) / j1(torch.from_numpy(S), w)) - 1) < 1e-5
    with pytest.raises(ValueError, match="newton_every"):
        min_trace_ellipsoid(X, v, newton_every=-1)
