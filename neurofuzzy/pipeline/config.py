"""The configuration of the whole pipeline (``neurofuzzy run``): one TOML file, validated before any work.

Layout (every section optional but ``[fuzzy]``; the first five sections, ``[holdout]``, ``[tube]`` and ``[tms]`` are
:class:`neurofuzzy.tms.experiment.ExperimentConfig`; see ``experiments/remus100_tms.toml``)::

    extends = "base.toml"    # optional: start from another config ("single_maneuver": the built-in one)
    description = "..."
    [vehicle] [fuzzy] [sampling] [maneuver] [simulation]  # neurofuzzy.data.SimulationConfig: the training set S_p
    [holdout]    method = "random", n = 32, seed = 1, alpha = 0.0   # held-out parameter vectors, never in S_p
    [tube]       spread_factor = 1.5, floor = 1e-4  |  eps_add = {x = 4.0, ...}  # D_add of eq. 7 (all states)
    [infosets]   method = "mvee", every = 0.5        # ellipsoids of eqs. 4-6 every `every` seconds
    [tms]        epsilon_star = ..., rules = [...], dt = ..., [tms.train] epochs = ...   # neurofuzzy.tms.TMSConfig
    [report]     states = ["z", "theta", "psi", "u"], alphas = [0.0, 0.5, 1.0]

A bad key, type or range raises ``ValueError`` whose one-line message names the key (``tms.epsilon_star ...``).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from neurofuzzy.data.checks import check_keys, check_table, choice, real
from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.tms.experiment import SIMULATION_SECTIONS, ExperimentConfig
from neurofuzzy.utils import read_toml, write_toml

__all__ = ["RunConfig", "InfosetsConfig", "ReportConfig", "default_config_path", "single_maneuver_config_path"]

INFOSET_METHODS = ("mvee", "mintrace")


def default_config_path() -> Path:
    """The built-in default of ``neurofuzzy run``: REMUS 100 with fuzzy coefficients over a maneuver library
    (:class:`neurofuzzy.pipeline.control_config.ControlRunConfig`), shipped inside the package."""
    return Path(__file__).resolve().parent / "default.toml"


def single_maneuver_config_path() -> Path:
    """The built-in single-maneuver config (one maneuver, :class:`RunConfig`): ``extends = "single_maneuver"``."""
    return Path(__file__).resolve().parent / "single_maneuver.toml"


_BUILTIN = {"default": default_config_path, "single_maneuver": single_maneuver_config_path}


@dataclass(frozen=True)
class InfosetsConfig:
    method: str = "mvee"
    every: float = 0.5  # s between the time steps whose ellipsoids are computed (multiple of simulation.step)

    def __post_init__(self) -> None:
        choice(self.method, INFOSET_METHODS, "infosets.method")
        object.__setattr__(self, "every", real(self.every, "infosets.every", low=0.0, low_open=True))


@dataclass(frozen=True)
class ReportConfig:
    states: tuple[str, ...] = ("z", "theta", "psi", "u")
    alphas: tuple[float, ...] = (0.0, 0.5, 1.0)

    def __post_init__(self) -> None:
        states = tuple(self.states)
        for s in states:
            if s not in STATE_NAMES:
                raise ValueError(f"report.states: unknown state {s!r} (valid: {', '.join(STATE_NAMES)})")
        if not states:
            raise ValueError("report.states: name at least one state to draw")
        alphas = tuple(real(a, "report.alphas", low=0.0, high=1.0) for a in self.alphas)
        if not alphas:
            raise ValueError("report.alphas: give at least one α level")
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "alphas", tuple(sorted(set(alphas))))


def _merge(base: dict, over: Mapping[str, Any]) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def _read_with_extends(path: Path, seen: tuple) -> tuple[dict, Path]:
    """The TOML at ``path`` with its ``extends`` chain resolved; the folder relative paths are read from (the
    first file that names a vehicle file, else the file itself)."""
    if path.resolve() in seen:
        raise ValueError(f"extends: {path} extends itself (a cycle)")
    data = read_toml(path)
    parent = data.pop("extends", None)
    if parent is None:
        return data, path.parent
    if not isinstance(parent, str) or not parent:
        raise ValueError(f"extends: expected a file name or \"default\", got {parent!r}")
    base_path = _BUILTIN[parent]() if parent in _BUILTIN else (path.parent / parent)
    if not base_path.is_file():
        raise ValueError(f"extends: no such config file {base_path}")
    base, base_dir = _read_with_extends(base_path, seen + (path.resolve(),))
    if "file" in data.get("vehicle", {}):
        base_dir = path.parent
    if "vehicle" in data and ("preset" in data["vehicle"] or "file" in data["vehicle"]):
        base.get("vehicle", {}).pop("preset", None)  # a variant's vehicle replaces the base's, not adds to it
        base.get("vehicle", {}).pop("file", None)
    return _merge(base, data), base_dir


def read_config(cls, path: str | os.PathLike | None, default: Path):
    """``cls.from_dict`` of the TOML at ``path`` (``default`` when None) with its ``extends`` chain resolved; a
    ValueError names the file first."""
    path = Path(path) if path is not None else default
    try:
        data, base_dir = _read_with_extends(path, ())
        return cls.from_dict(data, base_dir=base_dir)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def _section(cls, d: Mapping[str, Any], name: str):
    check_table(d, name)
    check_keys(d, [f.name for f in fields(cls)], name)
    try:
        return cls(**dict(d))
    except TypeError as exc:  # wrong type deep inside: still name the section
        raise ValueError(f"{name}: {exc}") from None


@dataclass(frozen=True)
class RunConfig:
    """Everything ``neurofuzzy run`` needs: the TMS experiment (simulation, held-out set, tube, TMS settings; see
    :class:`neurofuzzy.tms.experiment.ExperimentConfig`) plus the information sets and the report."""

    experiment: ExperimentConfig
    infosets: InfosetsConfig = field(default_factory=InfosetsConfig)
    report: ReportConfig = field(default_factory=ReportConfig)

    @property
    def simulation(self):
        return self.experiment.simulation

    @property
    def holdout(self):
        return self.experiment.holdout

    @property
    def tube(self):
        return self.experiment.tube

    @property
    def tms(self):
        return self.experiment.tms

    def __post_init__(self) -> None:
        step = self.simulation.simulation.step
        for key, value in (("infosets.every", self.infosets.every), ("tms.dt", self.tms.dt)):
            ratio = value / step
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
                raise ValueError(f"{key}: {value} s is not a multiple of simulation.step {step} s")
        if self.tms.dt > self.simulation.simulation.duration:
            raise ValueError(f"tms.dt: {self.tms.dt} s is longer than simulation.duration")
        for key in ("premise_states", "consequent_states"):
            for s in getattr(self.tms, key) or ():
                if isinstance(s, str) and s not in STATE_NAMES:
                    raise ValueError(f"tms.{key}: unknown state {s!r} (valid: {', '.join(STATE_NAMES)})")
                if not isinstance(s, str) and not 0 <= int(s) < len(STATE_NAMES):
                    raise ValueError(f"tms.{key}: state index {s} is outside 0..{len(STATE_NAMES) - 1}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base_dir: str | os.PathLike | None = None) -> "RunConfig":
        check_table(d, "config")
        check_keys(d, SIMULATION_SECTIONS + ("holdout", "tube", "infosets", "tms", "report"), "")
        try:
            experiment = ExperimentConfig.from_dict({k: v for k, v in d.items() if k not in ("infosets", "report")},
                                                    base_dir=base_dir)
        except TypeError as exc:  # a wrong type deep inside a section: still one clear line
            raise ValueError(str(exc)) from None
        return cls(experiment=experiment, infosets=_section(InfosetsConfig, d.get("infosets", {}), "infosets"),
                   report=_section(ReportConfig, d.get("report", {}), "report"))

    @classmethod
    def from_toml(cls, path: str | os.PathLike | None = None) -> "RunConfig":
        """Read ``path`` (the built-in single-maneuver config when None); errors start with the file name and the
        key.

        ``extends = "base.toml"`` (relative to the file, or ``"single_maneuver"`` / ``"default"`` for a built-in
        config) reads the base first and lays this file's tables over it, key by key, so a variant states only what
        it changes."""
        return read_config(cls, path, single_maneuver_config_path())

    def to_dict(self) -> dict:
        out = self.simulation.to_dict()
        out["holdout"] = {f.name: getattr(self.holdout, f.name) for f in fields(self.holdout)}
        out["tube"] = self.tube.to_dict()
        out["infosets"] = {"method": self.infosets.method, "every": self.infosets.every}
        out["tms"] = self.tms.to_dict()
        out["report"] = {"states": list(self.report.states), "alphas": list(self.report.alphas)}
        return out

    def to_toml(self, path: str | os.PathLike) -> Path:
        return write_toml(self.to_dict(), path)

    def holdout_simulation(self):
        """The simulation config of the held-out set: the same vehicle, maneuver and step, other parameters."""
        return self.experiment.holdout_simulation()

    def fingerprint(self) -> str:
        """A short hash of the resolved config: a resumed run must have the same one."""
        blob = json.dumps(self.to_dict(), sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]
