"""Benchmark: batched minimum-volume ellipsoids vs cvxpy/Clarabel, per cloud, in one run.

    python benchmarks/infosets.py                      # 1000 skewed heavy-tailed clouds of 729 x 12, default threads
    python benchmarks/infosets.py --load               # the same with one core kept busy by another process
    python benchmarks/infosets.py --clouds grid --T 3001 --threads 1 2 --mintrace 30

Clouds (``--clouds``): ``skewed`` (default): per coordinate a split Student-t with 3 degrees of freedom, then a
random linear map per cloud (heavy tails and skew: the far points are few and scattered, unlike a grid's
vertices); ``grid``: a smooth random nonlinear map of a 3^6 parameter grid growing over time from a point (the
shape of a simulated information set); or the states of a dataset written by ``neurofuzzy simulate``
(``--dataset``). All clouds go through one ``mvee`` call; the per-cloud time is the call's wall time / T, the
median over ``--repeats`` calls, for each ``--threads`` setting (``default``: the library's own choice). cvxpy/
Clarabel solves ``--cvxpy`` of the same clouds (evenly spread over the unpadded ones) in the same run; the ratio of
the medians and the accuracy (volume ratio, worst Mahalanobis distance of the points in the fast ellipsoid) are
printed, with the machine's load before and after.

``--mintrace K`` (0 to skip) also times the minimum-trace ellipsoid of eq. 5 (v-normalised) on K clouds spread over
the same set, in one call, against cvxpy/Clarabel on one of them, with the relative J1 difference.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import busy_core, heavy_skewed_clouds, load_line  # noqa: E402

from neurofuzzy.infosets.synthetic import grid_cloud  # noqa: E402
from neurofuzzy.infosets import default_v, j1, min_trace_cvxpy, min_trace_ellipsoid, mvee, mvee_cvxpy  # noqa: E402


def ellipsoid_volume(shape) -> float:
    """Volume of {x : x^T shape^-1 x <= 1} (n-ball volume times sqrt det)."""
    shape = torch.as_tensor(shape, dtype=torch.float64)
    n = shape.shape[-1]
    return math.exp(0.5 * n * math.log(math.pi) - math.lgamma(0.5 * n + 1) + 0.5 * float(torch.logdet(shape)))


def clouds(args) -> torch.Tensor:
    if args.dataset:
        from neurofuzzy.data import load_dataset

        ds = load_dataset(args.dataset)
        return ds.states[ds.status == 0].transpose(0, 1).to(torch.float64).contiguous()
    if args.clouds == "grid":
        return grid_cloud(args.T)
    return heavy_skewed_clouds(args.T, args.q, 12, seed=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clouds", choices=("skewed", "grid"), default="skewed")
    ap.add_argument("--T", type=int, default=1000, help="clouds (default 1000)")
    ap.add_argument("--q", type=int, default=729, help="points per skewed cloud (default 729)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", nargs="+", default=["default"], help="'default' and/or thread counts")
    ap.add_argument("--cvxpy", type=int, default=5)
    ap.add_argument("--dataset", default=None)
    ap.add_argument("--load", action="store_true", help="keep one core busy with another process while measuring")
    ap.add_argument("--mintrace", type=int, default=0, help="clouds for the minimum-trace timing (0: skip)")
    args = ap.parse_args()
    X = clouds(args)
    T, Q, n = X.shape
    print(f"# clouds: T = {T}, Q = {Q}, n = {n} ({'dataset ' + args.dataset if args.dataset else args.clouds}); "
          f"busy core: {'yes' if args.load else 'no'}; {load_line()}", flush=True)
    per_cloud, E = {}, None
    with busy_core(args.load):
        for th in args.threads:
            kw = {} if th == "default" else {"threads": int(th)}
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                E = mvee(X, **kw)
                times.append(time.perf_counter() - t0)
            per_cloud[th] = statistics.median(times) / T
            print(f"mvee, threads {th}: calls {', '.join(f'{s:.1f}' for s in times)} s -> median "
                  f"{1e3 * per_cloud[th]:.2f} ms/cloud; iterations median {int(E.iterations.median())}, max "
                  f"{int(E.iterations.max())}; max gap {float(E.tolerance.max()):.1e}; padded {int(E.padded.sum())}",
                  flush=True)
        # compare on unpadded clouds: a padded (numerically flat) cloud has a near-singular exact answer, which the
        # padding replaces on purpose (see neurofuzzy/infosets/padding.py)
        unpadded = (~E.padded).nonzero().flatten()
        picks = unpadded[torch.linspace(0, len(unpadded) - 1, args.cvxpy).round().long()].tolist()
        ref_times = []
        for t in picks:
            t0 = time.perf_counter()
            c, S = mvee_cvxpy(X[t])
            ref_times.append(time.perf_counter() - t0)
            vr = ellipsoid_volume(E.shape[t]) / ellipsoid_volume(torch.from_numpy(S))
            worst = float(E[t].mahalanobis(X[t:t + 1]).max())
            print(f"cvxpy/Clarabel cloud {t}: {ref_times[-1]:.2f} s; volume fast/ref = {vr:.7f}; "
                  f"max Mahalanobis (fast) = {worst:.9f}", flush=True)
        ref = statistics.median(ref_times)
        for th, pc in per_cloud.items():
            print(f"ratio cvxpy / mvee per cloud (threads {th}): {ref / pc:.0f}x  (cvxpy median {ref:.2f} s, mvee "
                  f"{1e3 * pc:.2f} ms)")
        if args.mintrace:
            mintrace(X, args.mintrace, picks[-1])
    print(f"# after: {load_line()}")


def mintrace(X: torch.Tensor, k: int, ref_cloud: int) -> None:
    """Minimum trace (eq. 5) in v-normalised coordinates: k clouds in one call vs cvxpy on one cloud."""
    v = default_v(X)
    idx = torch.linspace(1, X.shape[0] - 1, k).round().long().unique()
    t0 = time.perf_counter()
    E = min_trace_ellipsoid(X[idx], v)
    per = (time.perf_counter() - t0) / len(idx)
    t0 = time.perf_counter()
    _, S = min_trace_cvxpy(X[ref_cloud], v)
    ref = time.perf_counter() - t0
    fast = float(j1(min_trace_ellipsoid(X[ref_cloud:ref_cloud + 1], v).shape, v)[0])
    exact = float(j1(torch.as_tensor(S)[None], v)[0])
    print(f"mintrace: {len(idx)} clouds in one call, {1e3 * per:.1f} ms/cloud (iterations median "
          f"{int(E.iterations.median())}, max {int(E.iterations.max())}; padded {int(E.padded.sum())}); "
          f"cvxpy/Clarabel cloud {ref_cloud}: {ref:.1f} s, J1 fast/ref - 1 = {fast / exact - 1:.1e}; "
          f"ratio {ref / per:.0f}x")


if __name__ == "__main__":
    main()
