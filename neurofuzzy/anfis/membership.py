"""Membership functions: a registry of ``nn.Module`` banks, MATLAB's set, in the log domain.

Each module holds a *bank* of membership functions of one family, every parameter a tensor of the bank's ``shape``
(for example ``(mfs,)`` for a grid partition's table, ``(rules, inputs)`` for clustered rules), and maps an input
that broadcasts against that shape to the **log**-membership log μ(x) (so products of many memberships never
underflow); :meth:`MembershipFunction.membership` gives μ itself. Parameters are stored unconstrained
(:mod:`neurofuzzy.anfis.constraints`): widths stay positive and corners ordered under any gradient step.
:meth:`~MembershipFunction.natural` returns MATLAB's parameters, in MATLAB's order.

Families (MATLAB's names and parameter order; s(t) = 2t² for t ≤ ½, 1 − 2(1 − t)² for t ≥ ½, t clamped to [0, 1]):

================  ======================  ==========================================================================
name              parameters              μ(x)
================  ======================  ==========================================================================
``trimf``         a ≤ b ≤ c               max(min((x − a)/(b − a), (c − x)/(c − b)), 0)
``trapmf``        a ≤ b ≤ c ≤ d           max(min((x − a)/(b − a), 1, (d − x)/(d − c)), 0)
``gbellmf``       a > 0, b > 0, c         1 / (1 + |(x − c)/a|^(2b))
``gaussmf``       σ > 0, c                exp(−(x − c)² / (2σ²))
``gauss2mf``      σ₁, c₁ ≤ c₂, σ₂         exp(−(x − c₁)²/(2σ₁²)) left of c₁, 1 on [c₁, c₂], exp(−(x − c₂)²/(2σ₂²)) right
``sigmf``         a, c                    1 / (1 + exp(−a(x − c)))
``dsigmf``        a₁, c₁, a₂, c₂          max(sig(a₁(x − c₁)) − sig(a₂(x − c₂)), 0)
``psigmf``        a₁, c₁, a₂, c₂          sig(a₁(x − c₁)) · sig(a₂(x − c₂))
``smf``           a ≤ b                   s((x − a)/(b − a))            (0 left of a, 1 right of b)
``zmf``           a ≤ b                   s((b − x)/(b − a))            (1 left of a, 0 right of b)
``pimf``          a ≤ b ≤ c ≤ d           smf(x; a, b) · zmf(x; c, d)
================  ======================  ==========================================================================

Families with a closed-form log (gbellmf, gaussmf, gauss2mf, sigmf, psigmf) are computed in the log domain exactly;
the others compute μ and take log(max(μ, tiny)), tiny the dtype's smallest normal number, so a zero membership is a
very small finite log, never −∞ (a rule base whose every rule is at zero gives equal normalised strengths, not 0/0).

Every family can be placed from centres and half-widths (:meth:`~MembershipFunction.init_from_centres`): the MF peaks
(or is centred) at c and crosses ½ at c ± h, which is how grid partitions and clusters initialise premises.

Shape:
    parameters: ``shape`` (e.g. ``(mfs,)`` or ``(rules, inputs)``); input: any shape that broadcasts against it,
    e.g. ``(batch, mfs)`` or ``(batch, 1, inputs)``; output: the broadcast shape.
"""

from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple, Type

import torch

from neurofuzzy.utils.registry import Registry
from torch import Tensor, nn
import torch.nn.functional as F

from neurofuzzy.anfis.constraints import MIN_WIDTH, inverse_positive, positive, width

__all__ = [
    "MembershipFunction", "MEMBERSHIP_FUNCTIONS", "register_membership", "get_membership",
    "TriMF", "TrapMF", "GBellMF", "GaussMF", "Gauss2MF", "SigMF", "DSigMF", "PSigMF", "SMF", "ZMF", "PiMF",
]


def _tiny(t: Tensor) -> float:
    """The smallest normal number of t's dtype (``torch.finfo`` is not scriptable)."""
    if t.dtype == torch.float64:
        return 2.2250738585072014e-308
    if t.dtype == torch.float16:
        return 6.103515625e-05
    return 1.1754943508222875e-38  # float32 and bfloat16


def _log_clamped(mu: Tensor) -> Tensor:
    """log(max(μ, tiny)): finite for μ = 0."""
    return torch.log(mu.clamp_min(_tiny(mu)))


def _ramp(num: Tensor, den: Tensor) -> Tensor:
    """clamp(num / den, 0, 1) with den ≥ 0 allowed to be 0 (a vertical edge): never 0/0."""
    return (num / den.clamp_min(_tiny(den))).clamp(0.0, 1.0)


def _s_curve(t: Tensor) -> Tensor:
    """MATLAB's spline s(t) for t in [0, 1]: 2t² below ½, 1 − 2(1 − t)² above."""
    return torch.where(t <= 0.5, 2.0 * t * t, 1.0 - 2.0 * (1.0 - t) * (1.0 - t))


class MembershipFunction(nn.Module):
    """A bank of membership functions of one family; ``forward`` returns log μ.

    Subclasses set ``PARAMS`` (MATLAB's parameter names, in order), ``RAW`` (the stored unconstrained parameters),
    and implement ``forward``, ``natural``, ``_raw_from_natural`` and ``_natural_from_centres``.

    Args:
        shape: the bank's shape, e.g. ``(mfs,)`` or ``(rules, inputs)``.
        device, dtype: as for ``nn.Linear``.
    """

    PARAMS: Tuple[str, ...] = ()
    RAW: Tuple[str, ...] = ()

    def __init__(self, shape: Sequence[int] = (1,), *, device=None, dtype=None) -> None:
        super().__init__()
        self.shape = tuple(int(s) for s in shape)
        for name in self.RAW:
            self.register_parameter(name, nn.Parameter(torch.empty(self.shape, device=device, dtype=dtype)))
        self.reset_parameters()

    # ---- Python-side helpers (not scripted) ---------------------------------------------------------------------
    def reset_parameters(self) -> None:
        """Centres 0, half-widths 1."""
        ref = getattr(self, self.RAW[0])
        self.init_from_centres(torch.zeros_like(ref), torch.ones_like(ref))

    def natural(self) -> Dict[str, Tensor]:
        """MATLAB's parameters, each of the bank's shape (detached)."""
        raise NotImplementedError

    def set_natural(self, **values) -> None:
        """Set MATLAB's parameters (each broadcast to the bank's shape); missing ones keep their values.
        Invalid combinations are projected: widths floored at :data:`MIN_WIDTH`, negative gaps set to ~0."""
        current = self.natural()
        unknown = set(values) - set(self.PARAMS)
        if unknown:
            raise ValueError(f"{type(self).__name__} has parameters {list(self.PARAMS)}, not {sorted(unknown)}")
        ref = getattr(self, self.RAW[0])
        for k, v in values.items():
            current[k] = torch.as_tensor(v, dtype=ref.dtype, device=ref.device).expand(self.shape)
        raw = self._raw_from_natural(current)
        with torch.no_grad():
            for name in self.RAW:
                getattr(self, name).copy_(raw[name])

    def init_from_centres(self, centres: Tensor, half_widths: Tensor) -> None:
        """Place each MF at ``centres`` with μ = ½ at ``centres ± half_widths`` (both of the bank's shape)."""
        ref = getattr(self, self.RAW[0])
        c = torch.as_tensor(centres, dtype=ref.dtype, device=ref.device).expand(self.shape)
        h = torch.as_tensor(half_widths, dtype=ref.dtype, device=ref.device).expand(self.shape)
        if not bool(torch.all(h > 0)):
            raise ValueError(f"half-widths must be positive, got minimum {float(h.min()):.3g}")
        self.set_natural(**self._natural_from_centres(c, h))

    def _raw_from_natural(self, nat: Dict[str, Tensor]) -> Dict[str, Tensor]:
        raise NotImplementedError

    def _natural_from_centres(self, c: Tensor, h: Tensor) -> Dict[str, Tensor]:
        raise NotImplementedError

    def extra_repr(self) -> str:
        return f"shape={self.shape}"

    # ---- scripted ---------------------------------------------------------------------------------------------
    @torch.jit.export
    def membership(self, x: Tensor) -> Tensor:
        """μ(x) = exp(log μ(x))."""
        return torch.exp(self.forward(x))


class TriMF(MembershipFunction):
    """Triangle: μ = max(min((x − a)/(b − a), (c − x)/(c − b)), 0); stored as b and the gaps b − a, c − b ≥ 0."""

    PARAMS = ("a", "b", "c")
    RAW = ("peak", "raw_left", "raw_right")

    def forward(self, x: Tensor) -> Tensor:
        left, right = positive(self.raw_left), positive(self.raw_right)
        d = x - self.peak
        mu = torch.minimum(_ramp(d + left, left), _ramp(right - d, right))
        return _log_clamped(mu)

    def natural(self) -> Dict[str, Tensor]:
        b = self.peak.detach()
        return {"a": b - positive(self.raw_left.detach()), "b": b, "c": b + positive(self.raw_right.detach())}

    def _raw_from_natural(self, nat):
        return {"peak": nat["b"], "raw_left": inverse_positive(nat["b"] - nat["a"]),
                "raw_right": inverse_positive(nat["c"] - nat["b"])}

    def _natural_from_centres(self, c, h):
        return {"a": c - 2 * h, "b": c, "c": c + 2 * h}


class TrapMF(MembershipFunction):
    """Trapezoid: μ = max(min((x − a)/(b − a), 1, (d − x)/(d − c)), 0); stored as b and gaps b − a, c − b, d − c."""

    PARAMS = ("a", "b", "c", "d")
    RAW = ("start", "raw_rise", "raw_top", "raw_fall")

    def forward(self, x: Tensor) -> Tensor:
        rise, top, fall = positive(self.raw_rise), positive(self.raw_top), positive(self.raw_fall)
        d = x - self.start  # distance from b
        mu = torch.minimum(_ramp(d + rise, rise), _ramp(top + fall - d, fall))
        return _log_clamped(mu)

    def natural(self) -> Dict[str, Tensor]:
        b = self.start.detach()
        rise, top, fall = (positive(p.detach()) for p in (self.raw_rise, self.raw_top, self.raw_fall))
        return {"a": b - rise, "b": b, "c": b + top, "d": b + top + fall}

    def _raw_from_natural(self, nat):
        return {"start": nat["b"], "raw_rise": inverse_positive(nat["b"] - nat["a"]),
                "raw_top": inverse_positive(nat["c"] - nat["b"]), "raw_fall": inverse_positive(nat["d"] - nat["c"])}

    def _natural_from_centres(self, c, h):
        return {"a": c - 1.5 * h, "b": c - 0.5 * h, "c": c + 0.5 * h, "d": c + 1.5 * h}


class GBellMF(MembershipFunction):
    """Generalised bell: μ = 1 / (1 + |(x − c)/a|^(2b)), log μ = −softplus(b · log((x − c)²/a²)); a, b > 0.

    Placed from centres with b = 2 (MATLAB's ``genfis`` default)."""

    PARAMS = ("a", "b", "c")
    RAW = ("raw_a", "raw_b", "c")

    def forward(self, x: Tensor) -> Tensor:
        a, b = width(self.raw_a), width(self.raw_b)
        z2 = ((x - self.c) / a).square()
        # clamp keeps log finite at x = c (where μ = 1 and the exact gradient is 0 for b > ½)
        return -F.softplus(b * torch.log(z2.clamp_min(_tiny(z2))))

    def natural(self) -> Dict[str, Tensor]:
        return {"a": positive(self.raw_a.detach(), MIN_WIDTH), "b": positive(self.raw_b.detach(), MIN_WIDTH),
                "c": self.c.detach()}

    def _raw_from_natural(self, nat):
        return {"raw_a": inverse_positive(nat["a"], MIN_WIDTH), "raw_b": inverse_positive(nat["b"], MIN_WIDTH),
                "c": nat["c"]}

    def _natural_from_centres(self, c, h):
        return {"a": h, "b": torch.full_like(h, 2.0), "c": c}


class GaussMF(MembershipFunction):
    """Gaussian: μ = exp(−(x − c)² / (2σ²)), σ > 0 (log μ computed exactly)."""

    PARAMS = ("sigma", "c")
    RAW = ("raw_sigma", "c")

    def forward(self, x: Tensor) -> Tensor:
        sigma = width(self.raw_sigma)
        return -0.5 * ((x - self.c) / sigma).square()

    def natural(self) -> Dict[str, Tensor]:
        return {"sigma": positive(self.raw_sigma.detach(), MIN_WIDTH), "c": self.c.detach()}

    def _raw_from_natural(self, nat):
        return {"raw_sigma": inverse_positive(nat["sigma"], MIN_WIDTH), "c": nat["c"]}

    def _natural_from_centres(self, c, h):
        return {"sigma": h / math.sqrt(2.0 * math.log(2.0)), "c": c}


class Gauss2MF(MembershipFunction):
    """Two-sided Gaussian: left flank N(c₁, σ₁) for x < c₁, 1 on [c₁, c₂], right flank N(c₂, σ₂) for x > c₂;
    log μ = −relu(c₁ − x)²/(2σ₁²) − relu(x − c₂)²/(2σ₂²), with c₂ = c₁ + gap, gap ≥ 0."""

    PARAMS = ("sigma1", "c1", "sigma2", "c2")
    RAW = ("raw_sigma1", "c1", "raw_sigma2", "raw_gap")

    def forward(self, x: Tensor) -> Tensor:
        s1, s2 = width(self.raw_sigma1), width(self.raw_sigma2)
        c2 = self.c1 + positive(self.raw_gap)
        return -0.5 * (F.relu(self.c1 - x) / s1).square() - 0.5 * (F.relu(x - c2) / s2).square()

    def natural(self) -> Dict[str, Tensor]:
        c1 = self.c1.detach()
        return {"sigma1": positive(self.raw_sigma1.detach(), MIN_WIDTH), "c1": c1,
                "sigma2": positive(self.raw_sigma2.detach(), MIN_WIDTH), "c2": c1 + positive(self.raw_gap.detach())}

    def _raw_from_natural(self, nat):
        return {"raw_sigma1": inverse_positive(nat["sigma1"], MIN_WIDTH), "c1": nat["c1"],
                "raw_sigma2": inverse_positive(nat["sigma2"], MIN_WIDTH),
                "raw_gap": inverse_positive(nat["c2"] - nat["c1"])}

    def _natural_from_centres(self, c, h):
        s = 0.5 * h / math.sqrt(2.0 * math.log(2.0))
        return {"sigma1": s, "c1": c - 0.5 * h, "sigma2": s, "c2": c + 0.5 * h}


class SigMF(MembershipFunction):
    """Sigmoid: μ = 1 / (1 + exp(−a(x − c))), log μ = logsigmoid(a(x − c)); a of either sign.

    Placed from centres as a rising edge through ½ at c with μ(c + h) = ¾ (a = ln 3 / h)."""

    PARAMS = ("a", "c")
    RAW = ("a", "c")

    def forward(self, x: Tensor) -> Tensor:
        return F.logsigmoid(self.a * (x - self.c))

    def natural(self) -> Dict[str, Tensor]:
        return {"a": self.a.detach(), "c": self.c.detach()}

    def _raw_from_natural(self, nat):
        return {"a": nat["a"], "c": nat["c"]}

    def _natural_from_centres(self, c, h):
        return {"a": math.log(3.0) / h, "c": c}


class DSigMF(MembershipFunction):
    """Difference of sigmoids: μ = max(sig(a₁(x − c₁)) − sig(a₂(x − c₂)), 0).

    Placed from centres as a bump with edges at c ± h: a₁ = a₂ = 4/h, c₁ = c − h, c₂ = c + h."""

    PARAMS = ("a1", "c1", "a2", "c2")
    RAW = ("a1", "c1", "a2", "c2")

    def forward(self, x: Tensor) -> Tensor:
        mu = torch.sigmoid(self.a1 * (x - self.c1)) - torch.sigmoid(self.a2 * (x - self.c2))
        return _log_clamped(mu)

    def natural(self) -> Dict[str, Tensor]:
        return {k: getattr(self, k).detach() for k in self.RAW}

    def _raw_from_natural(self, nat):
        return dict(nat)

    def _natural_from_centres(self, c, h):
        a = 4.0 / h
        return {"a1": a, "c1": c - h, "a2": a, "c2": c + h}


class PSigMF(DSigMF):
    """Product of sigmoids: μ = sig(a₁(x − c₁)) · sig(a₂(x − c₂)), log μ = logsigmoid(·) + logsigmoid(·) (the
    parameters of :class:`DSigMF`, unconstrained).

    Placed from centres as a bump with edges at c ± h: a₁ = 4/h, c₁ = c − h, a₂ = −4/h, c₂ = c + h."""

    def forward(self, x: Tensor) -> Tensor:
        return F.logsigmoid(self.a1 * (x - self.c1)) + F.logsigmoid(self.a2 * (x - self.c2))

    def _natural_from_centres(self, c, h):
        a = 4.0 / h
        return {"a1": a, "c1": c - h, "a2": -a, "c2": c + h}


class SMF(MembershipFunction):
    """S-shaped spline: μ = s((x − a)/(b − a)): 0 left of a, ½ at (a + b)/2, 1 right of b; b = a + gap, gap ≥ 0."""

    PARAMS = ("a", "b")
    RAW = ("a", "raw_gap")

    def forward(self, x: Tensor) -> Tensor:
        return _log_clamped(_s_curve(_ramp(x - self.a, positive(self.raw_gap))))

    def natural(self) -> Dict[str, Tensor]:
        a = self.a.detach()
        return {"a": a, "b": a + positive(self.raw_gap.detach())}

    def _raw_from_natural(self, nat):
        return {"a": nat["a"], "raw_gap": inverse_positive(nat["b"] - nat["a"])}

    def _natural_from_centres(self, c, h):
        return {"a": c - h, "b": c + h}


class ZMF(SMF):
    """Z-shaped spline: μ = s((b − x)/(b − a)): 1 left of a, ½ at (a + b)/2, 0 right of b; b = a + gap (the
    mirror of :class:`SMF`, with the same parameters)."""

    def forward(self, x: Tensor) -> Tensor:
        gap = positive(self.raw_gap)
        return _log_clamped(_s_curve(_ramp(self.a + gap - x, gap)))


class PiMF(MembershipFunction):
    """Π-shaped spline: μ = smf(x; a, b) · zmf(x; c, d), a ≤ b ≤ c ≤ d (stored as a and three gaps)."""

    PARAMS = ("a", "b", "c", "d")
    RAW = ("a", "raw_rise", "raw_top", "raw_fall")

    def forward(self, x: Tensor) -> Tensor:
        rise, top, fall = positive(self.raw_rise), positive(self.raw_top), positive(self.raw_fall)
        up = _s_curve(_ramp(x - self.a, rise))
        down = _s_curve(_ramp(self.a + rise + top + fall - x, fall))
        return _log_clamped(up) + _log_clamped(down)

    def natural(self) -> Dict[str, Tensor]:
        a = self.a.detach()
        rise, top, fall = (positive(p.detach()) for p in (self.raw_rise, self.raw_top, self.raw_fall))
        return {"a": a, "b": a + rise, "c": a + rise + top, "d": a + rise + top + fall}

    def _raw_from_natural(self, nat):
        return {"a": nat["a"], "raw_rise": inverse_positive(nat["b"] - nat["a"]),
                "raw_top": inverse_positive(nat["c"] - nat["b"]), "raw_fall": inverse_positive(nat["d"] - nat["c"])}

    def _natural_from_centres(self, c, h):
        return {"a": c - 2 * h, "b": c, "c": c, "d": c + 2 * h}


#: the registry: MATLAB name -> class
MEMBERSHIP_FUNCTIONS = Registry(
    "membership function", check=lambda c: isinstance(c, type) and issubclass(c, MembershipFunction),
    expected="a MembershipFunction subclass", aliases=lambda n: f"{n}mf")  # "gbell" stands for "gbellmf"
for _name, _cls in {"trimf": TriMF, "trapmf": TrapMF, "gbellmf": GBellMF, "gaussmf": GaussMF, "gauss2mf": Gauss2MF,
                    "sigmf": SigMF, "dsigmf": DSigMF, "psigmf": PSigMF, "smf": SMF, "zmf": ZMF,
                    "pimf": PiMF}.items():
    MEMBERSHIP_FUNCTIONS.register(_name, _cls)


def register_membership(name: str, cls: Type[MembershipFunction], *, overwrite: bool = False
                        ) -> Type[MembershipFunction]:
    """Add a membership family to the registry (a taken name raises unless ``overwrite``)."""
    return MEMBERSHIP_FUNCTIONS.register(name, cls, overwrite=overwrite)


def get_membership(name: str) -> Type[MembershipFunction]:
    """The class registered as ``name``; ``"gbell"`` is accepted for ``"gbellmf"`` (MATLAB's ``mf`` suffix)."""
    return MEMBERSHIP_FUNCTIONS.get(name)
