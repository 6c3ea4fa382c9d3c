"""The one way a config is validated: one exception type, one message form, every message naming its key.

Every config of the package (run, simulation, training, ANFIS) is a frozen dataclass that checks itself with these
helpers in ``__post_init__``/``from_dict``. A failure raises :class:`ConfigError` (a ``ValueError``), whose message is

    <where>: expected <what>, got <value>                     (a value of the wrong type or out of range)
    <where>.<key>: unknown key (valid keys in <where>: a, b)   (a key the section does not have)
    <where>: unknown value 'x' (valid: a, b)                  (a choice outside its set)

``where`` is the dotted path of the key in the TOML file (``tms.epsilon_star``, ``sampling.points``), so the one
line a user sees says where to look.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import fields
from typing import Any, Iterable, Mapping

__all__ = ["ConfigError", "table", "keys", "real", "integer", "string", "boolean", "choice", "exact_names", "one_each",
           "section"]


class ConfigError(ValueError):
    """A config value, key or table that is not valid (the message names its dotted key)."""


def table(value: Any, where: str) -> Mapping[str, Any]:
    """``value`` if it is a table (a mapping)."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a table, got {type(value).__name__} {value!r}")
    return value


def keys(d: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
    """Every key of ``d`` is one of ``allowed`` (the first unknown one is named)."""
    allowed = list(allowed)
    unknown = [k for k in d if k not in allowed]
    if unknown:
        prefix = f"{where}." if where else ""
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key (valid keys{' in ' + where if where else ''}: "
                          f"{', '.join(allowed)})")


def real(value: Any, where: str, *, low: float = -math.inf, high: float = math.inf, low_open: bool = False,
         high_open: bool = False) -> float:
    """A finite real number in [low, high] (an end open with ``low_open``/``high_open``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value}")
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high:
        lb, hb = "(" if low_open else "[", ")" if high_open else "]"
        raise ConfigError(f"{where}: expected a number in {lb}{low:g}, {high:g}{hb}, got {value:g}")
    return value


def integer(value: Any, where: str, *, low: int | None = None) -> int:
    """An integer (not a bool), at least ``low``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigError(f"{where}: expected an integer, got {type(value).__name__} {value!r}")
    if low is not None and value < low:
        raise ConfigError(f"{where}: expected an integer >= {low}, got {value}")
    return int(value)


def string(value: Any, where: str) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: expected a non-empty string, got {value!r}")
    return value


def boolean(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    return value


def choice(value: Any, valid: Iterable[str], where: str) -> str:
    """One of ``valid``."""
    valid = list(valid)
    value = string(value, where)
    if value not in valid:
        raise ConfigError(f"{where}: unknown value {value!r} (valid: {', '.join(valid)})")
    return value


def exact_names(given: Iterable[str], names: Iterable[str], where: str, *, noun: str = "",
                extra_word: str = "unknown") -> None:
    """``given`` holds exactly ``names``: ``<where> must name exactly <noun>[...]; missing [...], unknown [...]``
    (both lists in the order given)."""
    given, names = list(given), list(names)
    missing = [k for k in names if k not in given]
    extra = [k for k in given if k not in names]
    if missing or extra:
        raise ConfigError(f"{where} must name exactly {noun}{names}; missing {missing}, {extra_word} {extra}")


def one_each(values: Any, n: int, where: str, *, per: str, default: Any = None) -> Any:
    """``values`` as a list of exactly ``n`` entries, one per ``per`` (``None``: ``default``):
    ``<where> must give one entry per <per> (<n>), got <len>`` (a ``ValueError``)."""
    if values is None:
        return default
    values = list(values)
    if len(values) != n:
        raise ValueError(f"{where} must give one entry per {per} ({n}), got {len(values)}")
    return values


def section(cls: type, d: Any, where: str) -> Any:
    """``cls(**d)`` for the frozen dataclass ``cls`` of a TOML section: ``d`` a table with only ``cls``'s fields;
    a wrong type deep inside still names the section."""
    table(d, where)
    keys(d, [f.name for f in fields(cls)], where)
    try:
        return cls(**dict(d))
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None
