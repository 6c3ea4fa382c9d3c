"""The table of named vehicle coefficients: unit, valid range, description, REMUS 100 default.

Names follow ``shared/reference/remus100.md`` (Fossen 2021, §8.4.2). Two kinds:

- **primary** coefficients have a REMUS 100 default and must be present in a vehicle TOML file;
- **derived** coefficients (``m``, ``I_x``, ``W``, ``B``, the added-mass factors ``k1``, ``k2``, ``k_prime``,
  fin positions and areas) are computed from the primary ones (see :func:`neurofuzzy.dynamics.vehicle.derive`)
  unless given explicitly, in which case the given value wins and everything derived from it follows it
  (overriding ``m`` changes ``I_x``, ``W`` and ``B``; overriding ``W`` changes ``B``).

The range of each coefficient is a closed interval ``[low, high]`` used to validate user input; it is meant to
catch unit mistakes (degrees for radians, mm for m), not to encode physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Coefficient", "COEFFICIENTS", "PRIMARY", "DERIVED", "REMUS100_DEFAULTS"]

_INF = math.inf


@dataclass(frozen=True)
class Coefficient:
    """One named coefficient: ``unit``, valid closed range ``[low, high]``, description and REMUS 100 default
    (``None`` for a derived coefficient)."""

    name: str
    unit: str
    low: float
    high: float
    description: str
    default: float | None = None

    def __post_init__(self) -> None:
        if not self.low <= self.high:
            raise ValueError(f"coefficient {self.name!r}: low {self.low} exceeds high {self.high}")

    @property
    def derived(self) -> bool:
        return self.default is None


def _c(name, unit, low, high, description, default=None):
    return name, Coefficient(name, unit, float(low), float(high), description, default)


# fmt: off
COEFFICIENTS: dict[str, Coefficient] = dict([
    # geometry and environment
    _c("L", "m", 0.1, 100.0, "hull length (prolate spheroid, a = L/2)", 1.6),
    _c("D", "m", 0.01, 10.0, "hull diameter (b = D/2); also the cross-flow draft and beam", 0.19),
    _c("rho", "kg/m^3", 500.0, 2000.0, "water density", 1026.0),
    _c("g", "m/s^2", 0.1, 100.0, "gravitational acceleration", 9.81),
    _c("z_g", "m", 0.0, 1.0, "CG below CB (r_bg = [0, 0, z_g]); x_g = y_g = 0 in this model", 0.02),
    # added mass
    _c("k_roll", "1", 0.0, 10.0, "roll added inertia factor: M_A[3,3] = k_roll * I_x", 0.3),
    # linear damping
    _c("T_surge", "s", 1e-3, 1e6, "surge time constant: D11 = M11/T_surge (times exp(-D_decay U_r))", 20.0),
    _c("T_sway", "s", 1e-3, 1e6, "sway time constant: D22 = M22/T_sway (times exp(-D_decay U_r))", 20.0),
    _c("T_heave", "s", 1e-3, 1e6, "heave time constant: D33 = M33/T_heave", 20.0),
    _c("T_yaw", "s", 1e-3, 1e6, "yaw time constant: D66 = M66/T_yaw", 1.0),
    _c("zeta_roll", "1", 0.0, 10.0, "relative roll damping: D44 = 2 zeta_roll omega_roll M44", 0.3),
    _c("zeta_pitch", "1", 0.0, 10.0, "relative pitch damping: D55 = 2 zeta_pitch omega_pitch M55", 0.8),
    _c("D_decay", "s/m", 0.0, 100.0, "speed decay of D11, D22: factor exp(-D_decay U_r)", 3.0),
    # hull lift and drag, cross-flow
    _c("C_d", "1", 0.0, 10.0, "hull axial drag coefficient (C_D0 = C_d pi b^2 / S, S = 0.7 L D)", 0.42),
    _c("e_oswald", "1", 0.01, 1.0, "Oswald efficiency in C_D = C_D0 + C_L^2 / (pi e AR)", 0.7),
    _c("C_d2D", "1", 0.0, 10.0, "Hoerner 2-D cross-flow drag coefficient (B/2T = 0.5)", 1.198),
    # propeller
    _c("D_p", "m", 0.01, 10.0, "propeller diameter", 0.14),
    _c("J_max", "1", 1e-3, 10.0, "advance ratio at zero thrust", 0.6632),
    _c("K_T0", "1", 0.0, 10.0, "thrust coefficient at J = 0", 0.4566),
    _c("K_Q0", "1", 0.0, 10.0, "torque coefficient at J = 0", 0.0700),
    _c("K_Tmax", "1", 0.0, 10.0, "thrust coefficient at J_max (enters the linear-in-J term)", 0.1798),
    _c("K_Qmax", "1", 0.0, 10.0, "torque coefficient at J_max (enters the linear-in-J term)", 0.0312),
    _c("wake_factor", "1", 0.0, 2.0, "advance speed V_a = wake_factor * U", 0.944),
    _c("t_prop", "1", 0.0, 1.0, "thrust deduction: surge force (1 - t_prop) X_prop", 0.1),
    _c("K_prop_scale", "1", 0.0, 10.0, "fraction of propeller torque acting as roll moment (K = scale K_prop)", 0.1),
    # fins
    _c("S_fin", "m^2", 0.0, 10.0, "area of one fin (A_r = A_s = 2 S_fin)", 0.00665),
    _c("CL_delta_r", "1/rad", 0.0, 10.0, "rudder lift slope", 0.5),
    _c("CL_delta_s", "1/rad", 0.0, 10.0, "stern-plane lift slope", 0.7),
    # actuators
    _c("T_delta", "s", 1e-3, 100.0, "fin actuator time constant (first-order lag)", 0.1),
    _c("T_n", "s", 1e-3, 100.0, "propeller-speed time constant (first-order lag)", 1.0),
    _c("delta_max", "rad", 0.0, math.pi / 2, "fin saturation |delta| <= delta_max (15 deg)", math.radians(15.0)),
    _c("n_max", "rpm", 0.0, 1e5, "propeller saturation |n| <= n_max", 1525.0),
    # derived (computed from the above unless given)
    _c("m", "kg", 1e-6, 1e9, "mass, (4/3) pi rho a b^2 (derived)"),
    _c("I_x", "kg m^2", 1e-9, 1e12, "roll inertia about the CG, (2/5) m b^2 (derived)"),
    _c("I_y", "kg m^2", 1e-9, 1e12, "pitch inertia about the CG, (1/5) m (a^2 + b^2) (derived)"),
    _c("I_z", "kg m^2", 1e-9, 1e12, "yaw inertia about the CG, (1/5) m (a^2 + b^2) (derived)"),
    _c("W", "N", 0.0, 1e12, "weight m g (derived)"),
    _c("B", "N", 0.0, 1e12, "buoyancy, = W (neutral) unless given (derived)"),
    _c("k1", "1", 0.0, 10.0, "Lamb's surge added-mass factor (derived from b/a)"),
    _c("k2", "1", 0.0, 10.0, "Lamb's sway/heave added-mass factor (derived from b/a)"),
    _c("k_prime", "1", 0.0, 10.0, "Lamb's pitch/yaw added-inertia factor (derived from b/a)"),
    _c("x_r", "m", -_INF, _INF, "rudder position along x, = -L/2 (derived)"),
    _c("x_s", "m", -_INF, _INF, "stern-plane position along x, = -L/2 (derived)"),
    _c("A_r", "m^2", 0.0, 100.0, "rudder area, = 2 S_fin (derived)"),
    _c("A_s", "m^2", 0.0, 100.0, "stern-plane area, = 2 S_fin (derived)"),
])
# fmt: on

PRIMARY: tuple[str, ...] = tuple(n for n, c in COEFFICIENTS.items() if not c.derived)
DERIVED: tuple[str, ...] = tuple(n for n, c in COEFFICIENTS.items() if c.derived)
REMUS100_DEFAULTS: dict[str, float] = {n: COEFFICIENTS[n].default for n in PRIMARY}
