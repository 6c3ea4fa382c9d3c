"""``neurofuzzy run`` for a maneuver-library config: the model of the controlled vehicle, judged on maneuvers and
parameter vectors it never saw.

    result = run_control(ControlRunConfig.from_toml(), "out/run")
    result.selected.name, result.selected.epsilon("test")

Stages (each writes into the output folder and is marked in ``run.json``; ``resume=True`` continues):

1. **simulate**: draw the training, validation and test maneuvers from the envelope (three seeds) and fly each
   with its parameter vectors: training maneuvers × S_p (``train.pt``) and × held-out draws from the support
   (``holdout_vectors.pt``); validation and test maneuvers × the nominal, the 2^n_p vertices of the support and the
   held-out draws (``validation.pt``, ``test.pt``). See :mod:`neurofuzzy.data.maneuver_set`.
2. **tms**: each candidate (:class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` with C rules) identified on
   the training split (:func:`~neurofuzzy.tms.physics_fit.fit_physics_model`), every candidate and baseline scored
   on every split (:mod:`neurofuzzy.tms.scores`), the first adequate candidate selected
   (:mod:`neurofuzzy.tms.selection`).
3. **export**: the selected model as ``predictor.ts`` (TorchScript) and ``predictor.pt2`` (``torch.export`` of one
   step), each with its envelope.
4. **report**: ``summary.json`` (every :class:`~neurofuzzy.tms.selection.CandidateResult`), ``report.md``, figures.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import torch

from neurofuzzy.data.maneuver_set import ManeuverSet, load_maneuver_set, simulate_maneuver_set
from neurofuzzy.pipeline.control_config import ControlRunConfig
from neurofuzzy.pipeline.outputs import say
from neurofuzzy.pipeline.record import RunRecord
from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.scores import Split, tube_rule
from neurofuzzy.tms.selection import SPLITS, CandidateResult
from neurofuzzy.utils import atomic_write_bytes

__all__ = ["run_control", "ControlRunResult", "CONTROL_FILES", "make_split", "make_splits", "split_parameters", "at_vertex"]

CONTROL_FILES = {"train": "train.pt", "holdout_vectors": "holdout_vectors.pt", "validation": "validation.pt",
                 "test": "test.pt", "summary": "summary.json", "report": "report.md", "table": "tms_table.md",
                 "torchscript": "predictor.ts", "export": "predictor.pt2", "selected": "selected.pt",
                 "checkpoints": "checkpoints", "tensorboard": "tensorboard", "fig_complexity": "tms_complexity.png",
                 "fig_trajectories": "fuzzy_trajectories.png"}


@dataclass
class ControlRunResult:
    out_dir: Path
    results: list[CandidateResult]
    selected: CandidateResult | None
    summary: dict
    seconds: dict[str, float] = field(default_factory=dict)


# ---------------------------------------------------------------------------------------------------- simulate
def split_parameters(fuzzy, n_random: int, seed: int) -> tuple[torch.Tensor, tuple[str, ...]]:
    """The nominal, the 2^n_p vertices of the support and ``n_random`` uniform draws from it: (vectors, param)."""
    lo, nom, hi = (torch.as_tensor(v, dtype=torch.float64) for v in (fuzzy.lower, fuzzy.nominal, fuzzy.upper))
    n = lo.numel()
    corners = torch.tensor(list(itertools.product((0.0, 1.0), repeat=n)), dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    rnd = torch.rand(n_random, n, generator=g, dtype=torch.float64)
    values = torch.cat([nom[None], lo + corners * (hi - lo), lo + rnd * (hi - lo)])
    return values, ("nominal",) + ("vertex",) * corners.shape[0] + ("random",) * n_random


def at_vertex(values: torch.Tensor, fuzzy) -> torch.Tensor:
    """(vectors,) bool: every coordinate at an end of its support (to 1e-12 relative)."""
    lo, hi = (torch.as_tensor(v, dtype=torch.float64) for v in (fuzzy.lower, fuzzy.upper))
    return (((values - lo).abs() <= 1e-12 * (1 + lo.abs())) | ((values - hi).abs() <= 1e-12 * (1 + hi.abs()))).all(1)


def _grid_roles(values: torch.Tensor, fuzzy, nominal_index: int) -> tuple[str, ...]:
    vertex = at_vertex(values, fuzzy)
    return tuple("nominal" if i == nominal_index else ("vertex" if bool(vertex[i]) else "grid")
                 for i in range(values.shape[0]))


def _simulate_splits(cfg: ControlRunConfig, out: Path, record: RunRecord, progress: bool, echo
                     ) -> dict[str, ManeuverSet]:
    from neurofuzzy.data.simulate import build_fuzzy, build_parameter_set, build_vehicle
    from neurofuzzy.dynamics.library import draw_maneuvers

    if record.done("simulate"):
        return {s: load_maneuver_set(out / CONTROL_FILES[s]) for s in SPLITS}
    sim, lib = cfg.simulation, cfg.library
    vehicle = build_vehicle(sim.vehicle)
    fuzzy = build_fuzzy(sim, vehicle)
    t = torch.arange(sim.simulation.steps + 1, dtype=torch.float64) * sim.simulation.step
    batches = {name: draw_maneuvers(cfg.envelope, getattr(lib, name), t, seed=seed)
               for name, seed in zip(("train", "validation", "test"), lib.seeds)}
    grid = build_parameter_set(sim, fuzzy)
    held, held_roles = split_parameters(fuzzy, lib.holdout_vectors, lib.vector_seed)
    plan = {"train": (batches["train"], grid.values, _grid_roles(grid.values, fuzzy, grid.nominal_index),
                      grid.nominal_index),
            "holdout_vectors": (batches["train"], torch.cat([held[:1], held[-lib.holdout_vectors:]]),
                                ("nominal",) + ("random",) * lib.holdout_vectors, 0),
            "validation": (batches["validation"], held, held_roles, 0),
            "test": (batches["test"], held, held_roles, 0)}
    dtype = getattr(torch, sim.simulation.dtype)
    sets = {}
    for name, (batch, values, roles, nominal) in plan.items():
        ms = simulate_maneuver_set(vehicle, fuzzy, values, batch, roles=roles, nominal_index=nominal,
                                   store_every=lib.store_every, method=sim.simulation.method, dtype=dtype,
                                   chunk=lib.chunk, progress=progress)
        ms.save(out / CONTROL_FILES[name])
        say(echo, f"  {name}: {ms.summary()}")
        sets[name] = ms
    record.mark("simulate", **{k: [v.n_maneuvers, v.n_vectors] for k, v in sets.items()})
    return sets


def make_split(name: str, ms: ManeuverSet, cfg: ControlRunConfig) -> Split:
    """The maneuver set on the model grid (states every Δτ, actuators averaged over it) with each maneuver's D_add."""
    t, states, act = ms.on_model_grid(cfg.tms.dt)
    tol = None if cfg.tube.tolerances is None else \
        torch.tensor([cfg.tube.tolerances[s] for s in STATE_NAMES], dtype=torch.float64)
    eps_add = tube_rule(states, ms.ok, ms.nominal_index, factor=cfg.tube.spread_factor, floor=cfg.tube.floor,
                        tolerances=tol)
    M, W = ms.n_maneuvers, ms.n_vectors
    data = TrajectoryData(t=t, states=states.reshape(M * W, *states.shape[2:]),
                          controls=act.reshape(M * W, *act.shape[2:]), params=ms.params.repeat(M, 1),
                          param_names=tuple(ms.fuzzy["names"]))
    return Split(name=name, data=data, maneuver_names=ms.names, kinds=ms.kinds, roles=ms.roles, eps_add=eps_add,
                 ok=ms.ok.reshape(-1).clone(), nominal_index=int(ms.nominal_index))


def make_splits(sets: dict[str, ManeuverSet], cfg: ControlRunConfig) -> dict[str, Split]:
    """Every split on the model grid. The held-out vectors fly the training maneuvers: they are judged in the
    training inclusion's tube (D_add of all of S_p, the vertices included), not in the narrower spread of their own
    few random draws."""
    splits = {name: make_split(name, ms, cfg) for name, ms in sets.items()}
    if "holdout_vectors" in splits and "train" in splits:
        splits["holdout_vectors"] = dataclasses.replace(splits["holdout_vectors"], eps_add=splits["train"].eps_add)
    return splits


# ----------------------------------------------------------------------------------------------------- run
@torch.no_grad()
def selected_infosets(cfg: ControlRunConfig, split: Split, space) -> dict | None:
    """The selected model's information sets against the inclusion's on the test maneuvers, every second
    (:func:`neurofuzzy.tms.infoset_agreement.infoset_agreement`), or None."""
    from neurofuzzy.tms.infoset_agreement import infoset_agreement

    model = space.selected_model
    if model is None:
        return None
    d, dtype = split.data, model.z_mean.dtype
    pred = space.test_predictions.get(space.selected.name)  # from the scoring; a resumed run rolls out again
    if pred is None:
        pred = model.rollout(d.states[:, 0].to(dtype), d.controls.to(dtype), d.params.to(dtype))
    pred = pred.to(d.states.dtype)
    every = max(1, int(round(1.0 / cfg.tms.dt)))
    return infoset_agreement(split, pred, every_steps=every, epsilon_star=cfg.tms.epsilon_star).to_json()


def run_control(cfg: ControlRunConfig, out_dir: str | os.PathLike, *, resume: bool = False, progress: bool = True,
                echo: Callable[[str], None] | None = print) -> ControlRunResult:
    """Run every stage into ``out_dir`` (see the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    record = RunRecord(out, cfg.fingerprint(), cfg.to_dict(), resume=resume)
    threads = torch.get_num_threads()
    if cfg.tms.threads:
        torch.set_num_threads(cfg.tms.threads)
    torch.manual_seed(cfg.tms.seed)
    seconds: dict[str, float] = {}
    try:
        return _stages(cfg, out, record, seconds, progress, echo)
    finally:
        torch.set_num_threads(threads)


def _stages(cfg, out, record, seconds, progress, echo) -> ControlRunResult:
    from neurofuzzy.pipeline import control_export, control_report
    from neurofuzzy.pipeline.control_proximity import selected_proximity
    from neurofuzzy.tms.model_space import run_model_space

    def timed(name, fn, *args):
        say(echo, f"[{name}]" + (" (resumed)" if record.done(name) else ""))
        start = time.perf_counter()
        value = fn(*args)
        seconds[name] = round(time.perf_counter() - start, 2)
        return value

    sets = timed("simulate", _simulate_splits, cfg, out, record, progress, echo)
    splits = make_splits(sets, cfg)
    space = timed("tms", run_model_space, cfg, sets["train"], splits, out / CONTROL_FILES["checkpoints"],
                  out / CONTROL_FILES["tensorboard"], echo)
    record.mark("tms", selected=None if space.selected is None else space.selected.name)
    if record.done("proximity"):
        space.proximity = timed("proximity", lambda: record.stages["proximity"].get("result"))
    else:
        space.proximity = timed("proximity", selected_proximity, cfg, sets["test"], splits["test"], space)
        record.mark("proximity", result=space.proximity)
    if record.done("infosets"):
        space.infosets = timed("infosets", lambda: record.stages["infosets"].get("result"))
    else:
        space.infosets = timed("infosets", selected_infosets, cfg, splits["test"], space)
        record.mark("infosets", result=space.infosets)
    if record.done("export"):  # resumed: the files are written; the report needs only the eager predictor
        exported = timed("export", control_export.eager_predictor, cfg, sets["train"], splits["train"], space)
    else:
        exported = timed("export", control_export.export_selected, cfg, sets["train"], splits["train"], space, out,
                         echo)
        record.mark("export", exported=exported is not None)
    if record.done("report"):  # resumed: summary.json, report.md and the figures are written
        summary = timed("report", lambda: json.loads((out / CONTROL_FILES["summary"]).read_text()))
    else:
        summary = timed("report", control_report.write_report, cfg, sets, splits, space, exported, out, seconds)
        record.mark("report")
        summary["seconds"] = dict(seconds)
        atomic_write_bytes(out / CONTROL_FILES["summary"], json.dumps(summary, indent=2).encode())
    say(echo, control_report.final_line(summary))
    return ControlRunResult(out_dir=out, results=space.results, selected=space.selected, summary=summary,
                            seconds=seconds)
