"""Rule-base initialisers by clustering, a registry: k-means, fuzzy c-means, subtractive clustering.

Each initialiser takes premise-input data ``z (batch, P)`` and a chosen rule count C and returns the rules' centres
and spreads (a standard-deviation-like width per rule and input). Clustering runs on data scaled to [0, 1] per input
(a constant input is left unscaled) and maps back. All are deterministic for a given ``seed``.

- ``kmeans``: k-means++ seeding, then Lloyd's iterations; spread = the cluster's per-input standard deviation.
- ``fcm``: fuzzy c-means (Bezdek): u_ic ∝ d_ic^(−2/(m−1)) normalised over clusters,
  v_c = Σ_i u_ic^m z_i / Σ_i u_ic^m; spread = the u^m-weighted standard deviation. The fuzzifier defaults to
  m = 1 + 2/max(P, 2) (the usual m = 2 for one or two inputs): with m = 2 in many dimensions every centre collapses
  onto the data mean (seen here: 16 identical centres for 12 Gaussian inputs; Winkler, Klawonn & Kruse discuss
  this effect of high dimension on FCM).
- ``subtractive``: Chiu's mountain method, potential P_i = Σ_j exp(−4‖z_i − z_j‖²/r_a²); take the point of highest
  potential, subtract P_k exp(−4‖z − z_k‖²/r_b²) with r_b = 1.25 r_a, repeat C times (the chosen count replaces
  Chiu's accept/reject thresholds); spread = r_a / √8 of the range (MATLAB ``genfis2``). Potentials use at most
  ``max_points`` points (a seeded subsample) to bound the O(batch²) cost.

Every spread is floored at ``min_spread`` × the input's range, so no rule starts with a zero width.

Shape:
    input ``z``: ``(batch, P)``; outputs ``centres``, ``spreads``: ``(rules, P)``.
"""

from __future__ import annotations

from typing import Callable, Optional, Tuple

import torch
from torch import Tensor

from neurofuzzy.utils.registry import Registry

__all__ = ["RULE_INITIALISERS", "register_rule_initialiser", "get_rule_initialiser", "kmeans", "fcm", "subtractive"]

Initialiser = Callable[..., Tuple[Tensor, Tensor]]


def _scale(z: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    lo, hi = z.amin(0), z.amax(0)
    span = torch.where(hi > lo, hi - lo, torch.ones_like(hi))
    return (z - lo) / span, lo, span


def _check(z: Tensor, n_rules: int) -> None:
    if z.dim() != 2:
        raise ValueError(f"clustering needs data of shape (batch, inputs), got {tuple(z.shape)}")
    if n_rules < 1:
        raise ValueError(f"the rule count must be at least 1, got {n_rules}")
    if z.shape[0] < n_rules:
        raise ValueError(f"{n_rules} rules need at least {n_rules} data points to cluster, got {z.shape[0]}")
    if not bool(torch.isfinite(z).all()):
        raise ValueError("clustering data contains NaN or inf")


def _finish(centres: Tensor, spreads: Tensor, lo: Tensor, span: Tensor, min_spread: float) -> Tuple[Tensor, Tensor]:
    return centres * span + lo, spreads.clamp_min(min_spread) * span


def _kmeanspp(u: Tensor, c: int, gen: torch.Generator) -> Tensor:
    idx = [int(torch.randint(u.shape[0], (1,), generator=gen))]
    d2 = ((u - u[idx[0]]) ** 2).sum(1)
    for _ in range(1, c):
        total = float(d2.sum())
        if total <= 0:  # fewer distinct points than clusters: pick any unused point
            nxt = int(torch.randint(u.shape[0], (1,), generator=gen))
        else:
            nxt = int(torch.multinomial(d2 / total, 1, generator=gen))
        idx.append(nxt)
        d2 = torch.minimum(d2, ((u - u[nxt]) ** 2).sum(1))
    return u[idx].clone()


def kmeans(z: Tensor, n_rules: int, *, seed: int = 0, iterations: int = 100,
           min_spread: float = 0.02) -> Tuple[Tensor, Tensor]:
    """k-means++ then Lloyd; returns ``(centres, spreads)`` ``(rules, P)`` each."""
    _check(z, n_rules)
    u, lo, span = _scale(z.detach().to(torch.float64))
    gen = torch.Generator().manual_seed(seed)
    v = _kmeanspp(u, n_rules, gen)
    assign = torch.full((u.shape[0],), -1, dtype=torch.long)
    for _ in range(iterations):
        new = torch.cdist(u, v).argmin(1)  # (batch,)
        if torch.equal(new, assign):
            break
        assign = new
        for c in range(n_rules):
            members = u[assign == c]
            if members.shape[0] == 0:  # empty cluster: move it to the worst-served point
                far = int(torch.cdist(u, v).amin(1).argmax())
                v[c] = u[far]
            else:
                v[c] = members.mean(0)
    spreads = torch.stack([u[assign == c].std(0, unbiased=False) if int((assign == c).sum()) > 1
                           else torch.zeros(u.shape[1], dtype=u.dtype) for c in range(n_rules)])
    return _finish(v, spreads, lo, span, min_spread)


def fcm(z: Tensor, n_rules: int, *, seed: int = 0, m: Optional[float] = None, iterations: int = 300,
        tol: float = 1e-7, min_spread: float = 0.02) -> Tuple[Tensor, Tensor]:
    """Fuzzy c-means with fuzzifier ``m`` (default 1 + 2/max(P, 2)); returns ``(centres, spreads)`` ``(rules, P)``."""
    _check(z, n_rules)
    if m is None:
        m = 1.0 + 2.0 / max(z.shape[1], 2)
    if m <= 1:
        raise ValueError(f"the fuzzifier m must exceed 1, got {m}")
    u, lo, span = _scale(z.detach().to(torch.float64))
    v = _kmeanspp(u, n_rules, torch.Generator().manual_seed(seed))
    memb = None
    for _ in range(iterations):
        d2 = torch.cdist(u, v).square().clamp_min(1e-300)  # (batch, rules)
        memb_new = torch.softmax(-torch.log(d2) / (m - 1.0), dim=1)  # u_ic ∝ d_ic^(-2/(m-1))
        um = memb_new ** m
        v = (um.T @ u) / um.sum(0).unsqueeze(1)
        if memb is not None and float((memb_new - memb).abs().max()) < tol:
            memb = memb_new
            break
        memb = memb_new
    assert memb is not None
    um = memb ** m  # (batch, rules)
    var = (um.T @ u.square()) / um.sum(0).unsqueeze(1) - v.square()
    return _finish(v, var.clamp_min(0).sqrt(), lo, span, min_spread)


def subtractive(z: Tensor, n_rules: int, *, seed: int = 0, radius: float = 0.5, squash: float = 1.25,
                max_points: int = 2000, min_spread: float = 0.02) -> Tuple[Tensor, Tensor]:
    """Chiu's subtractive clustering with a chosen count; returns ``(centres, spreads)`` ``(rules, P)`` each."""
    _check(z, n_rules)
    if radius <= 0:
        raise ValueError(f"the cluster radius must be positive, got {radius}")
    u, lo, span = _scale(z.detach().to(torch.float64))
    if u.shape[0] > max_points:
        u = u[torch.randperm(u.shape[0], generator=torch.Generator().manual_seed(seed))[:max_points]]
    alpha, beta = 4.0 / radius ** 2, 4.0 / (squash * radius) ** 2
    d2 = torch.cdist(u, u).square()  # (points, points)
    potential = torch.exp(-alpha * d2).sum(1)
    centres = []
    for _ in range(n_rules):
        k = int(potential.argmax())
        centres.append(u[k])
        potential = potential - potential[k] * torch.exp(-beta * d2[k])
    v = torch.stack(centres)
    spreads = torch.full_like(v, radius / 8 ** 0.5)
    return _finish(v, spreads, lo, span, min_spread)


#: the registry: name -> initialiser(z, n_rules, *, seed, ...) -> (centres, spreads)
RULE_INITIALISERS = Registry("rule initialiser", check=callable, expected="a callable")
for _name, _fn in {"kmeans": kmeans, "fcm": fcm, "subtractive": subtractive}.items():
    RULE_INITIALISERS.register(_name, _fn)


def register_rule_initialiser(name: str, fn: Initialiser, *, overwrite: bool = False) -> Initialiser:
    """Add a rule-base initialiser ``fn(z, n_rules, *, seed) -> (centres, spreads)`` (a taken name raises unless
    ``overwrite``)."""
    return RULE_INITIALISERS.register(name, fn, overwrite=overwrite)


def get_rule_initialiser(name: str) -> Initialiser:
    return RULE_INITIALISERS.get(name)
