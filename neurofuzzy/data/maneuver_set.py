"""Identification data of the controlled vehicle: a library of maneuvers, each flown by W parameter vectors.

    ms = simulate_maneuver_set(vehicle, fuzzy, params, batch, duration=60.0, step=0.02, store_every=0.1)
    ms.save("out/run/train.pt");  ms = load_maneuver_set("out/run/train.pt")
    data = ms.trajectory_data()          # neurofuzzy.tms.TrajectoryData, rows maneuver-major (m · W + w)

Every maneuver of the :class:`~neurofuzzy.dynamics.library.ManeuverBatch` is simulated with every row of ``params``
(M · W vehicles, ``chunk`` maneuvers per batched ``simulate`` call so that memory stays bounded). Only every
``store_every`` seconds is kept: the states sampled there, the actual actuator values *averaged* over each stored
interval (the simulator's, kept for checks: no model reads them) and the commands averaged over it (the commands
are zero-order held at the simulation's steps; the mean is what a model holding one command over the interval
takes, and equals the command where it is constant over the interval, as every closed-loop law's is when it samples
at ``law_period`` = the interval).

Shape:
    t (time,)  states (maneuver, vector, time, state)  actuators, commands (maneuver, vector, time - 1, control)
    status (maneuver, vector) int8  params (vector, param)
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import torch

__all__ = ["ManeuverSet", "simulate_maneuver_set", "load_maneuver_set", "MANEUVER_SET_KIND"]

MANEUVER_SET_KIND = "neurofuzzy.maneuver_set"
FORMAT_VERSION = 1


@dataclass(frozen=True, eq=False)
class ManeuverSet:
    """M maneuvers × W parameter vectors of one vehicle (see the module docstring for the fields' shapes).

    ``maneuvers`` is the :meth:`ManeuverBatch.to_dict` table that regenerates the commands; ``fuzzy`` holds the
    fuzzy parameters' names and their ⟨p', p0, p''⟩; ``roles`` names each vector (``"nominal"``, ``"vertex"``,
    ``"grid"``, ``"random"``); ``nominal_index`` is the row of p0 in ``params`` (its trajectories are the axes of
    the tubes), or None."""

    t: torch.Tensor
    states: torch.Tensor
    actuators: torch.Tensor
    commands: torch.Tensor
    status: torch.Tensor
    params: torch.Tensor
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    fuzzy: dict
    vehicle: dict
    maneuvers: dict
    roles: tuple[str, ...]
    nominal_index: int | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        M, W = len(self.names), self.params.shape[0]
        T1 = self.t.shape[0]
        checks = (("states", self.states, (M, W, T1, 12)), ("actuators", self.actuators, (M, W, T1 - 1, 3)),
                  ("commands", self.commands, (M, W, T1 - 1, 3)), ("status", self.status, (M, W)))
        for name, v, shape in checks:
            if tuple(v.shape) != shape:
                raise ValueError(f"ManeuverSet.{name} must have shape {shape}, got {tuple(v.shape)}")
        if len(self.kinds) != M or len(self.roles) != W:
            raise ValueError(f"ManeuverSet needs {M} kinds and {W} roles, got {len(self.kinds)} and {len(self.roles)}")
        if self.nominal_index is not None and not 0 <= self.nominal_index < W:
            raise ValueError(f"nominal_index {self.nominal_index} is outside 0..{W - 1}")
        for name in ("names", "kinds", "roles"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    @property
    def n_maneuvers(self) -> int:
        return len(self.names)

    @property
    def n_vectors(self) -> int:
        return self.params.shape[0]

    @property
    def ok(self) -> torch.Tensor:
        """(maneuver, vector) bool: the simulation finished without failure."""
        return self.status == 0

    def summary(self) -> str:
        bad = int((~self.ok).sum())
        noun = "maneuver" if self.n_maneuvers == 1 else "maneuvers"
        return (f"{self.n_maneuvers} {noun} ({', '.join(sorted(set(self.kinds)))}) × {self.n_vectors} parameter "
                f"vectors, {self.t.shape[0] - 1} steps of {float(self.t[1] - self.t[0]):g} s"
                + (f", {bad} failed" if bad else ""))

    def on_model_grid(self, dt: float, field: str = "commands") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(t, states, controls) every ``dt`` seconds (a multiple of the stored step): the states sampled there,
        the ``field`` ("commands", the models' input, or "actuators") averaged over each ``dt``.
        Shape: (time,), (maneuver, vector, time, state), (maneuver, vector, time - 1, control)."""
        if field not in ("commands", "actuators"):
            raise ValueError(f"field must be 'commands' or 'actuators', got {field!r}")
        k = int(round(dt / float(self.t[1] - self.t[0])))
        n = (self.t.shape[0] - 1) // k
        v = getattr(self, field)
        mean = v[:, :, : n * k].reshape(*v.shape[:2], n, k, 3).mean(3)
        return self.t[: n * k + 1: k].clone(), self.states[:, :, : n * k + 1: k], mean

    def trajectory_data(self, dtype: torch.dtype = torch.float64):
        """The trajectories as :class:`neurofuzzy.tms.TrajectoryData` (controls: the commands), rows
        maneuver-major (m · W + w); failed trajectories are kept (check :attr:`ok`)."""
        from neurofuzzy.tms.data import TrajectoryData

        M, W = self.n_maneuvers, self.n_vectors
        return TrajectoryData(t=self.t.to(dtype), states=self.states.reshape(M * W, *self.states.shape[2:]).to(dtype),
                              controls=self.commands.reshape(M * W, *self.commands.shape[2:]).to(dtype),
                              params=self.params.repeat(M, 1).to(dtype),
                              param_names=tuple(self.fuzzy["names"]))

    def to_payload(self) -> dict:
        return {"format_version": FORMAT_VERSION, "t": self.t, "states": self.states, "actuators": self.actuators,
                "commands": self.commands, "status": self.status, "params": self.params, "names": list(self.names),
                "kinds": list(self.kinds), "fuzzy": self.fuzzy, "vehicle": self.vehicle, "maneuvers": self.maneuvers,
                "roles": list(self.roles), "nominal_index": self.nominal_index, "info": self.info}

    def save(self, path: str | os.PathLike) -> Path:
        from neurofuzzy.train import save_checkpoint

        return save_checkpoint(Path(path), self.to_payload(), kind=MANEUVER_SET_KIND)


def load_maneuver_set(path: str | os.PathLike) -> ManeuverSet:
    """Read a file written by :meth:`ManeuverSet.save` (``weights_only`` loading; a foreign file raises)."""
    from neurofuzzy.train import load_checkpoint

    d = dict(load_checkpoint(Path(path), kind=MANEUVER_SET_KIND))
    version = d.pop("format_version", None)
    if version != FORMAT_VERSION:
        raise ValueError(f"{path}: maneuver set format version {version}, this neurofuzzy reads {FORMAT_VERSION}")
    known = set(ManeuverSet.__dataclass_fields__)
    return ManeuverSet(**{k: v for k, v in d.items() if k in known})


def _store(traj, M: int, W: int, k: int) -> tuple[torch.Tensor, ...]:
    """Sample states every k steps, average the actuators and the commands over each k-step interval."""
    n = (traj.states.shape[1] - 1) // k
    states = traj.states[:, : n * k + 1: k]
    act = traj.actuators[:, : n * k + 1]
    # the actuators move between samples: the trapezoidal mean over each simulator step, then over k steps
    mid = 0.5 * (act[:, 1:] + act[:, :-1])
    act = mid.reshape(mid.shape[0], n, k, 3).mean(2)
    cmd = traj.commands[:, : n * k].reshape(traj.commands.shape[0], n, k, 3).mean(2)  # held over each sim step
    return (states.reshape(M, W, n + 1, 12), act.reshape(M, W, n, 3), cmd.reshape(M, W, n, 3),
            traj.status.reshape(M, W).to(torch.int8))


def simulate_maneuver_set(vehicle: Any, fuzzy: Any, params: torch.Tensor, batch: Any, *, roles: tuple[str, ...],
                          nominal_index: int | None, store_every: float = 0.1, method: str = "rk4",
                          dtype: torch.dtype = torch.float64, chunk: int = 8, progress: bool = False,
                          map_chunks: Callable | None = None, law_period: float | None = None) -> ManeuverSet:
    """Simulate every maneuver of ``batch`` with every parameter vector (rows of ``params``, named by
    ``fuzzy.names``); see the module docstring. ``vehicle`` is the base vehicle.

    The maneuvers are flown ``chunk`` at a time (one batched ``simulate`` call of chunk × W vehicles each);
    ``map_chunks(fn, starts)`` (default: in turn, here) may compute the chunks elsewhere, e.g. on the ranks of a
    torchrun launch (:meth:`neurofuzzy.pipeline.executor.TorchrunExecutor.map`), with the same result.
    ``law_period`` (s): the closed-loop maneuvers' laws sample the state every ``law_period`` seconds
    (:meth:`~neurofuzzy.dynamics.library.ManeuverBatch.law`); ``None``: at every simulation step."""
    from neurofuzzy.dynamics import simulate
    from neurofuzzy.utils import Progress

    t = batch.t
    h = float(t[1] - t[0])
    k = int(round(store_every / h))
    if k < 1 or abs(k * h - store_every) > 1e-9 * store_every:
        raise ValueError(f"store_every {store_every} s is not a multiple of the simulation step {h} s")
    M, W = len(batch), params.shape[0]
    names = list(fuzzy.names)
    start = time.perf_counter()
    with Progress(M, f"  simulate {M}×{W}", enabled=progress) as bar:
        def one(a: int) -> tuple[torch.Tensor, ...]:
            sub = batch.subset(slice(a, min(M, a + chunk)))
            m = len(sub)
            rows = params.repeat(m, 1)  # (m · W, param), maneuver-major
            veh = vehicle.with_overrides(**{nm: rows[:, i].to(torch.float64) for i, nm in enumerate(names)})
            traj = simulate(veh, sub.x0_rows(W).to(dtype), sub.law(W, law_period), t.to(dtype), method=method, dtype=dtype)
            bar.update(m)
            return _store(traj, m, W, k)

        starts = list(range(0, M, chunk))
        parts = [one(a) for a in starts] if map_chunks is None else map_chunks(one, starts)
    states, act, cmd, status = (torch.cat([p[i] for p in parts], 0) for i in range(4))
    n = states.shape[2] - 1
    return ManeuverSet(t=torch.arange(n + 1, dtype=torch.float64) * (k * h), states=states, actuators=act,
                       commands=cmd, status=status, params=params.to(torch.float64), names=batch.names,
                       kinds=batch.kinds, fuzzy={"names": names, "lower": list(map(float, fuzzy.lower)),
                                                 "nominal": list(map(float, fuzzy.nominal)),
                                                 "upper": list(map(float, fuzzy.upper))},
                       vehicle=vehicle.to_dict(), maneuvers=batch.to_dict(), roles=roles,
                       nominal_index=nominal_index, info={"simulate_wall_s": round(time.perf_counter() - start, 3),
                                                          "simulation_step": h, "method": method,
                                                          "law_period": law_period})
