"""``neurofuzzy simulate CONFIG.toml --out PATH [--quiet]``: simulate a vehicle over its fuzzy parameter set and
write the interval trajectory dataset (see :mod:`neurofuzzy.data`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate Q vehicles over a fuzzy parameter set and write the trajectory dataset",
        description="Read a simulation config (vehicle, fuzzy coefficients, sampling, maneuver, time grid), "
                    "simulate every parameter vector of the set S_p in one batched call, and write the interval "
                    "trajectory dataset to PATH (read it back with neurofuzzy.data.load_dataset).",
    )
    p.add_argument("config", metavar="CONFIG.toml", help="simulation config (see experiments/simulate_remus100.toml)")
    p.add_argument("--out", required=True, metavar="PATH", help="dataset file to write (e.g. out/remus100.pt)")
    p.add_argument("--record-step", type=float, metavar="S", default=None,
                   help="store one state every S seconds (a multiple of the step; overrides simulation.record_step; "
                        "default: the config's, else every step)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (the final summary line is still printed)")
    p.add_argument("--threads", type=int, metavar="N", default=None,
                   help="torch/simulator threads (default: chosen by the size of the work; see "
                        "neurofuzzy.utils.threads)")
    p.set_defaults(func=run)


def _threads_from_args(command):
    """Run ``command(args)`` with ``--threads`` as the process's thread setting for its duration."""
    import functools

    @functools.wraps(command)
    def wrapped(args: argparse.Namespace) -> int:
        from neurofuzzy.cli import CLIError
        from neurofuzzy.utils.threads import scoped_threads

        if args.threads is not None and args.threads < 1:
            raise CLIError(f"--threads must be a positive integer, got {args.threads}")
        with scoped_threads(args.threads):
            return command(args)

    return wrapped


@_threads_from_args
def run(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.out, example="dataset.pt")

    from neurofuzzy.cli import CLIError, launched_by_torchrun
    from neurofuzzy.data import SimulationConfig, simulate_dataset

    out = Path(args.out)
    if out.is_dir():
        raise CLIError(f"--out {out} is a directory; give a file name, e.g. {out / 'dataset.pt'}")
    cfg = SimulationConfig.from_toml(args.config)
    if args.record_step is not None:
        cfg = _with_record_step(cfg, args.record_step)
    start = time.perf_counter()
    if launched_by_torchrun():  # each rank simulates its rows of S_p, rank 0 gathers and saves
        from neurofuzzy.distributed import distributed_simulate_dataset as simulate_dataset  # noqa: F811
    try:
        ds = simulate_dataset(cfg, progress=not args.quiet)
    except RuntimeError as exc:  # SimulationError of strict mode: a failed trajectory, not a bug
        from neurofuzzy.dynamics import SimulationError

        if not isinstance(exc, SimulationError):
            raise
        raise CLIError(f"simulation failed (strict mode): {exc}") from None
    if ds is None:  # a rank other than 0
        return 0
    ds.save(out)
    elapsed = time.perf_counter() - start
    q, failed = len(ds), {k: v for k, v in ds.status_counts().items() if k != "ok"}
    tail = "" if not failed else " (" + ", ".join(f"{k}: {v}" for k, v in failed.items()) + ")"
    sim = cfg.simulation
    kept = "" if sim.record_every == 1 else f", stored every {sim.record_step:g} s ({ds.t.shape[0]} time points)"
    print(f"wrote {out}: Q = {q} trajectories, N = {sim.steps} steps of h = {sim.step:g} s{kept}, {ds.n_ok}/{q} "
          f"ok{tail} [{elapsed:.1f} s]")
    return 0


def _with_record_step(cfg, record_step: float):
    """``cfg`` with ``simulation.record_step`` replaced (validated like the config file's value)."""
    from dataclasses import replace

    from neurofuzzy.cli import CLIError

    try:
        return replace(cfg, simulation=replace(cfg.simulation, record_step=record_step))
    except ValueError as exc:
        raise CLIError(f"--record-step: {exc}") from None
