"""Synthetic information sets with the shape of simulated ones, for benchmarks and tests of the ellipsoid methods.

:func:`grid_cloud` maps a levels^n_params grid of parameters through a smooth random nonlinear map that grows over
time from a single point (so the first clouds are flat or a point, as a simulation's are at t0).

Shape:
    grid_cloud(...) -> (time, batch, state)
"""

from __future__ import annotations

import itertools

import torch

__all__ = ["grid_cloud"]


def grid_cloud(T: int, n: int = 12, levels: int = 3, n_params: int = 6, seed: int = 0) -> torch.Tensor:
    """A smooth random nonlinear map of a levels^n_params parameter grid, growing over time from a point (the shape
    of a simulated information set; see the module docstring). Same ``seed``, same cloud."""
    gen = torch.Generator().manual_seed(seed)
    pts = torch.tensor(list(itertools.product(torch.linspace(-1, 1, levels).tolist(), repeat=n_params)),
                       dtype=torch.float64)  # (batch, param)
    A = torch.randn(n_params, n, generator=gen, dtype=torch.float64)
    B = torch.randn(n_params, n, generator=gen, dtype=torch.float64)
    C = torch.randn(n_params, n_params, generator=gen, dtype=torch.float64)
    Wq = torch.randn(n_params, n_params, n, generator=gen, dtype=torch.float64) / n_params
    tau = torch.linspace(0, 1, T, dtype=torch.float64)[:, None, None]  # (time, 1, 1)
    lin = pts @ A  # (batch, state)
    nonlin = torch.sin(1.5 * pts @ C) @ B + torch.einsum("qi,qj,ijk->qk", pts, pts, Wq)
    rot = torch.randn(n, n, generator=gen, dtype=torch.float64) * 0.3
    growth = tau * (1 + 2 * tau)
    drift = torch.randn(n, generator=gen, dtype=torch.float64) * 5 * tau  # (time, 1, state)
    X = growth * (lin + (0.05 + 2 * tau) * nonlin)  # (time, batch, state)
    return X + (X @ rot) * tau + drift
