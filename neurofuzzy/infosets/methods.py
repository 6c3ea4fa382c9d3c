"""Registry of enclosing-ellipsoid methods: name -> ``f(points (T, Q, n), **kw) -> Ellipsoids``."""

from __future__ import annotations

from typing import Callable

from neurofuzzy.infosets.mintrace import min_trace_ellipsoid
from neurofuzzy.infosets.mvee import mvee
from neurofuzzy.utils.registry import Registry

__all__ = ["ELLIPSOID_METHODS", "register_ellipsoid_method", "get_ellipsoid_method"]

#: built-in methods: minimum volume (Loewner-John) and minimum trace in v-normalised coordinates (eq. 5)
ELLIPSOID_METHODS = Registry("ellipsoid method", check=callable, expected="a callable f(points, **kw)")
ELLIPSOID_METHODS.register("mvee", mvee)
ELLIPSOID_METHODS.register("mintrace", min_trace_ellipsoid)


def register_ellipsoid_method(name: str, fn: Callable, *, overwrite: bool = False) -> Callable:
    """Add ``fn(points (T, Q, n), **kw) -> Ellipsoids`` under ``name`` (a taken name raises unless ``overwrite``)."""
    return ELLIPSOID_METHODS.register(name, fn, overwrite=overwrite)


def get_ellipsoid_method(name: str) -> Callable:
    return ELLIPSOID_METHODS.get(name)
