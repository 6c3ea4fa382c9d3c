"""T-norms (the fuzzy AND of a rule's premises), a registry of ``nn.Module``, in the log domain.

A rule's firing strength is the t-norm of its premise memberships μ₁ … μ_P. Working on log μ:

- ``prod``: w = Π μ_j,  log w = Σ log μ_j  (Jang's ANFIS; smooth; never underflows in the log domain)
- ``min``:  w = min μ_j, log w = min log μ_j (Mamdani's AND; gradient reaches only the smallest membership)

A rule with no premises (P = 0) fires with w = 1 (log w = 0) under both.

Shape:
    input: log μ ``(batch, rules, premise inputs)``; output: log w ``(batch, rules)``.
"""

from __future__ import annotations

from typing import Type

from torch import Tensor, nn

from neurofuzzy.utils.registry import Registry

__all__ = ["TNorm", "ProductTNorm", "MinTNorm", "TNORMS", "register_tnorm", "get_tnorm"]


class TNorm(nn.Module):
    """Base class: ``forward(log_mu (batch, rules, P)) -> log_w (batch, rules)``."""

    def forward(self, log_mu: Tensor) -> Tensor:  # pragma: no cover - abstract
        raise NotImplementedError


class ProductTNorm(TNorm):
    """Algebraic product: log w = Σ_j log μ_j."""

    def forward(self, log_mu: Tensor) -> Tensor:
        return log_mu.sum(-1)


class MinTNorm(TNorm):
    """Minimum: log w = min_j log μ_j (log is monotone)."""

    def forward(self, log_mu: Tensor) -> Tensor:
        if log_mu.size(-1) == 0:
            return log_mu.sum(-1)
        return log_mu.amin(-1)


#: the registry: name -> class
TNORMS = Registry("t-norm", check=lambda c: isinstance(c, type) and issubclass(c, TNorm),
                  expected="a TNorm subclass")
TNORMS.register("prod", ProductTNorm)
TNORMS.register("min", MinTNorm)


def register_tnorm(name: str, cls: Type[TNorm], *, overwrite: bool = False) -> Type[TNorm]:
    """Add a t-norm to the registry (a taken name raises unless ``overwrite``)."""
    return TNORMS.register(name, cls, overwrite=overwrite)


def get_tnorm(name: str) -> Type[TNorm]:
    return TNORMS.get(name)
