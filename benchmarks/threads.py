"""One thread against two, idle and with one core busy: where a second thread starts to pay (the crossovers of
:mod:`neurofuzzy.utils.threads`).

    python benchmarks/threads.py              # the table for the README
    python benchmarks/threads.py --repeats 5

For each case (the C simulation kernel, the tensor simulation path, ``mvee``) and size it times the same call
with ``threads=1``, ``threads=2`` and the library's own choice (``threads=None``: by the work, see
:mod:`neurofuzzy.utils.threads`; for ``mvee`` the C kernel's threads and torch's are chosen apart, while
``threads=n`` fixes both), first with the machine as it is, then with one core kept busy by another process
(``python -c "while True: pass"``), and prints a markdown table of the medians and the ratios
t(2 threads) / t(1 thread) (below 1: the second thread pays) and t(default) / t(1 thread). The load is printed
before each half.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import busy_core, heavy_skewed_clouds, load_line, timed  # noqa: E402
from simulate import problem  # noqa: E402


def cases(quick: bool):
    from neurofuzzy.dynamics import simulate
    from neurofuzzy.infosets import mvee

    def sim(Q, N, **kw):
        vehicle, x0, controls, t = problem(Q, N)
        return lambda threads: simulate(vehicle, x0, controls, t, threads=threads, **kw)

    def ell(T, Q):
        X = heavy_skewed_clouds(T, Q, 12, seed=1)
        return lambda threads: mvee(X, threads=threads)

    out = [(f"simulate (C kernel), Q = {Q}, 300 steps", sim(Q, 300)) for Q in (16, 64, 256, 729, 4096)]
    out += [(f"simulate (tensor path), Q = {Q}, 20 steps", sim(Q, 20, compile=False)) for Q in (81, 729, 10_000)]
    out += [(f"mvee, {T} clouds of {Q} x 12", ell(T, Q)) for T, Q in ((64, 81), (64, 729), (8, 10_000))]
    return out[:3] if quick else out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    rows = cases(args.quick)
    results = {}
    for busy in (False, True):
        print(f"# {'one core busy' if busy else 'as it is'}: {load_line()}", flush=True)
        with busy_core(busy):
            for label, fn in rows:
                t1, _ = timed(lambda: fn(1), args.repeats)
                t2, _ = timed(lambda: fn(2), args.repeats)
                td, _ = timed(lambda: fn(None), args.repeats)
                results[label, busy] = (t1, t2, td)
                print(f"  {label:<45} 1 thread {1e3 * t1:9.1f} ms   2 threads {1e3 * t2:9.1f} ms   "
                      f"default {1e3 * td:9.1f} ms   2/1 {t2 / t1:5.2f}   default/1 {td / t1:5.2f}", flush=True)
    print(f"# after: {load_line()}; torch {torch.__version__}")
    print("\n| call | 1 thread | 2 threads | 2 / 1 | default / 1 | 1 thread, busy | 2 threads, busy | 2 / 1, busy | "
          "default / 1, busy |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, _ in rows:
        (a1, a2, ad), (b1, b2, bd) = results[label, False], results[label, True]
        print(f"| {label} | {1e3 * a1:.1f} ms | {1e3 * a2:.1f} ms | {a2 / a1:.2f} | {ad / a1:.2f} | "
              f"{1e3 * b1:.1f} ms | {1e3 * b2:.1f} ms | {b2 / b1:.2f} | {bd / b1:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
