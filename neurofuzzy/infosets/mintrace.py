"""Minimum-trace enclosing ellipsoids (eq. 5) in v-normalised coordinates, batched over T clouds.

min tr D is not affine-invariant; following eq. (6) the problem is solved in y = x / v, where tr D_y = J1:

    min_{c, D} tr D   s.t.  (y_q - c)^T D^{-1} (y_q - c) <= 1.

Its dual maximises phi(u)^2 = (tr Sigma_u^{1/2})^2 over point weights u on the simplex, Sigma_u the weighted
covariance about the weighted mean c_u; the optimum is D = phi Sigma_u^{1/2}, centre c_u, and J1 = phi^2.
phi is concave; with m_q = (y_q - c)^T Sigma^{-1/2} (y_q - c) its gradient is m_q / 2 (up to a constant), so the
points that leave the ellipsoid D = phi Sigma^{1/2} are exactly those with s_q = m_q / phi > 1, and the relative
duality gap of the inflated primal is max_q s_q - 1.

Method: Frank-Wolfe with away steps (to the point of largest s, or away from the supported point of smallest s),
each with a one-dimensional Newton step length from the exact first and second derivatives of
tr sqrt((1 - l) Sigma + l (1 - l) w w^T) at l = 0 (computed in Sigma's eigenbasis); every 16th iteration a full
Newton step on the support (``_newton_step``), which removes most of Frank-Wolfe's slow tail (grid clouds of
729 points in 12-D: median 530 -> 150 iterations, worst 3460 -> 300); all on the active set of
:mod:`neurofuzzy.infosets.activeset`, with padding for degenerate clouds and a final inflation as in
:func:`neurofuzzy.infosets.mvee`. One batched eigendecomposition per iteration.

Shape:
    points: (time, batch, state), v: (state,) -> center (time, state), shape (time, state, state)
"""

from __future__ import annotations

import torch

from neurofuzzy.infosets.activeset import active_set_solve, face_limit, face_point, initial_active_set, support_of
from neurofuzzy.infosets.criteria import default_v
from neurofuzzy.infosets.ellipsoid import Ellipsoids, inflate_to_contain
from neurofuzzy.infosets.padding import DEFAULT_PAD_REL, pad_points, padding_delta
from neurofuzzy.infosets.validation import ELLIPSOID_THREAD_CROSSOVER, as_points, as_positive_vector, auto_chunk
from neurofuzzy.utils.threads import intra_op_threads

__all__ = ["min_trace_ellipsoid"]


def _scatter(P, u):
    """Weighted mean c (b, d), offsets R = P - c (b, K, d) and the symmetrised covariance Sigma_u (b, d, d)."""
    c = (u.unsqueeze(-1) * P).sum(1)  # (batch, state)
    R = P - c.unsqueeze(1)
    S = (R * u.unsqueeze(-1)).mT @ R
    return c, R, 0.5 * (S + S.mT)


def _spectral(P, u):
    """Weighted mean, eigen-decomposition of Sigma_u, and s_q for the active points: (c, sig, V, Z, m, phi)."""
    c, R, S = _scatter(P, u)
    ev, V = torch.linalg.eigh(S)
    sig = ev.clamp_min(ev[:, -1:] * 1e-15).clamp_min(1e-300).sqrt()  # (batch, state): sqrt eigenvalues
    Z = R @ V  # (batch, active, state): offsets in the eigenbasis
    m = (Z * Z / sig.unsqueeze(1)).sum(-1)
    return c, sig, V, Z, m, sig.sum(-1)


def _phi(P, u):
    """φ(u) = tr Σ_u^{1/2} for a batch of weights: P (b, K, d), u (b, K) -> (b,)."""
    return torch.linalg.eigvalsh(_scatter(P, u)[2]).clamp_min(0).sqrt().sum(-1)


def _newton_step(P, u, sig, Z, phi):
    """Newton step for max φ(u) = tr Σ_u^{1/2} on the face {u_S >= 0, Σ u_S = 1}, S = the support.

    In Σ's eigenbasis (z_q = offsets of the support points, σ = sqrt eigenvalues) the gradient is g_q = m_q / 2 and
    the Hessian on the face is H_qp = -1/2 Σ_ij z_qi z_qj z_pi z_pj / (σ_i σ_j (σ_i + σ_j)) - z_q^T diag(1/σ) z_p
    (the second derivative of tr sqrt by Daleckii-Krein, and that of the weighted mean); the Newton direction solves
    H d = -g + μ 1 with 1^T d = 0. A line search over {1, 1/2, 1/4} of the step (each clipped to the face; the
    point that reaches zero is dropped) keeps the largest φ, or no move."""
    b, K, d = P.shape
    sel, S = support_of(u)  # (b, s) each
    ks = sel.shape[1]
    Zs = Z.gather(1, sel.unsqueeze(-1).expand(-1, -1, d))  # (b, s, d)
    kern = 1.0 / (sig.unsqueeze(-1) * sig.unsqueeze(-2) * (sig.unsqueeze(-1) + sig.unsqueeze(-2)))  # (b, d, d)
    F = (Zs.unsqueeze(-1) * Zs.unsqueeze(-2)).reshape(b, ks, d * d)  # z_q z_q^T, flattened
    N = 0.5 * (F * kern.reshape(b, 1, d * d)) @ F.mT + (Zs / sig.unsqueeze(1)) @ Zs.mT  # -H, (b, s, s)
    N = N * (S.unsqueeze(-1) * S.unsqueeze(-2))
    N.diagonal(dim1=-2, dim2=-1).add_((1 - S) + 1e-13 * N.diagonal(dim1=-2, dim2=-1).amax(-1, keepdim=True))
    g = 0.5 * (Zs * Zs / sig.unsqueeze(1)).sum(-1) * S  # (b, s)
    L, info = torch.linalg.cholesky_ex(N)
    a = torch.cholesky_solve(g.unsqueeze(-1), L).squeeze(-1) * S  # N^{-1} g
    one = torch.cholesky_solve(S.unsqueeze(-1), L).squeeze(-1) * S  # N^{-1} 1
    mu = -(a.sum(-1) / one.sum(-1).clamp_min(1e-300))
    ds = (a + mu.unsqueeze(-1) * one) * S  # N d = g + μ 1, 1^T d = 0
    ok = (info == 0) & torch.isfinite(ds).all(-1)
    ds = torch.where(ok.unsqueeze(-1), ds, torch.zeros_like(ds))
    delta = torch.zeros_like(u).scatter_(1, sel, ds)
    amax = face_limit(u, delta)
    best_u, best = u, phi
    for step in (1.0, 0.5, 0.25):
        cand = face_point(u, delta, torch.minimum(amax, torch.full_like(amax, step)).unsqueeze(-1))
        val = _phi(P, cand)
        better = val > best
        best = torch.where(better, val, best)
        best_u = torch.where(better.unsqueeze(-1), cand, best_u)
    return best_u


def _inner(P, u, tol, budget, newton_every: int = 16):
    """Frank-Wolfe / away steps on the active points P (b, K, d) until each cloud's gap <= tol or its budget is
    spent. Converged clouds leave the working batch at once: the slow tail of a few clouds then costs only their
    own eigendecompositions, not the whole batch's."""
    u = u.clone()
    it = torch.zeros(P.shape[0], dtype=torch.int64)
    alive = torch.arange(P.shape[0])  # clouds still iterating
    Pa, ua = P, u.clone()
    for r in range(int(budget.max())):
        c, sig, V, Z, m, phi = _spectral(Pa, ua)
        s = m / phi.unsqueeze(-1)
        smax, j = s.max(1)
        smin, k = torch.where(ua > 0, s, torch.full_like(s, float("inf"))).min(1)
        active = (torch.maximum(smax - 1, 1 - smin) > tol) & (it[alive] < budget[alive])
        if not bool(active.all()):
            u[alive] = ua
            keep = active.nonzero().squeeze(1)
            alive, Pa, ua = alive[keep], Pa[keep], ua[keep]
            if alive.numel() == 0:
                break
            sig, Z, m, phi, smax, j, smin, k = (t[keep] for t in (sig, Z, m, phi, smax, j, smin, k))
        if newton_every and r % newton_every == newton_every - 1:
            ua = _newton_step(Pa, ua, sig, Z, phi)
            it[alive] += 1
            continue
        ar = torch.arange(alive.numel())
        fw = (smax - 1) >= (1 - smin)
        i = torch.where(fw, j, k)
        w = Z[ar, i]  # (alive, state)
        mi = m[ar, i]
        g1 = 0.5 * (mi - phi)
        H1 = w.unsqueeze(-1) * w.unsqueeze(-2) - torch.diag_embed(sig * sig)
        den = sig.unsqueeze(-1) * sig.unsqueeze(-2) * (sig.unsqueeze(-1) + sig.unsqueeze(-2))
        g2 = -0.5 * (H1 * H1 / den).sum((-2, -1)) - mi
        lam = -g1 / g2.clamp_max(-1e-300)
        ui = ua[ar, i]
        lo = -ui / (1 - ui).clamp_min(1e-300)
        drop = (lam <= lo) & ~fw
        lam = torch.where(fw, lam.clamp(0.0, 1 - 1e-9), torch.maximum(lam, lo).clamp_max(0.0))
        ua = ua * (1 - lam).unsqueeze(-1)
        ua[ar, i] += lam
        ua[ar[drop], i[drop]] = 0.0
        ua = ua.clamp_min(0)
        it[alive] += 1
    else:
        u[alive] = ua
    return u, it


def _scores(Y, P, u):
    c, sig, V, _, _, phi = _spectral(P, u)
    Z = (Y - c.unsqueeze(1)) @ V
    return (Z * Z / sig.unsqueeze(1)).sum(-1) / phi.unsqueeze(-1)


def min_trace_ellipsoid(points, v=None, *, tol: float = 1e-4, eps_add=None, delta=None,
                        pad_rel: float = DEFAULT_PAD_REL, max_iter: int = 20_000, chunk_size: int | None = None,
                        newton_every: int = 16, progress=None, threads: int | None = None) -> Ellipsoids:
    """Minimum-J1 (eq. 5 in coordinates x / v, eq. 6) enclosing ellipsoid of every cloud (T, Q, n).

    ``v`` defaults to the per-state range of all points (:func:`~neurofuzzy.infosets.criteria.default_v`);
    ``tol`` is the relative duality gap (J1 of the result is within a factor 1 + tol of the optimum; the default
    1e-4 is ten times inside the 0.1 % the pipeline needs; each tenfold tightening costs more iterations);
    padding (``eps_add``/``delta``), chunking and ``threads`` as in :func:`~neurofuzzy.infosets.mvee`. Every ``newton_every``-th
    iteration is a Newton step on the support instead of a Frank-Wolfe step (0: Frank-Wolfe only).
    """
    if newton_every < 0:
        raise ValueError(f"newton_every must be >= 0, got {newton_every}")
    X = as_points(points)
    if not 0 < tol < 1:
        raise ValueError(f"tol must be in (0, 1); got {tol}")
    n = X.shape[-1]
    v = default_v(X) if v is None else as_positive_vector(v, n, name="v")
    dlt = padding_delta(X, eps_add=eps_add, delta=delta, rel=pad_rel)
    chunk_size = auto_chunk(chunk_size, X.shape[1], n)
    with intra_op_threads(min(X.shape[0], chunk_size) * X.shape[1], threads, crossover=ELLIPSOID_THREAD_CROSSOVER):
        parts = _min_trace_chunks(X, v, dlt, tol, max_iter, chunk_size, newton_every, progress)
    center, shape, iters, gap, padded = (torch.cat(p) for p in zip(*parts))
    return Ellipsoids(center=center, shape=shape, iterations=iters, tolerance=gap, padded=padded,
                      method="mintrace", tol=tol)


def _min_trace_chunks(X, v, dlt, tol, max_iter, chunk_size, newton_every, progress) -> list:
    n = X.shape[-1]
    parts = []
    for start in range(0, X.shape[0], chunk_size):
        Xc = X[start:start + chunk_size]
        T, Q, _ = Xc.shape
        Xp = pad_points(Xc, dlt)
        m0 = Xp.mean(1, keepdim=True)
        Y = (Xp - m0) / v
        idx, u = initial_active_set(Y, 4 * (n + 1))
        W, iters, gap = active_set_solve(Y, idx, u, inner=lambda P, w, tl, bud: _inner(P, w, tl, bud, newton_every),
                                         scores=_scores, tol=tol, max_iter=max_iter,
                                         grow=2 * (n + 1))
        W = W / W.sum(1, keepdim=True)
        c, sig, V, _, _, phi = _spectral(Y, W)
        Dy = phi[:, None, None] * (V * sig.unsqueeze(-2)) @ V.mT
        center = m0.squeeze(1) + v * c
        shape = v.unsqueeze(-1) * Dy * v
        padded = (W[:, Q:] > 0).any(1)
        shape, _ = inflate_to_contain(Xc, center, 0.5 * (shape + shape.mT), allow_shrink=~padded)
        parts.append((center, shape, iters, gap, padded))
        if progress is not None:
            progress.update(T)
    return parts
