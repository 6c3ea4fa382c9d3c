"""Wall time of `neurofuzzy run` on its built-in default (target: <= 90 s on a 2-core machine with no other job).

    python benchmarks/run.py [--runs 3] [--threads 1 2] [--config CONFIG.toml] [--load]

Without ``--config`` this times what ``neurofuzzy run --out DIR`` runs: the built-in default
(``neurofuzzy/pipeline/default.toml``, the maneuver-library model of the controlled REMUS 100,
:func:`neurofuzzy.pipeline.run_pipeline`); ``--config`` times another run config the same way.

Each run goes into a fresh temporary folder (nothing is resumed or cached between runs; the inductor cache is not
used: the pipeline runs eager). Prints the total and the per-stage seconds of every run (the stages from the run's
``run.json`` "seconds"), then per thread count the median total wall time, the median seconds of each stage,
and the ratio of the median total to the 90 s target and to the first thread count's median (the baseline of
this run). ``--load`` keeps one core busy with another process throughout (a user's busy machine).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from neurofuzzy.pipeline import RunConfig, run_pipeline

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import busy_core, load_line  # noqa: E402

TARGET_S = 90.0


def _stage_seconds(tmp: str, fallback: dict) -> dict:
    """The per-stage seconds the run wrote into run.json ("seconds"), else the result's own."""
    path = Path(tmp) / "run.json"
    if path.is_file():
        seconds = json.loads(path.read_text()).get("seconds")
        if seconds:
            return dict(seconds)
    return dict(fallback or {})


def one_run(cfg) -> dict:
    with tempfile.TemporaryDirectory(prefix="nf-bench-") as tmp:
        start = time.perf_counter()
        result = run_pipeline(cfg, tmp, progress=False, echo=None)
        total = time.perf_counter() - start
        stages = _stage_seconds(tmp, result.seconds)
    selected = None if result.selected is None else result.selected.name
    trained = sum(r.kind == "candidate" for r in result.results)
    return {"total_s": round(total, 2), "stages_s": stages, "selected": selected, "trained": trained}


def with_threads(base, threads: int):
    return replace(base, tms=replace(base.tms, threads=threads))


def _time_all(args, base, medians: dict, stage_medians: dict) -> None:
    """Every thread count's runs: their medians into ``medians`` and ``stage_medians``."""
    for threads in args.threads:
        cfg = with_threads(base, threads)
        runs = []
        for i in range(args.runs):
            r = one_run(cfg)
            runs.append(r)
            print(f"threads={threads} run {i + 1}: {r['total_s']:.1f} s  stages {r['stages_s']}  "
                  f"selected {r['selected']} ({r['trained']} candidates trained)", flush=True)
        medians[threads] = statistics.median(r["total_s"] for r in runs)
        stages = list(dict.fromkeys(s for r in runs for s in r["stages_s"]))
        stage_medians[threads] = {s: round(statistics.median(r["stages_s"].get(s, 0.0) for r in runs), 2)
                                  for s in stages}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--config", default=None, help="run config (default: the built-in one)")
    ap.add_argument("--load", action="store_true", help="keep one core busy with another process")
    args = ap.parse_args(argv)
    base = RunConfig.from_toml(args.config)
    what = "built-in default" if args.config is None else args.config
    print(f"timing `neurofuzzy run` on the {what}", flush=True)
    print(load_line(), flush=True)
    medians, stage_medians = {}, {}
    with busy_core(args.load):
        _time_all(args, base, medians, stage_medians)
    print(load_line(), flush=True)
    first = medians[args.threads[0]]
    report = {str(k): {"median_s": v, "stages_median_s": stage_medians[k], "vs_target": round(v / TARGET_S, 3),
                       "vs_baseline": round(v / first, 3)}
              for k, v in medians.items()}
    print(json.dumps({"config": what, "target_s": TARGET_S, "baseline_threads": args.threads[0], "runs": args.runs,
                      "medians": report}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
