"""Identification of a :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` from trajectories: normalised
scheduling variables, clustered premises, and the consequents by least squares (the ANFIS hybrid rule's
least-squares half, in force space).

With the premises fixed, the gains g enter the force linearly, so over one step of length Δτ from a sample
(x(τ), u(τ), p, x(τ+1)), u the command and the actuators the model's own along the commands, the residual of the secant physics (g = 0), taken to force space,

    r_F = M̃(p) (ν(τ+1) − ν̂_prior(τ+1)) / Δτ  ≈  Σ_i δ_i ΔF_i(x(τ), u(τ)) ⊙ g_i(v),   g_i = Σ_c w̄_c Θ_{c,i} [v, 1]

is linear in the consequents Θ: one ridge least-squares problem per force component j (its regressors
δ_i ΔF_ij w̄_c [v, 1] over i and c), solved in float64 with λ = ``ridge`` · mean(diag AᵀA). The approximation is
that the gain acts at x(τ) for the whole step (exact as Δτ → 0; Δτ = 0.1 s by default).
"""

from __future__ import annotations


import torch

from neurofuzzy.anfis import get_rule_initialiser, solve_least_squares
from neurofuzzy.tms.data import TrajectoryData, check_model_data
from neurofuzzy.tms.flight import model_tracks
from neurofuzzy.tms.identify import _scale, one_step_samples, set_premises
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel

__all__ = ["fit_physics_model"]


@torch.no_grad()
def _init_premises(model: PhysicsFuzzyModel, x: torch.Tensor, p: torch.Tensor, *, init: str, seed: int,
                   min_width: float) -> None:
    mean, scale = _scale(x.index_select(1, model.premise_index), (0,))
    model.z_mean.copy_(mean)
    model.z_scale.copy_(scale)
    zn = model.anfis_inputs(x, p)[:, : model.premise_index.numel()]
    if model.n_rules == 1:
        centres, spreads = zn.mean(0, keepdim=True), zn.std(0, keepdim=True)
    else:
        centres, spreads = get_rule_initialiser(init)(zn, model.n_rules, seed=seed)  # (rules, premise) each
    set_premises(model.anfis, centres, spreads, min_width)


def _ridge_solve(A: torch.Tensor, y: torch.Tensor, ridge: float) -> torch.Tensor:
    """Ridge least squares with λ = ``ridge`` · mean(diag AᵀA) (relative, so it means the same whatever the
    scales): y (samples,) -> (columns,)."""
    lam = ridge * float(A.double().square().sum(0).mean().clamp_min(1e-300))
    return solve_least_squares(A, y[:, None], lam)[:, 0]  # ridge = 0: the rank-revealing solver


@torch.no_grad()
def fit_physics_model(model: PhysicsFuzzyModel, data: TrajectoryData, *, ridge: float = 1e-6,
                      max_samples: int = 40000, seed: int = 0, init: str = "kmeans", min_width: float = 0.25
                      ) -> float:
    """Premises and consequents of ``model`` from the one-step samples of ``data`` (on the model's time grid), in
    place; returns the relative RMS of the force residual left after the fit (1 = the secants alone)."""
    check_model_data(data, model.n_params, model.dt)
    dtype = model.z_mean.dtype
    # the controls are commands: the model's own actuator positions along them (no simulator state is read)
    states, means = model_tracks(model.actuators, data.to(dtype), model.dt)
    aug = TrajectoryData(t=data.t.to(dtype), states=states,
                         controls=torch.cat([data.controls.to(dtype), means], -1), params=data.params.to(dtype))
    x, uc, p, xn = one_step_samples(aug, max_samples, seed)
    u, a_mean = uc[:, :3], uc[:, 3:]
    _init_premises(model, x, p, init=init, seed=seed, min_width=min_width)
    model.anfis.consequent.zero_()
    prior = model.step(x, u, p)  # g = 0: the secant physics
    phys = model.physics
    r = phys.times_mass((xn - prior)[:, 6:12] / model.dt, phys.mass(p))  # (samples, 6) force residual
    _, dF = phys.secants(x[:, :12], a_mean, p)  # (samples, param, 6) at the step's mean actuator positions
    phi = model.anfis.regressors(model.anfis_inputs(x, p))  # (samples, rules · terms)
    rules, terms = model.anfis.consequent.shape[:2]
    theta = torch.zeros(rules, terms, model.n_params * 6, dtype=torch.float64)
    left = torch.zeros(6, dtype=torch.float64)
    for j in range(6):
        A = (dF[:, :, j, None] * phi[:, None, :]).flatten(1)  # (samples, param · rules · terms)
        sol = _ridge_solve(A, r[:, j], ridge)
        left[j] = (A.double() @ sol - r[:, j].double()).square().mean() / r[:, j].double().square().mean() \
            .clamp_min(1e-300)
        for i in range(model.n_params):
            theta[:, :, i * 6 + j] = sol.reshape(model.n_params, rules, terms)[i]
    model.anfis.consequent.copy_(theta.to(dtype))
    return float(left.mean().sqrt())
