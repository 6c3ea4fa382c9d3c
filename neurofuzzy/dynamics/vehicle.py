"""An immutable, validated set of named vehicle coefficients, each a float or a (Q,) tensor.

A :class:`Vehicle` with tensor-valued coefficients stands for Q vehicles at once (one per parameter vector of the
set S_p): :func:`neurofuzzy.dynamics.simulate` integrates all of them in one batched call.

Shape:
    every tensor coefficient is ``(batch,)`` float64 on the CPU; all of them share one ``batch`` = Q.

Derivation (``shared/reference/remus100.md``), a = L/2, b = D/2; a given derived value wins over its formula and
the later formulas use it::

    m = (4/3) pi rho a b^2         I_x = (2/5) m b^2        I_y = I_z = (1/5) m (a^2 + b^2)
    W = m g                        B = W                    x_r = x_s = -a        A_r = A_s = 2 S_fin
    e = sqrt(1 - (b/a)^2), alpha0, beta0 -> k1 = alpha0/(2 - alpha0), k2 = beta0/(2 - beta0), k_prime (Lamb)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping, Union

import torch

from neurofuzzy.dynamics.coefficients import COEFFICIENTS, DERIVED, PRIMARY, REMUS100_DEFAULTS

__all__ = ["Vehicle", "Value", "derive", "remus100", "load_vehicle"]

Value = Union[float, torch.Tensor]


def _is_tensor(x: Any) -> bool:
    return isinstance(x, torch.Tensor)


def _fn(name: str):
    """``math.name`` for floats, ``torch.name`` for tensors."""
    mf, tf = getattr(math, name), getattr(torch, name)
    return lambda x: tf(x) if _is_tensor(x) else mf(x)


_sqrt, _log = _fn("sqrt"), _fn("log")


def _as_value(name: str, raw: Any) -> Value:
    """Convert one user value to a float or a 1-D float64 CPU tensor, or raise ValueError naming ``name``."""
    if isinstance(raw, bool) or raw is None or isinstance(raw, (str, bytes, dict)):
        raise ValueError(f"coefficient {name!r}: expected a number or a 1-D sequence of numbers, got {raw!r}")
    if isinstance(raw, (int, float)):
        value: Value = float(raw)
        if not math.isfinite(value):
            raise ValueError(f"coefficient {name!r}: value {value} is not finite")
        return value
    try:
        tensor = torch.as_tensor(raw, dtype=torch.float64).detach().to("cpu")
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"coefficient {name!r}: cannot read {raw!r} as numbers ({exc})") from None
    if tensor.ndim == 0:
        return _as_value(name, float(tensor))
    if tensor.ndim != 1 or tensor.numel() == 0:
        raise ValueError(f"coefficient {name!r}: a tensor value must have shape (Q,) with Q >= 1, "
                         f"got shape {tuple(tensor.shape)}")
    if not bool(torch.isfinite(tensor).all()):
        raise ValueError(f"coefficient {name!r}: tensor value has non-finite entries")
    return tensor.clone()


def _check_range(name: str, value: Value) -> None:
    c = COEFFICIENTS[name]
    lo, hi = (float(value.min()), float(value.max())) if _is_tensor(value) else (value, value)
    if lo < c.low or hi > c.high:
        got = f"{value}" if not _is_tensor(value) else f"values in [{lo}, {hi}]"
        raise ValueError(f"coefficient {name!r} = {got} [{c.unit}] is outside its valid range "
                         f"[{c.low}, {c.high}] ({c.description})")


def _lamb_factors(a: Value, b: Value) -> tuple[Value, Value, Value]:
    """Lamb's k-factors of a prolate spheroid with semi-axes a > b."""
    e = _sqrt(1.0 - (b / a) ** 2)
    log_term = _log((1.0 + e) / (1.0 - e))
    alpha0 = (2.0 * (1.0 - e**2) / e**3) * (0.5 * log_term - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * log_term
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    k_prime = e**4 * (beta0 - alpha0) / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * (beta0 - alpha0)))
    return k1, k2, k_prime


def derive(values: Mapping[str, Value]) -> dict[str, Value]:
    """All coefficients (primary and derived) from the primary ones plus any given derived ones."""
    v = dict(values)
    a, b = v["L"] / 2.0, v["D"] / 2.0
    v.setdefault("m", 4.0 / 3.0 * math.pi * v["rho"] * a * b**2)
    v.setdefault("I_x", 0.4 * v["m"] * b**2)
    v.setdefault("I_y", 0.2 * v["m"] * (a**2 + b**2))
    v.setdefault("I_z", 0.2 * v["m"] * (a**2 + b**2))
    v.setdefault("W", v["m"] * v["g"])
    v.setdefault("B", v["W"])
    v.setdefault("x_r", -a)
    v.setdefault("x_s", -a)
    v.setdefault("A_r", 2.0 * v["S_fin"])
    v.setdefault("A_s", 2.0 * v["S_fin"])
    if not all(k in v for k in ("k1", "k2", "k_prime")):
        ratio = b / a
        if float(ratio.max() if _is_tensor(ratio) else ratio) >= 1.0:
            raise ValueError("coefficients 'k1', 'k2', 'k_prime' are derived for a prolate spheroid and need "
                             "D < L; give them explicitly for this hull")
        for name, value in zip(("k1", "k2", "k_prime"), _lamb_factors(a, b)):
            v.setdefault(name, value)
    return v


@dataclass(frozen=True, eq=False)
class Vehicle:
    """Named coefficients of one vehicle (floats) or of Q vehicles (some (Q,) tensors).

    ``values`` holds what was given: every primary coefficient plus any derived one given explicitly;
    :attr:`coefficients` holds all of them, derived ones computed (see the module docstring).
    """

    name: str
    values: Mapping[str, Value]
    _resolved: Mapping[str, Value] = field(init=False, repr=False)
    _batch: int | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"vehicle name must be a non-empty string, got {self.name!r}")
        unknown = sorted(set(self.values) - set(COEFFICIENTS))
        if unknown:
            raise ValueError(f"unknown coefficient name(s) {unknown}; valid names are {list(COEFFICIENTS)}")
        missing = [n for n in PRIMARY if n not in self.values]
        if missing:
            raise ValueError(f"missing value for coefficient(s) {missing} (vehicle {self.name!r}); every primary "
                             f"coefficient needs a value")
        given = {n: _as_value(n, self.values[n]) for n in COEFFICIENTS if n in self.values}
        sizes = {n: int(x.numel()) for n, x in given.items() if _is_tensor(x)}
        if len(set(sizes.values())) > 1:
            raise ValueError(f"tensor coefficients must share one batch size Q, got {sizes}")
        for n, x in given.items():
            _check_range(n, x)
        resolved = derive(given)
        for n in DERIVED:
            _check_range(n, resolved[n])
        object.__setattr__(self, "values", MappingProxyType(given))
        object.__setattr__(self, "_resolved", MappingProxyType(resolved))
        object.__setattr__(self, "_batch", next(iter(sizes.values())) if sizes else None)

    # --- access
    # -------------------------------------------------------------------------------------------------
    @property
    def coefficients(self) -> Mapping[str, Value]:
        """All coefficients, primary and derived (read-only)."""
        return self._resolved

    def __getitem__(self, name: str) -> Value:
        if name not in self._resolved:
            raise KeyError(f"unknown coefficient {name!r}; valid names are {list(COEFFICIENTS)}")
        return self._resolved[name]

    @property
    def batch_size(self) -> int | None:
        """Q of the tensor coefficients, ``None`` when every coefficient is a float."""
        return self._batch

    def with_overrides(self, **overrides: Any) -> "Vehicle":
        """A new vehicle with some coefficients replaced (floats or (Q,) tensors); derived ones follow."""
        return Vehicle(self.name, {**self.values, **overrides})

    def __repr__(self) -> str:
        batched = [n for n, x in self.values.items() if _is_tensor(x)]
        return f"Vehicle(name={self.name!r}, batch_size={self._batch}, tensor_coefficients={batched})"

    # --- serialisation
    # ------------------------------------------------------------------------------------------
    def to_dict(self, resolved: bool = False) -> dict:
        """``{"name": str, "coefficients": {name: float | list[float]}}``, JSON- and TOML-able.

        With ``resolved=False`` (default) only the given values are written, so the derived coefficients are
        recomputed on reading; ``resolved=True`` writes all of them (they then count as given)."""
        src = self._resolved if resolved else self.values
        coeffs = {n: (x.tolist() if _is_tensor(x) else float(x)) for n, x in src.items()}
        return {"name": self.name, "coefficients": coeffs}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Vehicle":
        """Inverse of :meth:`to_dict`; validates like the constructor."""
        if not isinstance(data, Mapping) or "coefficients" not in data:
            raise ValueError("a vehicle dict needs a 'coefficients' table (and a 'name')")
        extra = sorted(set(data) - {"name", "coefficients"})
        if extra:
            raise ValueError(f"unknown vehicle key(s) {extra}; expected 'name' and 'coefficients'")
        coeffs = data["coefficients"]
        if not isinstance(coeffs, Mapping):
            raise ValueError(f"'coefficients' must be a table of name = value, got {type(coeffs).__name__}")
        return cls(str(data.get("name", "vehicle")), dict(coeffs))

    def save_toml(self, path: str | os.PathLike) -> Path:
        """Write the vehicle as TOML (``name = ...`` and a ``[coefficients]`` table); :func:`load_vehicle`
        reads it back."""
        from neurofuzzy.utils import write_toml

        return write_toml(self.to_dict(), path)


def remus100(**overrides: Any) -> Vehicle:
    """REMUS 100 as in ``shared/reference/remus100.md``; any coefficient (primary or derived, by name) may be
    overridden with a float or a (Q,) tensor, e.g. ``remus100(B=1.01 * remus100()["W"], z_g=torch.tensor(...))``."""
    return Vehicle("remus100", {**REMUS100_DEFAULTS, **overrides})


def load_vehicle(path: str | os.PathLike) -> Vehicle:
    """Read a vehicle TOML file (``name = "..."`` and a ``[coefficients]`` table of every primary coefficient,
    optionally derived ones); unknown names, out-of-range or missing values raise ValueError naming the file and
    the coefficient."""
    from neurofuzzy.utils import read_toml

    data = read_toml(path)
    try:
        return Vehicle.from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
