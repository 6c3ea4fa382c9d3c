"""``neurofuzzy run [CONFIG.toml] --out DIR [--resume]``: the whole pipeline (built-in default without CONFIG)."""

from __future__ import annotations

import argparse
import time

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate → information sets → TMS → selection → export → report",
                       description="Run the whole pipeline; without CONFIG the built-in REMUS 100 default.")
    p.add_argument("config", nargs="?", default=None, help="run config TOML (default: the built-in REMUS 100 job)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_run)


def _run_control(args: argparse.Namespace) -> int:
    from neurofuzzy.cli import CLIError, launched_by_torchrun
    from neurofuzzy.pipeline.control import run_control
    from neurofuzzy.pipeline.control_config import ControlRunConfig

    cfg = ControlRunConfig.from_toml(args.config)  # every config error surfaces here, before any work
    if launched_by_torchrun():
        raise CLIError("a maneuver-library run ([library] in the config) runs in one process; torchrun supports "
                       "single-maneuver configs only so far")
    start = time.perf_counter()
    result = run_control(cfg, args.out, resume=args.resume, progress=not args.quiet, echo=print)
    print(f"done in {time.perf_counter() - start:.0f} s; wrote into {result.out_dir}/ (report.md, summary.json"
          + (", predictor.ts, predictor.pt2)" if result.selected is not None else ")"))
    return 0 if result.selected is not None else 1


def _run(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_folder  # output paths checked before any work
    check_output_folder(args.out)

    from neurofuzzy.cli import launched_by_torchrun
    from neurofuzzy.pipeline import RunConfig, run_pipeline
    from neurofuzzy.pipeline.control_config import is_control_config

    if is_control_config(args.config):
        return _run_control(args)
    cfg = RunConfig.from_toml(args.config)  # every config error surfaces here, before any work
    start = time.perf_counter()
    if launched_by_torchrun():  # shards S_p and the candidates over the ranks; rank 0 returns the result
        from neurofuzzy.distributed import distributed_run_pipeline as run_pipeline  # noqa: F811
    result = run_pipeline(cfg, args.out, resume=args.resume, progress=not args.quiet, echo=print)
    if result is None:  # a rank other than 0: its share is done
        return 0
    sel = result.summary["selected"]
    took = time.perf_counter() - start
    if sel is None:
        print(f"no candidate reached ε* = {result.summary['epsilon_star']:g} [{took:.0f} s]; see "
              f"{result.paths['report']}")
        return 1
    names = ", ".join(sorted(str(p.relative_to(result.out_dir)) for p in result.paths.values()))
    print(f"selected {sel['rules']} rules (held-out ε-level {sel['epsilon_level']:.4g} ≤ ε* = "
          f"{result.summary['epsilon_star']:g}) in {took:.0f} s; wrote into {result.out_dir}/: {names}")
    return 0
