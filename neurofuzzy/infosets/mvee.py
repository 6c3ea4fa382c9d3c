"""Minimum-volume enclosing ellipsoids (Loewner-John) of T clouds at once: Khachiyan's algorithm with the
Todd-Yildirim away steps, rank-1 updates, an active set and the Kumar-Yildirim start.

Lift every point to q = (x, 1) in R^d, d = n + 1, and give the points weights u on the simplex. With
M(u) = sum_q u_q q q^T and kappa_q = q^T M^{-1} q, the dual problem max log det M(u) is solved when
max_q kappa_q <= d (and kappa_q = d where u_q > 0). Then, with c = sum u_q x_q and
Sigma = sum u_q (x_q - c)(x_q - c)^T,

    E = {x : (x - c)^T (n Sigma)^{-1} (x - c) <= 1}      (eq. 4, minimum volume).

Each iteration either moves weight to the point of largest kappa (Khachiyan / Frank-Wolfe step) or away from the
supported point of smallest kappa (Todd-Yildirim away step, which may drop it), with the exact line search
lambda = (kappa - d) / (d (kappa - 1)); M^{-1} and every kappa follow by a Sherman-Morrison rank-1 update, so a step
costs O(K d) per cloud on K active points. The default ``step="pairwise"`` does both at once: it moves weight from
the away point straight to the Khachiyan point with its exact line search (a rank-2 Woodbury update), which needed
about half the iterations on our clouds. The stopping test is the relative gap
max(max kappa / d - 1, 1 - min_{u>0} kappa / d) <= tol; the volume of the result is then within a factor about
(1 + tol)^{d/2} of the optimum. By default the iterations run in C, one cloud at a time
(:mod:`neurofuzzy.infosets.ckernel`, built on first use; ``kernel=False`` or no C compiler: the batched tensor
iterations below, which also solve any cloud the kernel reports as failed). The solver works in coordinates
whitened by each cloud's covariance (the problem is affine-equivariant, the arithmetic is better conditioned
there), and every cloud is padded with 2n virtual points
(:mod:`neurofuzzy.infosets.padding`) so flat and single-point clouds stay finite. A final inflation by the largest
squared Mahalanobis distance of the real points makes containment exact whatever the achieved gap.

Shape:
    points: (time, batch, state) -> center (time, state), shape (time, state, state)
"""

from __future__ import annotations

import torch

from neurofuzzy.infosets.activeset import (active_set_solve, face_limit, face_point, initial_active_set, ky_directions,
                                           support_of)
from neurofuzzy.infosets.ckernel import MAX_STATE, load_mvee_kernel, run_mvee_kernel
from neurofuzzy.infosets.ellipsoid import Ellipsoids, inflate_to_contain
from neurofuzzy.infosets.padding import DEFAULT_PAD_REL, pad_points, padding_delta
from neurofuzzy.infosets.validation import ELLIPSOID_THREAD_CROSSOVER, as_points, auto_chunk
from neurofuzzy.utils.threads import intra_op_threads, threads_for

__all__ = ["mvee", "DEFAULT_TOL"]

#: default relative gap of the Todd-Yildirim stopping test
DEFAULT_TOL = 1e-6
#: points per chunk (clouds x points) from which the C kernel spreads the clouds over every core by default (its
#: threads take small blocks of clouds in turn, so a thread on a busy core takes fewer of them; torch's own operations
#: stay on one thread). Measured on the 2-core machine (benchmarks/infosets.py, benchmarks/threads.py): 1000 skewed
#: clouds of 729 x 12 took 0.66 ms/cloud on two threads against 0.85 on one when idle, 0.74 against 0.79 with the
#: other core busy; 64 clouds of 81 or 729 points gained when idle (0.7x the time) but lost with a core busy (1.2-1.5x)
KERNEL_THREAD_CROSSOVER = 200_000
_REFRESH = 64  # iterations between recomputing M^{-1} from scratch (bounds rank-1 drift)
_COMPACT_AFTER, _COMPACT_BELOW = 4, 0.75  # compact the batch after this many iterations once this fraction is live


def _inverse_moments(P: torch.Tensor, u: torch.Tensor):
    """M^{-1} (b, d, d) and kappa (b, K) from scratch."""
    M = (P * u.unsqueeze(-1)).mT @ P
    L, info = torch.linalg.cholesky_ex(M)
    Minv = torch.cholesky_inverse(L)
    kap = ((P @ Minv) * P).sum(-1)
    return Minv, kap


def _run_inner(P, u, tol, budget, step, newton_every: int = 0):
    """Iterate ``step`` on active points P (b, K, d) lifted from weights u (b, K) until the gap <= tol or the
    budget runs out; clouds leave the batch when done (the batch is compacted as soon as half of it is done),
    M^{-1} is recomputed every _REFRESH steps and at each compaction."""
    b, K, d = P.shape
    u = u.clone()
    it_out = torch.zeros(b, dtype=torch.int64)
    live = torch.arange(b)
    budget = budget.clone()
    while live.numel():
        Pl, ul, nb = P[live], u[live], live.numel()
        Minv, kap = _inverse_moments(Pl, ul)
        ar = torch.arange(nb)
        count = torch.zeros(nb, dtype=torch.int64)
        gap = None
        lim = budget[live]
        for r in range(_REFRESH):
            kmax, j = kap.max(1)
            kmin, k = torch.where(ul > 0, kap, torch.full_like(kap, float("inf"))).min(1)
            gap = torch.maximum(kmax / d - 1, 1 - kmin / d)
            active = (gap > tol) & (count < lim)
            n_active = int(active.sum())
            if n_active == 0 or (r >= _COMPACT_AFTER and n_active < _COMPACT_BELOW * nb):
                break  # none left, or most are done: compact the batch (the finished clouds cost as much as live ones)
            if newton_every and r % newton_every == newton_every - 1:
                ul = _newton_step(Pl, ul, Minv, kap, active)
                Minv, kap = _inverse_moments(Pl, ul)
            else:
                Minv, kap = step(Pl, ul, Minv, kap, ar, j, k, kmax, kmin, active, d)
            count += active
        u[live] = ul
        it_out[live] += count
        budget[live] -= count
        live = live[(gap > tol) & (budget[live] > 0)]
    return u, it_out


def _logdet(M):
    L, info = torch.linalg.cholesky_ex(M)
    ld = 2 * torch.log(torch.diagonal(L, dim1=-2, dim2=-1)).sum(-1)
    return torch.where(info == 0, ld, torch.full_like(ld, -float("inf")))


def _newton_step(P, u, Minv, kap, active):
    """Newton step for max log det M(u) on the face {u_S >= 0, sum u_S = 1}, S = support.

    The Hessian is -(G o G) with G = P M^{-1} P^T, and (G o G) u = kappa, so the Newton point is
    u + Delta = 2u - y / (1^T y) with (G o G)_SS y = 1_S. A short line search over {1, 1/2, 1/4} of the step (each
    clipped to the face; the point that reaches zero is dropped) keeps the best log det, or no move.
    """
    b, K, d = P.shape
    sel, m = support_of(u)  # the supports, gathered: (batch, support)
    us = u.gather(1, sel)
    Ps = P.gather(1, sel.unsqueeze(-1).expand(-1, -1, d))
    G = Ps @ Minv @ Ps.mT  # (batch, support, support)
    A = G * G * (m.unsqueeze(-1) * m.unsqueeze(-2))
    A.diagonal(dim1=-2, dim2=-1).add_((1 - m) + 1e-13 * A.diagonal(dim1=-2, dim2=-1).amax(-1, keepdim=True))
    L, info = torch.linalg.cholesky_ex(A)
    y = torch.cholesky_solve(m.unsqueeze(-1), L).squeeze(-1)
    ds = (us - y / y.sum(-1, keepdim=True)) * m
    ok = (info == 0) & active & torch.isfinite(ds).all(-1)
    ds = torch.where(ok.unsqueeze(-1), ds, torch.zeros_like(ds))
    delta = torch.zeros_like(u).scatter_(1, sel, ds)
    amax = face_limit(u, delta)
    alphas = torch.stack([torch.zeros_like(amax)] + [torch.minimum(amax, torch.full_like(amax, a))
                                                     for a in (1.0, 0.5, 0.25)], dim=1)  # (batch, 4)
    M0 = (P * u.unsqueeze(-1)).mT @ P
    dM = (P * delta.unsqueeze(-1)).mT @ P  # M is linear in u: M(u + a delta) = M0 + a dM
    ld = _logdet(M0.unsqueeze(1) + alphas[..., None, None] * dM.unsqueeze(1))  # (batch, 4)
    return face_point(u, delta, alphas.gather(1, ld.argmax(1, keepdim=True)))


def _away_step(P, u, Minv, kap, ar, j, k, kmax, kmin, active, d):
    """Khachiyan step to j or Todd-Yildirim away step from k (whichever gap is larger); updates u in place."""
    fw = (kmax / d - 1) >= (1 - kmin / d)
    i = torch.where(fw, j, k)
    ki = torch.where(fw, kmax, kmin)
    ui = u[ar, i]
    lam_ls = (ki - d) / (d * (ki - 1)).clamp_min(1e-300)  # exact line search; negative for an away step
    lam_drop = ui / (1 - ui).clamp_min(1e-300)
    drop = ~fw & (lam_drop <= -lam_ls) & active
    lam = torch.where(fw, lam_ls, torch.where(drop, -lam_drop, lam_ls))
    lam = torch.where(active, lam, torch.zeros_like(lam))
    g = (Minv @ P[ar, i].unsqueeze(-1)).squeeze(-1)  # (batch, coords)
    Pg = (P @ g.unsqueeze(-1)).squeeze(-1)  # (batch, active)
    c = lam / (1 - lam + lam * ki)
    s = 1 / (1 - lam)
    Minv = s[:, None, None] * (Minv - c[:, None, None] * g.unsqueeze(-1) * g.unsqueeze(-2))
    kap = s[:, None] * (kap - c[:, None] * Pg * Pg)
    u.mul_((1 - lam)[:, None])
    u[ar, i] += lam
    u[ar[drop], i[drop]] = 0.0
    return Minv, kap


def _pairwise_step(P, u, Minv, kap, ar, j, k, kmax, kmin, active, d):
    """Move weight t from the supported point k of least kappa to the point j of largest kappa (a Todd-Yildirim
    pair in one step). det M' / det M = (1 + t k_j)(1 - t k_k) + t^2 k_jk^2 is maximised at
    t = (k_j - k_k) / (2 (k_j k_k - k_jk^2)), clipped to u_k (then k is dropped); M^{-1} by a rank-2 Woodbury update."""
    pjk = torch.stack([P[ar, j], P[ar, k]], -1)  # (batch, coords, 2)
    gj, gk = (Minv @ pjk).unbind(-1)  # one batched product for both points
    kjk = (gj * pjk[..., 1]).sum(-1)
    t = (kmax - kmin) / (2 * (kmax * kmin - kjk * kjk)).clamp_min(1e-300)
    uk = u[ar, k]
    drop = (t >= uk) & active
    t = torch.where(active, torch.minimum(t, uk), torch.zeros_like(t))
    # Z = (I + C S)^{-1} C with C = diag(t, -t), S = [[k_j, k_jk], [k_jk, k_k]]
    det = (1 + t * kmax) * (1 - t * kmin) + (t * kjk) ** 2
    z11 = t * (1 - t * kmin) / det
    z12 = t * t * kjk / det  # = z21
    z22 = -t * (1 + t * kmax) / det
    Pj, Pk = (P @ torch.stack([gj, gk], -1)).unbind(-1)  # (batch, active) each
    gj_, gk_ = gj.unsqueeze(-1), gk.unsqueeze(-1)
    Minv = Minv - (z11[:, None, None] * gj_ * gj_.mT + z12[:, None, None] * (gj_ * gk_.mT + gk_ * gj_.mT)
                   + z22[:, None, None] * gk_ * gk_.mT)
    kap = kap - (z11[:, None] * Pj * Pj + 2 * z12[:, None] * Pj * Pk + z22[:, None] * Pk * Pk)
    u[ar, j] += t
    u[ar, k] -= t
    u[ar[drop], k[drop]] = 0.0
    return Minv, kap


#: registry of inner iterations: name -> step function
STEPS = {"pairwise": _pairwise_step, "away": _away_step}


def _mvee_scores(Y: torch.Tensor, P: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    d = Y.shape[-1]
    Minv, _ = _inverse_moments(P, u)
    return ((Y @ Minv) * Y).sum(-1) / d


def _mvee_chunk(X: torch.Tensor, delta: torch.Tensor, tol: float, max_iter: int, active: int | None, step: str,
                newton_every: int, kernel: bool, kernel_threads: int):
    T, Q, n = X.shape
    d = n + 1
    Xp = pad_points(X, delta)  # (time, batch + 2 state, state)
    m = Xp.mean(1)
    R = Xp - m.unsqueeze(1)
    C = R.mT @ R / Xp.shape[1]
    w, V = torch.linalg.eigh(C)
    w = w.clamp_min(w[:, -1:] * 1e-14).clamp_min(1e-300)
    A = V * w.sqrt().unsqueeze(-2)  # x = m + A y
    Y = R @ (V / w.sqrt().unsqueeze(-2))  # whitened, (time, points, state)
    extra = active if active is not None else 4 * d
    fn = load_mvee_kernel() if kernel and step == "pairwise" and n <= MAX_STATE else None
    if fn is not None:  # the same iterations in C, one cloud at a time; a failed cloud goes to the tensor path
        W, iters, gap, status = run_mvee_kernel(fn, Y, ky_directions(n), extra=extra, tol=tol, max_iter=max_iter,
                                                newton_every=newton_every, grow=2 * d,
                                                threads=kernel_threads)
        failed = status.nonzero().flatten()
    else:
        W = Y.new_zeros(T, Y.shape[1])
        iters, gap = torch.zeros(T, dtype=torch.int64), Y.new_zeros(T)
        failed = torch.arange(T)
    if failed.numel():
        Yf = Y[failed]
        idx, u = initial_active_set(Yf, extra)
        Yl = torch.cat([Yf, Yf.new_ones(*Yf.shape[:2], 1)], dim=-1)  # lifted q = (y, 1)
        W[failed], iters[failed], gap[failed] = active_set_solve(
            Yl, idx, u, inner=lambda P, u, tl, bud: _run_inner(P, u, tl, bud, STEPS[step], newton_every),
            scores=_mvee_scores, tol=tol, max_iter=max_iter, grow=2 * d)
    W = W / W.sum(1, keepdim=True)
    cy = (W.unsqueeze(1) @ Y).squeeze(1)  # (time, state)
    S = n * (Y.mT @ (W.unsqueeze(-1) * Y) - cy.unsqueeze(-1) * cy.unsqueeze(-2))  # Y is centred and whitened
    center = m + (A @ cy.unsqueeze(-1)).squeeze(-1)
    shape = A @ S @ A.mT
    padded = (W[:, Q:] > 0).any(1)
    shape, _ = inflate_to_contain(X, center, 0.5 * (shape + shape.mT), allow_shrink=~padded)
    return center, shape, iters, gap, padded


def mvee(points, *, tol: float = DEFAULT_TOL, eps_add=None, delta=None, pad_rel: float = DEFAULT_PAD_REL,
         max_iter: int = 100_000, chunk_size: int | None = None, active: int | None = None, step: str = "pairwise",
         newton_every: int = 16, progress=None, threads: int | None = None, kernel: bool = True) -> Ellipsoids:
    """Minimum-volume enclosing ellipsoid of every cloud: points (T, Q, n) float64 -> :class:`Ellipsoids`.

    ``tol`` is the relative Todd-Yildirim gap; ``eps_add`` (the tube of eq. 7) or ``delta`` set the padding
    half-width of degenerate clouds (see :mod:`neurofuzzy.infosets.padding`); clouds are solved ``chunk_size`` at a
    time to bound memory (about chunk_size * (Q + 2n) * (n + 1) * 8 bytes, times a few; ``None``: as many as keep
    that within 128 MiB, see :func:`~neurofuzzy.infosets.validation.auto_chunk`); ``threads`` fixes torch's
    intra-op threads for the call (default: chosen by the chunk's size, :mod:`neurofuzzy.utils.threads`); ``active`` is the number
    of far points added to the Kumar-Yildirim start (default 4(n+1)); ``step`` is ``"pairwise"`` (default: the
    Todd-Yildirim pair as one swap, about half the iterations) or ``"away"`` (separate Khachiyan and away steps, tensor
    path only); ``kernel=False`` keeps the batched tensor iterations even where the C kernel is available. ``progress`` (a :class:`~neurofuzzy.utils.Progress`
    or anything with ``update(k)``) is advanced by the number of clouds done.
    """
    X = as_points(points)
    if not 0 < tol < 1:
        raise ValueError(f"tol must be in (0, 1); got {tol}")
    if max_iter < 1:
        raise ValueError(f"max_iter must be positive; got {max_iter}")
    if step not in STEPS:
        raise ValueError(f"unknown step {step!r}; valid: {sorted(STEPS)}")
    T, Q, n = X.shape
    chunk_size = auto_chunk(chunk_size, Q, n)
    dlt = padding_delta(X, eps_add=eps_add, delta=delta, rel=pad_rel)
    parts = []
    kernel_threads = threads_for(min(T, chunk_size) * Q, threads, crossover=KERNEL_THREAD_CROSSOVER)
    with intra_op_threads(min(T, chunk_size) * Q, threads, crossover=ELLIPSOID_THREAD_CROSSOVER):
        for start in range(0, T, chunk_size):
            parts.append(_mvee_chunk(X[start:start + chunk_size], dlt, tol, max_iter, active, step, newton_every,
                                     kernel, kernel_threads))
            if progress is not None:
                progress.update(min(chunk_size, T - start))
    center, shape, iters, gap, padded = (torch.cat(p) for p in zip(*parts))
    return Ellipsoids(center=center, shape=shape, iterations=iters, tolerance=gap, padded=padded,
                      method="mvee", tol=tol)
