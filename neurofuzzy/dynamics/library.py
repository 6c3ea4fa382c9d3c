"""A maneuver library for identification data: randomised maneuvers of several kinds inside an envelope.

    batch = draw_maneuvers(Envelope(rudder_deg=15, stern_deg=10), {"zigzag": 2, "prbs": 2}, t, seed=0)
    traj = simulate(vehicle, batch.x0_rows(81), batch.law(81), t)   # vehicle coefficients (M * 81,) tensors

Each maneuver draws its parameters (physical units: deg, rpm, s from the start of ``t``; switching times rounded
to 0.1 s) and its own x0 (z0, u0 uniform in the envelope's ranges, the other states 0) from a generator of its
own, seeded by (seed, kind, index): the i-th maneuver of a kind does not depend on the other counts. Commands stay
inside the envelope: |delta_r| <= rudder_deg, |delta_s| <= stern_deg, rpm in [rpm_lo, rpm_hi]. A/A_s/A_n below
are amplitudes, U(a, b) a uniform draw, ``env`` the envelope.

Kinds (:data:`KINDS`, ``register_maneuver_kind`` adds one):

- ``zigzag`` (closed loop, the Z-test): delta_r = s A from t_start ~ U(0, min(5, T/4)) (0 before), s = +-1 (random
  start side); s -> -1 when wrap(psi - psi0) >= A_psi while s = +1, s -> +1 when it is <= -A_psi while s = -1;
  psi0 the heading at t_start. A ~ U(0.5, 1) env.rudder_deg, A_psi ~ U(5, 20) deg, n ~ U(rpm), delta_s = 0.
- ``turning_circle``: delta_r = +-A (A ~ U(0.5, 1) env.rudder_deg) from t_step ~ U(1, 10) s, held; delta_s = 0;
  n constant ~ U(rpm), or (half of them) a ramp n0 -> n1 from t_ramp ~ U(0, T/2) over U(5, 20) s.
- ``depth_heading`` (closed loop): the PD loops of :class:`DepthHeadingAutopilot` (its default gains) with
  per-trajectory references, commands clipped to the envelope, n ~ U(rpm). References: z0 and psi0 = 0 (the
  maneuver's x0) before 1-3 steps each at times ~ U(1, 0.7 T); depth z0 + U(max(-5, min(0, 1 - z0)), 5) m (never
  shallower than 1 m unless z0 is), heading U(-60, 60) deg.
- ``speed_change``: n through 2-4 levels ~ U(rpm), each change at a time ~ U(2, 0.8 T) a step or (half of them) a
  ramp over U(2, 10) s (cut at the next change); constant trims delta_r ~ U(-0.2, 0.2) env.rudder_deg,
  delta_s ~ U(-0.2, 0.2) env.stern_deg.
- ``multisine``: per actuator a sum of K ~ {4..8} sines sin(2 pi f_i tau + phi_i), f_i ~ U(0.01, 0.3) Hz,
  phi_i ~ U(0, 2 pi), divided by its largest |value| on ``t`` and scaled to U(0.5, 1) of the envelope (rpm about
  the middle of its range by U(0.5, 1) of the half range).
- ``prbs``: per actuator random steps, levels ~ U(envelope), dwell times ~ U(1.5, 10) s.
- ``turn_dive``: the ``turn_dive`` maneuver of :mod:`neurofuzzy.dynamics.maneuvers` with n0, n1 ~ U(rpm),
  t_n ~ U(2, 20), rudder +-U(0.5, 1) env.rudder_deg with half period U(5, 15) s from t_rudder ~ U(1, 8), stern
  steps U(0.3, 1) env.stern_deg at three times U(5, 20), then +U(8, 20) each.

:meth:`ManeuverBatch.law` gives one control law for Q = M * repeat rows, maneuver-major (row = m * repeat + w):
open-loop kinds read their precomputed schedule at the step index k of ``t`` (the last grid time <= the call's
time, within 1e-3 of a step, so a float32 copy of ``t`` finds the same k), closed-loop kinds compute from the
state. The zig-zag's memory (s, psi0) changes only as a function of the
state at the call, so repeated calls at one time give one answer; a call at k = 0 resets it.

Shape:
    ``t`` ``(time,)`` float64; ``x0`` ``(batch, state)`` with batch = M maneuvers; law rows ``(batch, state)``
    -> ``(batch, control)`` with batch = M * repeat; a schedule ``(time, control)``.
"""

from __future__ import annotations

import bisect
import hashlib
import math
import numbers
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

import torch

from neurofuzzy.utils.registry import Registry

from neurofuzzy.dynamics.controls import DepthHeadingAutopilot
from neurofuzzy.dynamics.maneuvers import make_maneuver

__all__ = ["Envelope", "ManeuverKind", "ManeuverBatch", "KINDS", "draw_maneuvers", "register_maneuver_kind"]

F64 = torch.float64
_EPS = 1e-9  # s: a switching time within _EPS of a grid point counts as on it (k h is not exact in binary)
_RPM_MAX = 1525.0  # REMUS 100 propeller saturation n_max
_FIN_MAX = 15.0  # deg, REMUS 100 fin saturation delta_max
_GAINS = DepthHeadingAutopilot()  # the autopilot's default gains


# --- the envelope
# -----------------------------------------------------------------------------------------------
def _real(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        return None
    return float(value)


def _checked(name: str, value: Any, ok: Callable[..., bool], expected: str, pair: bool):
    """``value`` as a float (or a pair of floats) if ``ok``, else ValueError naming field, expectation, value."""
    got = list(value) if pair and isinstance(value, (list, tuple)) else [value]
    nums = [_real(v) for v in got]
    if (len(nums) != (2 if pair else 1)) or None in nums or not ok(*nums):
        raise ValueError(f"Envelope.{name}: expected {expected}, got {value!r}")
    return tuple(nums) if pair else nums[0]


@dataclass(frozen=True)
class Envelope:
    """Where identification maneuvers may go: command limits and initial-state ranges.

    ``rudder_deg``/``stern_deg``: the largest |delta_r| / |delta_s| command (deg, in (0, 15]); ``rpm``: the
    propeller command range (0 < lo <= hi <= 1525); ``depth``: z0 range (m, z down, 0 <= lo <= hi); ``speed``: u0
    range (m/s, 0 < lo <= hi).
    """

    rudder_deg: float = field(default=15.0, metadata={
        "doc": "the largest rudder command |δ_r| a maneuver gives, in (0, 15]", "unit": "deg"})
    stern_deg: float = field(default=10.0, metadata={
        "doc": "the largest stern-plane command |δ_s| a maneuver gives, in (0, 15]", "unit": "deg"})
    rpm: tuple[float, float] = field(default=(600.0, 1500.0), metadata={
        "doc": "[lo, hi] range of the propeller command n (0 < lo ≤ hi ≤ 1525)", "unit": "rpm"})
    depth: tuple[float, float] = field(default=(10.0, 10.0), metadata={
        "doc": "[lo, hi] range the initial depth z0 is drawn from (z down, 0 ≤ lo ≤ hi)", "unit": "m"})
    speed: tuple[float, float] = field(default=(1.3, 1.3), metadata={
        "doc": "[lo, hi] range the initial surge speed u0 is drawn from (0 < lo ≤ hi)", "unit": "m/s"})

    def __post_init__(self) -> None:
        checks = {
            "rudder_deg": (lambda v: 0 < v <= _FIN_MAX, "a number in (0, 15] degrees", False),
            "stern_deg": (lambda v: 0 < v <= _FIN_MAX, "a number in (0, 15] degrees", False),
            "rpm": (lambda lo, hi: 0 < lo <= hi <= _RPM_MAX, "a pair [lo, hi] with 0 < lo <= hi <= 1525 rpm", True),
            "depth": (lambda lo, hi: 0 <= lo <= hi, "a pair [lo, hi] with 0 <= lo <= hi m (z down)", True),
            "speed": (lambda lo, hi: 0 < lo <= hi, "a pair [lo, hi] with 0 < lo <= hi m/s", True),
        }
        for name, (ok, expected, pair) in checks.items():
            object.__setattr__(self, name, _checked(name, getattr(self, name), ok, expected, pair))

    def to_dict(self) -> dict:
        """A TOML table (pairs as lists); ``Envelope.from_dict(e.to_dict()) == e``."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Envelope":
        """An envelope from a table of some of its fields (the others keep their defaults)."""
        _check_keys(d, [f.name for f in fields(cls)], "Envelope")
        return cls(**d)


def _check_keys(d: Any, valid: Sequence[str], what: str) -> None:
    from neurofuzzy.utils.validate import keys, table

    keys(table(d, what), valid, what)


# --- kinds and their registry
# -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ManeuverKind:
    """How one kind of maneuver is drawn and turned into commands.

    ``draw(envelope, duration, x0, generator) -> params``: one maneuver's parameters, a dict of floats and lists of
    floats (physical units, times in s from ``t[0]``), ``x0`` its (12,) initial state. Then exactly one of
    ``schedule(params, tau) -> (time, 3)`` float64 commands on tau = t - t[0] (open loop), or
    ``law(params_list, t, repeat) -> group_law`` (closed loop) with ``group_law(k, x) -> commands`` for
    ``x`` (len(params_list) * repeat, 12) maneuver-major at the step index k, in the dtype of ``x``.
    """

    draw: Callable[..., dict]
    schedule: Callable[..., torch.Tensor] | None = None
    law: Callable[..., Callable] | None = None

    def __post_init__(self) -> None:
        if not callable(self.draw):
            raise TypeError(f"ManeuverKind.draw must be callable, got {type(self.draw).__name__}")
        if (self.schedule is None) == (self.law is None) or not callable(self.schedule or self.law):
            raise TypeError("ManeuverKind needs exactly one of schedule (open loop) or law (closed loop), callable")


#: the registry of maneuver kinds (:class:`neurofuzzy.utils.registry.Registry`)
KINDS = Registry("maneuver kind", check=lambda v: isinstance(v, ManeuverKind), expected="a ManeuverKind")


def register_maneuver_kind(name: str, kind: ManeuverKind, *, overwrite: bool = False) -> ManeuverKind:
    """Register ``kind`` under ``name`` (a duplicate name raises unless ``overwrite``)."""
    return KINDS.register(name, kind, overwrite=overwrite)


def _check_kind(name: Any) -> str:
    return KINDS.key(name)


# --- random draws (each a float from a torch.Generator)
# ---------------------------------------------------------
def _u(gen: torch.Generator, lo: float, hi: float) -> float:
    return lo + (hi - lo) * float(torch.rand((), generator=gen, dtype=F64))


def _time(gen: torch.Generator, lo: float, hi: float) -> float:
    """A switching time ~ U(lo, hi), rounded to 0.1 s (so that it lies on grids of h = 0.1, 0.05, 0.02 s ...)."""
    return round(_u(gen, lo, max(lo, hi)), 1)


def _int(gen: torch.Generator, lo: int, hi: int) -> int:
    return int(torch.randint(lo, hi + 1, (), generator=gen))


def _sign(gen: torch.Generator) -> float:
    return 1.0 if _int(gen, 0, 1) else -1.0


def _maneuver_generator(seed: int, kind: str, i: int) -> torch.Generator:
    digest = hashlib.sha256(f"{seed}/{kind}/{i}".encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") >> 1)


# --- schedule pieces on tau = t - t[0]
# --------------------------------------------------------------------------
def _steps(tau: torch.Tensor, times: Sequence[float], levels: Sequence[float]) -> torch.Tensor:
    """levels[0] before times[0], levels[i] from times[i - 1] on (times sorted).  Shape: (time,)."""
    idx = torch.searchsorted(torch.tensor(list(times), dtype=F64), tau + _EPS, right=True)
    return torch.tensor(list(levels), dtype=F64)[idx]


def _ramp(tau: torch.Tensor, start: float, duration: float, v0: float, v1: float) -> torch.Tensor:
    """v0 before ``start``, linear to v1 over ``duration`` (a step if 0), clipped to [v0, v1].  Shape: (time,)."""
    if duration <= 0:
        return torch.where(tau + _EPS >= start, v1, v0).to(F64)
    v = v0 + (v1 - v0) * ((tau - start) / duration).clamp(0.0, 1.0)
    return v.clamp(min(v0, v1), max(v0, v1))


def _stack(delta_r_deg: torch.Tensor | float, delta_s_deg: torch.Tensor | float, n: torch.Tensor | float,
           tau: torch.Tensor) -> torch.Tensor:
    """[delta_r, delta_s, n] in (rad, rad, rpm) from degrees.  Shape: (time, control)."""
    cols = [torch.as_tensor(c, dtype=F64).expand(tau.shape) for c in (delta_r_deg, delta_s_deg, n)]
    return torch.stack([torch.deg2rad(cols[0]), torch.deg2rad(cols[1]), cols[2]], -1)


def _wrap(angle: torch.Tensor) -> torch.Tensor:
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


def _rows(params: Sequence[Mapping], key: str, repeat: int, dtype: torch.dtype) -> torch.Tensor:
    """One parameter per row, maneuver-major.  Shape: (batch,)."""
    return torch.tensor([float(p[key]) for p in params], dtype=dtype).repeat_interleave(repeat)


# --- zigzag
# -----------------------------------------------------------------------------------------------------
def _draw_zigzag(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    return {"rudder_deg": _u(gen, 0.5, 1.0) * env.rudder_deg, "psi_deg": _u(gen, 5.0, 20.0), "sign": _sign(gen),
            "t_start": _time(gen, 0.0, min(5.0, duration / 4)), "rpm": _u(gen, *env.rpm)}


class _ZigZagLaw:
    """The Z-test's switching rudder for ``len(params) * repeat`` rows; memory s (rudder side) and psi0."""

    def __init__(self, params: Sequence[Mapping], t: torch.Tensor, repeat: int):
        self.params, self.repeat, self.dtype = params, repeat, None
        starts = torch.tensor([float(p["t_start"]) for p in params], dtype=F64)
        k_start = torch.searchsorted(t - t[0], starts - _EPS)  # first index with tau >= t_start
        self.k_start = k_start.repeat_interleave(repeat)  # (batch,)

    def _reset(self, x: torch.Tensor) -> None:
        col = lambda key: _rows(self.params, key, self.repeat, x.dtype)  # noqa: E731
        self.A, self.A_psi = torch.deg2rad(col("rudder_deg")), torch.deg2rad(col("psi_deg"))
        self.rpm, self.s, self.psi0, self.dtype = col("rpm"), col("sign"), x[:, 5].clone(), x.dtype
        self.zeros = torch.zeros_like(self.rpm)

    def __call__(self, k: int, x: torch.Tensor) -> torch.Tensor:
        if k == 0 or self.dtype != x.dtype:
            self._reset(x)
        psi = x[:, 5]
        self.psi0 = torch.where(k <= self.k_start, psi, self.psi0)  # (batch,) latched when the rudder is executed
        flip = self.s * _wrap(psi - self.psi0) >= self.A_psi  # s = +1 and dpsi >= A_psi, or s = -1 and <= -A_psi
        self.s = torch.where(flip, -self.s, self.s)
        delta_r = torch.where(k >= self.k_start, self.s * self.A, 0.0)
        return torch.stack([delta_r, self.zeros, self.rpm], -1)  # (batch, control)


# --- depth_heading
# ----------------------------------------------------------------------------------------------
def _draw_depth_heading(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    z0, t_hi = float(x0[2]), max(1.0, 0.7 * duration)
    dz_lo = max(-5.0, min(0.0, 1.0 - z0))
    n_depth, n_heading = _int(gen, 1, 3), _int(gen, 1, 3)
    return {"rpm": _u(gen, *env.rpm), "depth0": z0, "heading0_deg": math.degrees(float(x0[5])),
            "depth_times": sorted(_time(gen, 1.0, t_hi) for _ in range(n_depth)),
            "depth": [z0 + _u(gen, dz_lo, 5.0) for _ in range(n_depth)],
            "heading_times": sorted(_time(gen, 1.0, t_hi) for _ in range(n_heading)),
            "heading_deg": [_u(gen, -60.0, 60.0) for _ in range(n_heading)],
            "rudder_limit_deg": env.rudder_deg, "stern_limit_deg": env.stern_deg}


def _autopilot(x: torch.Tensor, z_d: torch.Tensor, psi_d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(delta_r, delta_s) of :class:`DepthHeadingAutopilot` with per-row references.  Shape: (batch,)."""
    g = _GAINS
    z, theta, psi, q, r = x[:, 2], x[:, 4], x[:, 5], x[:, 10], x[:, 11]
    theta_d = torch.clamp(-g.K_z * (z_d - z), -g.theta_max, g.theta_max)
    delta_s = -g.Kp_theta * (theta_d - theta) + g.Kd_theta * q
    delta_r = g.Kp_psi * _wrap(psi_d - psi) - g.Kd_psi * r
    return delta_r, delta_s


class _DepthHeadingLaw:
    """Per-trajectory depth and heading references followed by the PD autopilot, clipped to the envelope."""

    def __init__(self, params: Sequence[Mapping], t: torch.Tensor, repeat: int):
        tau = t - t[0]
        z_ref = torch.stack([_steps(tau, p["depth_times"], [p["depth0"], *p["depth"]]) for p in params], 1)
        psi_ref = torch.deg2rad(torch.stack(
            [_steps(tau, p["heading_times"], [p["heading0_deg"], *p["heading_deg"]]) for p in params], 1))
        self.refs = torch.stack([z_ref, psi_ref], 1)  # (time, 2, M)
        self.index = torch.arange(len(params)).repeat_interleave(repeat)  # (batch,) row -> maneuver
        self.rudder = torch.deg2rad(_rows(params, "rudder_limit_deg", repeat, F64))
        self.stern = torch.deg2rad(_rows(params, "stern_limit_deg", repeat, F64))
        self.rpm = _rows(params, "rpm", repeat, F64)
        self.cast = {}

    def _in(self, dtype: torch.dtype) -> tuple[torch.Tensor, ...]:
        """(refs, rudder, stern, rpm) in ``dtype``, cast once."""
        if dtype not in self.cast:
            self.cast[dtype] = tuple(v.to(dtype) for v in (self.refs, self.rudder, self.stern, self.rpm))
        return self.cast[dtype]

    def __call__(self, k: int, x: torch.Tensor) -> torch.Tensor:
        refs, lim_r, lim_s, rpm = self._in(x.dtype)
        z_d, psi_d = refs[k].index_select(1, self.index)  # (batch,) each
        delta_r, delta_s = _autopilot(x, z_d, psi_d)
        delta_r = torch.clamp(delta_r, min=-lim_r, max=lim_r)
        delta_s = torch.clamp(delta_s, min=-lim_s, max=lim_s)
        return torch.stack([delta_r, delta_s, rpm], -1)  # (batch, control)


# --- open-loop kinds
# --------------------------------------------------------------------------------------------
def _draw_turning_circle(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    rudder, t_step, rpm0 = _sign(gen) * _u(gen, 0.5, 1.0) * env.rudder_deg, _time(gen, 1.0, 10.0), _u(gen, *env.rpm)
    if _int(gen, 0, 1):  # a ramp
        return {"rudder_deg": rudder, "t_step": t_step, "rpm0": rpm0, "rpm1": _u(gen, *env.rpm),
                "t_ramp": _time(gen, 0.0, duration / 2), "ramp_s": _time(gen, 5.0, 20.0)}
    return {"rudder_deg": rudder, "t_step": t_step, "rpm0": rpm0, "rpm1": rpm0, "t_ramp": 0.0, "ramp_s": 0.0}


def _turning_circle(p: Mapping, tau: torch.Tensor) -> torch.Tensor:
    rudder = torch.where(tau + _EPS >= p["t_step"], float(p["rudder_deg"]), 0.0)
    return _stack(rudder, 0.0, _ramp(tau, p["t_ramp"], p["ramp_s"], p["rpm0"], p["rpm1"]), tau)


def _draw_speed_change(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    levels = [_u(gen, *env.rpm) for _ in range(_int(gen, 2, 4))]
    times = sorted(_time(gen, 2.0, 0.8 * duration) for _ in levels[1:])
    ramps = [_time(gen, 2.0, 10.0) if _int(gen, 0, 1) else 0.0 for _ in times]
    ramps = [min(r, nxt - t_i) for r, t_i, nxt in zip(ramps, times, [*times[1:], math.inf])]  # no overlap
    return {"rpm": levels, "times": times, "ramp_s": ramps, "rudder_deg": _u(gen, -0.2, 0.2) * env.rudder_deg,
            "stern_deg": _u(gen, -0.2, 0.2) * env.stern_deg}


def _speed_change(p: Mapping, tau: torch.Tensor) -> torch.Tensor:
    levels = [float(v) for v in p["rpm"]]
    n = torch.full_like(tau, levels[0])
    for i, (t_i, ramp) in enumerate(zip(p["times"], p["ramp_s"])):  # ramps do not overlap: n stays in the range
        n = n + _ramp(tau, t_i, ramp, 0.0, levels[i + 1] - levels[i])
    return _stack(p["rudder_deg"], p["stern_deg"], n.clamp(min(levels), max(levels)), tau)


_ACTUATORS = ("rudder", "stern", "rpm")


def _draw_multisine(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    d: dict = {"rpm_center": 0.5 * (env.rpm[0] + env.rpm[1])}
    for name, full in zip(_ACTUATORS, (env.rudder_deg, env.stern_deg, 0.5 * (env.rpm[1] - env.rpm[0]))):
        n_sines = _int(gen, 4, 8)
        d[f"{name}_freq"] = [_u(gen, 0.01, 0.3) for _ in range(n_sines)]
        d[f"{name}_phase"] = [_u(gen, 0.0, 2 * math.pi) for _ in range(n_sines)]
        d[f"{name}_amp"] = _u(gen, 0.5, 1.0) * full
    return d


def _sines(tau: torch.Tensor, freq: Sequence[float], phase: Sequence[float]) -> torch.Tensor:
    """sum_i sin(2 pi f_i tau + phi_i) divided by its largest |value| on tau.  Shape: (time,)."""
    f, ph = torch.tensor(list(freq), dtype=F64), torch.tensor(list(phase), dtype=F64)
    s = torch.sin(2 * math.pi * tau[:, None] * f + ph).sum(-1)  # (time,)
    return s / s.abs().max().clamp(min=1e-300)


def _multisine(p: Mapping, tau: torch.Tensor) -> torch.Tensor:
    r, s, n = (float(p[f"{a}_amp"]) * _sines(tau, p[f"{a}_freq"], p[f"{a}_phase"]) for a in _ACTUATORS)
    return _stack(r, s, float(p["rpm_center"]) + n, tau)


def _levels(gen: torch.Generator, duration: float, lo: float, hi: float) -> tuple[list[float], list[float]]:
    times = [_time(gen, 1.5, 10.0)]
    while times[-1] < duration:
        times.append(round(times[-1] + _time(gen, 1.5, 10.0), 1))
    return times[:-1], [_u(gen, lo, hi) for _ in times]


def _draw_prbs(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    d: dict = {}
    for name, lo, hi in (("rudder", -env.rudder_deg, env.rudder_deg), ("stern", -env.stern_deg, env.stern_deg),
                         ("rpm", *env.rpm)):
        d[f"{name}_times"], d[f"{name}_levels"] = _levels(gen, duration, lo, hi)
    return d


def _prbs(p: Mapping, tau: torch.Tensor) -> torch.Tensor:
    r, s, n = (_steps(tau, p[f"{a}_times"], p[f"{a}_levels"]) for a in _ACTUATORS)
    return _stack(r, s, n, tau)


def _draw_turn_dive(env: Envelope, duration: float, x0: torch.Tensor, gen: torch.Generator) -> dict:
    d = {"n0": _u(gen, *env.rpm), "n1": _u(gen, *env.rpm), "t_n": _time(gen, 2.0, 20.0),
         "rudder_deg": _u(gen, 0.5, 1.0) * env.rudder_deg, "rudder_half_period": _time(gen, 5.0, 15.0),
         "t_rudder": _time(gen, 1.0, 8.0), "stern_deg": _u(gen, 0.3, 1.0) * env.stern_deg}
    stern_times = [_time(gen, 5.0, 20.0)]
    for _ in range(2):
        stern_times.append(round(stern_times[-1] + _time(gen, 8.0, 20.0), 1))
    return {**d, "stern_times": stern_times}


def _turn_dive(p: Mapping, tau: torch.Tensor) -> torch.Tensor:
    return make_maneuver("turn_dive", tau, **p).commands


register_maneuver_kind("zigzag", ManeuverKind(_draw_zigzag, law=_ZigZagLaw))
register_maneuver_kind("turning_circle", ManeuverKind(_draw_turning_circle, schedule=_turning_circle))
register_maneuver_kind("depth_heading", ManeuverKind(_draw_depth_heading, law=_DepthHeadingLaw))
register_maneuver_kind("speed_change", ManeuverKind(_draw_speed_change, schedule=_speed_change))
register_maneuver_kind("multisine", ManeuverKind(_draw_multisine, schedule=_multisine))
register_maneuver_kind("prbs", ManeuverKind(_draw_prbs, schedule=_prbs))
register_maneuver_kind("turn_dive", ManeuverKind(_draw_turn_dive, schedule=_turn_dive))


# --- the batch
# --------------------------------------------------------------------------------------------------
def _as_grid(t: Any) -> torch.Tensor:
    t = torch.as_tensor(t, dtype=F64)
    if t.ndim != 1 or t.numel() < 2 or not bool(torch.isfinite(t).all()) or not bool((t[1:] > t[:-1]).all()):
        raise ValueError(f"t must be a finite, strictly increasing (N+1,) time grid with N >= 1, got shape "
                         f"{tuple(t.shape)}")
    return t


def _plain_params(params: Any, name: str) -> Mapping[str, Any]:
    """A read-only copy with floats and tuples of floats (TOML-friendly), or ValueError naming the maneuver."""
    if not isinstance(params, Mapping):
        raise ValueError(f"maneuver {name!r}: params must be a table, got {type(params).__name__}")
    out: dict[str, Any] = {}
    for key, value in params.items():
        seq = isinstance(value, (list, tuple))
        nums = [_real(v) for v in (value if seq else [value])]
        if None in nums:
            raise ValueError(f"maneuver {name!r}: params.{key} must be a finite number or a list of them, "
                             f"got {value!r}")
        out[str(key)] = tuple(nums) if seq else nums[0]
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class ManeuverBatch:
    """M drawn maneuvers on the time grid ``t``: their names (``"zigzag#0"``), kinds, initial states and
    parameters (see the module docstring for each kind's); the commands follow from these by :meth:`law`.

    Shape: ``x0`` ``(batch, state)`` float64 with batch = M; ``t`` ``(time,)`` float64.
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    x0: torch.Tensor
    params: tuple[Mapping[str, Any], ...]
    t: torch.Tensor
    envelope: Envelope = Envelope()

    def __post_init__(self) -> None:
        names, kinds, params = tuple(self.names), tuple(self.kinds), tuple(self.params)
        if not names or not len(names) == len(kinds) == len(params):
            raise ValueError(f"ManeuverBatch needs M >= 1 names, kinds and params of one length, got "
                             f"{len(names)}, {len(kinds)}, {len(params)}")
        if not all(isinstance(n, str) and n for n in names):
            raise ValueError(f"ManeuverBatch names must be non-empty strings, got {list(names)}")
        if len(set(names)) != len(names):
            raise ValueError(f"ManeuverBatch names must be unique, got {list(names)}")
        x0 = torch.as_tensor(self.x0, dtype=F64)
        if x0.shape != (len(names), 12) or not bool(torch.isfinite(x0).all()):
            raise ValueError(f"ManeuverBatch x0 must be finite with shape ({len(names)}, 12), got "
                             f"{tuple(x0.shape)}")
        if not isinstance(self.envelope, Envelope):
            raise TypeError(f"ManeuverBatch envelope must be an Envelope, got {type(self.envelope).__name__}")
        for attr, value in (("names", names), ("kinds", tuple(_check_kind(k) for k in kinds)), ("x0", x0),
                            ("params", tuple(_plain_params(p, n) for p, n in zip(params, names))),
                            ("t", _as_grid(self.t))):
            object.__setattr__(self, attr, value)

    def __len__(self) -> int:
        return len(self.names)

    def x0_rows(self, repeat: int) -> torch.Tensor:
        """Each maneuver's x0 repeated for ``repeat`` vehicles, maneuver-major.  Shape: (M * repeat, 12)."""
        return self.x0.repeat_interleave(_check_repeat(repeat), 0)

    def law(self, repeat: int, period: float | None = None) -> Callable[[float, torch.Tensor, torch.Tensor],
                                                                        torch.Tensor]:
        """A batched control law for ``simulate`` over M * repeat rows (row = m * repeat + w); fresh memory.

        ``period`` (s, a multiple of the grid's step): the closed-loop kinds sample the state and update their
        commands only every ``period`` seconds and hold them in between (a digital autopilot; a model with that
        step flies the same law exactly); ``None``: at every call."""
        return _BatchLaw(self, _check_repeat(repeat), period)

    @property
    def closed_loop(self) -> tuple[bool, ...]:
        """Per maneuver: its commands come from a control law that reads the state (not a schedule)."""
        return tuple(KINDS[k].law is not None for k in self.kinds)

    def subset(self, index) -> "ManeuverBatch":
        """The maneuvers at ``index`` (an int, a slice, a sequence of ints or a bool mask), in that order."""
        idx = torch.arange(len(self))[index].reshape(-1).tolist()
        return ManeuverBatch(tuple(self.names[i] for i in idx), tuple(self.kinds[i] for i in idx), self.x0[idx],
                             tuple(self.params[i] for i in idx), self.t, self.envelope)

    def to_dict(self) -> dict:
        """A TOML-friendly table (lists and floats); ``from_dict`` rebuilds the same commands."""
        maneuvers = [{"name": n, "kind": k, "x0": x.tolist(),
                      "params": {key: list(v) if isinstance(v, tuple) else v for key, v in p.items()}}
                     for n, k, x, p in zip(self.names, self.kinds, self.x0, self.params)]
        return {"envelope": self.envelope.to_dict(), "t": self.t.tolist(), "maneuvers": maneuvers}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "ManeuverBatch":
        _check_keys(d, ["envelope", "t", "maneuvers"], "ManeuverBatch")
        ms = list(d.get("maneuvers", []))
        for m in ms:
            _check_keys(m, ["name", "kind", "x0", "params"], "ManeuverBatch.maneuvers")
        return cls(tuple(m.get("name") for m in ms), tuple(m.get("kind") for m in ms),
                   [m.get("x0") for m in ms], tuple(m.get("params") for m in ms), d.get("t"),
                   Envelope.from_dict(d.get("envelope", {})))


def _check_repeat(repeat: Any) -> int:
    if isinstance(repeat, bool) or not isinstance(repeat, numbers.Integral) or repeat < 1:
        raise ValueError(f"repeat must be an integer >= 1 (vehicles per maneuver), got {repeat!r}")
    return int(repeat)


class _BatchLaw:
    """``law(t, x, actuators) -> commands`` for M * repeat rows: one gather of the open-loop schedules, then each
    closed-loop kind on its rows (a Python loop over kinds, not rows)."""

    def __init__(self, batch: ManeuverBatch, repeat: int, period: float | None = None):
        t, M = batch.t, len(batch)
        self.t_list, self.Q = t.tolist(), M * repeat
        self.tol = 1e-3 * float((t[1:] - t[:-1]).min())  # a call this close below t_k is at t_k (float32 grids)
        self.every = 1
        if period is not None:
            h = float(t[1] - t[0])
            every = round(float(period) / h)
            if not float(period) > 0 or every < 1 or abs(every * h - float(period)) > 1e-6 * float(period) or \
                    float((t[1:] - t[:-1] - h).abs().max()) > 1e-9 * h:
                raise ValueError(f"period must be a positive multiple of the time grid's (uniform) step {h:g} s, "
                                 f"got {period!r}")
            self.every = int(every)
        self.held: dict[int, torch.Tensor] = {}  # group -> its commands since the last sample (period > step)
        self.held_at = -1
        tau = t - t[0]
        self.schedule = torch.zeros(t.numel(), M, 3, dtype=F64)  # (time, M, control); 0 for closed-loop kinds
        for m, kind in enumerate(batch.kinds):
            if KINDS[kind].schedule is not None:
                self.schedule[:, m] = KINDS[kind].schedule(batch.params[m], tau)
        self.index = torch.arange(M).repeat_interleave(repeat)  # (batch,) row -> maneuver
        self.groups = []  # (rows: a slice where the kind's maneuvers are consecutive, else an index, group law)
        for kind in dict.fromkeys(batch.kinds):
            if KINDS[kind].law is not None:
                ms = [m for m, k in enumerate(batch.kinds) if k == kind]
                consecutive = ms == list(range(ms[0], ms[0] + len(ms)))
                rows = slice(ms[0] * repeat, (ms[-1] + 1) * repeat) if consecutive else \
                    (torch.tensor(ms)[:, None] * repeat + torch.arange(repeat)).reshape(-1)
                self.groups.append((rows, KINDS[kind].law([batch.params[m] for m in ms], t, repeat)))

    def __call__(self, t: float, x: torch.Tensor, actuators: torch.Tensor) -> torch.Tensor:
        if x.shape != (self.Q, 12):
            raise ValueError(f"this law drives Q = {self.Q} rows (M maneuvers x repeat), got x of shape "
                             f"{tuple(x.shape)}")
        k = max(bisect.bisect_right(self.t_list, float(t) + self.tol) - 1, 0)
        out = self.schedule[k].to(x.dtype).index_select(0, self.index)  # (batch, control)
        sample = k - k % self.every  # the closed-loop kinds' last sampling step
        fresh = self.every == 1 or sample != self.held_at or k == 0
        for i, (rows, group_law) in enumerate(self.groups):
            if fresh or self.held[i].dtype != x.dtype:
                self.held[i] = group_law(sample, x[rows])
            out[rows] = self.held[i]
        self.held_at = sample
        return out


def draw_maneuvers(envelope: Envelope, counts: Mapping[str, int], t, *, seed: int) -> ManeuverBatch:
    """``counts[kind]`` random maneuvers of each kind (in the order of ``counts``) on the grid ``t``; the same
    seed gives the same batch.  Shape: t (time,) -> batch.x0 (M, 12)."""
    if not isinstance(envelope, Envelope):
        raise TypeError(f"envelope must be an Envelope, got {type(envelope).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if not isinstance(counts, Mapping):
        raise TypeError(f"counts must be a mapping kind -> number of maneuvers, got {type(counts).__name__}")
    for kind, n in counts.items():
        _check_kind(kind)
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 0:
            raise ValueError(f"counts[{kind!r}] must be an integer >= 0, got {n!r}")
    if sum(counts.values()) < 1:
        raise ValueError(f"counts must ask for at least one maneuver, got {dict(counts)}")
    t = _as_grid(t)
    duration = float(t[-1] - t[0])
    names, kinds, x0s, params = [], [], [], []
    for kind, n in counts.items():
        for i in range(int(n)):
            gen = _maneuver_generator(int(seed), kind, i)
            x0 = torch.zeros(12, dtype=F64)
            x0[2], x0[6] = _u(gen, *envelope.depth), _u(gen, *envelope.speed)
            params.append(KINDS[kind].draw(envelope, duration, x0, gen))
            names.append(f"{kind}#{i}")
            kinds.append(kind)
            x0s.append(x0)
    return ManeuverBatch(tuple(names), tuple(kinds), torch.stack(x0s), tuple(params), t, envelope)
