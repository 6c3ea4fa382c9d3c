"""Eq. 3 in the textbook dense form, a test reference: ``nu' = M^-1 (tau - (C_RB + C_A + D) nu - g)``,
``eta' = J(eta) nu``.

A second, independent transcription of ``shared/reference/remus100.md``: the dense 6x6 matrices of
:mod:`neurofuzzy.dynamics.matrices`, the forces re-typed from the reference with the raw coefficients (no folded
constants), and ``M^-1`` by a matrix inverse. It is slow (generic bmm of mostly zeros) and exists only to check the
fast right-hand side (:mod:`neurofuzzy.dynamics.rhs`), so it lives with the tests.

Shape:
    ``y`` ``(batch, 15)`` = [eta (6), nu (6), actuators (3)]; ``cmd`` ``(batch, 3)`` saturated commands;
    the result ``(batch, 15)``.
"""

from __future__ import annotations

import math

import torch

from neurofuzzy.dynamics import matrices as mt
from neurofuzzy.dynamics.terms import Terms
from neurofuzzy.dynamics.vehicle import Vehicle

__all__ = ["DenseModel"]


class DenseModel:
    """The dense form of one (batched) vehicle; ``model(y, cmd)`` is the time derivative."""

    def __init__(self, vehicle: Vehicle, batch: int, dtype: torch.dtype = torch.float64, terms: Terms = Terms()):
        self.vehicle, self.batch, self.dtype, self.terms = vehicle, batch, dtype, terms
        self.c = {n: mt.coefficient(vehicle, n, batch, dtype) for n in vehicle.coefficients}
        self.M = mt.mass(vehicle, batch, dtype)
        self.M_inv = torch.linalg.inv(self.M)

    def forces(self, nu: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """tau + tau_liftdrag + tau_crossflow.  Shape: (batch, 6), (batch, 3) -> (batch, 6)."""
        c, terms = self.c, self.terms
        u, v, w, r = nu[:, 0], nu[:, 1], nu[:, 2], nu[:, 5]
        F = torch.zeros_like(nu)
        rho, L, D = c["rho"], c["L"], c["D"]
        if terms.hull:
            U_r = torch.sqrt(u**2 + v**2 + w**2)
            alpha = torch.atan2(w, u)
            S = 0.7 * L * D
            CD_0 = c["C_d"] * math.pi * (D / 2) ** 2 / S
            AR = D**2 / S
            CL = math.pi * AR / (1 + torch.sqrt(1 + (AR / 2) ** 2)) * alpha
            CD = CD_0 + CL**2 / (math.pi * c["e_oswald"] * AR)
            F_drag, F_lift = 0.5 * rho * U_r**2 * S * CD, 0.5 * rho * U_r**2 * S * CL
            F[:, 0] += -torch.cos(alpha) * F_drag + torch.sin(alpha) * F_lift
            F[:, 2] += -torch.sin(alpha) * F_drag - torch.cos(alpha) * F_lift
            dx = L / 20
            for k in range(21):
                x_k = -L / 2 + k * dx
                U_cf = v + x_k * r
                F[:, 1] += -0.5 * rho * D * c["C_d2D"] * U_cf.abs() * U_cf * dx
                F[:, 5] += -0.5 * rho * D * c["C_d2D"] * x_k * U_cf.abs() * U_cf * dx
        if terms.actuation:
            d_r, d_s, n = act[:, 0], act[:, 1], act[:, 2]
            n_rps, D_p, J_max = n / 60, c["D_p"], c["J_max"]
            V_a = c["wake_factor"] * torch.sqrt(u**2 + v**2 + w**2)
            lin = (n_rps > 0).to(nu.dtype) * (V_a / D_p) * n_rps.abs() / J_max
            X_prop = rho * D_p**4 * (c["K_T0"] * n_rps.abs() * n_rps + (c["K_Tmax"] - c["K_T0"]) * lin)
            K_prop = rho * D_p**5 * (c["K_Q0"] * n_rps.abs() * n_rps + (c["K_Qmax"] - c["K_Q0"]) * lin)
            U_rh2, U_rv2 = u**2 + v**2, u**2 + w**2
            Y_r = -0.5 * rho * U_rh2 * c["A_r"] * c["CL_delta_r"] * d_r
            Z_s = -0.5 * rho * U_rv2 * c["A_s"] * c["CL_delta_s"] * d_s
            X_r = -0.5 * rho * U_rh2 * c["A_r"] * c["CL_delta_r"] * d_r**2
            X_s = -0.5 * rho * U_rv2 * c["A_s"] * c["CL_delta_s"] * d_s**2
            F = F + torch.stack([(1 - c["t_prop"]) * X_prop + X_r + X_s, Y_r, Z_s, c["K_prop_scale"] * K_prop,
                                 -c["x_s"] * Z_s, c["x_r"] * Y_r], -1)
        return F

    def __call__(self, y: torch.Tensor, cmd: torch.Tensor) -> torch.Tensor:
        eta, nu, act = y[:, :6], y[:, 6:12], y[:, 12:]
        terms, v = self.terms, self.vehicle
        rhs = self.forces(nu, act)
        mat = torch.zeros_like(self.M)
        if terms.coriolis:
            mat = mat + mt.coriolis_rigid_body(v, nu) + mt.coriolis_added(v, nu)
        if terms.damping:
            mat = mat + mt.damping_linear(v, nu)
        rhs = rhs - (mat @ nu.unsqueeze(-1)).squeeze(-1)
        if terms.restoring:
            rhs = rhs - mt.restoring(v, eta)
        nu_dot = (self.M_inv @ rhs.unsqueeze(-1)).squeeze(-1)
        eta_dot = (mt.kinematics(eta) @ nu.unsqueeze(-1)).squeeze(-1)
        T = torch.stack([self.c["T_delta"], self.c["T_delta"], self.c["T_n"]], -1)
        return torch.cat([eta_dot, nu_dot, (cmd - act) / T], -1)
