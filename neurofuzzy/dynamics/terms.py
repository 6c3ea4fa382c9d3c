"""Which terms of eq. 3 the right-hand side includes: a documented switch for physics checks.

``Terms()`` is the full model. ``Terms.conservative()`` keeps only the Coriolis-centripetal term
(D = g = tau = 0): then M nu' = -C(nu) nu and, C being skew-symmetric, the kinetic energy (1/2) nu^T M nu is
conserved.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

__all__ = ["Terms"]


@dataclass(frozen=True)
class Terms:
    """Switches of the right-hand side terms (all on by default).

    - ``coriolis``: C_RB(nu) nu + C_A(nu) nu
    - ``damping``: the linear damping D(nu) nu
    - ``hull``: hull lift/drag and strip-theory cross-flow drag (the nonlinear damping)
    - ``restoring``: g(eta)
    - ``actuation``: propeller thrust/torque and fin forces (tau)
    """

    coriolis: bool = True
    damping: bool = True
    hull: bool = True
    restoring: bool = True
    actuation: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            if not isinstance(getattr(self, f.name), bool):
                raise ValueError(f"Terms.{f.name} must be a bool, got {getattr(self, f.name)!r}")

    @classmethod
    def conservative(cls) -> "Terms":
        """D = g = tau = 0: only the Coriolis-centripetal term (kinetic energy is conserved)."""
        return cls(damping=False, hull=False, restoring=False, actuation=False)
