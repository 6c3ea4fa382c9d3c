"""A run on trajectories from outside: the ``[data]`` section of a run config and the splits it reads.

An engineer whose vehicle lives in another simulator (or in logged trials) writes each split as a CSV dataset
(:mod:`neurofuzzy.data.csv_format`; ``neurofuzzy simulate RUN.toml --csv FOLDER`` writes an example) and names the
folders instead of ``[vehicle]``, ``[fuzzy]``, ``[sampling]``, ``[simulation]``, ``[envelope]`` and ``[library]``::

    [data]
    train = "trials/train"                 # flown by every vector of S_p: the candidates are identified on it
    holdout_vectors = "trials/holdout"     # the training maneuvers flown by vectors not in S_p
    validation = "trials/validation"       # other maneuvers: the baselines' tuning and the selection
    test = "trials/test"                   # other maneuvers again: what the report reports
    vehicle = { L = 2.2, T_delta = 0.2, T_n = 0.8, delta_max = 0.35, n_max = 1600 }

Paths are relative to the config file. The fuzzy parameters, their ⟨p', p0, p''⟩, the vectors and the time step
come from the files (every split the same fuzzy numbers and step; tms.dt a multiple of it). ``vehicle`` gives what
the simulator-free models read of the vehicle: the actuators' lags (T_delta, T_n, s) and limits (delta_max rad,
n_max rpm), which every model integrates from the commands, and the hull length L (m, the Takagi–Sugeno class's
cross-flow words); required unless every split's ``neurofuzzy.json`` names the vehicle (then it overrides those
values). Nothing else of neurofuzzy's vehicle model is used.

What such a run cannot do, without a simulator: the physics-structured candidates and the ``secant`` baseline
(they evaluate neurofuzzy's vehicle model: ``tms.rules`` must be empty, and is by default); eq. 8's search inside
the α-cut boxes (it is computed over the test split's given vectors only); flying a closed-loop maneuver's law
around the model, unless the split's ``neurofuzzy.json`` carries the maneuver table that regenerates it (else the
maneuver is replayed on its recorded commands, which came from the law around the true vehicle). The "nominal ODE"
baseline is the recorded trajectory of the nominal vector (role ``nominal``), which every split must hold.

The config's fingerprint includes each folder's content digest (SHA-256 over every file's name and bytes), so a run
folder belongs to the data it was made from.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from neurofuzzy.utils.validate import ConfigError, keys, real, table

__all__ = ["DataConfig", "DATA_SPLITS", "VEHICLE_KEYS", "read_data_splits", "folder_digest"]

DATA_SPLITS = ("train", "holdout_vectors", "validation", "test")
#: what a data run reads of the vehicle (each with its unit)
VEHICLE_KEYS = {"L": "m", "T_delta": "s", "T_n": "s", "delta_max": "rad", "n_max": "rpm"}


def folder_digest(folder: Path) -> str:
    """SHA-256 over the relative path and the bytes of every file under ``folder``, in sorted order."""
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(folder)).encode() + b"\0")
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        h.update(b"\0")
    return h.hexdigest()


@dataclass(frozen=True)
class DataConfig:
    """The ``[data]`` section (module docstring): the four split folders (absolute), the vehicle's values a data
    run reads, a description, and each folder's content digest (computed when the config is read)."""

    train: str = field(metadata={"doc": "CSV dataset folder of the training split (relative to the config file)",
                                 "unit": ""})
    holdout_vectors: str = field(metadata={
        "doc": "CSV dataset folder of the training maneuvers flown by held-out vectors", "unit": ""})
    validation: str = field(metadata={"doc": "CSV dataset folder of the validation maneuvers", "unit": ""})
    test: str = field(metadata={"doc": "CSV dataset folder of the test maneuvers", "unit": ""})
    vehicle: Mapping[str, float] = field(default_factory=dict, metadata={
        "doc": "what the simulator-free models read of the vehicle: L (m), T_delta, T_n (s), delta_max (rad), "
               "n_max (rpm); required unless the data's neurofuzzy.json names the vehicle", "unit": ""})
    description: str = field(default="", metadata={
        "doc": "what the data is: the config's top-level description (not a key of this table)", "unit": ""})
    digests: Mapping[str, str] = field(default_factory=dict, metadata={
        "doc": "each folder's SHA-256 (computed when the config is read; not written by hand)", "unit": ""})

    @classmethod
    def from_dict(cls, d: Any, base_dir: str | os.PathLike | None = None, description: str = "") -> "DataConfig":
        table(d, "data")
        keys(d, DATA_SPLITS + ("vehicle", "digests"), "data")
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        folders = {}
        for name in DATA_SPLITS:
            if name not in d:
                raise ConfigError(f"data.{name}: missing (the four splits {', '.join(DATA_SPLITS)} are each a CSV "
                                  f"dataset folder; `neurofuzzy simulate RUN.toml --csv FOLDER` writes an example)")
            if not isinstance(d[name], str) or not d[name]:
                raise ConfigError(f"data.{name}: expected a folder name, got {d[name]!r}")
            path = Path(d[name]).expanduser()
            path = (base / path) if not path.is_absolute() else path
            if not path.is_dir():
                raise ConfigError(f"data.{name}: no such folder {path}")
            folders[name] = str(path.resolve())
        veh = d.get("vehicle", {})
        table(veh, "data.vehicle")
        keys(veh, tuple(VEHICLE_KEYS), "data.vehicle")
        vehicle = {k: real(v, f"data.vehicle.{k}", low=0.0, low_open=True) for k, v in veh.items()}
        digests = {name: folder_digest(Path(p)) for name, p in folders.items()}
        given = d.get("digests", {})  # a written config (run.json): the folders must still hold that data
        table(given, "data.digests")
        for name, digest in given.items():
            if name in digests and digest != digests[name]:
                raise ConfigError(f"data.{name}: the folder {folders[name]} changed since this config was written "
                                  f"(SHA-256 {digests[name][:12]}…, the config says {str(digest)[:12]}…)")
        return cls(**folders, vehicle=vehicle, description=str(description), digests=digests)

    def folder(self, name: str) -> Path:
        return Path(getattr(self, name))

    def to_dict(self) -> dict:
        return {**{name: getattr(self, name) for name in DATA_SPLITS}, "vehicle": dict(self.vehicle),
                "description": self.description, "digests": dict(self.digests)}


def _vehicle(cfg: DataConfig, given: dict, where: str) -> dict:
    """The vehicle dict of a split: its own (neurofuzzy.json), [data].vehicle's values over it; a split without one
    needs every value of [data].vehicle."""
    from neurofuzzy.dynamics import Vehicle

    if given:
        base = Vehicle.from_dict(given)
        return base.with_overrides(**cfg.vehicle).to_dict() if cfg.vehicle else base.to_dict()
    missing = [k for k in VEHICLE_KEYS if k not in cfg.vehicle]
    if missing:
        raise ConfigError(f"data.vehicle: {where} names no vehicle (no neurofuzzy.json), so give "
                          + ", ".join(f"{k} ({VEHICLE_KEYS[k]})" for k in missing)
                          + ": the actuators' lags and limits every model integrates from the commands, and the "
                            "hull length")
    # neurofuzzy's Vehicle needs every coefficient: the others are placeholders (REMUS 100's) that no model of a
    # data run reads (the physics-structured class, the one that would, is refused), as its name says
    from neurofuzzy.dynamics.coefficients import REMUS100_DEFAULTS

    return Vehicle("data (L, T_delta, T_n, delta_max, n_max given; nothing else read)",
                   {**REMUS100_DEFAULTS, **cfg.vehicle}).to_dict()


def read_data_splits(cfg: DataConfig, dt: float) -> dict[str, Any]:
    """The four splits' ManeuverSets read from their folders (:func:`~neurofuzzy.data.csv_format.read_csv_dataset`,
    its one-line errors), each with its vehicle (:func:`_vehicle`), checked against each other: the same fuzzy
    parameters and numbers, the same step, ``dt`` a multiple of it, a nominal vector in every split."""
    import math

    from neurofuzzy.data.csv_format import read_csv_dataset
    from dataclasses import replace

    sets = {}
    for name in DATA_SPLITS:
        ms = read_csv_dataset(cfg.folder(name))
        sets[name] = replace(ms, vehicle=_vehicle(cfg, ms.vehicle, f"the {name} folder {cfg.folder(name)}"))
    ref = sets["train"]
    step = float(ref.t[1] - ref.t[0])
    for name, ms in sets.items():
        where = f"data.{name} ({cfg.folder(name)})"
        if ms.fuzzy["names"] != ref.fuzzy["names"] or any(
                not all(math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300) for a, b in zip(ms.fuzzy[k], ref.fuzzy[k]))
                for k in ("lower", "nominal", "upper")):
            raise ConfigError(f"{where}: its fuzzy parameters (fuzzy.csv) differ from the train split's")
        s = float(ms.t[1] - ms.t[0])
        if not math.isclose(s, step, rel_tol=1e-9):
            raise ConfigError(f"{where}: step {s:g} s, but the train split's is {step:g} s")
        if ms.nominal_index is None:
            raise ConfigError(f"{where}: no nominal vector (vectors.csv: the vector at p0; its trajectories are the "
                              f"axes of the tubes and the nominal baseline)")
    ratio = dt / step
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
        raise ConfigError(f"tms.dt: {dt:g} s is not a multiple of the data's step {step:g} s")
    return sets
