"""Active-set driver shared by the batched enclosing-ellipsoid solvers, and the Kumar-Yildirim start.

Only a few points of a cloud (at most n(n+3)/2, typically a few dozen) touch its optimal ellipsoid, so the
iterations run on a small *active set* of candidate support points per cloud: the Kumar-Yildirim points plus the
points farthest from the mean. After the inner solver has converged on the active set, one pass over every point
computes the normalised score s_q (s_q <= 1 for all q and s_q = 1 on the support at the optimum); clouds with points
above 1 + tol get their worst ``grow`` points added and are solved again, warm-started. Clouds leave the batch as
soon as they are done, so late rounds cost only what is left.

Shape:
    Y: (batch, points, coords)  idx, u: (batch, active)  weights W: (batch, points)
"""

from __future__ import annotations

from typing import Callable

import torch

__all__ = ["kumar_yildirim", "ky_directions", "initial_active_set", "active_set_solve", "support_of", "face_limit", "face_point"]


def ky_directions(n: int, seed: int = 0, dtype=torch.float64) -> torch.Tensor:
    """The n random directions (n, n), row i the i-th, that the Kumar-Yildirim start orthogonalises in turn."""
    return torch.randn(n, n, generator=torch.Generator().manual_seed(seed), dtype=dtype)


def kumar_yildirim(Y: torch.Tensor, seed: int = 0) -> torch.Tensor:
    """Kumar-Yildirim initial points: for n directions, each orthogonal to the span of the previous picks'
    differences, the two extreme points of the projection. Y (B, Q, n) -> indices (B, 2n)."""
    B, Q, n = Y.shape
    dirs = ky_directions(n, seed, Y.dtype).expand(B, n, n)
    ar = torch.arange(B)
    basis = Y.new_zeros(B, n, 0)
    tiny = 1e-12 * Y.abs().amax((1, 2)).unsqueeze(-1)
    picks = []
    Yt = Y.mT.contiguous()  # (batch, coords, points): b^T Y^T is a faster batched product than Y b (same numbers)
    for i in range(n):
        b = dirs[:, i]
        b = b - (basis @ (basis.mT @ b.unsqueeze(-1))).squeeze(-1)
        b = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-300)
        proj = (b.unsqueeze(1) @ Yt).squeeze(1)  # (batch, points)
        hi, lo = proj.argmax(1), proj.argmin(1)
        picks += [hi, lo]
        diff = Y[ar, hi] - Y[ar, lo]
        diff = diff - (basis @ (basis.mT @ diff.unsqueeze(-1))).squeeze(-1)
        nrm = diff.norm(dim=-1, keepdim=True)
        diff = torch.where(nrm > tiny, diff / nrm.clamp_min(1e-300), b)
        basis = torch.cat([basis, diff.unsqueeze(-1)], dim=-1)
    return torch.stack(picks, dim=1)


def initial_active_set(Y: torch.Tensor, extra: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Active indices (B, 2n + extra): Kumar-Yildirim points (weight 1/(2n) each) and the ``extra`` points of largest
    |Y - mean| (weight 0). Y should be centred and, for affine-invariant methods, whitened."""
    B, Q, n = Y.shape
    ky = kumar_yildirim(Y)
    extra = min(extra, Q)
    far = (Y * Y).sum(-1).topk(extra, dim=1).indices if extra > 0 else ky[:, :0]
    idx = torch.cat([ky, far], dim=1)
    u = torch.cat([Y.new_full(ky.shape, 1.0 / ky.shape[1]), Y.new_zeros(far.shape)], dim=1)
    return idx, u


def support_of(u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The supports of weights u (b, K), gathered for a Newton step on the face: indices (b, s) of the s largest
    weights (s = the largest support size in the batch) and a 0/1 mask (b, s) of those that are > 0."""
    ks = int((u > 0).sum(1).max())
    sel = u.topk(ks, dim=1).indices
    return sel, (u.gather(1, sel) > 0).to(u.dtype)


def face_limit(u: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """The longest step t along ``delta`` that keeps u + t·delta >= 0: (b,) (inf where nothing decreases)."""
    return torch.where(delta < 0, u / (-delta).clamp_min(1e-300), torch.full_like(u, float("inf"))).amin(-1)


def face_point(u: torch.Tensor, delta: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """u + t·delta (t (b, 1)) back on the simplex: clipped at 0, weights below 1e-15 of the largest dropped (the
    point a clipped step reaches leaves the support), renormalised."""
    new = (u + t * delta).clamp_min(0)
    new = torch.where(new <= 1e-15 * new.amax(-1, keepdim=True), torch.zeros_like(new), new)
    return new / new.sum(-1, keepdim=True)


def active_set_solve(Y, idx, u, *, inner: Callable, scores: Callable, tol: float, max_iter: int,
                     grow: int, max_rounds: int = 50):
    """Solve on active sets, check all points, grow, repeat.

    ``inner(P, u, tol, budget) -> (u, iterations)`` solves on the active points P (b, K, d);
    ``scores(Y, P, u) -> s`` (b, Q) scores every point (<= 1 inside, = 1 on the support at the optimum).
    Returns the weights W (B, Q) over all points, iterations (B,) and the achieved gap (B,):
    max(max_q s_q - 1, 1 - min_{W_q > 0} s_q).
    """
    B, Q, _ = Y.shape
    W = Y.new_zeros(B, Q)
    iters = torch.zeros(B, dtype=torch.int64)
    gap = Y.new_zeros(B)
    pending = torch.arange(B)
    for _ in range(max_rounds):
        Yp = Y[pending]
        P = torch.gather(Yp, 1, idx.unsqueeze(-1).expand(-1, -1, Y.shape[-1]))  # (batch, active, coords)
        u, it = inner(P, u, tol, max_iter - iters[pending])
        iters[pending] += it
        s = scores(Yp, P, u)  # (batch, points)
        w = Y.new_zeros(len(pending), Q).scatter_add_(1, idx, u)
        smax = s.amax(1)
        smin = torch.where(w > 0, s, torch.full_like(s, float("inf"))).amin(1)
        g = torch.maximum(smax - 1, 1 - smin)
        again = (smax > 1 + tol) & (iters[pending] < max_iter)
        done = ~again
        W[pending[done]] = w[done]
        gap[pending[done]] = g[done]
        if not again.any():
            break
        s = s[again].scatter(1, idx[again], float("-inf"))
        new = s.topk(min(grow, Q), dim=1).indices
        idx = torch.cat([idx[again], new], dim=1)
        u = torch.cat([u[again], u.new_zeros(new.shape)], dim=1)
        pending = pending[again]
    else:  # rounds exhausted: keep what we have
        W[pending] = w[again]
        gap[pending] = g[again]
    return W, iters, gap
