"""Fuzzy proximity of the model's and the inclusion's outputs (eq. 8), by Zadeh's extension principle.

The distance of the two outputs for one parameter vector p over the whole horizon (the ∧ over τ = 0..N of eq. 8
read as "at every time") is r(p) = max_τ (x̂(τ; p) − x(τ; p))ᵀ D_add⁻¹ (x̂(τ; p) − x(τ; p)), the s_w of the
ε-level. The fuzzy parameter p̃ (membership μ(p) = min_i μ_{p̃_i}(p_i)) maps to the fuzzy proximity Ẽ with

    μ_Ẽ(y) = sup { μ(p) : r(p) = y },

whose α-cut is [min, max] of r over the α-cut of p̃ (r continuous, α-cuts connected).
:func:`proximity_by_extension` computes those ranges by searching each α-cut box (what the maneuver-library run
reports; every cut is searched, none is empty). Adequacy is read off μ_Ẽ as the degrees of the statement
"Ẽ ≤ ε*":

    necessity   N = 1 − sup{α : max Ẽ_α > ε*}   (1: within ε* on the whole support; 0: not even at the nominal)
    possibility Π = sup{α : min Ẽ_α ≤ ε*}

evaluated on the given α grid, conservatively (the sup is rounded up to the next grid α).

Shape:
    distance(P (batch, param)) -> (batch,);  alphas, lower, upper (alpha,)
"""

from __future__ import annotations

from dataclasses import dataclass


__all__ = ["DEFAULT_ALPHAS", "FuzzyProximity", "proximity_by_extension", "degrees"]

DEFAULT_ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class FuzzyProximity:
    alphas: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    necessity: float
    possibility: float

    def to_dict(self) -> dict:
        return {"alphas": list(self.alphas), "lower": list(self.lower), "upper": list(self.upper),
                "necessity": self.necessity, "possibility": self.possibility}

    @classmethod
    def from_dict(cls, d: dict) -> "FuzzyProximity":
        return cls(tuple(d["alphas"]), tuple(d["lower"]), tuple(d["upper"]), float(d["necessity"]),
                   float(d["possibility"]))


def degrees(alphas: tuple[float, ...], lower: list[float], upper: list[float], epsilon_star: float
            ) -> tuple[float, float]:
    """(necessity, possibility) of "Ẽ ≤ ε*" from the α-cuts [lower, upper] (NaN lower: an unknown cut, whose upper
    is a nesting bound), on the α grid, conservatively (see the module docstring)."""
    above = [a for a, h in zip(alphas, upper) if h > epsilon_star]
    # a cut is possibly within ε* if its smallest distance is, or if its (bound on the) largest already is: Π ≥ N
    below = [a for a, low, b in zip(alphas, lower, upper)
             if (low == low and low <= epsilon_star) or b <= epsilon_star]
    # on the grid the sup lies in [max(above), next α): take the next α (conservative)
    nxt = [a for a in alphas if above and a > max(above)]
    necessity = 1.0 if not above else (1.0 - min(nxt) if nxt else 0.0)
    return float(necessity), float(max(below)) if below else 0.0


def proximity_by_extension(distance, fuzzy, epsilon_star: float, alphas: tuple[float, ...] = DEFAULT_ALPHAS, *,
                           points: int = 3, refine: int = 2) -> FuzzyProximity:
    """Eq. 8 by Zadeh's extension principle: the α-cuts of Ẽ = r(p̃) are the ranges of the distance
    ``distance(P (batch, param)) -> (batch,)`` over each α-cut box of the fuzzy vector ``fuzzy``, searched by
    :func:`neurofuzzy.fuzzy.extend` (the 3^n grid of each box — vertices, centre, edge and face midpoints — then a
    pattern search for the min and the max); no cut is empty."""
    from neurofuzzy.fuzzy import extend

    a, lo, hi = extend(distance, fuzzy, alphas, points=points, refine=refine)
    alphas_t = tuple(float(v) for v in a)
    lower, upper = [float(v) for v in lo], [float(v) for v in hi]
    necessity, possibility = degrees(alphas_t, lower, upper, epsilon_star)
    return FuzzyProximity(alphas_t, tuple(lower), tuple(upper), necessity, possibility)
