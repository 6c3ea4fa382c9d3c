"""Zadeh's extension principle on α-cuts: the fuzzy image of a fuzzy vector under a crisp function.

For continuous f, the α-cut of the image f(p̃) is the range of f over the α-cut box of p̃:

    [f(p̃)]_α = [ min_{p ∈ [p̃]_α} f(p),  max_{p ∈ [p̃]_α} f(p) ].

:func:`extend` searches each box: first the grid of ``points`` per parameter over it (the box's vertices and, for
an odd count, its centre and the midpoints of its edges and faces among them, so monotone and multilinear f are
exact), then ``refine`` rounds of a compass search from the best point for the min and for the max (the best of the
points moved by ± a step along every coordinate, clipped to the box, replaces it while it improves, up to two
moves a round; the step starts at half the grid spacing and halves every round), and finally enforces the nesting [f]_α ⊇ [f]_α' (α < α') that the true cuts have (a point of a
higher cut is a point of every lower one). f is called once per stage with the points of every α together, so a
costly f (a batched simulation) runs a few large batches. No cut is ever empty. Used for eq. 8's proximity.

Shape:
    f: (batch, param) -> (batch, *out);   returns alphas (alpha,), lo and hi (alpha, *out).
"""

from __future__ import annotations

from typing import Callable, Sequence

import torch

from neurofuzzy.fuzzy.parameter_set import parameter_set
from neurofuzzy.fuzzy.vector import FuzzyVector

__all__ = ["extend"]

_MOVES = 2  # compass moves per step size of the pattern search


def _call(f: Callable[[torch.Tensor], torch.Tensor], points: torch.Tensor, n_params: int) -> torch.Tensor:
    """f at ``points``, each distinct point evaluated once (an α = 1 box is one point; clipped trials repeat)."""
    unique, inverse = torch.unique(points, dim=0, return_inverse=True)
    y = f(unique)
    if not isinstance(y, torch.Tensor) or y.ndim < 1 or y.shape[0] != unique.shape[0]:
        raise ValueError(f"f must map (batch, {n_params}) parameter vectors to a (batch, ...) tensor, got "
                         f"{type(y).__name__} {tuple(getattr(y, 'shape', ()))}")
    return y[inverse]


def _boxes(fv: FuzzyVector, alphas: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(alpha, param) lower and upper ends of each α-cut box."""
    lo, nom, hi = (torch.as_tensor(v, dtype=torch.float64) for v in (fv.lower, fv.nominal, fv.upper))
    a = alphas[:, None]
    return lo + a * (nom - lo), hi - a * (hi - nom)


def _pattern(best: torch.Tensor, step: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """Trial points best ± step_i e_i in the box: best (param,), step (param,) -> (2 param, param)."""
    n = best.numel()
    eye = torch.eye(n, dtype=best.dtype)
    trials = torch.cat([best + eye * step, best - eye * step])
    return torch.minimum(torch.maximum(trials, lo), hi)


def extend(f: Callable[[torch.Tensor], torch.Tensor], fv: FuzzyVector,
           alphas: Sequence[float] | torch.Tensor = (0.0, 0.25, 0.5, 0.75, 1.0), points: int = 3,
           max_size: int = 100_000, refine: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """α-cuts (lo, hi) of f(p̃) at the given levels (sorted ascending); see the module docstring. The pattern
    search (``refine`` > 0) needs a scalar f: (batch, param) -> (batch,)."""
    alphas = torch.as_tensor(alphas, dtype=torch.float64).reshape(-1).sort().values
    if alphas.numel() == 0:
        raise ValueError("extend needs at least one alpha level")
    if int(refine) < 0:
        raise ValueError(f"refine must be >= 0 rounds, got {refine}")
    n = len(fv)
    grids = [parameter_set(fv, method="grid", points=points, alpha=float(a), max_size=max_size).values
             for a in alphas.tolist()]
    sizes = [g.shape[0] for g in grids]
    y = _call(f, torch.cat(grids), n)
    parts = list(torch.split(y, sizes))
    lo = torch.stack([p.amin(dim=0) for p in parts])  # (alpha, *out)
    hi = torch.stack([p.amax(dim=0) for p in parts])
    if refine:
        if y.ndim != 1:
            raise ValueError(f"refine needs a scalar f (batch,) -> got outputs of shape {tuple(y.shape[1:])}")
        box_lo, box_hi = _boxes(fv, alphas)
        arg_lo = [g[p.argmin()] for g, p in zip(grids, parts)]
        arg_hi = [g[p.argmax()] for g, p in zip(grids, parts)]
        step = (box_hi - box_lo) / (2 * max(points - 1, 1))  # (alpha, param)
        k = alphas.numel()
        for _ in range(int(refine)):
            for _move in range(_MOVES):  # compass moves at this step size while one improves, then halve it
                trials = [_pattern(b, st, bl, bh) for bests in (arg_lo, arg_hi)
                          for b, st, bl, bh in zip(bests, step, box_lo, box_hi)]
                vals = torch.split(_call(f, torch.cat(trials), n), 2 * n)
                moved = False
                for i in range(k):
                    v_lo, v_hi = vals[i], vals[k + i]
                    if bool(v_lo.min() < lo[i]):
                        lo[i], arg_lo[i], moved = v_lo.min(), trials[i][v_lo.argmin()], True
                    if bool(v_hi.max() > hi[i]):
                        hi[i], arg_hi[i], moved = v_hi.max(), trials[k + i][v_hi.argmax()], True
                if not moved:
                    break
            step = step / 2
    # nesting: the cut at a lower alpha contains every cut above it
    lo = torch.flip(torch.cummin(torch.flip(lo, [0]), dim=0).values, [0])
    hi = torch.flip(torch.cummax(torch.flip(hi, [0]), dim=0).values, [0])
    return alphas, lo, hi
