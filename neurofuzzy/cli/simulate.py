"""``neurofuzzy simulate CONFIG.toml (--out PATH | --csv FOLDER) [--quiet]``: simulate a vehicle over its fuzzy
parameter set and write the interval trajectory dataset (see :mod:`neurofuzzy.data`).

CONFIG is a simulation config (its ``[maneuver]`` is flown) or a run config (``extends``, ``[envelope]``,
``[library]``: :class:`neurofuzzy.pipeline.RunConfig`, ``extends`` resolved). A run config has no one maneuver:
``neurofuzzy run`` flies its whole library. Here one of its training maneuvers is flown, drawn exactly as the run
draws it (``library.train`` with ``library.seeds[0]``, its own initial state and control law from the envelope):
the first, or the one ``--maneuver NAME`` names (``zigzag#1``...), by every vector of S_p; the dataset's
``config["maneuver"]`` records which (its name, kind, split, seed, x0, parameters and the envelope).

``--csv FOLDER`` writes CSV dataset folders (:mod:`neurofuzzy.data.csv_format`) instead of one ``.pt`` file:

- a run config: its four splits exactly as the run's simulate stage makes them
  (:func:`neurofuzzy.pipeline.simulate.simulate_splits`), as ``FOLDER/train``, ``FOLDER/holdout_vectors``,
  ``FOLDER/validation`` and ``FOLDER/test``: the folders a run config's ``[data]`` section names;
- a simulation config: its one maneuver × S_p as the one-maneuver dataset ``FOLDER``, simulated at every step and
  stored every ``record_step`` (the states sampled there, the commands and actuators averaged over each interval, as
  the run's maneuver sets are stored).

FOLDER must be new or empty (nothing is overwritten); it is written whole or not at all (into a hidden folder
inside it, whose entries are moved up at the end).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

from neurofuzzy.cli import with_threads_option

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate Q vehicles over a fuzzy parameter set and write the trajectory dataset",
        description="Read a simulation config (vehicle, fuzzy coefficients, sampling, maneuver, time grid), "
                    "simulate every parameter vector of the set S_p in one batched call, and write the interval "
                    "trajectory dataset to PATH (read it back with neurofuzzy.data.load_dataset). A run config "
                    "(the one of `neurofuzzy run`) gives one of its library's training maneuvers instead: the "
                    "first, or --maneuver NAME (`neurofuzzy run` flies them all).",
    )
    p.add_argument("config", metavar="CONFIG.toml",
                   help="simulation config (see experiments/simulate_remus100.toml) or run config (see "
                        "docs/config.md)")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--out", metavar="PATH", help="dataset file to write (e.g. out/remus100.pt)")
    where.add_argument("--csv", metavar="FOLDER",
                       help="write CSV dataset folders instead (neurofuzzy.data.csv_format), into a new or empty "
                            "FOLDER: a run config's four splits as FOLDER/train, FOLDER/holdout_vectors, "
                            "FOLDER/validation, FOLDER/test (for a run config's [data] section); a simulation "
                            "config's maneuver as FOLDER")
    p.add_argument("--record-step", type=float, metavar="S", default=None,
                   help="store one state every S seconds (a multiple of the step; overrides simulation.record_step; "
                        "default: the config's, else every step)")
    p.add_argument("--maneuver", metavar="NAME", default=None,
                   help="run config only: the training maneuver to fly, e.g. zigzag#1 (default: the first one)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (the final summary line is still printed)")
    p.add_argument("--threads", type=int, metavar="N", default=None,
                   help="torch/simulator threads (default: chosen by the size of the work; see "
                        "neurofuzzy.utils.threads)")
    p.set_defaults(func=run)


@with_threads_option
def run(args: argparse.Namespace) -> int:
    if args.csv is not None:
        return _run_csv(args)
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.out, example="dataset.pt")

    from neurofuzzy.cli import CLIError, launched_by_torchrun
    from neurofuzzy.data import SimulationConfig, simulate_dataset

    out = Path(args.out)
    if out.is_dir():
        raise CLIError(f"--out {out} is a directory; give a file name, e.g. {out / 'dataset.pt'}")
    from neurofuzzy.cli.config import is_run_config
    from neurofuzzy.utils import read_toml

    run_cfg, flown = None, ""
    if is_run_config(read_toml(args.config)):
        run_cfg, pick = _library_maneuver(args)
        cfg = run_cfg.simulation
    elif args.maneuver is not None:
        raise CLIError(f"--maneuver: only for a run config; the simulation config {args.config} flies its own "
                       "[maneuver]")
    else:
        cfg = SimulationConfig.from_toml(args.config)
    if args.record_step is not None:
        cfg = _with_record_step(cfg, args.record_step)
    start = time.perf_counter()
    if launched_by_torchrun():  # each rank simulates its rows of S_p, rank 0 gathers and saves
        from neurofuzzy.distributed import distributed_simulate_dataset as simulate_dataset  # noqa: F811
    with _strict_failures():
        if run_cfg is not None:
            ds, flown = _simulate_library_maneuver(run_cfg, cfg, pick, progress=not args.quiet)
        else:
            ds = simulate_dataset(cfg, progress=not args.quiet)
    if ds is None:  # a rank other than 0
        return 0
    ds.save(out)
    elapsed = time.perf_counter() - start
    q, failed = len(ds), {k: v for k, v in ds.status_counts().items() if k != "ok"}
    tail = "" if not failed else " (" + ", ".join(f"{k}: {v}" for k, v in failed.items()) + ")"
    sim = cfg.simulation
    kept = "" if sim.record_every == 1 else f", stored every {sim.record_step:g} s ({ds.t.shape[0]} time points)"
    print(f"wrote {out}: {flown}Q = {q} trajectories, N = {sim.steps} steps of h = {sim.step:g} s{kept}, {ds.n_ok}/{q} "
          f"ok{tail} [{elapsed:.1f} s]")
    return 0


@contextlib.contextmanager
def _strict_failures():
    """A SimulationError of strict mode (a failed trajectory, not a bug) as a one-line CLIError."""
    from neurofuzzy.cli import CLIError
    from neurofuzzy.dynamics import SimulationError

    try:
        yield
    except SimulationError as exc:
        raise CLIError(f"simulation failed (strict mode): {exc}") from None


def _with_record_step(cfg, record_step: float):
    """``cfg`` with ``simulation.record_step`` replaced (validated like the config file's value)."""
    from dataclasses import replace

    from neurofuzzy.cli import CLIError

    try:
        return replace(cfg, simulation=replace(cfg.simulation, record_step=record_step))
    except ValueError as exc:
        raise CLIError(f"--record-step: {exc}") from None


def _library_maneuver(args: argparse.Namespace):
    """The run config at ``args.config`` and the training maneuver to fly: (config, (batch, index)), checked
    before any simulation."""
    from neurofuzzy.cli import CLIError, launched_by_torchrun
    from neurofuzzy.pipeline import RunConfig
    from neurofuzzy.pipeline.simulate import library_batches

    if launched_by_torchrun():
        raise CLIError("a run config's maneuver is simulated in one process; run `neurofuzzy simulate` without "
                       "torchrun (or `torchrun ... -m neurofuzzy run` for the whole library)")
    cfg = RunConfig.from_toml(args.config)
    batch = library_batches(cfg)["train"]  # drawn as the run's simulate stage draws it
    name = batch.names[0] if args.maneuver is None else args.maneuver
    if name not in batch.names:
        raise CLIError(f"--maneuver: no training maneuver {name!r} in {args.config} (its library.train draws "
                       f"{', '.join(batch.names)})")
    return cfg, (batch, batch.names.index(name))


def _simulate_library_maneuver(run_cfg, cfg, pick, progress: bool):
    """Every vector of S_p flies training maneuver ``pick`` = (batch, index) of the run config ``run_cfg`` with
    the time grid of ``cfg`` (its simulation part, ``record_step`` possibly replaced): (dataset, what was flown)."""
    import torch

    from neurofuzzy.data.simulate import assemble_dataset, build_fuzzy, build_parameter_set, build_vehicle
    from neurofuzzy.dynamics import simulate
    from neurofuzzy.utils.resources import SimulationSize, check_simulation_memory

    batch, index = pick
    one = batch.subset(index)
    grid, lib = cfg.simulation, run_cfg.library
    base = build_vehicle(cfg.vehicle)
    params = build_parameter_set(cfg, build_fuzzy(cfg, base))
    W, dtype = len(params), getattr(torch, grid.dtype)
    check_simulation_memory(SimulationSize(q=W, steps=grid.steps, record_every=grid.record_every,
                                           dtype=grid.dtype, control_law=True), what="the simulation")
    vehicles = base.with_overrides(**{n: params.values[:, i].clone() for i, n in enumerate(params.names)})
    start = time.perf_counter()
    traj = simulate(vehicles, one.x0_rows(W).to(dtype), one.law(W), one.t.to(dtype), method=grid.method,
                    strict=grid.strict, dtype=dtype, progress=progress, record_every=grid.record_every)
    parts = {"t": traj.t, "states": traj.states, "status": traj.status.to(torch.int8),
             **{k: getattr(traj, k).expand(W, *getattr(traj, k).shape[-2:]).contiguous()
                for k in ("commands", "actuators")}}
    ds = assemble_dataset(cfg, params, parts, time.perf_counter() - start)
    entry = one.to_dict()["maneuvers"][0]
    ds.config = {**{k: v for k, v in ds.config.items() if k != "maneuver"},
                 "maneuver": {**entry, "split": "train", "seed": lib.seeds[0], "envelope": run_cfg.envelope.to_dict()}}
    n = len(batch)
    which = "the first" if index == 0 else f"number {index + 1}"
    return ds, (f"maneuver {one.names[0]} ({which} of the run config's {n} training maneuvers, library.seeds[0] = "
                f"{lib.seeds[0]}; `neurofuzzy run` flies them all), ")


# ---------------------------------------------------------------------------------------------------------- --csv
def _run_csv(args: argparse.Namespace) -> int:
    """``--csv FOLDER``: a run config's four splits, or a simulation config's one maneuver, as CSV datasets."""
    from neurofuzzy.cli import CLIError
    from neurofuzzy.cli.config import is_run_config
    from neurofuzzy.utils import read_toml

    folder = _check_csv_folder(args.csv)
    if not is_run_config(read_toml(args.config)):
        return _csv_of_simulation_config(args, folder)
    for flag, value in (("--maneuver", args.maneuver), ("--record-step", args.record_step)):
        if value is not None:
            raise CLIError(f"{flag}: not with a run config and --csv, which writes the run's four splits as its "
                           "simulate stage makes them (every maneuver, library.store_every)")
    return _csv_of_run_config(args, folder)


def _check_csv_folder(path: str) -> Path:
    """The --csv folder, refused before any work when it is not new or empty or cannot be written."""
    from neurofuzzy.cli import CLIError
    from neurofuzzy.utils.paths import check_output_folder

    folder = check_output_folder(path, flag="--csv")
    if folder.is_dir() and any(folder.iterdir()):
        raise CLIError(f"--csv {folder}: the folder is not empty; give a new or empty folder (nothing is "
                       "overwritten)")
    return folder


def _csv_of_run_config(args: argparse.Namespace, folder: Path) -> int:
    import json

    from neurofuzzy.cli import CLIError, launched_by_torchrun
    from neurofuzzy.data.csv_format import write_csv_dataset
    from neurofuzzy.pipeline import RunConfig
    from neurofuzzy.pipeline.simulate import simulate_splits
    from neurofuzzy.tms.selection import SPLITS

    if launched_by_torchrun():
        raise CLIError("--csv with a run config runs in one process; run `neurofuzzy simulate` without torchrun")
    cfg = RunConfig.from_toml(args.config)
    start = time.perf_counter()
    sets = simulate_splits(cfg, progress=not args.quiet)

    def write(tmp: Path) -> None:
        for name in SPLITS:
            write_csv_dataset(sets[name], tmp / name)

    _write_whole(folder, write)
    for name in SPLITS:
        print(f"{name}: {sets[name].summary()} -> {folder / name}")
    # absolute paths: right whatever folder the run config that names them is in (TOML strings, JSON-escaped)
    data = ", ".join(f"{name} = {json.dumps(str((folder / name).resolve()))}" for name in SPLITS)
    print(f"wrote {folder} [{time.perf_counter() - start:.1f} s]; to run on them, the run config's [data] section: "
          f"{data}")
    return 0


def _write_whole(folder: Path, write) -> None:
    """``write(tmp)`` into a new hidden folder inside ``folder`` (created if needed), whose entries are then moved
    up: an error while writing leaves ``folder`` as it was (a folder created here is removed again), and nothing
    that appeared there meanwhile is replaced."""
    import os
    import secrets
    import shutil

    from neurofuzzy.cli import CLIError

    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".partial.{secrets.token_hex(4)}.tmp"
    tmp.mkdir()
    try:
        write(tmp)
        if any(entry != tmp for entry in folder.iterdir()):
            raise CLIError(f"--csv {folder}: files appeared in the folder while the data was simulated; nothing "
                           "was written (give a new or empty folder)")
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if created:
            folder.rmdir()
        raise
    for entry in sorted(tmp.iterdir()):
        os.rename(entry, folder / entry.name)
    tmp.rmdir()


def _csv_of_simulation_config(args: argparse.Namespace, folder: Path) -> int:
    """The config's maneuver × S_p, simulated at every step and stored every record_step, as one CSV dataset."""
    from dataclasses import replace

    from neurofuzzy.cli import CLIError, launched_by_torchrun
    from neurofuzzy.data import SimulationConfig, simulate_dataset
    from neurofuzzy.data.csv_format import write_csv_dataset

    if args.maneuver is not None:
        raise CLIError(f"--maneuver: only for a run config; the simulation config {args.config} flies its own "
                       "[maneuver]")
    cfg = SimulationConfig.from_toml(args.config)
    if args.record_step is not None:
        cfg = _with_record_step(cfg, args.record_step)
    every = cfg.simulation.record_every
    full = replace(cfg, simulation=replace(cfg.simulation, record_step=None))  # every step: the means need them
    if launched_by_torchrun():  # each rank simulates its rows of S_p, rank 0 gathers and writes
        from neurofuzzy.distributed import distributed_simulate_dataset as simulate_dataset  # noqa: F811
    start = time.perf_counter()
    with _strict_failures():
        ds = simulate_dataset(full, progress=not args.quiet)
    if ds is None:  # a rank other than 0
        return 0
    ms = _one_maneuver_set(cfg, ds, every)
    _write_whole(folder, lambda tmp: write_csv_dataset(ms, tmp))
    print(f"wrote {folder}: maneuver {ms.names[0]}, {ms.summary()} [{time.perf_counter() - start:.1f} s]")
    return 0


def _one_maneuver_set(cfg, ds, every: int):
    """The dataset ``ds`` of ``cfg`` (recorded at every step) as a one-maneuver ManeuverSet stored every ``every``
    steps: the arithmetic of the run's maneuver sets (:func:`neurofuzzy.data.maneuver_set._store`)."""
    import torch

    from neurofuzzy.data.maneuver_set import ManeuverSet, _store
    from neurofuzzy.dynamics import ControlSchedule, make_maneuver
    from neurofuzzy.pipeline.simulate import _grid_roles

    q, fuzzy = len(ds), ds.fuzzy
    states, act, cmd, status = _store(ds, 1, q, every)  # ds has the fields _store reads: states, actuators...
    roles = _grid_roles(ds.params.values, fuzzy, ds.nominal_index,
                        other="grid" if ds.params.method == "grid" else "random")
    name = cfg.maneuver.name
    h = cfg.simulation.step
    law = make_maneuver(name, torch.tensor([0.0, h], dtype=torch.float64), **dict(cfg.maneuver.params))
    t = torch.arange(states.shape[2], dtype=torch.float64) * (every * h)  # simulate_maneuver_set's stored grid
    return ManeuverSet(t=t, states=states.to(torch.float64),
                       actuators=act.to(torch.float64), commands=cmd.to(torch.float64), status=status,
                       params=ds.params.values.clone(), names=(name,), kinds=(name,),
                       fuzzy={"names": list(fuzzy.names), "lower": fuzzy.lower.tolist(),
                              "nominal": fuzzy.nominal.tolist(), "upper": fuzzy.upper.tolist()},
                       vehicle=ds.vehicle, maneuvers={}, roles=roles, nominal_index=ds.nominal_index,
                       info={"simulation_config": cfg.to_dict(), "simulation_step": h, "method": cfg.simulation.method,
                             "simulate_wall_s": ds.info.get("simulate_wall_s"),
                             "csv": {"closed_loop": [not isinstance(law, (ControlSchedule, torch.Tensor))]}})
