"""The configuration of ``neurofuzzy run``: the model of the *controlled* vehicle over a maneuver library.

One TOML file, validated before any work (the built-in default is ``neurofuzzy/pipeline/default.toml``)::

    extends = "default"                # optional: start from another config (a file, or "default": the built-in)
    description = "..."
    [vehicle] [fuzzy] [sampling] [simulation]    # as neurofuzzy.data.SimulationConfig (no [maneuver])
    [envelope]                                   # neurofuzzy.dynamics.library.Envelope
    [library] [tube] [tms] [report]              # LibraryConfig, TubeConfig, TMSConfig, ReportConfig below

Every section is a frozen dataclass that checks itself; a bad key, type or range raises ``ValueError`` naming it.
Each field carries its default, meaning and unit (``field(default=..., metadata={"doc": ..., "unit": ...})``): the
dataclasses are the one source of defaults, ``default.toml`` states only the job's choices, and ``docs/config.md``
(``neurofuzzy config --reference``) is generated from them.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

from neurofuzzy.utils.validate import ConfigError, choice, integer, keys, real, section, table
from neurofuzzy.data.config import SimulationConfig
from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.dynamics.library import KINDS, Envelope
from neurofuzzy.pipeline.data_source import DataConfig
from neurofuzzy.utils import read_toml

__all__ = ["RunConfig", "LibraryConfig", "TubeConfig", "TMSConfig", "ReportConfig", "default_config_path", "ts_specs"]

BASELINES = ("arx", "mlp")
OPTIONAL_BASELINES = ("secant",)
TS_FEATURES = ("linear", "physical")


def _counts(d: Any, where: str) -> dict[str, int]:
    table(d, where)
    out = {}
    for kind, n in d.items():
        if kind not in KINDS:
            raise ConfigError(f"{where}.{kind}: unknown maneuver kind (valid: {', '.join(sorted(KINDS))})")  # the key
        out[kind] = integer(n, f"{where}.{kind}", low=0)
    if not sum(out.values()):
        raise ConfigError(f"{where}: draw at least one maneuver")
    return out


@dataclass(frozen=True)
class LibraryConfig:
    """How many maneuvers of each kind each split draws from the envelope, and with which seeds."""

    train: Mapping[str, int] = field(metadata={
        "doc": "training maneuvers per kind (zigzag, turning_circle, depth_heading, speed_change, multisine, prbs, "
               "turn_dive: neurofuzzy.dynamics.library.KINDS), drawn with seeds[0]; each is flown by every vector "
               "of S_p and the candidates are identified on them", "unit": ""})
    validation: Mapping[str, int] = field(metadata={
        "doc": "validation maneuvers per kind, drawn with seeds[1] and flown by the nominal, the 2^n_p vertices of "
               "the support and the holdout_vectors draws; they take part in the selection", "unit": ""})
    test: Mapping[str, int] = field(metadata={
        "doc": "test maneuvers per kind, drawn with seeds[2] and flown by the same vectors as validation; they "
               "report the selected model's figures and never select", "unit": ""})
    seeds: tuple[int, int, int] = field(default=(0, 1, 2), metadata={
        "doc": "seeds of the train, validation and test draws (three different integers)", "unit": ""})
    holdout_vectors: int = field(default=16, metadata={
        "doc": "parameter vectors drawn uniformly from the support (seed vector_seed), none in S_p: with the "
               "nominal they fly the training maneuvers (the holdout_vectors split), and with the nominal and the "
               "vertices the validation and test maneuvers", "unit": ""})
    vector_seed: int = field(default=7, metadata={"doc": "seed of the holdout_vectors draws", "unit": ""})
    store_every: float = field(default=0.1, metadata={
        "doc": "a state is kept every store_every seconds, the commands (and, for checks, the simulator's "
               "actuators) averaged over each interval (a multiple of simulation.step; tms.dt must be a multiple "
               "of it); the closed-loop maneuvers' laws sample the state every tms.dt", "unit": "s"})
    chunk: int = field(default=8, metadata={
        "doc": "maneuvers flown in one batched simulator call (chunk × Q vehicles at once: memory against speed); "
               "also the share of work one torchrun rank takes at a time", "unit": ""})

    def __post_init__(self) -> None:
        for name in ("train", "validation", "test"):
            object.__setattr__(self, name, _counts(getattr(self, name), f"library.{name}"))
        seeds = tuple(integer(s, "library.seeds") for s in self.seeds)
        if len(seeds) != 3 or len(set(seeds)) != 3:
            raise ConfigError(f"library.seeds: give three different seeds (train, validation, test), got {list(seeds)}")
        object.__setattr__(self, "seeds", seeds)
        object.__setattr__(self, "holdout_vectors", integer(self.holdout_vectors, "library.holdout_vectors", low=1))
        object.__setattr__(self, "vector_seed", integer(self.vector_seed, "library.vector_seed"))
        object.__setattr__(self, "store_every", real(self.store_every, "library.store_every", low=0.0, low_open=True))
        object.__setattr__(self, "chunk", integer(self.chunk, "library.chunk", low=1))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["seeds"] = list(self.seeds)
        return {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in d.items()}


@dataclass(frozen=True)
class TubeConfig:
    """D_add of eq. 7 per maneuver: the spread rule ε_add,i = max((k d_i)², floor), or ``tolerances``: the
    admissible error of every state in physical units (m, rad, m/s, rad/s), ε_add,i = tolerance_i²."""

    spread_factor: float = field(default=1.5, metadata={
        "doc": "k of the spread rule ε_add,i = max((k·d_i)², floor), d_i the largest deviation of state i from the "
               "nominal trajectory over the maneuver's ok trajectories and times", "unit": ""})
    floor: float = field(default=1e-4, metadata={
        "doc": "the least ε_add,i of the spread rule (keeps D_add invertible where a state does not spread)",
        "unit": "state unit²"})
    tolerances: Mapping[str, float] | None = field(default=None, metadata={
        "doc": "instead of the spread rule: the admissible error of every one of the 12 states by name "
               "(x y z phi theta psi u v w p q r), ε_add,i = tolerance_i² for every maneuver",
        "unit": "m, rad, m/s, rad/s"})

    def __post_init__(self) -> None:
        real(self.spread_factor, "tube.spread_factor", low=0.0, low_open=True)
        real(self.floor, "tube.floor", low=0.0, low_open=True)
        if self.tolerances is not None:
            table(self.tolerances, "tube.tolerances")
            missing = [s for s in STATE_NAMES if s not in self.tolerances]
            extra = [s for s in self.tolerances if s not in STATE_NAMES]
            if missing or extra:
                raise ConfigError(f"tube.tolerances: give every state {list(STATE_NAMES)} once (missing {missing}, "
                                 f"unknown {extra})")
            object.__setattr__(self, "tolerances", {s: real(self.tolerances[s], f"tube.tolerances.{s}", low=0.0,
                                                            low_open=True) for s in STATE_NAMES})

    def to_dict(self) -> dict:
        d = {"spread_factor": self.spread_factor, "floor": self.floor}
        if self.tolerances is not None:
            d["tolerances"] = dict(self.tolerances)
        return d


def _ts_spec(spec: Any) -> tuple[str, int]:
    """("features", rules) of one ``tms.takagi_sugeno`` entry "features:rules"."""
    text = str(spec)
    features, sep, rules = text.partition(":")
    if not sep or features not in TS_FEATURES or not rules.strip().isdigit() or int(rules) < 1:
        raise ConfigError(f"tms.takagi_sugeno: each entry is \"features:rules\" with features one of "
                          f"{', '.join(TS_FEATURES)} and rules >= 1, got {text!r}")
    return features, int(rules)


def ts_specs(tms: "TMSConfig") -> tuple[tuple[str, int], ...]:
    """The Takagi–Sugeno candidates of a model space as (features, rules)."""
    return tuple(_ts_spec(s) for s in tms.takagi_sugeno)


@dataclass(frozen=True)
class TMSConfig:
    """The candidates of the target model space (Takagi–Sugeno models and the physics-structured fuzzy model) and
    how they are identified."""

    takagi_sugeno: tuple[str, ...] = field(default=("linear:1", "physical:1", "physical:2", "physical:4"), metadata={
        "doc": "the Takagi–Sugeno candidates (eq. 2 read literally: the rules' local affine consequents are the "
               "model), each \"features:rules\": features linear (A ξ + B ā + G p + d) or physical (the products the "
               "vehicle's forces are made of, and the fuzzy parameters' carriers), rules C >= 1 (physical:8 is left "
               "out by default: on the built-in run it was worse than C = 1 on validation and test, 10.7 and 295 "
               "against 1.23 and 4.57, and the longest fit)", "unit": ""})
    rules: tuple[int, ...] = field(default=(1,), metadata={
        "doc": "rule counts C of the physics-structured candidates (nominal physics, the fuzzy parameters' secants, "
               "TSK gains: the top of the scale of complexity; [] for none). Every candidate is fitted and scored; "
               "the complexity principle selects the cheapest adequate one (counted flops per vehicle-step)",
        "unit": ""})
    epsilon_star: float = field(default=0.25, metadata={
        "doc": "ε*, the required ε-level: a candidate is adequate when s = max over w, τ of "
               "(x̂ − x)ᵀ D_add⁻¹ (x̂ − x) ≤ ε* on the train, holdout_vectors and validation splits (eq. 7)",
        "unit": ""})
    dt: float = field(default=0.1, metadata={
        "doc": "Δτ, the model's sample time: one step of the fuzzy model and of the exported predictor (a multiple "
               "of library.store_every)", "unit": "s"})
    substeps: int = field(default=1, metadata={
        "doc": "Runge–Kutta 4 steps of length dt / substeps in one model step", "unit": ""})
    knots: int = field(default=1, metadata={
        "doc": "pieces per side of each support of the piecewise-linear force secants ΔF_i (1: secants through "
               "the support's ends, exact for forces linear in p)", "unit": ""})
    premise_states: tuple[str, ...] = field(default=("u", "theta"), metadata={
        "doc": "the scheduling variables z = h(x) the rules' premises read (at least one state name)",
        "unit": ""})
    ridge: float = field(default=1e-6, metadata={
        "doc": "relative ridge of the consequents' least squares, λ = ridge · mean diag(AᵀA) (0: the "
               "rank-revealing solver)", "unit": ""})
    max_samples: int = field(default=40000, metadata={
        "doc": "one-step samples (x(τ), u(τ), p, x(τ + Δτ)) of the training split used by the fit (a seeded "
               "subsample when there are more)", "unit": ""})
    rule_init: str = field(default="kmeans", metadata={
        "doc": "how the premises' centres and widths start for C > 1: kmeans, fcm (fuzzy c-means) or "
               "subtractive clustering of the scheduling variables", "unit": ""})
    baselines: tuple[str, ...] = field(default=BASELINES, metadata={
        "doc": "baselines scored beside the candidates (the nominal ODE always is), each driven by the commands "
               "through the actuators' lags: secant (the physics-structured candidates' structure without rules, "
               "g = 0: what their rules add) and, tuned on the validation split, arx "
               "(increments linear in the states, actuators, p and physical products; features, frame and ridge "
               "chosen on validation) and mlp (a tanh network of the body-velocity increments with the kinematics "
               "integrated; width and checkpoint chosen on validation)",
        "unit": ""})
    mlp_epochs: int = field(default=60, metadata={
        "doc": "rollout-training epochs of the mlp baseline after its one-step warm start (windows of growing "
               "horizon; the best validated checkpoint is kept)", "unit": ""})
    polish_epochs: int = field(default=30, metadata={
        "doc": "epochs of the eq. 7 polish (Adam on rollout windows, loss fit + polish_lam · tube excess), run "
               "only when a candidate's training ε-level is above ε* after least squares (0: never)",
        "unit": ""})
    polish_lam: float = field(default=10.0, metadata={
        "doc": "λ, the weight of the tube penalty in the polish loss", "unit": ""})
    rules_min_gain: float = field(default=0.02, metadata={
        "doc": "a physics-structured candidate keeps its rules only when they remove at least this share of the "
               "secants' force residual on the training data (its fit's message says how much they remove); "
               "below it the rules do no measurable work and are dropped (g = 0: the secant physics alone, "
               "cheaper to evaluate); 0 keeps them always", "unit": ""})
    refine_epochs: int = field(default=20, metadata={
        "doc": "epochs of the Takagi–Sugeno candidates' refinement on rollout windows under eq. 7's tube penalty, "
               "after their one-step least squares (0: none)", "unit": ""})
    proximity_points: int = field(default=2, metadata={
        "doc": "grid points per parameter searched in each α-cut box for eq. 8's inf and sup (2: the vertices; "
               "3: also the centre and the edge and face midpoints)", "unit": ""})
    proximity_refine: int = field(default=1, metadata={
        "doc": "rounds of compass search after that grid (eq. 8)", "unit": ""})
    dtype: str = field(default="float64", metadata={
        "doc": "floating-point type of the model's rollouts, its scores and the exported predictor "
               "(identification is in float64): float64 (the default: a 600-step float32 rollout carries ~1e-3 "
               "relative rounding in its deviations, which another CPU's kernels change, at about the same cost "
               "here) or float32", "unit": ""})
    workers: int = field(default=0, metadata={
        "doc": "processes that fit the candidates, then the baselines, side by side (each on one torch thread; "
               "0: the usable cores, at most 2; 1: one after the other in this process). Every candidate's fit is "
               "seeded and single-threaded, so the results do not depend on it", "unit": ""})
    threads: int = field(default=1, metadata={
        "doc": "torch threads for the model-space stages (tms, eq. 8, export, report; 0: leave torch's own "
               "setting); the simulation and the information sets choose theirs by the work", "unit": ""})
    seed: int = field(default=0, metadata={
        "doc": "seed of torch for the run, of the fit's subsample and clustering, the polish windows and the mlp",
        "unit": ""})

    def __post_init__(self) -> None:
        rules = tuple(integer(r, "tms.rules", low=1) for r in self.rules)
        if len(set(rules)) != len(rules):
            raise ConfigError(f"tms.rules: give distinct rule counts >= 1, got {list(self.rules)}")
        object.__setattr__(self, "rules", tuple(sorted(rules)))
        specs = tuple(_ts_spec(s) for s in self.takagi_sugeno)
        if len(set(specs)) != len(specs):
            raise ConfigError(f"tms.takagi_sugeno: give each \"features:rules\" once, got {list(self.takagi_sugeno)}")
        object.__setattr__(self, "takagi_sugeno", tuple(f"{f}:{c}" for f, c in specs))
        if not rules and not specs:
            raise ConfigError("the target model space is empty: give tms.rules or tms.takagi_sugeno")
        real(self.epsilon_star, "tms.epsilon_star", low=0.0, low_open=True)
        real(self.dt, "tms.dt", low=0.0, low_open=True)
        integer(self.substeps, "tms.substeps", low=1)
        integer(self.knots, "tms.knots", low=1)
        for s in self.premise_states:
            if s not in STATE_NAMES:
                raise ConfigError(f"tms.premise_states: unknown state {s!r} (valid: {', '.join(STATE_NAMES)})")
        object.__setattr__(self, "premise_states", tuple(self.premise_states))
        real(self.ridge, "tms.ridge", low=0.0)
        integer(self.max_samples, "tms.max_samples", low=100)
        choice(self.rule_init, ("kmeans", "fcm", "subtractive"), "tms.rule_init")
        for b in self.baselines:
            choice(b, BASELINES + OPTIONAL_BASELINES, "tms.baselines")
        object.__setattr__(self, "baselines", tuple(self.baselines))
        integer(self.mlp_epochs, "tms.mlp_epochs", low=1)
        choice(self.dtype, ("float32", "float64"), "tms.dtype")
        integer(self.polish_epochs, "tms.polish_epochs", low=0)
        integer(self.refine_epochs, "tms.refine_epochs", low=0)
        real(self.rules_min_gain, "tms.rules_min_gain", low=0.0, high=1.0)
        integer(self.proximity_points, "tms.proximity_points", low=2)
        integer(self.proximity_refine, "tms.proximity_refine", low=0)
        real(self.polish_lam, "tms.polish_lam", low=0.0)
        integer(self.threads, "tms.threads", low=0)
        integer(self.workers, "tms.workers", low=0)
        integer(self.seed, "tms.seed")

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


@dataclass(frozen=True)
class ReportConfig:
    """What the report's trajectory figure (``trajectories.png``) draws."""

    states: tuple[str, ...] = field(default=("z", "theta", "psi", "u"), metadata={
        "doc": "states drawn, one panel each (state names)", "unit": ""})
    alphas: tuple[float, ...] = field(default=(0.0, 0.5, 1.0), metadata={
        "doc": "α levels of the model's fuzzy tube drawn (each in [0, 1])", "unit": ""})

    def __post_init__(self) -> None:
        for s in self.states:
            if s not in STATE_NAMES:
                raise ConfigError(f"report.states: unknown state {s!r} (valid: {', '.join(STATE_NAMES)})")
        alphas = tuple(sorted({real(a, "report.alphas", low=0.0, high=1.0) for a in self.alphas}))
        if not self.states or not alphas:
            raise ConfigError("report: name at least one state and one α level")
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "alphas", alphas)

    def to_dict(self) -> dict:
        return {"states": list(self.states), "alphas": list(self.alphas)}


_SIM_KEYS = ("description", "vehicle", "fuzzy", "sampling", "simulation")


def default_config_path() -> Path:
    """The built-in default of ``neurofuzzy run`` (REMUS 100, fuzzy coefficients, a maneuver library), shipped
    inside the package."""
    return Path(__file__).resolve().parent / "default.toml"


def _merge(base: dict, over: Mapping[str, Any]) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def _read_with_extends(path: Path, seen: tuple) -> tuple[dict, Path]:
    """The TOML at ``path`` with its ``extends`` chain resolved, and the folder relative paths are read from (the
    first file that names a vehicle file, else the file itself)."""
    if path.resolve() in seen:
        raise ConfigError(f"extends: {path} extends itself (a cycle)")
    data = read_toml(path)
    parent = data.pop("extends", None)
    if parent is None:
        return data, path.parent
    if parent == "single_maneuver":
        raise ConfigError("extends: the single-maneuver pipeline was retired (a model of one maneuver is a curve "
                         "fit); use extends = \"default\" and describe the maneuvers of each split in [library]")
    if not isinstance(parent, str) or not parent:
        raise ConfigError(f"extends: expected a file name or \"default\", got {parent!r}")
    base_path = default_config_path() if parent == "default" else (path.parent / parent)
    if not base_path.is_file():
        raise ConfigError(f"extends: no such config file {base_path}")
    base, base_dir = _read_with_extends(base_path, seen + (path.resolve(),))
    if "file" in data.get("vehicle", {}) or "data" in data:  # its relative paths are this file's
        base_dir = path.parent
    if "vehicle" in data and ("preset" in data["vehicle"] or "file" in data["vehicle"]):
        base.get("vehicle", {}).pop("preset", None)  # a variant's vehicle replaces the base's, not adds to it
        base.get("vehicle", {}).pop("file", None)
    return _merge(base, data), base_dir


@dataclass(frozen=True)
class RunConfig:
    """Everything a maneuver-library run needs (see the module docstring)."""

    simulation: SimulationConfig | None = field(default=None, metadata={
        "doc": "the vehicle, its fuzzy coefficients, the parameter set S_p and the time grid: description, "
               "[vehicle], [fuzzy], [sampling] and [simulation] as in a simulation config (no [maneuver]: the "
               "maneuvers come from [envelope] and [library]); none in a [data] run", "unit": ""})
    envelope: Envelope | None = field(default=None, metadata={
        "doc": "where the identification maneuvers may go: command limits and initial-state ranges (the exported "
               "predictor's own envelope is the range of states and actuators the training flights then visit); "
               "none in a [data] run", "unit": ""})
    library: LibraryConfig | None = field(default=None, metadata={
        "doc": "the maneuvers of each split drawn from the envelope, the held-out parameter vectors, and how the "
               "flights are stored; none in a [data] run", "unit": ""})
    tube: TubeConfig = field(default_factory=TubeConfig, metadata={
        "doc": "D_add of eq. 7, per maneuver: the admissible error of each state", "unit": ""})
    tms: TMSConfig = field(default_factory=TMSConfig, metadata={
        "doc": "the target model space (candidates, baselines), how each is identified and judged, eq. 8",
        "unit": ""})
    report: ReportConfig = field(default_factory=ReportConfig, metadata={
        "doc": "what the report's trajectory figure draws", "unit": ""})
    data: DataConfig | None = field(default=None, metadata={
        "doc": "a run on trajectories from outside (neurofuzzy.pipeline.data_source): the four splits' CSV dataset "
               "folders instead of [vehicle], [fuzzy], [sampling], [simulation], [envelope] and [library]",
        "unit": ""})

    @property
    def description(self) -> str:
        return self.data.description if self.data is not None else self.simulation.description

    def __post_init__(self) -> None:
        if self.data is not None:
            if any(v is not None for v in (self.simulation, self.envelope, self.library)):
                raise ConfigError("data: a [data] run brings its vehicle, fuzzy parameters, maneuvers and time grid "
                                  "in its files; leave out [vehicle], [fuzzy], [sampling], [simulation], [envelope] "
                                  "and [library]")
            if self.tms.rules:
                raise ConfigError("tms.rules: the physics-structured candidates evaluate neurofuzzy's vehicle "
                                  "model, which a [data] run does not have; set tms.rules = [] (its default in a "
                                  "[data] run)")
            if "secant" in self.tms.baselines:
                raise ConfigError("tms.baselines: the secant baseline is the physics-structured structure; a [data] "
                                  "run has no vehicle model for it")
            if not self.tms.takagi_sugeno:
                raise ConfigError("tms.takagi_sugeno: a [data] run's candidates are the Takagi–Sugeno ones; name "
                                  "at least one")
            return
        if self.simulation is None or self.envelope is None or self.library is None:
            raise ConfigError("library: missing section [library] (the maneuvers of each split), or name the "
                              "trajectories of each split in [data]")
        step = self.simulation.simulation.step
        for key, value in (("library.store_every", self.library.store_every), ("tms.dt", self.tms.dt)):
            ratio = value / step
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
                raise ConfigError(f"{key}: {value} s is not a multiple of simulation.step {step} s")
        ratio = self.tms.dt / self.library.store_every
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise ConfigError(f"tms.dt: {self.tms.dt} s is not a multiple of library.store_every "
                             f"{self.library.store_every} s")
        if self.tms.dt > self.simulation.simulation.duration:
            raise ConfigError(f"tms.dt: {self.tms.dt} s is longer than simulation.duration")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base_dir: str | os.PathLike | None = None) -> "RunConfig":
        table(d, "config")
        if "data" in d:
            return cls._from_data_dict(d, base_dir)
        if "library" not in d:
            hint = (" (a single-maneuver config: that pipeline was retired, since a model of one maneuver is a curve "
                    "fit; start from `extends = \"default\"` and describe the maneuvers of each split in [library])"
                    if "maneuver" in d or "holdout" in d or "infosets" in d else "")
            raise ConfigError("library: missing section [library] (the maneuvers of each split)" + hint)
        keys(d, _SIM_KEYS + ("envelope", "library", "tube", "tms", "report"), "")
        sim = SimulationConfig.from_dict({k: v for k, v in d.items() if k in _SIM_KEYS}, base_dir=base_dir)
        env = d.get("envelope", {})
        table(env, "envelope")
        try:
            envelope = Envelope.from_dict(env)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"envelope: {exc}") from None
        return cls(simulation=sim, envelope=envelope, library=section(LibraryConfig, d["library"], "library"),
                   tube=section(TubeConfig, d.get("tube", {}), "tube"),
                   tms=section(TMSConfig, d.get("tms", {}), "tms"),
                   report=section(ReportConfig, d.get("report", {}), "report"))

    @classmethod
    def _from_data_dict(cls, d: Mapping[str, Any], base_dir: str | os.PathLike | None) -> "RunConfig":
        """A [data] run: the data's sections and tube, tms and report (tms.rules [] unless given)."""
        given = [k for k in _SIM_KEYS + ("envelope", "library") if k in d and k != "description"]
        if given:
            raise ConfigError(f"{given[0]}: a [data] run brings its vehicle, fuzzy parameters, maneuvers and time "
                              f"grid in its files; leave out [vehicle], [fuzzy], [sampling], [simulation], "
                              f"[envelope] and [library]")
        keys(d, ("description", "data", "tube", "tms", "report"), "")
        tms = dict(table(d.get("tms", {}), "tms"))
        tms.setdefault("rules", [])
        return cls(data=DataConfig.from_dict(d["data"], base_dir, str(d.get("description", ""))),
                   tube=section(TubeConfig, d.get("tube", {}), "tube"), tms=section(TMSConfig, tms, "tms"),
                   report=section(ReportConfig, d.get("report", {}), "report"))

    @classmethod
    def from_toml(cls, path: str | os.PathLike | None = None) -> "RunConfig":
        """Read ``path`` (the built-in default when None), ``extends`` resolved; errors name the file and key."""
        path = Path(path) if path is not None else default_config_path()
        try:
            data, base_dir = _read_with_extends(path, ())
            return cls.from_dict(data, base_dir=base_dir)
        except ValueError as exc:  # name the file once (read_toml's own errors already start with it)
            text = str(exc)
            raise ConfigError(text if text.startswith(f"{path}:") else f"{path}: {text}") from None

    def to_dict(self) -> dict:
        if self.data is not None:
            data = self.data.to_dict()
            return {"description": data.pop("description"), "data": data, "tube": self.tube.to_dict(),
                    "tms": self.tms.to_dict(), "report": self.report.to_dict()}
        sim = self.simulation.to_dict()
        sim.pop("maneuver", None)
        return {**sim, "envelope": self.envelope.to_dict(), "library": self.library.to_dict(),
                "tube": self.tube.to_dict(), "tms": self.tms.to_dict(), "report": self.report.to_dict()}

    def to_toml(self, path: str | os.PathLike) -> Path:
        """Write the config as TOML (``from_toml`` reads it back to the same fingerprint)."""
        from neurofuzzy.utils import write_toml

        return write_toml(self.to_dict(), path)

    def fingerprint(self) -> str:
        blob = json.dumps(self.to_dict(), sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]
