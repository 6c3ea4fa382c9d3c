"""One registry for every pluggable family (integrators, maneuvers, maneuver kinds, samplers, ellipsoid methods,
membership functions, t-norms, rule-base initialisers).

    INTEGRATORS = Registry("integration method", check=lambda v: isinstance(v, (FixedStep, Adaptive)),
                           expected="a FixedStep or Adaptive")
    INTEGRATORS.register("rk4", RK4)              # or @INTEGRATORS.register("rk4") on a function or class
    INTEGRATORS.get("rk5")   # ValueError: unknown integration method 'rk5'; valid: dopri5, euler, rk4

One policy for duplicates: registering a name that is taken raises ``ValueError`` unless ``overwrite=True``. A
registry is
a read-only :class:`~collections.abc.Mapping` (``name in R``, ``sorted(R)``, ``R[name]``); an unknown name raises
:class:`UnknownNameError`, a ``ValueError`` and ``KeyError`` whose message lists the valid names.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Callable, Iterator, TypeVar

__all__ = ["Registry", "UnknownNameError"]

T = TypeVar("T")


class UnknownNameError(ValueError, KeyError):
    """A name that is not in a registry (a ValueError for callers, a KeyError for Mapping semantics)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class Registry(Mapping):
    """Name -> implementation, with one duplicate policy and errors that list the valid names."""

    def __init__(self, kind: str, *, check: Callable[[Any], bool] | None = None, expected: str = "",
                 aliases: Callable[[str], str] | None = None) -> None:
        self.kind = kind
        self._check, self._expected = check, expected
        self._alias = aliases
        self._items: dict[str, Any] = {}

    def register(self, name: str, obj: Any = None, *, overwrite: bool = False) -> Any:
        """Add ``obj`` under ``name`` and return it; without ``obj``, a decorator that does so."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.kind} name must be a non-empty string, got {name!r}")

        def add(value: Any) -> Any:
            if self._check is not None and not self._check(value):
                raise TypeError(f"{self.kind} {name!r}: expected {self._expected or 'a valid implementation'}, "
                                f"got {type(value).__name__}")
            if name in self._items and not overwrite:
                raise ValueError(f"{self.kind} {name!r} is already registered (pass overwrite=True to replace it)")
            self._items[name] = value
            return value

        return add if obj is None else add(obj)

    def unregister(self, name: str) -> Any:
        """Remove ``name`` (an unknown name raises) and return what was registered."""
        return self._items.pop(self.key(name))

    def key(self, name: Any) -> str:
        """The registered name ``name`` stands for (after the registry's aliases), or UnknownNameError."""
        if isinstance(name, str):
            if name in self._items:
                return name
            if self._alias is not None and self._alias(name) in self._items:
                return self._alias(name)
        raise UnknownNameError(f"unknown {self.kind} {name!r}; valid: {', '.join(sorted(self._items))}")

    def get(self, name: Any, default: Any = None) -> Any:  # noqa: D417 - Mapping.get's signature, strict
        """The implementation registered as ``name`` (an unknown name raises, whatever ``default``)."""
        return self._items[self.key(name)]

    def __getitem__(self, name: str) -> Any:
        return self._items[self.key(name)]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._items)})"
