"""Does a model's information set agree with the inclusion's? Sizes and tube containment, per maneuver.

A model of the inclusion rolled out over the W parameter vectors of a maneuver gives its own information set
Ĝ_x(τ) (DESIGN.md, eq. 2); the true trajectories give G_x(τ). At every ``every_steps``-th time τ ≥ 1 (τ = 0 is
left out: every state starts at x(0) there) both clouds are enclosed by their minimum-trace ellipsoids
E(π, D) = {x : (x − π)ᵀ D⁻¹ (x − π) ≤ 1} (eq. 5), in coordinates y = x / √ε_add of the maneuver, so the 12 states
are measured in half-widths of the tube and v = 1 in J1 = Σ_i D_ii / v_i² (eq. 6). Reported per maneuver:

- J1(Ĝ) / J1(G) and the ratio of the largest semi-axes √λ_max(D) (min, median, max over τ): 1 means the model's
  information set has the inclusion's size, < 1 that it is narrower (J1 is quadratic in a scale about a point:
  predictions x̂ = x_nom + k (x − x_nom) give J1 ratio k² and semi-axis ratio k);
- the containment level of the inclusion's ellipsoid E_τ in the tube around the model's nominal prediction x̂_nom,

      c_τ = max_{x ∈ E_τ} (x − x̂_nom(τ))ᵀ D_add⁻¹ (x − x̂_nom(τ)),

  contained iff max_τ c_τ ≤ s (s = ``scale``, default ε*), i.e. every E_τ ⊂ E(x̂_nom(τ), s · D_add); beside it the
  same level against the true nominal trajectory (the number the nominal ODE, used as the model, would get).

c_τ is a trust-region subproblem: with D = B Bᵀ and a = π − x̂_nom (normalised), c = max_{‖y‖ ≤ 1} ‖a + B y‖²
(:func:`ball_max_quadratic`). With BᵀB = U diag(μ) Uᵀ, b = Uᵀ Bᵀ a, its maximiser is y = U z, z_i = b_i / (ν − μ_i)
with ν ≥ μ_max the root of the secular equation Σ_i b_i² / (ν − μ_i)² = 1, and

    c = ‖a‖² + ν + Σ_i b_i² / (ν − μ_i)          (= min over ν ≥ μ_max of the right side: the S-lemma dual),

so any ν ≥ μ_max gives an upper bound and the error is second order in ν's. Hard case (b = 0 on the top
eigenspace and Σ_{μ_i < μ_max} b_i² / (μ_max − μ_i)² ≤ 1): ν = μ_max, and z is completed to the unit sphere
along the top eigenvector.

With D_add from the spread rule (ε_add,i = (k d_i)², k = 1.5) every state of the inclusion is within 1/k of the
tube's half-width, but their sum of squares is not: the inclusion's own level is c ≈ 2-3 on the REMUS test split, so
s = ε* (0.25) contains no maneuver even for the nominal ODE; read ``containment`` against ``inclusion_containment``
(the model's nominal axis is as good a centre as the true one when they agree) or pass the ``scale`` of interest.

Rows whose true trajectory failed (``split.ok`` false) are left out of both clouds (replaced by the maneuver's
nominal row, a duplicate point changes no enclosing ellipsoid); a maneuver whose predictions are not finite on its
ok rows at the checked times gets ratios and levels inf and ``finite`` false.

Shape:
    pred, split.data.states: (batch, time, state), rows maneuver-major (m · W + w); clouds (maneuver · time,
    vector, state); ball_max_quadratic: a (batch, state), B (batch, state, state) -> (batch,), (batch, state)
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from typing import Any

import torch

from neurofuzzy.infosets import j1, min_trace_ellipsoid
from neurofuzzy.infosets.padding import DEFAULT_PAD_REL
from neurofuzzy.tms.scores import Split

__all__ = ["InfosetAgreement", "OverTime", "infoset_agreement", "ball_max_quadratic"]


# ------------------------------------------------------------------------------------- the trust-region problem
def ball_max_quadratic(a: torch.Tensor, B: torch.Tensor, *, max_iter: int = 100) -> tuple[torch.Tensor, torch.Tensor]:
    """max_{‖y‖ ≤ 1} ‖a + B y‖² for a batch: a (batch, n), B (batch, n, n) -> (value (batch,), maximiser (batch, n)).

    The value is the dual bound ‖a‖² + ν + Σ b_i²/(ν − μ_i) at the secular root ν (see the module docstring), the
    maximiser a unit vector whose objective equals it to rounding. Float64 throughout."""
    if not isinstance(a, torch.Tensor) or not isinstance(B, torch.Tensor):
        raise TypeError(f"a and B must be tensors, got {type(a).__name__} and {type(B).__name__}")
    if a.dim() != 2 or B.dim() != 3 or B.shape != (a.shape[0], a.shape[1], a.shape[1]):
        raise ValueError(f"a must be (batch, n) and B (batch, n, n); got {tuple(a.shape)} and {tuple(B.shape)}")
    a, B = a.to(torch.float64), B.to(torch.float64)
    if not bool(torch.isfinite(a).all() and torch.isfinite(B).all()):
        raise ValueError("a and B must be finite")
    H = B.mT @ B
    mu, U = torch.linalg.eigh(0.5 * (H + H.mT))  # (batch, n) ascending
    b = (U.mT @ (B.mT @ a.unsqueeze(-1))).squeeze(-1)  # (batch, n)
    value, z = _secular_max((a * a).sum(-1), mu, b, max_iter)
    return value, (U @ z.unsqueeze(-1)).squeeze(-1)


def _secular_max(a2, mu, b, max_iter):
    """The trust-region maximum in H's eigenbasis: ‖a‖² (batch,), μ ascending (batch, n), b (batch, n).

    Newton on ψ(ν) = 1/‖z(ν)‖ − 1, which is increasing and concave on (μ_max, ∞): started at a point left of the
    root it climbs to it monotonically, never overshooting. The start lo = max(μ_max, max_i μ_i + |b_i|) has
    ‖z(lo)‖ ≥ 1 wherever b ≠ 0 there; if ‖z(lo)‖ ≤ 1 already, lo is the answer (the root, or the hard case)."""
    mu = mu.clamp_min(0.0)  # H = BᵀB is PSD; rounding can leave -1e-17
    b2 = b * b
    live = b2 > 0
    top = mu[:, -1]
    scale = top + b2.sum(-1).sqrt() + 1e-300
    tiny = 1e-300

    floor = torch.maximum(b.abs(), 1e-13 * scale.unsqueeze(-1)).clamp_min(tiny)

    def gaps(nu):  # ν − μ_i: the root has ν − μ_i ≥ |b_i|, and a gap below 1e-13 of the problem's scale is
        # rounding (a b_i of 1e-16 on a top eigenvalue would otherwise get z_i = ±1); the floor moves c by < 1e-13 c
        return torch.maximum(nu.unsqueeze(-1) - mu, floor)

    def terms(nu, p):  # Σ b_i² / (ν − μ_i)^p over the b_i ≠ 0
        return torch.where(live, b2 / gaps(nu).pow(p), torch.zeros_like(b2)).sum(-1)

    lo = torch.maximum(top, (mu + b.abs()).amax(-1))
    hi = top + b2.sum(-1).sqrt()
    nu = lo.clone()
    for _ in range(max_iter):
        n2 = terms(nu, 2)
        psi = n2.rsqrt() - 1.0
        step = torch.where(psi < 0, -psi / (n2.pow(-1.5) * terms(nu, 3)).clamp_min(tiny), torch.zeros_like(nu))
        step = torch.nan_to_num(step, nan=0.0, posinf=0.0)
        nu = torch.minimum(nu + step, hi)
        if bool((step <= 1e-15 * scale).all()):
            break
    value = a2 + nu + terms(nu, 1)
    z = torch.where(live, b / gaps(nu), torch.zeros_like(b))
    rest = (1.0 - (z * z).sum(-1)).clamp_min(0.0)  # > 0 only in the hard case (up to rounding)
    sign = torch.where(b[:, -1] < 0, -1.0, 1.0).to(z)
    z = z.clone()
    z[:, -1] = sign * (z[:, -1].square() + rest).sqrt()
    return value, z / z.norm(dim=-1, keepdim=True).clamp_min(1.0)  # Newton stops a hair left: ‖z‖ = 1 + O(1e-15)


# ------------------------------------------------------------------------------------------------- the result
@dataclass(frozen=True)
class OverTime:
    """min, median and max of one maneuver's value (a ratio model / inclusion, or J1) over the checked times."""

    min: float
    median: float
    max: float

    @classmethod
    def of(cls, r: torch.Tensor) -> "OverTime":
        if not bool(torch.isfinite(r).all()):
            return cls(math.inf, math.inf, math.inf)
        return cls(float(r.min()), float(torch.quantile(r, 0.5)), float(r.max()))


@dataclass(frozen=True)
class InfosetAgreement:
    """A model's information sets against the inclusion's on one split (see the module docstring); every tuple has
    one entry per maneuver. Levels c are in units of D_add (the tube E(x̂_nom, s·D_add) holds E_τ iff c_τ ≤ s)."""

    split: str
    maneuver_names: tuple[str, ...]
    times: tuple[float, ...]  # the checked times (s)
    scale: float  # s
    j1_ratio: tuple[OverTime, ...]  # J1(model) / J1(inclusion)
    semi_axis_ratio: tuple[OverTime, ...]  # largest semi-axis, model / inclusion
    inclusion_j1: tuple[OverTime, ...]  # J1 of the inclusion itself (tube units: a ratio of tiny sets means little)
    containment: tuple[float, ...]  # max_τ c_τ against the model's nominal prediction
    containment_time: tuple[float, ...]  # the time (s) of that maximum
    contained: tuple[bool, ...]  # containment <= scale
    inclusion_containment: tuple[float, ...]  # max_τ c_τ against the true nominal trajectory (the nominal ODE)
    finite: tuple[bool, ...]  # the model's predictions were finite on the maneuver's ok rows
    padded: float  # share of the clouds whose ellipsoid the padding points touched (flat clouds)

    @property
    def all_contained(self) -> bool:
        return all(self.contained)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "InfosetAgreement":
        d = dict(d)
        for k in ("j1_ratio", "semi_axis_ratio", "inclusion_j1"):
            d[k] = tuple(OverTime(**r) for r in d[k])
        for k in ("maneuver_names", "times", "containment", "containment_time", "contained",
                  "inclusion_containment", "finite"):
            d[k] = tuple(d[k])
        return cls(**d)


# ------------------------------------------------------------------------------------------------- the measure
def _check(split: Split, pred: torch.Tensor, every_steps: int, epsilon_star: float, scale: float | None) -> float:
    true = split.data.states
    M, W = split.n_maneuvers, split.n_vectors
    if true.shape[0] != M * W:
        raise ValueError(f"the split has {M} maneuvers × {W} vectors but {true.shape[0]} rows")
    if not isinstance(pred, torch.Tensor) or pred.shape != true.shape:
        got = tuple(pred.shape) if isinstance(pred, torch.Tensor) else type(pred).__name__
        raise ValueError(f"predictions have shape {got}, the split's trajectories {tuple(true.shape)}")
    T = split.data.n_steps
    if isinstance(every_steps, bool) or not isinstance(every_steps, numbers.Integral) \
            or not 1 <= every_steps <= T:
        raise ValueError(f"every_steps must be an integer in 1..{T} (the split's time steps), got {every_steps!r}")
    for name, v in (("epsilon_star", epsilon_star), ("scale", scale)):
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if tuple(split.eps_add.shape) != (M, true.shape[2]) or not bool((split.eps_add > 0).all()):
        raise ValueError(f"split.eps_add must be ({M}, {true.shape[2]}) and > 0, got shape {tuple(split.eps_add.shape)}")
    ok = split.ok.reshape(M, W)
    bad = (~ok[:, split.nominal_index]).nonzero().flatten().tolist()
    if bad:
        raise ValueError(f"the nominal row of maneuver {split.maneuver_names[bad[0]]!r} failed (ok is false); "
                         "its tube has no axis: drop the maneuver from the split")
    return float(epsilon_star if scale is None else scale)


def _clouds(x: torch.Tensor, split: Split, idx: torch.Tensor) -> torch.Tensor:
    """(batch, time, state) -> normalised clouds (maneuver, checked time, vector, state); failed rows -> nominal."""
    M, W = split.n_maneuvers, split.n_vectors
    x = x.to(torch.float64).reshape(M, W, x.shape[1], x.shape[2])[:, :, idx]  # (maneuver, vector, time, state)
    ok = split.ok.reshape(M, W)[:, :, None, None]
    x = torch.where(ok, x, x[:, split.nominal_index: split.nominal_index + 1].expand_as(x))
    return (x / split.eps_add.to(torch.float64).sqrt()[:, None, None, :]).permute(0, 2, 1, 3)


def _sizes(E, M: int, K: int):
    """J1 and the largest semi-axis of each ellipsoid, (2, maneuver, time) each, and B with B Bᵀ = D (cloud, n, n)."""
    lam, V = torch.linalg.eigh(E.shape)  # (cloud, state) ascending
    lam = lam.clamp_min(0.0)
    size = j1(E.shape, torch.ones(E.n, dtype=torch.float64)).reshape(2, M, K)
    return size, lam[:, -1].sqrt().reshape(2, M, K), V * lam.sqrt().unsqueeze(-2)


def infoset_agreement(split: Split, pred: torch.Tensor, *, every_steps: int, epsilon_star: float,
                      scale: float | None = None, tol: float = 1e-4) -> InfosetAgreement:
    """Compare the model's information sets (its predictions ``pred`` of ``split``'s rows) with the inclusion's at
    every ``every_steps``-th time step (see the module docstring); ``tol`` is the min-trace solver's relative gap
    (ratios are good to about 2·tol)."""
    s = _check(split, pred, every_steps, epsilon_star, scale)
    M, W, n, nom_i = split.n_maneuvers, split.n_vectors, split.data.n_states, split.nominal_index
    idx = torch.arange(int(every_steps), split.data.n_steps + 1, int(every_steps))
    K = idx.numel()
    X = _clouds(split.data.states, split, idx)  # (maneuver, time, vector, state)
    P = _clouds(pred, split, idx)
    finite = torch.isfinite(P).all(dim=(1, 2, 3))  # (maneuver,)
    P = torch.where(finite[:, None, None, None], P, X)  # harmless stand-ins; their results are set to inf below
    ones = torch.ones(n, dtype=torch.float64)
    E = min_trace_ellipsoid(torch.cat([X, P]).reshape(2 * M * K, W, n), ones, tol=tol,
                            delta=DEFAULT_PAD_REL * ones, chunk_size=256)
    size, axis, B = _sizes(E, M, K)
    inf = torch.tensor(math.inf, dtype=torch.float64)
    j1_r = torch.where(finite[:, None], size[1] / size[0], inf)  # (maneuver, time)
    ax_r = torch.where(finite[:, None], axis[1] / axis[0], inf)
    center = E.center[: M * K].reshape(M, K, n)  # the inclusion's ellipsoids; a = π − axis of the tube:
    a = torch.cat([center - P[:, :, nom_i], center - X[:, :, nom_i]]).reshape(2 * M * K, n)
    c = ball_max_quadratic(a, B[: M * K].repeat(2, 1, 1))[0].reshape(2, M, K)
    c_model = torch.where(finite[:, None], c[0], inf)  # (maneuver, time)
    worst = c_model.amax(1)
    t = split.data.t.to(torch.float64)[idx]
    return InfosetAgreement(
        split=split.name, maneuver_names=tuple(split.maneuver_names), times=tuple(t.tolist()), scale=s,
        j1_ratio=tuple(OverTime.of(r) for r in j1_r), semi_axis_ratio=tuple(OverTime.of(r) for r in ax_r),
        inclusion_j1=tuple(OverTime.of(r) for r in size[0]), containment=tuple(worst.tolist()),
        containment_time=tuple(t[c_model.argmax(1)].tolist()), contained=tuple(bool(v <= s) for v in worst),
        inclusion_containment=tuple(c[1].amax(1).tolist()), finite=tuple(bool(f) for f in finite),
        padded=float(E.padded.to(torch.float64).mean()))
