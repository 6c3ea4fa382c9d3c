"""The :class:`Ellipsoids` result type: one ellipsoid per time step (eq. 4).

    E_t = {x : (x - center_t)^T shape_t^{-1} (x - center_t) <= 1}

``shape`` is symmetric positive definite; its eigenvalues are the squared semi-axes, ``sqrt(shape_ii)`` the
half-width of the projection of E_t on state axis i. Besides the geometry a result reports, per cloud, how the
solver converged (``iterations``, achieved relative ``tolerance``) and whether virtual padding points (see
:mod:`neurofuzzy.infosets.padding`) shaped the answer.

Shape:
    center: (time, state)         shape: (time, state, state)
    iterations, tolerance, padded: (time,)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

__all__ = ["Ellipsoids", "mahalanobis", "inflate_to_contain", "containment_scale"]


def _chol(shape: torch.Tensor) -> torch.Tensor:
    """Cholesky factor of a batch of SPD matrices; a factor that fails is repaired by an eigenvalue floor."""
    L, info = torch.linalg.cholesky_ex(shape)
    if (info != 0).any():
        bad = info != 0
        w, V = torch.linalg.eigh(shape[bad])
        floor = w.abs().amax(-1, keepdim=True).clamp_min(1e-300) * 1e-15
        fixed = (V * w.clamp_min(floor).unsqueeze(-2)) @ V.mT
        L = L.clone()
        L[bad] = torch.linalg.cholesky(0.5 * (fixed + fixed.mT))
    return L


def mahalanobis(points: torch.Tensor, center: torch.Tensor, shape: torch.Tensor) -> torch.Tensor:
    """Squared Mahalanobis distances (x - c)^T D^{-1} (x - c): points (T, Q, n) -> (T, Q)."""
    L = _chol(shape)  # (time, state, state)
    z = torch.linalg.solve_triangular(L, (points - center.unsqueeze(1)).mT, upper=False)  # (time, state, batch)
    return (z * z).sum(1)


def inflate_to_contain(points, center, shape, *, allow_shrink: torch.Tensor | bool = True):
    """Scale each shape by the largest squared Mahalanobis distance of its points, so every point is inside.

    Where ``allow_shrink`` is False the shape is only ever enlarged (padded clouds: shrinking onto the real points
    would collapse the padded directions). Returns (shape, scale).
    """
    r = mahalanobis(points, center, shape).amax(1)  # (time,)
    if not isinstance(allow_shrink, torch.Tensor):
        allow_shrink = torch.full_like(r, bool(allow_shrink), dtype=torch.bool)
    r = torch.where(allow_shrink, r, r.clamp_min(1.0))
    r = r.clamp_min(1e-300) * (1.0 + 1e-12)  # a hair over, so rounding never leaves the farthest point outside
    shape = r[:, None, None] * shape
    return 0.5 * (shape + shape.mT), r


def containment_scale(outer_c, outer_D, inner_c, inner_D, iters: int = 100) -> torch.Tensor:
    """Largest squared outer-Mahalanobis distance of a point of the inner ellipsoid: (T,).

    The inner ellipsoid lies in the outer one iff the result is <= 1. Solved exactly as the trust-region problem
    max_{|z|<=1} |a + B z|^2 with B = Lo^{-1} Li, a = Lo^{-1}(ci - co), by bisection on the secular equation.
    For equal centres it is the largest eigenvalue of Do^{-1} Di (the Loewner order Di <= Do iff it is <= 1).
    """
    Lo, Li = _chol(outer_D), _chol(inner_D)
    B = torch.linalg.solve_triangular(Lo, Li, upper=False)  # (time, state, state)
    a = torch.linalg.solve_triangular(Lo, (inner_c - outer_c).unsqueeze(-1), upper=False).squeeze(-1)
    mu, U = torch.linalg.eigh(B.mT @ B)  # (time, state)
    b = (U.mT @ (B.mT @ a.unsqueeze(-1))).squeeze(-1)  # (time, state)
    mmax = mu[:, -1:]
    lo = mmax.squeeze(-1).clone()
    hi = lo + b.norm(dim=-1) + 1e-300
    for _ in range(iters):  # sum b^2/(nu - mu)^2 = 1, nu > mu_max
        nu = 0.5 * (lo + hi)
        g = (b * b / (nu.unsqueeze(-1) - mu).clamp_min(1e-300) ** 2).sum(-1)
        big = g > 1
        lo, hi = torch.where(big, nu, lo), torch.where(big, hi, nu)
    nu = hi.unsqueeze(-1)
    z = b / (nu - mu).clamp_min(1e-300)
    val = (a * a).sum(-1) + (2 * b * z + mu * z * z).sum(-1)
    # hard case: the whole unit sphere is not used by the regular solution; fill it along the top eigenvector
    rest = (1.0 - (z * z).sum(-1)).clamp_min(0.0)
    return val + rest * mmax.squeeze(-1)


@dataclass(frozen=True)
class Ellipsoids:
    """A batch of ellipsoids E_t(center_t, shape_t) with per-cloud solver diagnostics."""

    center: torch.Tensor  # (time, state)
    shape: torch.Tensor  # (time, state, state)
    iterations: torch.Tensor = field(default=None)  # (time,) int64, solver iterations (0: not iterative)
    tolerance: torch.Tensor = field(default=None)  # (time,) achieved relative optimality gap before inflation
    padded: torch.Tensor = field(default=None)  # (time,) bool, virtual padding points touched the result
    method: str = "given"
    tol: float = float("nan")  # requested tolerance

    def __post_init__(self):
        T = self.center.shape[0]
        if self.center.dim() != 2 or self.shape.shape != (T, self.center.shape[1], self.center.shape[1]):
            raise ValueError(f"center (T, n) and shape (T, n, n) disagree: {tuple(self.center.shape)} vs "
                             f"{tuple(self.shape.shape)}")
        if self.iterations is None:
            object.__setattr__(self, "iterations", torch.zeros(T, dtype=torch.int64))
        if self.tolerance is None:
            object.__setattr__(self, "tolerance", torch.zeros(T, dtype=torch.float64))
        if self.padded is None:
            object.__setattr__(self, "padded", torch.zeros(T, dtype=torch.bool))

    def __len__(self) -> int:
        return self.center.shape[0]

    @property
    def n(self) -> int:
        return self.center.shape[1]

    @property
    def converged(self) -> torch.Tensor:
        """(T,) bool: the achieved tolerance met the requested one."""
        return self.tolerance <= self.tol if math.isfinite(self.tol) else torch.ones(len(self), dtype=torch.bool)

    def log_volume(self) -> torch.Tensor:
        """log vol E_t = log(unit-ball volume) + 0.5 log det shape_t: (T,)."""
        n = self.n
        unit = 0.5 * n * math.log(math.pi) - math.lgamma(0.5 * n + 1)
        return unit + 0.5 * torch.linalg.slogdet(self.shape)[1]

    def volume(self) -> torch.Tensor:
        return self.log_volume().exp()

    def mahalanobis(self, points: torch.Tensor) -> torch.Tensor:
        """Squared Mahalanobis distance of points (T, Q, n) in E_t: (T, Q); <= 1 means inside."""
        return mahalanobis(points.to(self.center.dtype), self.center, self.shape)

    def contains(self, points: torch.Tensor, rtol: float = 1e-9) -> torch.Tensor:
        """(T, Q) bool: point q of cloud t lies in E_t (to 1 + rtol)."""
        return self.mahalanobis(points) <= 1.0 + rtol

    def bounds(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Projection of E_t on each state axis: (lower, upper), each (T, n) = center -/+ sqrt(shape_ii)."""
        half = torch.diagonal(self.shape, dim1=-2, dim2=-1).clamp_min(0).sqrt()
        return self.center - half, self.center + half

    def contains_ellipsoids(self, inner: "Ellipsoids", rtol: float = 1e-9) -> torch.Tensor:
        """(T,) bool: inner E_t is a subset of this E_t (exact test; the Loewner order for equal centres)."""
        return containment_scale(self.center, self.shape, inner.center, inner.shape) <= 1.0 + rtol

    def to_dict(self) -> dict:
        return {"center": self.center, "shape": self.shape, "iterations": self.iterations,
                "tolerance": self.tolerance, "padded": self.padded, "method": self.method, "tol": float(self.tol)}

    @classmethod
    def from_dict(cls, d: dict) -> "Ellipsoids":
        return cls(center=d["center"], shape=d["shape"], iterations=d["iterations"], tolerance=d["tolerance"],
                   padded=d["padded"], method=str(d["method"]), tol=float(d["tol"]))

    @classmethod
    def cat(cls, parts: "list[Ellipsoids]") -> "Ellipsoids":
        """The ellipsoids of consecutive time chunks as one (same method and tolerance)."""
        if len(parts) == 1:
            return parts[0]
        return cls(torch.cat([e.center for e in parts]), torch.cat([e.shape for e in parts]),
                   torch.cat([e.iterations for e in parts]), torch.cat([e.tolerance for e in parts]),
                   torch.cat([e.padded for e in parts]), parts[0].method, parts[0].tol)

    def __getitem__(self, idx) -> "Ellipsoids":
        """Select time steps (an int keeps the time dimension of length 1)."""
        if isinstance(idx, int):
            idx = slice(idx, idx + 1 if idx != -1 else None)
        return Ellipsoids(self.center[idx], self.shape[idx], self.iterations[idx], self.tolerance[idx],
                          self.padded[idx], self.method, self.tol)
