"""Explicit Runge-Kutta integrators as Butcher tableaus, and their registry.

Controls are held over each step of the time grid (zero-order hold), so the right-hand side ``f(y)`` is
autonomous inside one interval [t_k, t_k+1]; an integrator advances ``y`` across one interval of length ``H``:

- a fixed-step method takes one step of size H: ``y + H sum_i b_i k_i``, ``k_i = f(y + H sum_j a_ij k_j)``;
- an adaptive method (``dopri5``: Dormand-Prince 5(4), error per trajectory, one shared step size for the
  batch, controller h <- h min(5, max(0.2, 0.9 err^(-1/5)))) takes as many sub-steps as its tolerances need
  and lands on t_k+1 exactly, so it still returns states at the requested times.

Registered: ``euler`` (order 1, for illustration), ``rk4`` (classic, order 4), ``rk5`` (Dormand-Prince
5th-order weights, fixed step), ``dopri5`` (adaptive). ``register_integrator(name, integrator)`` adds one.

Shape:
    ``y`` is ``(state, batch)``; ``active`` is ``(batch,)`` bool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Union

import torch

from neurofuzzy.utils.registry import Registry

__all__ = ["ButcherTableau", "FixedStep", "Adaptive", "Integrator", "INTEGRATORS", "register_integrator",
           "get_integrator"]

RHS = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit tableau: ``a`` (lower-triangular rows, row i has i entries), weights ``b``, optional embedded
    weights ``b_err`` (lower order, for error estimates), and the order of ``b``."""

    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    order: int
    b_err: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        s = len(self.b)
        if len(self.a) != s or any(len(row) != i for i, row in enumerate(self.a)):
            raise ValueError(f"tableau rows must have 0, 1, ..., {s - 1} entries, got {[len(r) for r in self.a]}")
        for name, w in (("b", self.b), ("b_err", self.b_err)):
            if w is not None and (len(w) != s or abs(sum(w) - 1.0) > 1e-12):
                raise ValueError(f"tableau weights {name} must have {s} entries summing to 1, got {w}")

    def stages(self, f: RHS, y: torch.Tensor, h) -> list[torch.Tensor]:
        """The stage derivatives k_1..k_s for a step of size ``h``."""
        ks: list[torch.Tensor] = []
        for row in self.a:
            z = y
            for a_ij, k in zip(row, ks):
                if a_ij != 0.0:
                    z = torch.add(z, k, alpha=h * a_ij)
            ks.append(f(z))
        return ks

    @staticmethod
    def combine(y: torch.Tensor, ks: list[torch.Tensor], weights: tuple[float, ...], h) -> torch.Tensor:
        """y + h sum_i w_i k_i."""
        out = y
        for w_i, k in zip(weights, ks):
            if w_i != 0.0:
                out = torch.add(out, k, alpha=h * w_i)
        return out

    def step_rows(self, f: Callable[[tuple], tuple], y: tuple, h) -> tuple:
        """One step on a tuple of ``(batch,)`` rows (``f`` maps rows to rows): the form that ``torch.compile``
        fuses into one pointwise loop."""
        ks: list[tuple] = []
        for row in self.a:
            ks.append(f(self._combine_rows(y, ks, row, h)))
        return self._combine_rows(y, ks, self.b, h)

    @staticmethod
    def _combine_rows(y: tuple, ks: list[tuple], weights, h) -> tuple:
        terms = [(w_i * h, k) for w_i, k in zip(weights, ks) if w_i != 0.0]
        out = []
        for i, y_i in enumerate(y):
            z = y_i
            for c, k in terms:
                z = z + c * k[i]
            out.append(z)
        return tuple(out)


@dataclass(frozen=True)
class FixedStep:
    """One step of an explicit Runge-Kutta method per interval of the time grid."""

    name: str
    tableau: ButcherTableau
    adaptive = False

    @property
    def order(self) -> int:
        return self.tableau.order

    def advance(self, f: RHS, y: torch.Tensor, H) -> torch.Tensor:
        return self.tableau.combine(y, self.tableau.stages(f, y, H), self.tableau.b, H)


@dataclass(frozen=True)
class Adaptive:
    """Embedded-pair adaptive sub-stepping inside each interval (see the module docstring)."""

    name: str
    tableau: ButcherTableau
    rtol: float = 1e-8
    atol: float = 1e-10
    max_substeps: int = 100_000
    adaptive = True

    def __post_init__(self) -> None:
        if self.tableau.b_err is None:
            raise ValueError(f"adaptive integrator {self.name!r} needs a tableau with embedded weights b_err")
        if not (self.rtol > 0 and self.atol > 0):
            raise ValueError(f"rtol and atol must be positive, got rtol={self.rtol}, atol={self.atol}")

    @property
    def order(self) -> int:
        return self.tableau.order

    def error_norm(self, y0, y1, err, active) -> float:
        """max over active trajectories of the RMS of err / (atol + rtol max(|y0|, |y1|)); a non-finite
        trajectory is left to the caller's status check (it does not shrink the step of the others)."""
        scale = self.atol + self.rtol * torch.maximum(y0.abs(), y1.abs())
        e = torch.sqrt(torch.mean((err / scale) ** 2, dim=0))  # (batch,)
        e = torch.where(active & torch.isfinite(e), e, torch.zeros_like(e))
        return float(e.max())

    def advance(self, f: RHS, y: torch.Tensor, H: float, h: float, active: torch.Tensor
                ) -> tuple[torch.Tensor, float, int]:
        """Advance across an interval of length ``H`` starting with step ``h``; returns (y, next h,
        sub-steps)."""
        tb, t, count = self.tableau, 0.0, 0
        h = min(h, H)
        while t < H:
            count += 1
            if count > self.max_substeps:
                raise RuntimeError(f"{self.name}: more than {self.max_substeps} sub-steps in one interval "
                                   f"(step size {h:.3g} s); loosen rtol/atol or check the model")
            last = t + h >= H * (1 - 1e-12)
            step = H - t if last else h
            ks = tb.stages(f, y, step)
            y_new = tb.combine(y, ks, tb.b, step)
            err = tb.combine(torch.zeros_like(y), ks, tuple(p - q for p, q in zip(tb.b, tb.b_err)), step)
            e = self.error_norm(y, y_new, err, active)
            factor = 5.0 if e == 0.0 else min(5.0, max(0.2, 0.9 * e ** (-1.0 / (tb.order))))
            if e <= 1.0:
                t, y = (H if last else t + step), y_new
                # a last step cut short to land on H says little about the step size: keep the larger
                h = max(h, step * factor) if (last and step < h) else step * factor
            else:
                h = step * factor
        return y, h, count


Integrator = Union[FixedStep, Adaptive]

EULER = ButcherTableau(a=((),), b=(1.0,), order=1)
RK4 = ButcherTableau(a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), b=(1 / 6, 1 / 3, 1 / 3, 1 / 6), order=4)
DOPRI5 = ButcherTableau(
    a=((),
       (1 / 5,),
       (3 / 40, 9 / 40),
       (44 / 45, -56 / 15, 32 / 9),
       (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
       (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
       (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)),
    b=(35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
    b_err=(5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40),
    order=5,
)

INTEGRATORS = Registry("integration method", check=lambda v: isinstance(v, (FixedStep, Adaptive)),
                       expected="a FixedStep or Adaptive")


def register_integrator(name: str, integrator: Integrator, *, overwrite: bool = False) -> Integrator:
    """Add ``integrator`` (a :class:`FixedStep` or :class:`Adaptive`) under ``name`` (a taken name raises unless
    ``overwrite``)."""
    return INTEGRATORS.register(name, integrator, overwrite=overwrite)


def get_integrator(method: str | Integrator) -> Integrator:
    """The integrator registered as ``method`` (or ``method`` itself if it is one)."""
    if isinstance(method, (FixedStep, Adaptive)):
        return method
    return INTEGRATORS.get(method)


register_integrator("euler", FixedStep("euler", EULER))
register_integrator("rk4", FixedStep("rk4", RK4))
register_integrator("rk5", FixedStep("rk5", DOPRI5))
register_integrator("dopri5", Adaptive("dopri5", DOPRI5))
assert math.isclose(sum(RK4.b), 1.0)
