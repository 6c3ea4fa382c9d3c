"""Initialisation of a dynamic fuzzy model from data: normalisation, clustered premises, one-step least squares.

1. Normalisation buffers from the training trajectories: m_x, s_x over all states; m_u, s_u; m_p, s_p; s_Δ the
   standard deviation of the one-step increments x(τ+1) − x(τ). Constant columns get scale 1 (so they normalise
   to 0 instead of dividing by zero). m_Δ is the mean one-step increment (the model's increments are centred on
   it).
2. Premises: a rule initialiser of :mod:`neurofuzzy.anfis` (``kmeans`` by default, or ``fcm`` / ``subtractive``)
   clusters the premise inputs z̄ of all one-step samples into C rules; each rule's MF is centred on its cluster,
   with half-width σ_cj √(2 ln 2) from the cluster's spread σ_cj, floored at ``min_width`` normalised units (so a
   rule never starts as a spike that fires on one sample).
3. Consequents: the ANFIS hybrid rule's least-squares half (:func:`neurofuzzy.anfis.fit_consequents`): with the
   premises fixed the normalised increment is linear in the consequents, g = Φ θ with Φ = w̄ ⊗ [v, 1] (each
   sample's regressors weighted by its normalised firing strengths), so the one-step fit
   min_θ ‖Φ θ − G‖² + λ‖θ‖², G = clamp((Δx − m_Δ) / s_Δ, −b, b), is solved in float64. λ = ``ridge`` · mean(diag ΦᵀΦ)
   (relative, so it means the same whatever the scales); ``ridge = 0`` uses the rank-revealing least squares.
"""

from __future__ import annotations

import math

import torch

from neurofuzzy.anfis import fit_consequents, get_rule_initialiser
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.model import FuzzyDynamicModel

__all__ = ["set_normalisation", "init_premises", "set_premises", "fit_consequents_one_step", "initialise",
           "one_step_samples"]

_MIN_WIDTH = 0.25
_HALF = math.sqrt(2.0 * math.log(2.0))  # half-width at half maximum of a Gaussian of unit σ


def _scale(v: torch.Tensor, dim: tuple[int, ...]) -> tuple[torch.Tensor, torch.Tensor]:
    mean = v.mean(dim=dim)
    std = v.std(dim=dim) if v.numel() > 1 else torch.ones_like(mean)
    tiny = 1e-9 * (1.0 + mean.abs())
    return mean, torch.where(std > tiny, std, torch.ones_like(std))


@torch.no_grad()
def set_normalisation(model: FuzzyDynamicModel, data: TrajectoryData) -> None:
    x, u, p = data.states, data.controls, data.params
    dt = model.x_mean.dtype
    for name, (m, s) in (("x", _scale(x, (0, 1))), ("u", _scale(u, (0, 1))), ("p", _scale(p, (0,)))):
        getattr(model, f"{name}_mean").copy_(m.to(dt))
        getattr(model, f"{name}_scale").copy_(s.to(dt))
    m, s = _scale(x[:, 1:] - x[:, :-1], (0, 1))
    model.dx_mean.copy_(m.to(dt))
    model.dx_scale.copy_(s.to(dt))


def one_step_samples(data: TrajectoryData, max_samples: int | None = None, seed: int = 0
                     ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """All (x(τ), u(τ), p, x(τ+1)) of the trajectories as rows, optionally a seeded subsample of them."""
    q, n = data.n_batch, data.n_steps
    x = data.states[:, :-1].reshape(q * n, -1)
    xn = data.states[:, 1:].reshape(q * n, -1)
    u = data.controls.reshape(q * n, -1)
    p = data.params[:, None].expand(q, n, data.n_params).reshape(q * n, -1)
    if max_samples is not None and x.shape[0] > max_samples:
        idx = torch.randperm(x.shape[0], generator=torch.Generator().manual_seed(seed))[:max_samples]
        x, u, p, xn = x[idx], u[idx], p[idx], xn[idx]
    return x, u, p, xn


@torch.no_grad()
def init_premises(model: FuzzyDynamicModel, data: TrajectoryData, *, seed: int = 0, max_samples: int = 20000,
                  init: str = "kmeans", min_width: float = _MIN_WIDTH) -> None:
    dtype = model.x_mean.dtype
    x, u, p, _ = (v.to(dtype) for v in one_step_samples(data, max_samples, seed))
    v = model.anfis_inputs(x, u, p)  # (samples, inputs)
    z = v[:, model.anfis.premise_inputs]  # (samples, premise)
    centres, spreads = get_rule_initialiser(init)(z, model.n_rules, seed=seed)  # (rules, premise) each
    set_premises(model.anfis, centres, spreads, min_width)


@torch.no_grad()
def set_premises(anfis, centres: torch.Tensor, spreads: torch.Tensor, min_width: float = _MIN_WIDTH) -> None:
    """Each rule's MF centred on its cluster, half-width σ √(2 ln 2) from the cluster's spread σ, floored at
    ``min_width`` normalised units.  Shape: centres, spreads (rules, premise)."""
    half = (spreads * _HALF).clamp_min(min_width * _HALF)
    dtype = anfis.consequent.dtype
    anfis.mf.init_from_centres(centres.to(dtype), half.to(dtype))


@torch.no_grad()
def fit_consequents_one_step(model: FuzzyDynamicModel, data: TrajectoryData, *, ridge: float = 1e-8,
                             max_samples: int = 20000, seed: int = 0) -> float:
    """Least-squares consequents for the one-step map (ANFIS hybrid rule); returns the RMS normalised residual."""
    dtype = model.x_mean.dtype
    x, u, p, xn = (v.to(dtype) for v in one_step_samples(data, max_samples, seed))
    v = model.anfis_inputs(x, u, p)  # (samples, inputs)
    b = model.increment_bound
    target = ((xn - x - model.dx_mean) / model.dx_scale).clamp(-b, b)  # (samples, state)
    lam = 0.0
    if ridge > 0:
        phi = model.anfis.regressors(v).double()  # (samples, rules·terms)
        lam = ridge * float(phi.square().sum(0).mean().clamp_min(1e-12))  # ridge · mean(diag ΦᵀΦ)
    return fit_consequents(model.anfis, v, target, ridge=lam)


def initialise(model: FuzzyDynamicModel, data: TrajectoryData, *, ridge: float = 1e-8, seed: int = 0,
               init: str = "kmeans", min_width: float = _MIN_WIDTH) -> float:
    """Steps 1-3 of the module docstring, in place; returns the one-step RMS residual (normalised units)."""
    set_normalisation(model, data)
    init_premises(model, data, seed=seed, init=init, min_width=min_width)
    return fit_consequents_one_step(model, data, ridge=ridge, seed=seed)
