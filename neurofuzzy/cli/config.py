"""``neurofuzzy config --reference | --default | --check FILE.toml``: the run config explained by the code itself.

Every key of a config is a field of a frozen dataclass, and its meaning and unit live beside its default as the
field's metadata, ``field(default=..., metadata={"doc": ..., "unit": ...})`` (optional ``"key"``: how the key is
spelled in TOML when that differs from the field's name; ``"type"``: its TOML type when the annotation says less).
From them:

- :func:`reference_markdown` writes every section, key, type, default, unit and meaning as Markdown tables
  (``docs/config.md`` is its output, and a test keeps it so);
- :func:`default_toml` writes the built-in run config (``neurofuzzy/pipeline/default.toml`` over the dataclass
  defaults) as complete TOML, every key with its value, which :meth:`RunConfig.from_toml` reads back to the same
  fingerprint;
- :func:`check_config` validates a run config or a simulation config and says so in one line.

:func:`sections` lists the tables of a config file and the dataclass behind each.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import types
import typing
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Any, Mapping

__all__ = ["register", "run", "Section", "sections", "reference_markdown", "default_toml", "check_config",
           "is_run_config", "toml_value"]


@dataclass(frozen=True)
class Section:
    """One table of a config file: its TOML name (``""``: the top level), the dataclass whose fields are its keys,
    and where it sits (``path``: attribute names from a :class:`RunConfig`; ``None``: not part of a run config)."""

    table: str
    cls: type
    path: tuple[str, ...] | None
    owner: tuple[type, str]  # the dataclass field that holds the section: its doc heads the section


def sections() -> tuple[Section, ...]:
    """The tables of a config file in the order of the reference (imported on call: they belong to the stages)."""
    from neurofuzzy.data.config import (FuzzyEntry, IntegrationConfig, ManeuverConfig, SamplingConfig,
                                        SimulationConfig, VehicleConfig)
    from neurofuzzy.dynamics.library import Envelope
    from neurofuzzy.pipeline.config import LibraryConfig, ReportConfig, RunConfig, TMSConfig, TubeConfig
    from neurofuzzy.pipeline.data_source import DataConfig

    return (
        Section("vehicle", VehicleConfig, ("simulation", "vehicle"), (SimulationConfig, "vehicle")),
        Section("fuzzy", FuzzyEntry, ("simulation", "fuzzy"), (SimulationConfig, "fuzzy")),
        Section("sampling", SamplingConfig, ("simulation", "sampling"), (SimulationConfig, "sampling")),
        Section("simulation", IntegrationConfig, ("simulation", "simulation"), (SimulationConfig, "simulation")),
        Section("envelope", Envelope, ("envelope",), (RunConfig, "envelope")),
        Section("library", LibraryConfig, ("library",), (RunConfig, "library")),
        Section("tube", TubeConfig, ("tube",), (RunConfig, "tube")),
        Section("tms", TMSConfig, ("tms",), (RunConfig, "tms")),
        Section("report", ReportConfig, ("report",), (RunConfig, "report")),
        Section("data", DataConfig, None, (RunConfig, "data")),
        Section("maneuver", ManeuverConfig, None, (SimulationConfig, "maneuver")),
    )


#: the one top-level key that is not a dataclass field: it is resolved while the file is read
EXTENDS_DOC = ("start from another run config and change some of its keys: a file name (relative to this file) or "
               "\"default\" (the built-in run); tables merge key by key, and a [vehicle] that names a preset or a "
               "file replaces the base's vehicle")


# ------------------------------------------------------------------------------------------------ TOML values
_BARE = re.compile(r"[A-Za-z0-9_-]+")


def toml_value(value: Any) -> str:
    """``value`` as a TOML value on one line (tables inline); None has no TOML form and raises ``ValueError``."""
    from neurofuzzy.data.config import FuzzyEntry

    if isinstance(value, FuzzyEntry):
        value = value.to_value()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                         ("inf" if value > 0 else "-inf"))
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {toml_value(v)}" for k, v in value.items()) + " }"
    raise ValueError(f"no TOML form for {value!r} ({type(value).__name__}); expected a number, string, boolean, "
                     "list or table")


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else json.dumps(k, ensure_ascii=False)


# ------------------------------------------------------------------------------------------------ the reference
def _doc(f: dataclasses.Field) -> tuple[str, str]:
    """The field's (meaning, unit); a field without them is a bug the reference test names."""
    return f.metadata["doc"], f.metadata["unit"]


_WORDS = {float: "float", int: "integer", str: "string", bool: "boolean", Any: "value"}


def _type_words(tp: Any, plural: bool = False) -> str:
    """A type annotation in TOML words: ``tuple[int, ...]`` -> list of integers, ``Mapping[str, float]`` -> table
    of floats, ``X | None`` -> X (optional)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        words = " or ".join(_type_words(a, plural) for a in rest)
        return words + (" (optional)" if len(rest) < len(args) else "")
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return "list of " + _type_words(args[0], plural=True)
        return "[" + ", ".join(_type_words(a) for a in args) + "]"
    if origin is not None and issubclass(origin, Mapping):
        inner = args[1] if len(args) == 2 else Any
        return "table" if inner is Any or dataclasses.is_dataclass(inner) else "table of " + _type_words(inner, True)
    if dataclasses.is_dataclass(tp):
        return "table"
    word = _WORDS.get(tp, getattr(tp, "__name__", str(tp)))
    return word + "s" if plural else word


def _default(f: dataclasses.Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def _shown(value: Any) -> str:
    if value is MISSING:
        return "required"
    if value is None:
        return "unset"
    return f"`{toml_value(value)}`"


def _plain(value: Any) -> Any:
    """Tuples as lists, mappings as dicts: a value as TOML reads it back, for comparisons."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _at(cfg: Any, path: tuple[str, ...]) -> Any:
    for name in path:
        cfg = getattr(cfg, name)
    return cfg


def _rows(section: Section, builtin: Any) -> list[str]:
    hints = typing.get_type_hints(section.cls)
    instance = None if builtin is None or section.path is None or section.table == "fuzzy" else \
        _at(builtin, section.path)
    rows = []
    for f in dataclasses.fields(section.cls):
        text, unit = _doc(f)
        key = f.metadata.get("key", f.name)
        kind = f.metadata.get("type") or _type_words(hints[f.name])
        default = _default(f)
        ours = "" if instance is None or _plain(getattr(instance, f.name)) == _plain(default) else \
            _shown(getattr(instance, f.name))
        cells = [f"`{key}`", kind, _shown(default), unit or "–", text] + ([ours] if builtin is not None else [])
        rows.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return rows


def _section_markdown(section: Section, builtin: Any) -> list[str]:
    owner_cls, owner_field = section.owner
    field = {f.name: f for f in dataclasses.fields(owner_cls)}[owner_field]
    name = f"{section.cls.__module__}.{section.cls.__qualname__}"
    text = _doc(field)[0]
    out = [f"## `[{section.table}]`", "", f"{text[0].upper()}{text[1:]}. Keys: the fields of `{name}`."]
    if section.table == "fuzzy":
        out += ["", "Each key of `[fuzzy]` is a coefficient's name and its value one fuzzy number, e.g. "
                "`z_g = [0.016, 0.02, 0.024]` or `C_d = { spread = 0.15 }`."]
    head = ["key", "type", "default", "unit", "meaning"] + (["built-in run"] if builtin is not None else [])
    out += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return out + _rows(section, builtin) + [""]


def reference_markdown() -> str:
    """The config reference (``docs/config.md``): every section, key, type, default, unit and meaning, read from
    the dataclasses' field metadata; the column "built-in run" gives the value of ``neurofuzzy run`` without a
    config where it differs from the default."""
    from neurofuzzy.data.config import SimulationConfig
    from neurofuzzy.pipeline.config import RunConfig

    builtin = RunConfig.from_toml()
    desc = {f.name: f for f in dataclasses.fields(SimulationConfig)}["description"]
    top = [f"| `extends` | string | unset | – | {_cell(EXTENDS_DOC)} | |",
           f"| `description` | string | `\"\"` | – | {_cell(_doc(desc)[0])} | {_cell(_shown(builtin.simulation.description))} |"]
    lines = [
        "<!-- Generated by `neurofuzzy config --reference` (neurofuzzy/cli/config.py) from the field metadata of the",
        "     config dataclasses; do not edit: tests/test_config_reference.py fails when this file differs. -->",
        "# Configuration reference",
        "",
        "`neurofuzzy run [CONFIG.toml]` reads one TOML file of the tables below; without CONFIG it runs the built-in",
        "job, `neurofuzzy/pipeline/default.toml`, which states only its own choices: every key it leaves out takes",
        "the default of this reference. `neurofuzzy config --default` prints that job with every key resolved,",
        "`neurofuzzy config --check FILE.toml` validates a file in one line. `neurofuzzy simulate` reads a",
        "simulation config (the same `[vehicle]`, `[fuzzy]`, `[sampling]`, `[simulation]` and a `[maneuver]`) or a",
        "run config (it then flies one training maneuver of the library).",
        "",
        "Every table is a frozen dataclass that checks itself: an unknown key, a wrong type or a value out of range",
        "stops the command before any work with one line naming the key. \"required\": the key has no default;",
        "\"unset\": the key is optional and absent by default. Units: SI (m, s, rad, m/s, rad/s), with the",
        "exceptions named (deg, rpm); – marks a count, a pure number or a name.",
        "",
        "## Top level",
        "",
        "| key | type | default | unit | meaning | built-in run |",
        "|---|---|---|---|---|---|",
        *top,
        "",
    ]
    for section in sections():
        lines += _section_markdown(section, builtin if section.path is not None else None)
    return "\n".join(lines).rstrip("\n") + "\n"


# ------------------------------------------------------------------------------------------------ --default
def _toml_table(section: Section, value: Any) -> list[str]:
    out = [f"[{section.table}]"]
    if section.table == "fuzzy":
        return out + [f"{_key(name)} = {toml_value(entry)}" for name, entry in value.items()]
    for f in dataclasses.fields(section.cls):
        v = getattr(value, f.name)
        unit = f.metadata.get("unit", "")
        if v is None:
            out.append(f"# {f.name}: unset")
            continue
        line = f"{f.name} = {toml_value(v)}"
        out.append(line + (f"  # {unit}" if unit else ""))
    return out


def default_toml(cfg: Any = None) -> str:
    """``cfg`` (default: the built-in run config) as complete TOML: every key of every table with its value (an
    unset optional key as a comment), units as comments. ``RunConfig.from_toml`` reads it to the same
    fingerprint."""
    from neurofuzzy.pipeline.config import RunConfig

    what = ("The built-in run config of `neurofuzzy run` (neurofuzzy/pipeline/default.toml over the dataclass "
            "defaults)" if cfg is None else "A run config")
    cfg = RunConfig.from_toml() if cfg is None else cfg
    lines = [f"# {what},", f"# every key resolved (docs/config.md says what each means). Fingerprint {cfg.fingerprint()}.",
             f"description = {toml_value(cfg.simulation.description)}", ""]
    for section in sections():
        if section.path is not None:
            lines += _toml_table(section, _at(cfg, section.path)) + [""]
    return "\n".join(lines).rstrip("\n") + "\n"


# ------------------------------------------------------------------------------------------------ --check
def is_run_config(data: Mapping[str, Any]) -> bool:
    """A TOML table read from a file is a run config when it names ``extends``, ``library``, ``envelope`` or
    ``data``; else it is read as a simulation config."""
    return any(k in data for k in ("extends", "library", "envelope", "data"))


SPLIT_KEYS = ("train", "holdout_vectors", "validation", "test")


def check_config(path: str | Path) -> str:
    """Validate the run config or simulation config at ``path`` (the parameter set is built too, so a relative
    spread about a coefficient the vehicle lacks fails here); one line saying what it is. Errors: ``ValueError``
    naming the file and the key."""
    from neurofuzzy.data import SimulationConfig
    from neurofuzzy.data.simulate import build_fuzzy, build_parameter_set, build_vehicle
    from neurofuzzy.pipeline.config import RunConfig
    from neurofuzzy.utils import read_toml

    path = Path(path)
    if is_run_config(read_toml(path)):
        cfg = RunConfig.from_toml(path)
        if cfg.data is not None:
            return (f"{path}: a valid run config on data (fingerprint {cfg.fingerprint()}): the splits' CSV folders "
                    + ", ".join(f"{k} {v}" for k, v in cfg.data.to_dict().items() if k in SPLIT_KEYS)
                    + f", candidates {', '.join(cfg.tms.takagi_sugeno)}, ε* = {cfg.tms.epsilon_star:g}")
        sim, lib = cfg.simulation, cfg.library
        what = (f"a valid run config (fingerprint {cfg.fingerprint()}): Q = {{q}} parameter vectors, "
                f"{sum(lib.train.values())} training / {sum(lib.validation.values())} validation / "
                f"{sum(lib.test.values())} test maneuvers of {sim.simulation.duration:g} s, candidates C = "
                f"{', '.join(map(str, cfg.tms.rules))}, ε* = {cfg.tms.epsilon_star:g}")
    else:
        sim = SimulationConfig.from_toml(path)
        what = (f"a valid simulation config: Q = {{q}} parameter vectors, maneuver {sim.maneuver.name}, "
                f"N = {sim.simulation.steps} steps of h = {sim.simulation.step:g} s")
    try:
        q = len(build_parameter_set(sim, build_fuzzy(sim, build_vehicle(sim.vehicle))))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return f"{path}: {what.format(q=q)}"


# ------------------------------------------------------------------------------------------------ the command
def register(subparsers) -> None:
    p = subparsers.add_parser(
        "config",
        help="explain, print or check run configs (the reference of every key, the built-in TOML)",
        description="Print the config reference (every section, key, type, default, unit and meaning, as in "
                    "docs/config.md), the built-in run config as complete TOML, or check a config file.",
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--reference", action="store_true", help="print the config reference (Markdown)")
    what.add_argument("--default", action="store_true",
                      help="print the built-in run config as complete TOML (every key with its value)")
    what.add_argument("--check", metavar="FILE.toml", help="validate a run or simulation config; one line")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.reference:
        print(reference_markdown(), end="")
    elif args.default:
        print(default_toml(), end="")
    else:
        print(check_config(args.check))
    return 0
