"""Input checks shared by the ellipsoid methods and the tube.

Every public function of :mod:`neurofuzzy.infosets` takes plain tensors and checks them here, so a caller gets one
clear ``ValueError``/``TypeError`` saying what was expected and what arrived.

Shape:
    points: (time, batch, state) -- T clouds of Q points in n dimensions
"""

from __future__ import annotations

import torch

__all__ = ["as_points", "as_positive_vector", "auto_chunk", "ELLIPSOID_THREAD_CROSSOVER"]

#: points per solved chunk (clouds x points) from which the ellipsoid solvers use every core by default (below it
#: one intra-op thread; see neurofuzzy.utils.threads). Measured with benchmarks/threads.py on the 2-core machine: a
#: second torch thread gained at most 1.2x when the machine was idle (8 clouds of 10^4 points) and cost up to 19x
#: when another process held a core (64 clouds of 729 points), so the default chunk (at most ~1.3 M points, see
#: auto_chunk) always runs on one thread; threads= or neurofuzzy.utils.threads.set_threads asks for more
ELLIPSOID_THREAD_CROSSOVER = 10**8
#: bytes of one (clouds, points, state + 1) working array of a solved chunk
_CHUNK_BYTES = 2**27


def auto_chunk(chunk_size: int | None, Q: int, n: int) -> int:
    """Clouds solved at once: ``chunk_size`` if given, else as many as keep one working array of
    (clouds, Q + 2n, n + 1) float64 within 128 MiB (1024 at most), so memory does not grow with T and shrinks
    with Q."""
    if chunk_size is not None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise ValueError(f"chunk_size must be a positive integer or None, got {chunk_size!r}")
        return chunk_size
    return max(1, min(1024, _CHUNK_BYTES // (8 * (Q + 2 * n) * (n + 1))))


def as_points(points, *, name: str = "points", min_points: int = 2) -> torch.Tensor:
    """Return ``points`` as a float64 tensor of shape (T, Q, n), checked finite, with Q >= ``min_points``.

    A single cloud of shape (Q, n) is accepted and returned as (1, Q, n).
    """
    if not isinstance(points, torch.Tensor):
        try:
            points = torch.as_tensor(points)
        except (TypeError, ValueError, RuntimeError) as exc:
            raise TypeError(f"{name} must be a tensor of shape (T, Q, n); got {type(points).__name__}") from exc
    if points.is_complex() or not (points.is_floating_point() or points.dtype in (torch.int32, torch.int64)):
        raise TypeError(f"{name} must be a real tensor, got dtype {points.dtype}")
    if points.dim() == 2:
        points = points.unsqueeze(0)
    if points.dim() != 3:
        raise ValueError(f"{name} must have shape (T, Q, n) (time, batch, state); got shape {tuple(points.shape)}")
    T, Q, n = points.shape
    if n < 1 or T < 1:
        raise ValueError(f"{name} must have T >= 1 clouds of dimension n >= 1; got shape {tuple(points.shape)}")
    if Q < min_points:
        raise ValueError(
            f"{name} needs at least {min_points} points per cloud (Q >= {min_points}); got Q = {Q}. "
            "For a single trajectory, repeat it or use the tube (eq. 7) directly."
        )
    points = points.to(torch.float64)
    # a finite sum means every entry is finite (NaN and inf propagate); only otherwise look for the culprits
    bad = None if bool(torch.isfinite(points.sum())) else ~torch.isfinite(points)
    if bad is not None and bad.any():
        t, q, i = (int(k) for k in bad.nonzero()[0])
        raise ValueError(
            f"{name} contains NaN or inf ({int(bad.sum())} entries; first at time {t}, point {q}, state {i}); "
            "drop or repair the failed trajectories first (see the dataset's status)"
        )
    return points


def as_positive_vector(value, n: int, *, name: str) -> torch.Tensor:
    """Return ``value`` (a scalar or a length-n sequence) as a float64 (n,) tensor of finite positive entries."""
    v = torch.as_tensor(value, dtype=torch.float64)
    if v.dim() == 0:
        v = v.expand(n).clone()
    if v.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} entries (one per state); got shape {tuple(v.shape)}")
    if not torch.isfinite(v).all() or (v <= 0).any():
        raise ValueError(f"{name} must be finite and positive in every state; got {v.tolist()}")
    return v
