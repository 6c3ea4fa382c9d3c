"""Per-vehicle constants of the right-hand side, folded once per simulation.

:func:`pack` turns a :class:`~neurofuzzy.dynamics.vehicle.Vehicle` into a :class:`VehicleParams` of (batch,)
tensors: the inverse of the constant mass matrix M (block structure, see below), the Coriolis products, the
damping diagonal, and the force constants. The right-hand side then needs only elementwise algebra.

With r_bg = [0, 0, z_g] and a diagonal M_A, M couples only (u, q) and (v, p)::

    [M11  m z_g]   [u]        [M22  -m z_g]   [v]
    [m z_g  M55] . [q],       [-m z_g  M44] . [p],      M33 w,   M66 r

so M^-1 is two 2x2 inverses and two reciprocals (entries ``i_uu, i_uq, i_qq, i_vv, i_vp, i_pp, i_ww, i_rr``).

Shape:
    every field is ``(batch,)``; :meth:`VehicleParams.stacked` is ``(param, batch)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from neurofuzzy.dynamics.matrices import coefficient
from neurofuzzy.dynamics.vehicle import Vehicle

__all__ = ["VehicleParams", "pack"]


class VehicleParams(NamedTuple):
    """Folded constants of Q vehicles; each field a ``(batch,)`` tensor."""

    # M^-1 (block structure)
    i_uu: torch.Tensor
    i_uq: torch.Tensor
    i_qq: torch.Tensor
    i_vv: torch.Tensor
    i_vp: torch.Tensor
    i_pp: torch.Tensor
    i_ww: torch.Tensor
    i_rr: torch.Tensor
    # Coriolis (C_RB + C_A with Munk terms zeroed)
    m: torch.Tensor
    mzg: torch.Tensor
    A2: torch.Tensor
    A3: torch.Tensor
    k_vw: torch.Tensor
    k_qr: torch.Tensor
    k_pr: torch.Tensor
    k_pq: torch.Tensor
    # linear damping diagonal (d_u, d_v before the speed decay)
    d_u: torch.Tensor
    d_v: torch.Tensor
    d_w: torch.Tensor
    d_p: torch.Tensor
    d_q: torch.Tensor
    d_r: torch.Tensor
    decay: torch.Tensor
    # hull lift/drag and cross-flow
    qS: torch.Tensor
    CD_0: torch.Tensor
    CL_alpha: torch.Tensor
    k_ind: torch.Tensor
    L: torch.Tensor
    c_Y: torch.Tensor
    # propeller (thrust deduction and torque scale folded in), fins
    a_T: torch.Tensor
    b_T: torch.Tensor
    a_K: torch.Tensor
    b_K: torch.Tensor
    q_r: torch.Tensor
    q_s: torch.Tensor
    x_r: torch.Tensor
    x_s: torch.Tensor
    # restoring
    WmB: torch.Tensor
    zgW: torch.Tensor
    # actuators
    inv_T_delta: torch.Tensor
    inv_T_n: torch.Tensor
    delta_max: torch.Tensor
    n_max: torch.Tensor

    def stacked(self) -> torch.Tensor:
        """All fields as one ``(param, batch)`` tensor (one graph input for ``torch.compile``)."""
        return torch.stack(tuple(self), 0)

    @classmethod
    def from_stacked(cls, P: torch.Tensor) -> "VehicleParams":
        return cls(*P.unbind(0))


def pack(vehicle: Vehicle, batch: int, dtype: torch.dtype = torch.float64) -> VehicleParams:
    """Fold the vehicle's coefficients into :class:`VehicleParams` (computed in float64, then cast)."""
    c = {n: coefficient(vehicle, n, batch) for n in vehicle.coefficients}
    m, z_g, rho = c["m"], c["z_g"], c["rho"]
    A = [m * c["k1"], m * c["k2"], m * c["k2"], c["k_roll"] * c["I_x"], c["k_prime"] * c["I_y"],
         c["k_prime"] * c["I_z"]]
    I_xo, I_yo, I_z = c["I_x"] + m * z_g**2, c["I_y"] + m * z_g**2, c["I_z"]
    M11, M22, M33, M44, M55, M66 = m + A[0], m + A[1], m + A[2], I_xo + A[3], I_yo + A[4], I_z + A[5]
    mzg = m * z_g
    det_uq, det_vp = M11 * M55 - mzg**2, M22 * M44 - mzg**2
    # damping
    w_roll, w_pitch = torch.sqrt(c["W"] * z_g / M44), torch.sqrt(c["W"] * z_g / M55)
    # hull as a wing
    L, D = c["L"], c["D"]
    S = 0.7 * L * D
    AR = D**2 / S
    # propeller: n in rpm -> rps = n / 60
    D_p, wake = c["D_p"], c["wake_factor"]
    thrust, torque = 1.0 - c["t_prop"], c["K_prop_scale"]
    fields = dict(
        i_uu=M55 / det_uq, i_uq=-mzg / det_uq, i_qq=M11 / det_uq,
        i_vv=M44 / det_vp, i_vp=mzg / det_vp, i_pp=M22 / det_vp,
        i_ww=1.0 / M33, i_rr=1.0 / M66,
        m=m, mzg=mzg, A2=A[1], A3=A[2], k_vw=A[2] - A[1],
        k_qr=(I_z - I_yo) + (A[5] - A[4]), k_pr=(I_xo - I_z) + (A[3] - A[5]), k_pq=(I_yo - I_xo) + (A[4] - A[3]),
        d_u=M11 / c["T_surge"], d_v=M22 / c["T_sway"], d_w=M33 / c["T_heave"],
        d_p=2 * c["zeta_roll"] * w_roll * M44, d_q=2 * c["zeta_pitch"] * w_pitch * M55, d_r=M66 / c["T_yaw"],
        decay=c["D_decay"],
        qS=0.5 * rho * S, CD_0=c["C_d"] * math.pi * (D / 2) ** 2 / S,
        CL_alpha=math.pi * AR / (1 + torch.sqrt(1 + (AR / 2) ** 2)), k_ind=1.0 / (math.pi * c["e_oswald"] * AR),
        L=L, c_Y=-0.5 * rho * D * c["C_d2D"] * L / 20,
        a_T=thrust * rho * D_p**4 * c["K_T0"] / 3600.0,
        b_T=thrust * rho * D_p**3 * wake * (c["K_Tmax"] - c["K_T0"]) / (c["J_max"] * 60.0),
        a_K=torque * rho * D_p**5 * c["K_Q0"] / 3600.0,
        b_K=torque * rho * D_p**4 * wake * (c["K_Qmax"] - c["K_Q0"]) / (c["J_max"] * 60.0),
        q_r=0.5 * rho * c["A_r"] * c["CL_delta_r"], q_s=0.5 * rho * c["A_s"] * c["CL_delta_s"],
        x_r=c["x_r"], x_s=c["x_s"],
        WmB=c["W"] - c["B"], zgW=z_g * c["W"],
        inv_T_delta=1.0 / c["T_delta"], inv_T_n=1.0 / c["T_n"], delta_max=c["delta_max"], n_max=c["n_max"],
    )
    return VehicleParams(**{k: v.to(dtype).contiguous() for k, v in fields.items()})
