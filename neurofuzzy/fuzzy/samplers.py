"""Samplers that turn a fuzzy vector's α-cut box into parameter vectors (the set S_p of the paper).

A sampler is ``fn(fv, alpha, *, points, n, seed, max_size) -> (values, nominal_index, points_used)``:

- ``values``: (batch, param) float64, every row inside the α-cut box, the nominal vector p0 among them;
- ``nominal_index``: the row that equals p0 (the central axis x*(τ) is simulated from it);
- ``points_used``: the per-parameter point counts of a grid (``None`` for the other samplers).

``"grid"`` is the paper's S_p: M_i points in each α-cut interval, Q = Π M_i vectors. An odd M_i puts the nominal in
the middle with (M_i − 1)/2 evenly spaced points on each side (so an asymmetric triangle is sampled at equally spaced
membership levels); a one-sided triangle (p0 at an end) spreads M_i points evenly; an even M_i spreads M_i
points evenly over the interval and inserts the nominal (M_i + 1 points); a zero-width interval (a crisp parameter, or α = 1) gets the one point. The rows are ordered as
``itertools.product`` (the last parameter varies fastest).

``"sobol"``, ``"lhs"`` (``scipy.stats.qmc``, scrambled, seeded) and ``"random"`` (uniform, ``torch.Generator``)
draw ``n`` points in the box; the nominal is row 0, so Q = n + 1.

Shape:
    values: (batch, param) float64, batch = Q.
"""

from __future__ import annotations

import math
import warnings
from typing import Callable, Mapping

import numpy as np
import torch

from neurofuzzy.utils.registry import Registry

from neurofuzzy.utils.validate import exact_names

__all__ = ["SAMPLERS", "register_sampler", "grid_axis"]

Sampler = Callable[..., tuple[torch.Tensor, int, "tuple[int, ...] | None"]]

#: name -> sampler
SAMPLERS = Registry("sampling method", check=callable, expected="a callable sampler")


def register_sampler(name: str, fn: Sampler | None = None, *, overwrite: bool = False):
    """Register ``fn`` under ``name`` (usable as a decorator: ``@register_sampler("halton")``)."""
    return SAMPLERS.register(name, fn, overwrite=overwrite)


def grid_axis(lo: float, nominal: float, hi: float, m: int) -> torch.Tensor:
    """The sorted grid points of one α-cut interval [lo, hi] ∋ nominal for a requested count m (see module doc)."""
    f64 = torch.float64
    if lo == hi:
        return torch.tensor([nominal], dtype=f64)
    if nominal in (lo, hi):  # one-sided triangle: the nominal is an end point of the even spacing
        pts = torch.linspace(lo, hi, m, dtype=f64)
        pts[0 if nominal == lo else -1] = nominal
    elif m % 2 == 1:
        k = (m - 1) // 2
        left = torch.linspace(lo, nominal, k + 1, dtype=f64)[:-1]
        right = torch.linspace(nominal, hi, k + 1, dtype=f64)[1:]
        pts = torch.cat([left, torch.tensor([nominal], dtype=f64), right])
    else:
        pts = torch.cat([torch.linspace(lo, hi, m, dtype=f64), torch.tensor([nominal], dtype=f64)])
    return torch.unique(pts)  # sorted; drops the nominal if a grid point already equals it


def _grid_counts(names: tuple[str, ...], points) -> list[int]:
    if isinstance(points, Mapping):
        exact_names(points, names, "points per parameter")
        counts = [points[k] for k in names]
    else:
        counts = [points] * len(names)
    for name, m in zip(names, counts):
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ValueError(f"points for parameter {name!r} must be an integer >= 1, got {m!r}")
    return [int(m) for m in counts]


@register_sampler("grid")
def grid_sampler(fv, alpha: float, *, points=3, n=None, seed=0, max_size=100_000):
    """S_p: the Cartesian product of per-parameter grids (see module doc)."""
    if n is not None:
        raise ValueError("n is not used by method 'grid' (its size is set by points); "
                         "use method 'sobol', 'lhs' or 'random' for n samples")
    counts = _grid_counts(fv.names, points)
    for name, m in zip(fv.names, counts):
        if m > max_size:  # before building any axis: one axis alone is a lower bound on Q
            raise ValueError(f"points = {m} for parameter {name!r} alone gives Q >= {m} parameter vectors, "
                             f"more than max_size = {max_size}; use method 'sobol' or 'lhs' with n samples")
    lo, hi = fv.alpha_cut(alpha)
    nom = fv.nominal
    axes = [grid_axis(float(lo[i]), float(nom[i]), float(hi[i]), counts[i]) for i in range(len(fv))]
    used = tuple(len(a) for a in axes)
    q = math.prod(used)
    if q > max_size:
        shape = " x ".join(str(m) for m in used)
        raise ValueError(f"grid of {shape} points would give Q = {q} parameter vectors, more than "
                         f"max_size = {max_size}; use fewer points, raise max_size, or use method 'sobol' or "
                         f"'lhs' with n samples")
    mesh = torch.meshgrid(*axes, indexing="ij")
    values = torch.stack([m.reshape(-1) for m in mesh], dim=-1)  # (batch, param)
    index = 0
    for i, axis in enumerate(axes):  # row-major position of the nominal
        j = int(torch.nonzero(axis == nom[i])[0, 0])
        index = index * len(axis) + j
    return values, index, used


def _check_n(method: str, n, max_size: int) -> int:
    if n is None:
        raise ValueError(f"method {method!r} needs n, the number of samples (Q = n + 1 with the nominal)")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    if n + 1 > max_size:
        raise ValueError(f"n = {n} samples would give Q = {n + 1} parameter vectors, more than "
                         f"max_size = {max_size}; lower n or raise max_size")
    return int(n)


def _scaled_with_nominal(fv, alpha: float, unit: torch.Tensor) -> tuple[torch.Tensor, int, None]:
    """Map unit-cube samples (n, param) into the α-cut box and put the nominal in front as row 0."""
    lo, hi = fv.alpha_cut(alpha)
    values = lo + unit * (hi - lo)  # (batch, param)
    values = torch.minimum(torch.maximum(values, lo), hi)  # rounding never leaves the box
    return torch.cat([fv.nominal[None, :], values], dim=0), 0, None


def _qmc(engine_name: str, method: str, fv, alpha, *, points, n, seed, max_size, **engine_kw):
    from scipy.stats import qmc  # here: importing scipy.stats costs 0.6 s, and the grid sampler is the default

    n = _check_n(method, n, max_size)
    engine = getattr(qmc, engine_name)(len(fv), scramble=True, rng=np.random.default_rng(seed), **engine_kw)
    with warnings.catch_warnings():
        # Sobol's balance needs n a power of two; other n are still valid low-discrepancy points.
        warnings.filterwarnings("ignore", message=".*balance properties.*")
        unit = torch.from_numpy(engine.random(n)).to(torch.float64)
    return _scaled_with_nominal(fv, alpha, unit)


@register_sampler("sobol")
def sobol_sampler(fv, alpha: float, *, points=None, n=None, seed=0, max_size=100_000):
    """Scrambled Sobol' points (best with n a power of two) plus the nominal."""
    return _qmc("Sobol", "sobol", fv, alpha, points=points, n=n, seed=seed, max_size=max_size)


@register_sampler("lhs")
def lhs_sampler(fv, alpha: float, *, points=None, n=None, seed=0, max_size=100_000):
    """A scrambled Latin hypercube (each parameter's range cut in n strata, one point each) plus the nominal."""
    return _qmc("LatinHypercube", "lhs", fv, alpha, points=points, n=n, seed=seed, max_size=max_size)


@register_sampler("random")
def random_sampler(fv, alpha: float, *, points=None, n=None, seed=0, max_size=100_000):
    """Independent uniform points in the α-cut box (α = 0: the support), for held-out sets; plus the nominal."""
    n = _check_n("random", n, max_size)
    gen = torch.Generator().manual_seed(int(seed))
    unit = torch.rand(n, len(fv), dtype=torch.float64, generator=gen)
    return _scaled_with_nominal(fv, alpha, unit)
