"""Point clouds with known or reference answers for the information-set tests and the benchmark.

- ``ellipsoid_surface``: points on the surface of a given ellipsoid (plus interior points); its minimum-volume
  ellipsoid is that ellipsoid when the surface points include a John-decomposition of it (here: the images of
  +/- e_i and of a random sphere sample, which contains +/- e_i).
- ``skewed_cloud``: skewed, correlated random clouds (a quadratic skew of Gaussian samples under a random linear map).
- ``grid_cloud``: the realistic case, a smooth random nonlinear map of a 3^6 parameter grid that grows over time
  from a single point (as the trajectories of a fuzzy-parameter simulation do), so the first clouds are a point and
  then numerically flat.
"""

from __future__ import annotations

import math

import torch

from neurofuzzy.infosets.synthetic import grid_cloud  # noqa: F401  (the tests' grid clouds)

__all__ = ["random_spd", "ellipsoid_surface", "skewed_cloud", "grid_cloud", "ellipsoid_volume"]


def random_spd(n: int, gen: torch.Generator, cond: float = 30.0) -> torch.Tensor:
    Qm, _ = torch.linalg.qr(torch.randn(n, n, generator=gen, dtype=torch.float64))
    w = torch.logspace(0, math.log10(cond), n, dtype=torch.float64)
    return (Qm * w) @ Qm.T


def ellipsoid_volume(shape) -> float:
    n = shape.shape[-1]
    return math.exp(0.5 * n * math.log(math.pi) - math.lgamma(0.5 * n + 1) + 0.5 * torch.linalg.slogdet(shape)[1])


def ellipsoid_surface(center, shape, n_surface: int, n_inside: int, gen: torch.Generator) -> torch.Tensor:
    """Points x = c + L z with |z| = 1 (the +/- unit vectors and random directions) or |z| < 1: (Q, n)."""
    n = center.shape[0]
    L = torch.linalg.cholesky(shape)
    eye = torch.eye(n, dtype=torch.float64)
    z = torch.randn(n_surface, n, generator=gen, dtype=torch.float64)
    z = torch.cat([eye, -eye, z / z.norm(dim=1, keepdim=True)])
    zi = torch.randn(n_inside, n, generator=gen, dtype=torch.float64)
    zi = zi / zi.norm(dim=1, keepdim=True) * torch.rand(n_inside, 1, generator=gen, dtype=torch.float64) * 0.95
    return center + torch.cat([z, zi]) @ L.T


def skewed_cloud(T: int, Q: int, n: int, seed: int = 0) -> torch.Tensor:
    """Skewed, correlated clouds (T, Q, n): z + 0.5 z^2 (per coordinate), then a random linear map and shift."""
    gen = torch.Generator().manual_seed(seed)
    z = torch.randn(T, Q, n, generator=gen, dtype=torch.float64)
    z = z + 0.5 * z * z - 0.3 * z.roll(1, dims=-1) * z
    A = torch.randn(T, n, n, generator=gen, dtype=torch.float64)
    shift = 3 * torch.randn(T, 1, n, generator=gen, dtype=torch.float64)
    return z @ A + shift


