"""Where a Takagi–Sugeno rollout's time goes: per model step, by operation, beside the interpreter's floor.

    python benchmarks/ts_step.py out/run                 # every Takagi-Sugeno candidate, B = 1, 33, 256
    python benchmarks/ts_step.py out/run --sizes 33 --top 12

For each Takagi–Sugeno candidate of the run (``summary.json``), its model is rebuilt from its checkpoint, put in
eval mode and scripted (as its exported predictor runs it), on one torch thread. For each B: the median of
``--repeats`` 600-step rollouts after two warm-up calls (μs per model step and per vehicle-step), then one rollout
under ``torch.profiler``: the aten operations dispatched per step (not counting those an operation calls
inside itself) and the ``--top`` operations by self time per step (the
profiler's own overhead inflates these; read them as shares). The floor, measured in the same process: a scripted
loop of as many ``torch.add`` calls per step as the rollout makes aten calls, on an (8, B) tensor, what the
operations would cost if each did almost no arithmetic.

The maneuver: constant commands from rest at the cruise speed; the same for every candidate. The load average is
printed before and after: other jobs share the machine; repeat before trusting a difference of less than ~30 %.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_line, ts_candidates, ts_inputs  # noqa: E402

F64 = torch.float64
STEPS = 600


@torch.jit.script
def _floor_loop(a: torch.Tensor, steps: int, ops: int) -> torch.Tensor:
    for _ in range(steps):
        for _ in range(ops):
            a = torch.add(a, a, alpha=0.5)
    return a


def _median_ms(fn, repeats: int) -> float:
    fn()
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def profile(scripted, b: int, repeats: int, top: int) -> dict:
    """Timing and per-operation shares of one candidate's scripted rollout at batch b."""
    x0, u, p = ts_inputs(scripted, b, STEPS)
    with torch.no_grad():
        ms = _median_ms(lambda: scripted.rollout(x0, u, p), repeats)
        with torch.profiler.profile() as prof:
            scripted.rollout(x0, u, p)
    events = [e for e in prof.key_averages() if e.key.startswith("aten::")]
    # the operations the interpreter dispatches: aten calls whose parent is not another aten call (the allocations,
    # views and copies an operation makes inside itself are not counted)
    calls = sum(1 for e in prof.events() if e.name.startswith("aten::")
                and (e.cpu_parent is None or not e.cpu_parent.name.startswith("aten::")))
    ops_per_step = max(1, round(calls / STEPS))
    floor_ms = _median_ms(lambda: _floor_loop(torch.rand(8, b, dtype=F64), STEPS, ops_per_step), repeats)
    ranked = sorted(events, key=lambda e: e.self_cpu_time_total, reverse=True)[:top]
    return {"b": b, "ms": ms, "us_step": 1e3 * ms / STEPS, "us_vehicle_step": 1e3 * ms / (STEPS * b),
            "ops_per_step": ops_per_step, "floor_ms": floor_ms,
            "top": [(e.key, e.count / STEPS, e.self_cpu_time_total / STEPS) for e in ranked]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run's folder (summary.json, checkpoints/)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 33, 256])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--top", type=int, default=8, help="operations listed per candidate and B")
    args = ap.parse_args(argv)
    from neurofuzzy.tms.model_classes import model_from_payload
    from neurofuzzy.train import load_checkpoint

    torch.set_num_threads(1)
    names = ts_candidates(args.run)
    if not names:
        print(f"{args.run}: no Takagi-Sugeno candidate in summary.json", file=sys.stderr)
        return 2
    print(load_line())
    rows = []
    for name, ckpt in names:
        model = model_from_payload(load_checkpoint(args.run / "checkpoints" / f"{ckpt}.pt")["model"]).eval()
        scripted = torch.jit.script(model)
        for b in args.sizes:
            r = profile(scripted, b, args.repeats, args.top)
            rows.append((name, r))
            print(f"{name}, B = {b}: {r['ms']:.1f} ms a rollout, {r['us_step']:.1f} us a step "
                  f"({r['us_vehicle_step']:.3f} us a vehicle-step), {r['ops_per_step']} aten calls a step; "
                  f"the floor of as many calls: {r['floor_ms']:.1f} ms ({r['ms'] / r['floor_ms']:.2f}x)")
            for key, count, us in r["top"]:
                print(f"    {key:<28} {count:5.2f} a step  {us:7.2f} us a step (profiled)")
    print(load_line())
    print("\n| candidate | B | ms / rollout | μs / step | aten calls / step | the floor's ms | ÷ floor |")
    print("|---|---|---|---|---|---|---|")
    for name, r in rows:
        print(f"| {name} | {r['b']} | {r['ms']:.1f} | {r['us_step']:.1f} | {r['ops_per_step']} | "
              f"{r['floor_ms']:.1f} | {r['ms'] / r['floor_ms']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
