"""The simulation config: vehicle, fuzzy parameters, sampling, maneuver and integration, read from TOML.

    description = "REMUS 100, turn and dive"   # optional
    [vehicle]
    preset = "remus100"               # or: file = "my_vehicle.toml" (relative to the config file)
    [vehicle.overrides]               # crisp changes to the preset, by coefficient name
    z_g = 0.02
    [fuzzy]                           # the uncertain coefficients, each one of:
    z_g = [0.016, 0.02, 0.024]        #   [lower, nominal, upper]
    C_d = { spread = 0.1 }            #   ±10 % about the vehicle's value
    T_surge = { spread = [0.1, 0.2] } #   (down, up) relative spreads
    B = { nominal = 306.0, spread = 0.01 }
    [sampling]
    method = "grid"                   # grid | sobol | lhs | random (neurofuzzy.fuzzy.SAMPLERS)
    points = 3                        # grid: M_i, or a table { z_g = 5, ... }
    alpha = 0.0                       # alpha-cut level sampled (0 = the support)
    max_size = 100000                 # refuse larger sets
    seed = 0
    # n = 256                         # sobol | lhs | random: number of samples (Q = n + 1)
    [maneuver]
    name = "turn_dive"                # neurofuzzy.dynamics.MANEUVERS; other keys are its parameters
    [simulation]
    duration = 60.0                   # s
    step = 0.02                       # s, fixed integration step h (duration must be a multiple)
    record_step = 0.5                 # s, keep one state every 0.5 s (a multiple of step; default: every step)
    method = "rk4"
    dtype = "float64"                 # or "float32"
    strict = false                    # true: raise on the first failed trajectory
    [simulation.x0]                   # initial state by name (others 0): x y z phi theta psi u v w p q r
    u = 1.5

Every section is a frozen dataclass that validates itself; a bad key, type or range raises ``ValueError`` naming the
key (``sampling.points: ...``). ``to_dict`` returns the TOML table back (``from_dict(to_dict())`` is the identity).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from neurofuzzy.utils.validate import boolean, choice, integer, real, string
from neurofuzzy.utils.validate import exact_names as check_exact_names, keys as check_keys, table as check_table
from neurofuzzy.fuzzy import SAMPLERS, FuzzyVector, TriangularFuzzyNumber
from neurofuzzy.utils import read_toml, write_toml

__all__ = ["VehicleConfig", "FuzzyEntry", "SamplingConfig", "ManeuverConfig", "IntegrationConfig",
           "SimulationConfig", "VEHICLE_PRESETS", "DTYPES"]

#: vehicle preset names (constructors live in neurofuzzy.dynamics)
VEHICLE_PRESETS = ("remus100",)
DTYPES = ("float64", "float32")


def _frozen_map(d: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(d))


def _coefficient_names() -> tuple[str, ...]:
    from neurofuzzy.dynamics import COEFFICIENTS

    return tuple(COEFFICIENTS)


def _check_coefficient(name: str, where: str) -> None:
    valid = _coefficient_names()
    if name not in valid:
        raise ValueError(f"{where}: unknown vehicle coefficient {name!r} (valid: {', '.join(valid)})")


# ----------------------------------------------------------------------------------------------------- [vehicle]
@dataclass(frozen=True)
class VehicleConfig:
    """A preset (``remus100``) or a vehicle TOML ``file``, plus crisp ``overrides`` by coefficient name."""

    preset: str | None = field(default="remus100", metadata={
        "doc": "a built-in vehicle: remus100 (REMUS 100 as modelled in Fossen's handbook, reference/remus100.md); "
               "give preset or file, not both", "unit": ""})
    file: str | None = field(default=None, metadata={
        "doc": "a vehicle TOML file of the same coefficients, relative to the config file that names it "
               "(experiments/my_vehicle.toml is one)", "unit": ""})
    overrides: Mapping[str, float] = field(default_factory=dict, metadata={
        "key": "overrides.NAME", "doc": "crisp changes to the vehicle's coefficients by name (e.g. z_g = 0.02); "
        "a coefficient is set here or in [fuzzy], not both", "unit": "SI, as the coefficient"})

    def __post_init__(self) -> None:
        if (self.preset is None) == (self.file is None):
            raise ValueError("vehicle: give exactly one of preset or file")
        if self.preset is not None:
            choice(self.preset, VEHICLE_PRESETS, "vehicle.preset")
        if self.file is not None:
            string(self.file, "vehicle.file")
        check_table(self.overrides, "vehicle.overrides")
        clean = {}
        for name, value in self.overrides.items():
            _check_coefficient(name, f"vehicle.overrides.{name}")
            clean[name] = real(value, f"vehicle.overrides.{name}")
        object.__setattr__(self, "overrides", _frozen_map(clean))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base_dir: str | os.PathLike | None = None) -> "VehicleConfig":
        check_table(d, "vehicle")
        check_keys(d, ("preset", "file", "overrides"), "vehicle")
        file = d.get("file")
        if isinstance(file, str) and file and base_dir is not None and not Path(file).is_absolute():
            file = str(Path(base_dir) / file)
        preset = d.get("preset", None if file is not None else "remus100")
        return cls(preset=preset, file=file, overrides=check_table(d.get("overrides", {}), "vehicle.overrides"))

    def to_dict(self) -> dict:
        d: dict = {"preset": self.preset} if self.preset is not None else {"file": self.file}
        if self.overrides:
            d["overrides"] = dict(self.overrides)
        return d


# ----------------------------------------------------------------------------------------------------- [fuzzy]
@dataclass(frozen=True)
class FuzzyEntry:
    """One fuzzy coefficient: an explicit ``triangle`` (lower, nominal, upper), or a relative ``spread``
    (down, up) about ``nominal`` (``None``: the vehicle's own value)."""

    name: str = field(metadata={
        "key": "NAME", "type": "key", "doc": "the uncertain vehicle coefficient, a name of neurofuzzy.dynamics.COEFFICIENTS "
        "(e.g. C_d, z_g, CL_delta_s); one entry per fuzzy parameter, each in one of the two forms below",
        "unit": ""})
    triangle: tuple[float, float, float] | None = field(default=None, metadata={
        "key": "NAME = [lower, nominal, upper]", "type": "[float, float, float]",
        "doc": "the triangular fuzzy number ⟨p', p0, p''⟩ given explicitly (p' ≤ p0 ≤ p''); α = 0 is the "
               "support [p', p'']", "unit": "SI, as the coefficient"})
    nominal: float | None = field(default=None, metadata={
        "key": "NAME.nominal", "doc": "spread form: p0 (unset: the vehicle's own value of the coefficient)",
        "unit": "SI, as the coefficient"})
    spread: tuple[float, float] | None = field(default=None, metadata={
        "key": "NAME.spread", "type": "float or [float, float]",
        "doc": "spread form, NAME = { spread = s } or { spread = [down, up] }: ⟨p0 − down·|p0|, p0, p0 + "
               "up·|p0|⟩ (one number: down = up)", "unit": "fraction of |p0|"})

    def __post_init__(self) -> None:
        where = f"fuzzy.{self.name}"
        if (self.triangle is None) == (self.spread is None):
            raise ValueError(f"{where}: give [lower, nominal, upper] or {{ spread = ... }}")
        if self.triangle is not None:
            if self.nominal is not None:
                raise ValueError(f"{where}: nominal is given inside [lower, nominal, upper]")
            tri = tuple(real(v, f"{where}[{i}]") for i, v in enumerate(self.triangle))
            _ordered(tri, where)
            object.__setattr__(self, "triangle", tri)
        else:
            spread = tuple(real(v, f"{where}.spread", low=0.0) for v in self.spread)
            object.__setattr__(self, "spread", spread)
            if self.nominal is not None:
                object.__setattr__(self, "nominal", real(self.nominal, f"{where}.nominal"))

    @classmethod
    def from_value(cls, name: str, value: Any) -> "FuzzyEntry":
        where = f"fuzzy.{name}"
        if isinstance(value, (list, tuple)):
            if len(value) != 3:
                raise ValueError(f"{where}: expected [lower, nominal, upper], got {len(value)} values")
            return cls(name, triangle=tuple(value))
        if isinstance(value, Mapping):
            check_keys(value, ("spread", "nominal"), where)
            if "spread" not in value:
                raise ValueError(f"{where}.spread: missing (a relative spread, e.g. 0.1 or [0.05, 0.2])")
            spread = value["spread"]
            if isinstance(spread, (list, tuple)):
                if len(spread) != 2:
                    raise ValueError(f"{where}.spread: expected one number or [down, up], got {len(spread)} values")
                spread = tuple(spread)
            else:
                spread = (spread, spread)
            return cls(name, spread=spread, nominal=value.get("nominal"))
        raise ValueError(f"{where}: expected [lower, nominal, upper] or {{ spread = ... }}, got {value!r}")

    def resolve(self, vehicle_value: float | None) -> TriangularFuzzyNumber:
        """The fuzzy number, taking the nominal from the vehicle where the entry does not give one."""
        if self.triangle is not None:
            return TriangularFuzzyNumber(*self.triangle, name=self.name)
        nominal = self.nominal if self.nominal is not None else vehicle_value
        if nominal is None:
            raise ValueError(f"fuzzy.{self.name}: the vehicle has no scalar value for {self.name!r}; "
                             f"give nominal = ... or [lower, nominal, upper]")
        return TriangularFuzzyNumber.from_relative(nominal, self.spread, name=self.name)

    def to_value(self) -> Any:
        if self.triangle is not None:
            return list(self.triangle)
        spread = self.spread[0] if self.spread[0] == self.spread[1] else list(self.spread)
        d: dict = {"spread": spread}
        if self.nominal is not None:
            d["nominal"] = self.nominal
        return d


def _ordered(tri: tuple[float, float, float], where: str) -> None:
    try:
        TriangularFuzzyNumber(*tri, name=where.split(".", 1)[1])
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _fuzzy_entries(d: Any) -> Mapping[str, FuzzyEntry]:
    check_table(d, "fuzzy")
    if not d:
        raise ValueError("fuzzy: no fuzzy parameters (give at least one, e.g. C_d = { spread = 0.1 })")
    for name in d:
        _check_coefficient(name, f"fuzzy.{name}")
    return _frozen_map({name: FuzzyEntry.from_value(name, v) for name, v in d.items()})


# ----------------------------------------------------------------------------------------------------- [sampling]
@dataclass(frozen=True)
class SamplingConfig:
    """Arguments of :func:`neurofuzzy.fuzzy.parameter_set`."""

    method: str = field(default="grid", metadata={
        "doc": "how S_p is drawn from the α-cut box of the fuzzy parameters: grid (the paper's, Q = Π M_i), "
               "sobol, lhs or random (n samples and the nominal: neurofuzzy.fuzzy.SAMPLERS)", "unit": ""})
    points: int | Mapping[str, int] = field(default=3, metadata={
        "doc": "grid: M_i, the points per parameter over its α-cut (one integer for all, or a table by parameter "
               "name): an odd M_i puts the nominal in the middle of evenly spaced points from end to end, an even "
               "M_i spreads M_i points and adds the nominal (M_i + 1); 1: the nominal alone", "unit": ""})
    alpha: float = field(default=0.0, metadata={
        "doc": "the α-cut sampled, in [0, 1] (0: the whole support; 1: the nominal alone)", "unit": ""})
    max_size: int = field(default=100_000, metadata={
        "doc": "the largest Q accepted (a larger set is refused before any work)", "unit": ""})
    seed: int = field(default=0, metadata={"doc": "seed of the sobol, lhs and random draws", "unit": ""})
    n: int | None = field(default=None, metadata={
        "doc": "sobol, lhs, random: the number of samples (Q = n + 1 with the nominal); unset for grid",
        "unit": ""})

    def __post_init__(self) -> None:
        choice(self.method, sorted(SAMPLERS), "sampling.method")
        if isinstance(self.points, Mapping):
            pts = {k: integer(v, f"sampling.points.{k}", low=1) for k, v in self.points.items()}
            object.__setattr__(self, "points", _frozen_map(pts))
        else:
            integer(self.points, "sampling.points", low=1)
        object.__setattr__(self, "alpha", real(self.alpha, "sampling.alpha", low=0.0, high=1.0))
        integer(self.max_size, "sampling.max_size", low=1)
        integer(self.seed, "sampling.seed", low=0)
        if self.method == "grid":
            if self.n is not None:
                raise ValueError("sampling.n: not used by method 'grid' (its size is set by sampling.points)")
            q = math.prod(self.points.values()) if isinstance(self.points, Mapping) else None
            if q is not None and q > self.max_size:
                raise ValueError(f"sampling.points: the grid would have Q >= {q} parameter vectors, more than "
                                 f"sampling.max_size = {self.max_size}; use method 'sobol' or 'lhs'")
        else:
            if self.n is None:
                raise ValueError(f"sampling.n: method {self.method!r} needs n, the number of samples")
            integer(self.n, "sampling.n", low=1)
            if self.n + 1 > self.max_size:
                raise ValueError(f"sampling.n: Q = n + 1 = {self.n + 1} exceeds sampling.max_size = {self.max_size}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "SamplingConfig":
        check_table(d, "sampling")
        check_keys(d, [f.name for f in fields(cls)], "sampling")
        points = d.get("points", 3)
        if isinstance(points, Mapping):
            for k in points:
                _check_coefficient(k, f"sampling.points.{k}")
        elif isinstance(points, bool) or not isinstance(points, int):
            raise ValueError(f"sampling.points: expected an integer or a table of integers per parameter, "
                             f"got {points!r}")
        return cls(**dict(d))

    def to_dict(self) -> dict:
        d = {"method": self.method,
             "points": dict(self.points) if isinstance(self.points, Mapping) else self.points,
             "alpha": self.alpha, "max_size": self.max_size, "seed": self.seed}
        if self.n is not None:
            d["n"] = self.n
        return d

    def kwargs(self) -> dict:
        """Keyword arguments for :func:`neurofuzzy.fuzzy.parameter_set`."""
        d = self.to_dict()
        d.setdefault("n", None)
        return d


# ----------------------------------------------------------------------------------------------------- [maneuver]
@dataclass(frozen=True)
class ManeuverConfig:
    """A maneuver of :data:`neurofuzzy.dynamics.MANEUVERS` and its parameters (passed to ``make_maneuver``)."""

    name: str = field(default="turn_dive", metadata={
        "doc": "the maneuver: a name of neurofuzzy.dynamics.MANEUVERS (constant, depth_heading, turn_dive)",
        "unit": ""})
    params: Mapping[str, Any] = field(default_factory=dict, metadata={
        "key": "(other keys)", "type": "numbers, strings, booleans, lists",
        "doc": "the maneuver's own parameters, passed to neurofuzzy.dynamics.make_maneuver (see that maneuver's "
               "docstring; unset ones keep its defaults)", "unit": "as the maneuver documents"})

    def __post_init__(self) -> None:
        from neurofuzzy.dynamics import MANEUVERS

        choice(self.name, sorted(MANEUVERS), "maneuver.name")
        check_table(self.params, "maneuver")
        for key, value in self.params.items():
            _check_plain(value, f"maneuver.{key}")
        _try_maneuver(self.name, self.params)
        object.__setattr__(self, "params", _frozen_map(self.params))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ManeuverConfig":
        check_table(d, "maneuver")
        params = {k: v for k, v in d.items() if k != "name"}
        return cls(name=d.get("name", "turn_dive"), params=params)

    def to_dict(self) -> dict:
        return {"name": self.name, **dict(self.params)}


def _try_maneuver(name: str, params: Mapping[str, Any]) -> None:
    """Build the maneuver on a two-point grid, so that a bad parameter fails now and names ``maneuver``."""
    import torch

    from neurofuzzy.dynamics import make_maneuver

    try:
        make_maneuver(name, torch.tensor([0.0, 1.0], dtype=torch.float64), **dict(params))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"maneuver: {exc}") from None


def _check_plain(value: Any, where: str) -> None:
    """Maneuver parameters are numbers, strings, booleans or lists of them."""
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{where}: expected a finite number, got {value}")
    elif not isinstance(value, (int, float, str, bool)):
        raise ValueError(f"{where}: expected a number, string, boolean or list, got {type(value).__name__}")


# ----------------------------------------------------------------------------------------------------- [simulation]
@dataclass(frozen=True)
class IntegrationConfig:
    """The ``[simulation]`` table: time grid t = 0, h, ..., duration; integrator; dtype; initial state; which times
    are stored (``record_step``: one state every record_step seconds, t = 0, r, 2r, ..., duration; ``None``: every
    step). A dataset keeps only what later stages use: the model's sample time and the ellipsoids' times."""

    duration: float = field(default=60.0, metadata={
        "doc": "length of every trajectory, t = 0 … duration (a multiple of step); in a run, of every maneuver",
        "unit": "s"})
    step: float = field(default=0.02, metadata={"doc": "h, the fixed integration step", "unit": "s"})
    method: str = field(default="rk4", metadata={
        "doc": "the integrator: a name of neurofuzzy.dynamics.INTEGRATORS (euler, rk4, rk5, dopri5)", "unit": ""})
    dtype: str = field(default="float64", metadata={
        "doc": "floating-point type of the simulation: float64 or float32", "unit": ""})
    strict: bool = field(default=False, metadata={
        "doc": "true: stop with an error at the first failed trajectory; false: keep going and mark it in the "
               "status (neurofuzzy simulate; a run always keeps going)", "unit": ""})
    x0: Mapping[str, float] = field(default_factory=dict, metadata={
        "key": "x0.STATE", "doc": "the initial state by name (x y z phi theta psi u v w p q r; the others 0) "
        "(neurofuzzy simulate with a [maneuver]; a run draws each maneuver's depth and speed from [envelope])",
        "unit": "m, rad, m/s, rad/s"})
    record_step: float | None = field(default=None, metadata={
        "doc": "keep one state every record_step seconds (a multiple of step that divides duration; unset: every "
               "step) (neurofuzzy simulate; a run keeps one every library.store_every)", "unit": "s"})

    def __post_init__(self) -> None:
        from neurofuzzy.dynamics import STATE_NAMES

        object.__setattr__(self, "duration", real(self.duration, "simulation.duration", low=0.0, low_open=True))
        object.__setattr__(self, "step", real(self.step, "simulation.step", low=0.0, low_open=True))
        if self.step > self.duration:
            raise ValueError(f"simulation.step: {self.step} s is longer than simulation.duration {self.duration} s")
        n = round(self.duration / self.step)
        if abs(n * self.step - self.duration) > 1e-9 * self.duration:
            raise ValueError(f"simulation.duration: {self.duration} s is not a multiple of simulation.step "
                             f"{self.step} s")
        if self.record_step is not None:
            rs = real(self.record_step, "simulation.record_step", low=0.0, low_open=True)
            k = round(rs / self.step)
            if k < 1 or abs(k * self.step - rs) > 1e-9 * rs:
                raise ValueError(f"simulation.record_step: {rs} s is not a multiple of simulation.step {self.step} s")
            if n % k:
                raise ValueError(f"simulation.record_step: {rs} s does not divide simulation.duration "
                                 f"{self.duration} s")
            object.__setattr__(self, "record_step", rs)
        string(self.method, "simulation.method")
        import neurofuzzy.dynamics as dynamics

        integrators = getattr(dynamics, "INTEGRATORS", None)
        if integrators is not None:
            choice(self.method, sorted(integrators), "simulation.method")
        choice(self.dtype, DTYPES, "simulation.dtype")
        boolean(self.strict, "simulation.strict")
        check_table(self.x0, "simulation.x0")
        clean = {}
        for key, value in self.x0.items():
            if key not in STATE_NAMES:
                raise ValueError(f"simulation.x0.{key}: unknown state (valid: {', '.join(STATE_NAMES)})")
            clean[key] = real(value, f"simulation.x0.{key}")
        object.__setattr__(self, "x0", _frozen_map(clean))

    @property
    def steps(self) -> int:
        """N, the number of integration steps (N + 1 time points)."""
        return round(self.duration / self.step)

    @property
    def record_every(self) -> int:
        """Integration steps per stored time point (1: every step)."""
        return 1 if self.record_step is None else round(self.record_step / self.step)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "IntegrationConfig":
        check_table(d, "simulation")
        check_keys(d, [f.name for f in fields(cls)], "simulation")
        return cls(**dict(d))

    def to_dict(self) -> dict:
        out = {"duration": self.duration, "step": self.step, "method": self.method, "dtype": self.dtype,
               "strict": self.strict, "x0": dict(self.x0)}
        if self.record_step is not None:
            out["record_step"] = self.record_step
        return out


# ----------------------------------------------------------------------------------------------------- top level
@dataclass(frozen=True)
class SimulationConfig:
    """The whole job: ``simulate_dataset(cfg)`` runs it."""

    fuzzy: Mapping[str, FuzzyEntry] = field(metadata={
        "doc": "the uncertain coefficients p̃, each a triangular fuzzy number (at least one)", "unit": ""})
    vehicle: VehicleConfig = field(default_factory=VehicleConfig, metadata={
        "doc": "the vehicle whose coefficients the fuzzy parameters replace", "unit": ""})
    sampling: SamplingConfig = field(default_factory=SamplingConfig, metadata={
        "doc": "the parameter set S_p: the Q crisp vectors simulated (neurofuzzy.fuzzy.parameter_set)",
        "unit": ""})
    maneuver: ManeuverConfig = field(default_factory=ManeuverConfig, metadata={
        "doc": "the one maneuver every vector of S_p flies (a simulation config only; a run config draws its "
               "maneuvers from [envelope] and [library])", "unit": ""})
    simulation: IntegrationConfig = field(default_factory=IntegrationConfig, metadata={
        "doc": "the time grid, the integrator and what is stored", "unit": ""})
    description: str = field(default="", metadata={
        "doc": "one line saying what the job is (kept in the outputs)", "unit": ""})

    def __post_init__(self) -> None:
        if not isinstance(self.fuzzy, Mapping) or not all(isinstance(v, FuzzyEntry) for v in self.fuzzy.values()):
            object.__setattr__(self, "fuzzy", _fuzzy_entries(self.fuzzy))
        else:
            object.__setattr__(self, "fuzzy", _frozen_map(self.fuzzy))
        for name, cls in (("vehicle", VehicleConfig), ("sampling", SamplingConfig), ("maneuver", ManeuverConfig),
                          ("simulation", IntegrationConfig)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"{name}: expected a {cls.__name__}, got {type(getattr(self, name)).__name__}")
        if not isinstance(self.description, str):
            raise ValueError(f"description: expected a string, got {self.description!r}")
        if isinstance(self.sampling.points, Mapping):
            check_exact_names(self.sampling.points, self.fuzzy, "sampling.points: a table",
                              noun="the fuzzy parameters ", extra_word="not fuzzy")
        clash = [k for k in self.fuzzy if k in self.vehicle.overrides]
        if clash:
            raise ValueError(f"fuzzy.{clash[0]}: also set in vehicle.overrides; give it in one place")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base_dir: str | os.PathLike | None = None) -> "SimulationConfig":
        check_table(d, "config")
        check_keys(d, ("description", "vehicle", "fuzzy", "sampling", "maneuver", "simulation"), "")
        if "fuzzy" not in d:
            raise ValueError("fuzzy: missing section [fuzzy] (the uncertain coefficients)")
        return cls(
            fuzzy=_fuzzy_entries(d["fuzzy"]),
            vehicle=VehicleConfig.from_dict(d.get("vehicle", {}), base_dir=base_dir),
            sampling=SamplingConfig.from_dict(d.get("sampling", {})),
            maneuver=ManeuverConfig.from_dict(d.get("maneuver", {})),
            simulation=IntegrationConfig.from_dict(d.get("simulation", {})),
            description=d.get("description", ""),
        )

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "SimulationConfig":
        """Read a config file; a relative ``vehicle.file`` is taken relative to the config's folder."""
        path = Path(path)
        try:
            return cls.from_dict(read_toml(path), base_dir=path.parent)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def to_dict(self) -> dict:
        d: dict = {"description": self.description} if self.description else {}
        d.update({
            "vehicle": self.vehicle.to_dict(),
            "fuzzy": {name: e.to_value() for name, e in self.fuzzy.items()},
            "sampling": self.sampling.to_dict(),
            "maneuver": self.maneuver.to_dict(),
            "simulation": self.simulation.to_dict(),
        })
        return d

    def to_toml(self, path: str | os.PathLike) -> Path:
        return write_toml(self.to_dict(), path)

    def fuzzy_vector(self, vehicle_values: Mapping[str, Any]) -> FuzzyVector:
        """The fuzzy vector, relative spreads resolved about ``vehicle_values[name]`` (a float)."""
        out = {}
        for name, entry in self.fuzzy.items():
            value = vehicle_values.get(name)
            out[name] = entry.resolve(float(value) if isinstance(value, (int, float)) else None)
        return FuzzyVector(out)
