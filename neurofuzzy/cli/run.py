"""``neurofuzzy run [CONFIG.toml] --out DIR [--resume]``: the whole pipeline (built-in default without CONFIG).

Under ``torchrun --nproc-per-node K -m neurofuzzy run ...`` the same orchestrator spreads the simulation and the
TMS candidates over the K ranks (:class:`neurofuzzy.pipeline.executor.TorchrunExecutor`); rank 0 writes the files."""

from __future__ import annotations

import argparse
import time

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate → TMS → selection → eq. 8 → information sets → export → report",
                       description="Run the whole pipeline; without CONFIG the built-in REMUS 100 default.")
    p.add_argument("config", nargs="?", default=None, help="run config TOML (default: the built-in REMUS 100 job)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_folder  # output paths checked before any work
    check_output_folder(args.out)

    from neurofuzzy.pipeline import RunConfig, run_pipeline
    from neurofuzzy.pipeline.executor import executor_from_environment

    cfg = RunConfig.from_toml(args.config)  # every config error surfaces here, before any work
    executor = executor_from_environment()
    start = time.perf_counter()
    result = run_pipeline(cfg, args.out, resume=args.resume, progress=not args.quiet, echo=print,
                          executor=executor)
    if result is None:  # a rank other than 0: its share is done
        return 0
    print(f"done in {time.perf_counter() - start:.0f} s; wrote into {result.out_dir}/ (report.md, summary.json"
          + (", predictor.ts, predictor.pt2)" if result.selected is not None else ")"))
    return 0 if result.selected is not None else 1
