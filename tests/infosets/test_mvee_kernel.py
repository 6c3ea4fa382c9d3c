"""The C ellipsoid kernel (the default path of ``mvee``) against the tensor path on the same clouds.

Both solve the same convex problem to the same relative gap, so their ellipsoids agree to the volume bound of the
gap ((1 + tol)^{d/2} in the volume: about 6.5e-6 for n = 12 at tol = 1e-6), and both contain every point.
"""

import importlib
import math

import pytest
import torch

from neurofuzzy.infosets import mvee
from neurofuzzy.infosets.ckernel import load_mvee_kernel
from tests.infosets.problems import grid_cloud, skewed_cloud

mvee_module = importlib.import_module("neurofuzzy.infosets.mvee")  # the module: the package exports the function

pytestmark = pytest.mark.skipif(load_mvee_kernel() is None, reason="no C compiler: mvee runs the tensor path")


def half_log_volume(E):
    return 0.5 * torch.logdet(E.shape)


def agree(X, tol=1e-6, **kw):
    Ek, Et = mvee(X, tol=tol, **kw), mvee(X, tol=tol, kernel=False, **kw)
    d = X.shape[-1] + 1
    bound = 2 * d / 2 * tol + 1e-9  # both within (1 + tol)^{d/2} of the optimal volume
    assert (half_log_volume(Ek) - half_log_volume(Et)).abs().max() <= bound
    assert (Ek.tolerance <= tol).all() and (Et.tolerance <= tol).all()
    assert torch.equal(Ek.padded, Et.padded)
    for E in (Ek, Et):
        assert (E.mahalanobis(X).amax(1) <= 1 + 1e-9).all()
    return Ek, Et


@pytest.mark.parametrize("n,Q", [(1, 7), (2, 50), (3, 81), (6, 243), (12, 729), (20, 200)])
def test_kernel_matches_the_tensor_path_on_skewed_clouds(n, Q):
    agree(skewed_cloud(6, Q, n, seed=3 * n + Q))


def test_kernel_matches_on_grid_clouds_growing_from_a_point():
    X = grid_cloud(61, n=12)[::6]  # the first cloud is one point (padded), later ones flat, then full
    Ek, _ = agree(X)
    assert Ek.padded[0]


def test_single_point_and_flat_clouds():
    one = torch.full((1, 40, 3), 2.0, dtype=torch.float64)
    flat = torch.randn(1, 40, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    flat[..., 2] = 0.5
    Ek, _ = agree(torch.cat([one, flat]), delta=torch.full((3,), 1e-3, dtype=torch.float64))
    assert torch.allclose(Ek.center[0], one[0, 0])
    assert Ek.padded.all()


def test_duplicated_points_and_coarse_tolerances():
    X = skewed_cloud(3, 60, 4, seed=9)
    X = torch.cat([X, X[:, :20]], dim=1)  # every far point twice
    for tol in (1e-3, 1e-6, 1e-9):
        agree(X, tol=tol)


def test_kernel_threads_give_the_same_numbers():
    X = skewed_cloud(40, 100, 5, seed=2)
    a, b = mvee(X, threads=1), mvee(X, threads=2)
    assert torch.equal(a.shape, b.shape) and torch.equal(a.iterations, b.iterations)


def test_iteration_budget_is_kept():
    X = skewed_cloud(4, 200, 8, seed=4)
    E = mvee(X, max_iter=5)
    assert (E.iterations <= 5).all() and not E.converged.all()
    assert (E.mahalanobis(X).amax(1) <= 1 + 1e-9).all()  # inflated to contain whatever the gap


def test_a_failed_cloud_is_solved_on_the_tensor_path(monkeypatch):
    X = skewed_cloud(5, 90, 4, seed=5)
    run = mvee_module.run_mvee_kernel

    def failing(*args, **kw):
        W, it, gap, status = run(*args, **kw)
        status[1::2] = 1  # as if a moment matrix had lost positive definiteness in these clouds
        W[1::2] = math.nan
        return W, it, gap, status

    monkeypatch.setattr(mvee_module, "run_mvee_kernel", failing)
    E = mvee(X)
    ref = mvee(X, kernel=False)
    assert torch.isfinite(E.shape).all()
    # the tensor path solved those clouds (batched with the others its compaction steps differ, hence not bit-equal)
    assert torch.allclose(E.shape[1::2], ref.shape[1::2], rtol=1e-6) and (E.tolerance <= 1e-6).all()
