"""Config -> parameter set -> one batched simulation -> :class:`IntervalDataset`.

    cfg = SimulationConfig.from_toml("experiments/simulate_remus100.toml")
    ds = simulate_dataset(cfg)     # all Q vehicles in one simulate() call
    ds.save("out/remus100.pt")
"""

from __future__ import annotations

import time
from typing import Mapping

import torch

from neurofuzzy.data.config import SimulationConfig, VehicleConfig
from neurofuzzy.data.dataset import IntervalDataset
from neurofuzzy.fuzzy import FuzzyVector, ParameterSet, parameter_set

__all__ = ["build_vehicle", "build_fuzzy", "build_parameter_set", "simulate_rows", "assemble_dataset",
           "simulate_dataset"]


def build_vehicle(cfg: VehicleConfig):
    """The base (crisp) vehicle: the preset or file, with the config's overrides."""
    from neurofuzzy.dynamics import load_vehicle, remus100

    presets = {"remus100": remus100}
    vehicle = presets[cfg.preset]() if cfg.preset is not None else load_vehicle(cfg.file)
    try:
        return vehicle.with_overrides(**cfg.overrides) if cfg.overrides else vehicle
    except ValueError as exc:
        raise ValueError(f"vehicle.overrides: {exc}") from None


def build_fuzzy(cfg: SimulationConfig, vehicle) -> FuzzyVector:
    """The fuzzy vector, relative spreads taken about the base vehicle's (possibly derived) coefficients."""
    return cfg.fuzzy_vector(dict(vehicle.coefficients))


def build_parameter_set(cfg: SimulationConfig, fuzzy: FuzzyVector) -> ParameterSet:
    try:
        return parameter_set(fuzzy, **cfg.sampling.kwargs())
    except ValueError as exc:
        raise ValueError(f"sampling: {exc}") from None


def _initial_state(cfg: SimulationConfig, dtype: torch.dtype) -> torch.Tensor:
    from neurofuzzy.dynamics import STATE_NAMES

    x0 = torch.zeros(len(STATE_NAMES), dtype=dtype)  # (state,)
    for name, value in cfg.simulation.x0.items():
        x0[STATE_NAMES.index(name)] = value
    return x0


def _status_names(names) -> tuple[str, ...]:
    """Status names indexed by code (the dynamics gives ``{code: name}``; a sequence is taken as is)."""
    if isinstance(names, Mapping):
        return tuple(str(names.get(code, f"code {code}")) for code in range(max(names) + 1))
    return tuple(str(n) for n in names)


def simulate_rows(cfg: SimulationConfig, params: ParameterSet, a: int, b: int, progress: bool = False
                  ) -> dict[str, torch.Tensor]:
    """Simulate rows [a, b) of ``params`` in one batched call: ``{t (time,), states (rows, time, state), commands,
    actuators (rows, time, control), status (rows,) int8}``; an empty slice gives empty tensors of the right
    shapes. (A shard of the parameter set, as ``neurofuzzy.distributed`` runs it, or the whole of it.)"""
    from neurofuzzy.dynamics import CONTROL_NAMES, STATE_NAMES, make_maneuver, simulate

    sim = cfg.simulation
    dtype = getattr(torch, sim.dtype)
    t = torch.arange(sim.steps + 1, dtype=torch.float64).mul(sim.step).to(dtype)  # (time,)
    if b <= a:
        def empty(k: int) -> torch.Tensor:
            return torch.zeros((0, t[::sim.record_every].shape[0], k), dtype=dtype)

        return {"t": t[::sim.record_every].contiguous(), "states": empty(len(STATE_NAMES)), "commands": empty(len(CONTROL_NAMES)),
                "actuators": empty(len(CONTROL_NAMES)), "status": torch.zeros(0, dtype=torch.int8)}
    base = build_vehicle(cfg.vehicle)
    rows = {name: params.values[a:b, i].clone() for i, name in enumerate(params.names)}  # (rows,) each
    try:
        vehicles = base.with_overrides(**rows)  # one vehicle per row
    except ValueError as exc:
        raise ValueError(f"fuzzy: the parameter set gives an invalid vehicle: {exc}") from None
    controls = make_maneuver(cfg.maneuver.name, t, **dict(cfg.maneuver.params))
    traj = simulate(vehicles, _initial_state(cfg, dtype), controls, t, method=sim.method, strict=sim.strict,
                    dtype=dtype, progress=progress, record_every=sim.record_every)
    q = b - a

    def expand(x: torch.Tensor) -> torch.Tensor:  # a shared schedule (time, control) -> per trajectory
        return x.expand(q, *x.shape[-2:]) if x.ndim == 2 else x

    return {"t": traj.t, "states": traj.states, "commands": expand(traj.commands).contiguous(),
            "actuators": expand(traj.actuators).contiguous(), "status": traj.status.to(torch.int8)}


def assemble_dataset(cfg: SimulationConfig, params: ParameterSet, parts: dict[str, torch.Tensor],
                     wall_s: float) -> IntervalDataset:
    """The :class:`IntervalDataset` of simulated rows covering the whole parameter set ``params``."""
    from neurofuzzy.dynamics import CONTROL_NAMES, STATE_NAMES, STATUS_NAMES

    base = build_vehicle(cfg.vehicle)
    return IntervalDataset(
        t=parts["t"], states=parts["states"], commands=parts["commands"], actuators=parts["actuators"],
        status=parts["status"], params=params, vehicle=base.to_dict(), config=cfg.to_dict(),
        state_names=tuple(STATE_NAMES), control_names=tuple(CONTROL_NAMES), status_names=_status_names(STATUS_NAMES),
        info={"simulate_wall_s": round(wall_s, 3)})


def simulate_dataset(cfg: SimulationConfig, progress: bool = True) -> IntervalDataset:
    """Simulate every parameter vector of the config's set S_p in one batched call and collect the dataset."""
    if not isinstance(cfg, SimulationConfig):
        raise TypeError(f"simulate_dataset expects a SimulationConfig, got {type(cfg).__name__}")
    params = build_parameter_set(cfg, build_fuzzy(cfg, build_vehicle(cfg.vehicle)))
    start = time.perf_counter()
    parts = simulate_rows(cfg, params, 0, len(params), progress=progress)
    return assemble_dataset(cfg, params, parts, time.perf_counter() - start)
