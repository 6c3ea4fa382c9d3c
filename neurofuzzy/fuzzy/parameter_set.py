"""Parameter sets S_p: Q crisp parameter vectors drawn from a fuzzy vector's α-cut box, the nominal among them.

``parameter_set(fv, method="grid", points=3)`` is the paper's S_p (Q = Π M_i, eq. before (4)); ``"sobol"``, ``"lhs"``
and ``"random"`` draw n samples when a grid is too large (see :mod:`neurofuzzy.fuzzy.samplers`). Every set marks
the row equal to the nominal vector p0 (``nominal_index``), the parameters of the central axis x*(τ).

Shape:
    values: (batch, param) float64.   membership: (batch,).   overrides(): {name: (batch,)}.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch

from neurofuzzy.fuzzy.number import check_alpha
from neurofuzzy.fuzzy.samplers import SAMPLERS
from neurofuzzy.fuzzy.vector import FuzzyVector

__all__ = ["ParameterSet", "parameter_set"]


class ParameterSet:
    """Q parameter vectors for the named fuzzy parameters of ``fuzzy``, with the nominal at ``nominal_index``.

    ``method``, ``alpha``, ``seed``, ``points`` (the per-parameter grid counts actually used, or ``None``) and
    ``n`` record how the set was made. Validated on construction (shapes, finiteness, the nominal row).
    """

    def __init__(self, fuzzy: FuzzyVector, values: Any, nominal_index: int, *, method: str = "custom",
                 alpha: float = 0.0, seed: int | None = None, points: tuple[int, ...] | None = None,
                 n: int | None = None) -> None:
        if not isinstance(fuzzy, FuzzyVector):
            raise TypeError(f"fuzzy must be a FuzzyVector, got {type(fuzzy).__name__}")
        values = torch.as_tensor(values, dtype=torch.float64).detach().cpu().contiguous()
        n_p = len(fuzzy)
        if values.ndim != 2 or values.shape[1] != n_p or values.shape[0] < 1:
            raise ValueError(f"parameter values must have shape (Q >= 1, {n_p}) for {list(fuzzy.names)}, "
                             f"got {tuple(values.shape)}")
        if not torch.isfinite(values).all():
            raise ValueError("parameter values must be finite")
        if isinstance(nominal_index, bool) or not isinstance(nominal_index, (int, np.integer)):
            raise TypeError(f"nominal_index must be an integer, got {nominal_index!r}")
        q = values.shape[0]
        if not 0 <= int(nominal_index) < q:
            raise ValueError(f"nominal_index {nominal_index} is out of range for Q = {q}")
        if not torch.equal(values[int(nominal_index)], fuzzy.nominal):
            raise ValueError(f"row {nominal_index} (the nominal index) is {values[int(nominal_index)].tolist()}, "
                             f"not the nominal vector {fuzzy.nominal.tolist()}")
        self.fuzzy = fuzzy
        self.values = values
        self.nominal_index = int(nominal_index)
        self.method = str(method)
        self.alpha = check_alpha(alpha)
        self.seed = None if seed is None else int(seed)
        self.points = None if points is None else tuple(int(m) for m in points)
        self.n = None if n is None else int(n)
        self.membership = fuzzy.membership(values)  # (batch,)

    # ----------------------------------------------------------------- views
    @property
    def names(self) -> tuple[str, ...]:
        return self.fuzzy.names

    @property
    def nominal(self) -> torch.Tensor:
        """p0, (param,)."""
        return self.values[self.nominal_index].clone()

    def __len__(self) -> int:
        return self.values.shape[0]

    def __repr__(self) -> str:
        return (f"ParameterSet(Q={len(self)}, names={list(self.names)}, method={self.method!r}, "
                f"alpha={self.alpha}, nominal_index={self.nominal_index})")

    def overrides(self) -> dict[str, torch.Tensor]:
        """``{name: (Q,) float64 tensor}``, ready for ``remus100(**ps.overrides())``."""
        return {name: self.values[:, i].clone() for i, name in enumerate(self.names)}

    def subset(self, index: Any) -> "ParameterSet":
        """The rows ``index`` (which must contain the nominal row) as a new set (method kept, marked ``subset``)."""
        index = torch.as_tensor(index, dtype=torch.long).reshape(-1)
        where = torch.nonzero(index == self.nominal_index)
        if where.numel() == 0:
            raise ValueError(f"a subset must keep the nominal row {self.nominal_index}")
        return ParameterSet(self.fuzzy, self.values[index], int(where[0, 0]), method=f"{self.method}:subset",
                            alpha=self.alpha, seed=self.seed, points=None, n=None)

    # ----------------------------------------------------------------- serialisation
    def to_dict(self, tensors: bool = False) -> dict:
        """Plain values (``values`` as nested lists, or as a tensor if ``tensors``); JSON-able unless ``tensors``."""
        d: dict = {
            "names": list(self.names),
            "fuzzy": self.fuzzy.to_dict(),
            "values": self.values.clone() if tensors else self.values.tolist(),
            "nominal_index": self.nominal_index,
            "method": self.method,
            "alpha": self.alpha,
            "seed": self.seed,
            "points": None if self.points is None else list(self.points),
            "n": self.n,
        }
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ParameterSet":
        if not isinstance(d, Mapping):
            raise TypeError(f"ParameterSet.from_dict expects a mapping, got {type(d).__name__}")
        missing = [k for k in ("names", "fuzzy", "values", "nominal_index") if k not in d]
        if missing:
            raise ValueError(f"parameter set: missing keys {missing}")
        fuzzy = FuzzyVector.from_dict(d["fuzzy"])
        if list(fuzzy.names) != list(d["names"]):
            raise ValueError(f"parameter set: names {list(d['names'])} do not match the fuzzy vector's "
                             f"{list(fuzzy.names)}")
        return cls(fuzzy, d["values"], d["nominal_index"], method=d.get("method", "custom"),
                   alpha=d.get("alpha", 0.0), seed=d.get("seed"), points=d.get("points"), n=d.get("n"))


def _check_int(value: Any, what: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def parameter_set(fv: FuzzyVector, method: str = "grid", points: int | Mapping[str, int] = 3, alpha: float = 0.0,
                  max_size: int = 100_000, seed: int = 0, n: int | None = None) -> ParameterSet:
    """Build S_p from the α-cut box of ``fv`` with a registered sampler (``SAMPLERS``).

    ``points`` (grid only): M_i per parameter, one int or ``{name: M_i}``; ``n`` (sobol/lhs/random): number of
    samples, Q = n + 1 with the nominal. A set larger than ``max_size`` is refused with a ``ValueError`` stating Q.
    """
    if not isinstance(fv, FuzzyVector):
        raise TypeError(f"parameter_set expects a FuzzyVector, got {type(fv).__name__}")
    alpha = check_alpha(alpha)
    max_size = _check_int(max_size, "max_size", 1)
    seed = _check_int(seed, "seed", 0)
    values, index, used = SAMPLERS.get(method)(fv, alpha, points=points, n=n, seed=seed, max_size=max_size)
    assert values.shape[0] <= max_size, "a sampler returned more than max_size rows"
    return ParameterSet(fv, values, index, method=method, alpha=alpha, seed=seed, points=used, n=n)
