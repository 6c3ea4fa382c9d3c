"""Training loss under the tube constraint (eq. 7): multi-step rollout fit + λ · tube penalty.

With D_add = diag(ε_add) and the quadratic form q(e) = eᵀ D_add⁻¹ e = Σ_i e_i² / ε_add,i, eq. 7 read as DESIGN.md
does (the tube's axis is the model's own prediction: every true state lies in E(x̂ʷ(τ), ε* D_add)):

    fit  = mean_{w,τ} q(x̂ʷ(τ) − xʷ(τ))                       (rollout error in tube units)
    tube = mean_{w,τ} max(0, q(x̂ʷ(τ) − xʷ(τ)) / ε* − 1)       (zero when the true state is inside the ε* tube)
    loss = fit + λ · tube

The penalty never refers to the nominal trajectory (an earlier reading penalised the model's distance from it,
which rewarded shrinking the model's spread below the inclusion's). It is zero for a perfect prediction and
non-decreasing as a prediction moves away from its true trajectory. The violation share is the fraction of true
states (w, τ) outside the ε* tube around their prediction. (:mod:`neurofuzzy.tms.tube_penalty` is the same penalty
with per-maneuver D_add, for the maneuver-library run.)

Shape:
    pred, target (batch, time, state); inv_d (state,) -> scalars
"""

from __future__ import annotations

import torch

__all__ = ["quadratic_form", "fit_loss", "tube_penalty", "violation_share", "tube_loss"]


def quadratic_form(err: torch.Tensor, inv_d: torch.Tensor) -> torch.Tensor:
    """q = eᵀ D_add⁻¹ e for diagonal D_add: (..., state) -> (...)."""
    return (err * err * inv_d).sum(dim=-1)


def fit_loss(pred: torch.Tensor, target: torch.Tensor, inv_d: torch.Tensor) -> torch.Tensor:
    return quadratic_form(pred - target, inv_d).mean()


def tube_penalty(pred: torch.Tensor, target: torch.Tensor, inv_d: torch.Tensor, epsilon_star: float = 1.0
                 ) -> torch.Tensor:
    """mean max(0, q(x̂ − x)/ε* − 1): true states outside the ε* tube around their prediction."""
    return torch.relu(quadratic_form(pred - target, inv_d) / epsilon_star - 1.0).mean()


def violation_share(pred: torch.Tensor, target: torch.Tensor, inv_d: torch.Tensor, epsilon_star: float = 1.0
                    ) -> torch.Tensor:
    """Share of true states outside the ε* tube around their prediction."""
    return (quadratic_form(pred - target, inv_d) > epsilon_star).to(pred.dtype).mean()


def tube_loss(pred: torch.Tensor, target: torch.Tensor, inv_d: torch.Tensor, lam: float, epsilon_star: float = 1.0
              ) -> dict[str, torch.Tensor]:
    """Loss parts of eq. 7 for rolled-out predictions; the initial state (τ = 0, given) is excluded."""
    p, t = pred[:, 1:], target[:, 1:]
    fit = fit_loss(p, t, inv_d)
    tube = tube_penalty(p, t, inv_d, epsilon_star)
    with torch.no_grad():
        viol = violation_share(p, t, inv_d, epsilon_star)
    return {"loss": fit + lam * tube, "fit": fit, "tube": tube, "violation_share": viol}
