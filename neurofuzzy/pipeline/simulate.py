"""Stage 1, ``simulate``: the maneuvers of the four splits, drawn from the envelope, flown by every parameter vector.

- ``train``: the training maneuvers (``library.train``, seed ``library.seeds[0]``) × S_p (the grid or sample of the
  config, the nominal and the support's vertices included);
- ``holdout_vectors``: the training maneuvers × the nominal and ``library.holdout_vectors`` uniform draws from the
  support (seed ``library.vector_seed``), none of them in S_p;
- ``validation`` / ``test``: maneuvers drawn with the second / third seed × the nominal, the 2^n_p vertices of the
  support and the same draws.

Each split is saved as a :class:`~neurofuzzy.data.maneuver_set.ManeuverSet` (``train.pt`` ...) and put on the
model's time grid with each maneuver's D_add (:class:`~neurofuzzy.tms.scores.Split`): the states every Δτ and the
commands averaged over it, the models' only input. The closed-loop maneuvers' laws sample the state every Δτ =
``tms.dt`` (a digital autopilot), so that the same law flies the model at the same instants. Under torchrun the chunks of
maneuvers are flown on every rank in turn and gathered (the same numbers as one process); rank 0 writes the files.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Callable

import torch

from neurofuzzy.data.maneuver_set import ManeuverSet, load_maneuver_set, simulate_maneuver_set
from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.pipeline.config import RunConfig
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.scores import Split, Splits, tube_rule
from neurofuzzy.tms.selection import SPLITS

__all__ = ["Datasets", "run", "load", "make_split", "make_splits", "split_parameters", "at_vertex", "library_batches",
           "simulate_splits"]


@dataclass(frozen=True, eq=False)
class Datasets:
    """The stage's output: each split's maneuver set as simulated and saved, and the same on the model grid."""

    train: ManeuverSet
    holdout_vectors: ManeuverSet
    validation: ManeuverSet
    test: ManeuverSet
    splits: Splits

    def __getitem__(self, name: str) -> ManeuverSet:
        if name not in SPLITS:
            raise KeyError(f"no split {name!r}; the splits are {list(SPLITS)}")
        return getattr(self, name)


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


def _grid_roles(values: torch.Tensor, fuzzy, nominal_index: int | None, other: str = "grid") -> tuple[str, ...]:
    """Each vector's role: ``nominal`` (row ``nominal_index``), ``vertex`` (at an end of every support) or
    ``other``."""
    vertex = at_vertex(values, fuzzy)
    return tuple("nominal" if i == nominal_index else ("vertex" if bool(vertex[i]) else other)
                 for i in range(values.shape[0]))


def make_split(name: str, ms: ManeuverSet, cfg: RunConfig) -> Split:
    """The maneuver set on the model grid (states every Δτ, the commands averaged over it) with each maneuver's
    D_add and its maneuver table (the closed-loop laws)."""
    t, states, cmd = ms.on_model_grid(cfg.tms.dt)
    tol = None if cfg.tube.tolerances is None else \
        torch.tensor([cfg.tube.tolerances[s] for s in STATE_NAMES], dtype=torch.float64)
    eps_add = tube_rule(states, ms.ok, ms.nominal_index, factor=cfg.tube.spread_factor, floor=cfg.tube.floor,
                        tolerances=tol)
    M, W = ms.n_maneuvers, ms.n_vectors
    data = TrajectoryData(t=t, states=states.reshape(M * W, *states.shape[2:]),
                          controls=cmd.reshape(M * W, *cmd.shape[2:]), params=ms.params.repeat(M, 1),
                          param_names=tuple(ms.fuzzy["names"]))
    return Split(name=name, data=data, maneuver_names=ms.names, kinds=ms.kinds, roles=ms.roles, eps_add=eps_add,
                 ok=ms.ok.reshape(-1).clone(), nominal_index=int(ms.nominal_index), maneuvers=ms.maneuvers)


def make_splits(sets: dict[str, ManeuverSet] | Datasets, cfg: RunConfig) -> Splits:
    """Every split on the model grid. The held-out vectors fly the training maneuvers: they are judged in the
    training inclusion's tube (D_add of all of S_p, the vertices included), not in the narrower spread of their own
    few random draws."""
    splits = {name: make_split(name, sets[name], cfg) for name in SPLITS}
    splits["holdout_vectors"] = dataclasses.replace(splits["holdout_vectors"], eps_add=splits["train"].eps_add)
    return Splits(**splits)


def _datasets(sets: dict[str, ManeuverSet], cfg: RunConfig) -> Datasets:
    return Datasets(**{name: sets[name] for name in SPLITS}, splits=make_splits(sets, cfg))


def library_batches(cfg: RunConfig) -> dict:
    """The maneuvers of each split, drawn from the envelope on the run's time grid: {"train", "validation",
    "test"} -> ManeuverBatch (seeded by ``library.seeds`` in that order)."""
    from neurofuzzy.dynamics.library import draw_maneuvers

    sim, lib = cfg.simulation, cfg.library
    t = torch.arange(sim.simulation.steps + 1, dtype=torch.float64) * sim.simulation.step
    return {name: draw_maneuvers(cfg.envelope, getattr(lib, name), t, seed=seed)
            for name, seed in zip(("train", "validation", "test"), lib.seeds)}


def _plan(cfg: RunConfig) -> tuple:
    from neurofuzzy.data.simulate import build_fuzzy, build_parameter_set, build_vehicle

    sim, lib = cfg.simulation, cfg.library
    vehicle = build_vehicle(sim.vehicle)
    fuzzy = build_fuzzy(sim, vehicle)
    batches = library_batches(cfg)
    grid = build_parameter_set(sim, fuzzy)
    held, held_roles = split_parameters(fuzzy, lib.holdout_vectors, lib.vector_seed)
    plan = {"train": (batches["train"], grid.values, _grid_roles(grid.values, fuzzy, grid.nominal_index),
                      grid.nominal_index),
            "holdout_vectors": (batches["train"], torch.cat([held[:1], held[-lib.holdout_vectors:]]),
                                ("nominal",) + ("random",) * lib.holdout_vectors, 0),
            "validation": (batches["validation"], held, held_roles, 0),
            "test": (batches["test"], held, held_roles, 0)}
    return vehicle, fuzzy, plan


def check_memory(cfg: RunConfig, plan: dict) -> None:
    """Refuse, before any work, a split whose simulation needs more memory than the machine has (the estimate
    and how to shrink it in the message: :func:`neurofuzzy.utils.resources.check_simulation_memory`)."""
    from neurofuzzy.utils.resources import SimulationSize, check_simulation_memory

    sim, lib = cfg.simulation, cfg.library
    for name, (batch, values, _, _) in plan.items():
        size = SimulationSize(q=int(values.shape[0]), steps=int(sim.simulation.steps), maneuvers=len(batch),
                              per_call=min(lib.chunk, len(batch)), control_law=True, dtype=sim.simulation.dtype)
        check_simulation_memory(size, what=f"the {name} split's simulation")


def simulate_splits(cfg: RunConfig, *, progress: bool = False, map_chunks: Callable | None = None,
                    done: Callable[[str, ManeuverSet], None] | None = None) -> dict[str, ManeuverSet]:
    """The four splits' maneuver sets of ``cfg``, {split name -> ManeuverSet} in :data:`SPLITS` order, exactly as
    the stage makes them (its :func:`run` calls this; ``neurofuzzy simulate RUN.toml --csv`` writes them).

    ``map_chunks(fn, items, what)`` computes a split's chunks of maneuvers (default: in turn, here; the stage
    passes its executor's ``map``); ``done(name, ms)`` is called as each split is finished, before the next is
    flown (the stage saves it there). Raises ``ValueError``, after every split, when a training maneuver failed at
    the nominal parameters."""
    vehicle, fuzzy, plan = _plan(cfg)
    check_memory(cfg, plan)
    sim, lib = cfg.simulation, cfg.library
    dtype = getattr(torch, sim.simulation.dtype)
    sets = {}
    for name, (batch, values, roles, nominal) in plan.items():
        chunks = None if map_chunks is None else \
            (lambda fn, items, name=name: map_chunks(fn, items, f"the {name} maneuvers"))
        sets[name] = simulate_maneuver_set(vehicle, fuzzy, values, batch, roles=roles, nominal_index=nominal,
                                           store_every=lib.store_every, method=sim.simulation.method, dtype=dtype,
                                           chunk=lib.chunk, progress=progress, law_period=cfg.tms.dt,
                                           map_chunks=chunks)
        if done is not None:
            done(name, sets[name])
    if not bool(sets["train"].ok[:, sets["train"].nominal_index].all()):
        raise ValueError("a training maneuver failed at the nominal parameters (see train.pt's status); narrow "
                         "the [envelope] or shorten simulation.duration")
    return sets


def run(ctx: RunContext) -> Datasets:
    """Simulate and save the four splits (see the module docstring); a [data] run reads them from its folders
    instead (:mod:`neurofuzzy.pipeline.data_source`: no simulation)."""
    def done(name: str, ms: ManeuverSet) -> None:
        if ctx.executor.is_main:
            ms.save(ctx.path(name))
        ctx.say(f"  {name}: {ms.summary()}")

    if ctx.config.data is not None:
        from neurofuzzy.pipeline.data_source import read_data_splits

        sets = read_data_splits(ctx.config.data, ctx.config.tms.dt)
        for name, ms in sets.items():
            done(name, ms)
            ctx.say(f"    read from {ctx.config.data.folder(name)}")
        return _datasets(sets, ctx.config)

    sets = simulate_splits(ctx.config, progress=ctx.progress and ctx.executor.is_main, map_chunks=ctx.executor.map,
                           done=done)
    return _datasets(sets, ctx.config)


def load(ctx: RunContext) -> Datasets:
    """The splits of a resumed run, from their files."""
    return _datasets({name: load_maneuver_set(ctx.path(name)) for name in SPLITS}, ctx.config)
