"""A named, ordered vector of triangular fuzzy numbers: p̃ = ⟨p', p0, p''⟩ ∈ R^{n_p}, the uncertain coefficients of
a vehicle (the paper's tuple ⟨p0, p^I⟩).

The membership of a crisp vector p is the minimum over its components (the min t-norm, the membership of p in the
fuzzy box p̃_1 × … × p̃_{n_p}); its α-cut is the box of the components' α-cuts.

Shape:
    lower, nominal, upper: (param,) float64.   alpha_cut(α): two (param,) tensors.
    membership(p): p (..., param) -> (...).
"""

from __future__ import annotations

from typing import Any, Iterator, Mapping

import torch

from neurofuzzy.fuzzy.membership import triangular_membership
from neurofuzzy.fuzzy.number import TriangularFuzzyNumber, check_alpha
from neurofuzzy.utils.validate import exact_names

__all__ = ["FuzzyVector"]


class FuzzyVector(Mapping[str, TriangularFuzzyNumber]):
    """An immutable ordered mapping ``name -> TriangularFuzzyNumber`` with vectorised α-cuts and membership."""

    def __init__(self, numbers_by_name: Mapping[str, Any]) -> None:
        if not isinstance(numbers_by_name, Mapping):
            raise TypeError(f"FuzzyVector expects a mapping name -> TriangularFuzzyNumber, "
                            f"got {type(numbers_by_name).__name__}")
        if not numbers_by_name:
            raise ValueError("FuzzyVector needs at least one fuzzy parameter")
        items: dict[str, TriangularFuzzyNumber] = {}
        for name, number in numbers_by_name.items():
            if not isinstance(name, str) or not name:
                raise TypeError(f"fuzzy parameter names must be non-empty strings, got {name!r}")
            if isinstance(number, TriangularFuzzyNumber):
                number = number.with_name(name)
            else:
                number = TriangularFuzzyNumber.from_dict(number, name=name)
            items[name] = number
        self._items = items
        self._names = tuple(items)
        cols = [[n.lower, n.nominal, n.upper] for n in items.values()]
        self._table = torch.tensor(cols, dtype=torch.float64)  # (param, 3)

    # ----------------------------------------------------------------- Mapping
    def __getitem__(self, name: str) -> TriangularFuzzyNumber:
        try:
            return self._items[name]
        except KeyError:
            raise KeyError(f"no fuzzy parameter {name!r}; have {list(self._names)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FuzzyVector):
            return NotImplemented
        return self._names == other._names and all(self[k] == other[k] for k in self._names)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}=<{v.lower:g}, {v.nominal:g}, {v.upper:g}>" for k, v in self._items.items())
        return f"FuzzyVector({inner})"

    # ----------------------------------------------------------------- vector views
    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def lower(self) -> torch.Tensor:
        """p', (param,) float64."""
        return self._table[:, 0].clone()

    @property
    def nominal(self) -> torch.Tensor:
        """p0, (param,) float64."""
        return self._table[:, 1].clone()

    @property
    def upper(self) -> torch.Tensor:
        """p'', (param,) float64."""
        return self._table[:, 2].clone()

    def alpha_cut(self, alpha: float) -> tuple[torch.Tensor, torch.Tensor]:
        """The α-cut box: two (param,) float64 tensors (lo, hi), the components' α-cuts."""
        check_alpha(alpha)
        cuts = [n.alpha_cut(alpha) for n in self._items.values()]
        lo = torch.tensor([c[0] for c in cuts], dtype=torch.float64)
        hi = torch.tensor([c[1] for c in cuts], dtype=torch.float64)
        return lo, hi

    def membership(self, p: Any) -> torch.Tensor:
        """μ(p) = min_i μ_i(p_i); p (..., param) -> (...). Computed in p's dtype if floating, else float64."""
        p = torch.as_tensor(p)
        if not p.is_floating_point():
            p = p.to(torch.float64)
        if p.ndim == 0 or p.shape[-1] != len(self):
            raise ValueError(f"membership expects (..., {len(self)}) values for parameters {list(self._names)}, "
                             f"got shape {tuple(p.shape)}")
        table = self._table.to(dtype=p.dtype, device=p.device)
        mu = triangular_membership(p, table[:, 0], table[:, 1], table[:, 2])  # (..., param)
        return mu.amin(dim=-1)

    def nominal_dict(self) -> dict[str, float]:
        return {k: v.nominal for k, v in self._items.items()}

    def select(self, names: Any) -> "FuzzyVector":
        """The sub-vector of the given names, in that order."""
        return FuzzyVector({k: self[k] for k in names})

    # ----------------------------------------------------------------- construction / serialisation
    @classmethod
    def from_relative(cls, nominals: Mapping[str, float],
                      spread: float | tuple[float, float] | Mapping[str, Any] = 0.1) -> "FuzzyVector":
        """⟨p0 − s|p0|, p0, p0 + s|p0|⟩ per name; ``spread`` one value, a ``(down, up)`` pair, or a per-name mapping
        of those (every name needs one)."""
        if not isinstance(nominals, Mapping) or not nominals:
            raise ValueError("from_relative needs a non-empty mapping name -> nominal value")
        if isinstance(spread, Mapping):
            exact_names(spread, nominals, "per-name spread", noun="the parameters ")
            spreads = dict(spread)
        else:
            spreads = {k: spread for k in nominals}
        return cls({k: TriangularFuzzyNumber.from_relative(v, spreads[k], name=k) for k, v in nominals.items()})

    def to_dict(self) -> dict[str, list[float]]:
        """``{name: [lower, nominal, upper]}`` in order (TOML/JSON-able)."""
        return {k: v.to_list() for k, v in self._items.items()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "FuzzyVector":
        """Inverse of :meth:`to_dict`; values may also be ``{lower, nominal, upper}`` tables."""
        if not isinstance(d, Mapping):
            raise TypeError(f"FuzzyVector.from_dict expects a mapping, got {type(d).__name__}")
        return cls(dict(d))
