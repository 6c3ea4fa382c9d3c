"""The fast right-hand side of eq. 3 with actuator lags: elementwise algebra on the explicit matrix structure.

The augmented state (15) is the vehicle state (12) followed by the actual actuator values
[delta_r, delta_s, n]::

    M nu' = tau + tau_liftdrag + tau_crossflow - (C_RB(nu) + C_A(nu) + D(nu)) nu - g(eta)      (eq. 3)
    eta'  = J(eta) nu,      a' = (sat(a_c) - a) / T       (T = T_delta for the fins, T_n for the propeller)

C(nu) nu is written out for r_bg = [0, 0, z_g] and diagonal M_A (Munk terms zeroed), e.g. its surge entry is
m (q w - r v + z_g p r); M^-1 uses the block structure of :mod:`neurofuzzy.dynamics.params`. The dense
textbook form in :mod:`neurofuzzy.dynamics.matrices` is the reference the tests compare this with.

Shape:
    ``y`` is ``(state, batch)`` with state = 15 (state-major, so each component is a contiguous row);
    ``cmd`` is ``(control, batch)``, already saturated; the result is ``(state, batch)``.
"""

from __future__ import annotations

import torch

from neurofuzzy.dynamics.forces import cross_flow, cross_flow_unrolled, fins, hull_lift_drag, propeller
from neurofuzzy.dynamics.params import VehicleParams
from neurofuzzy.dynamics.terms import Terms

__all__ = ["rhs", "rhs_rows", "N_AUGMENTED"]

N_AUGMENTED = 15


def rhs(y: torch.Tensor, cmd: torch.Tensor, p: VehicleParams, xi: torch.Tensor, terms: Terms = Terms()
        ) -> torch.Tensor:
    """Time derivative of the augmented state (see the module docstring); ``xi`` the cross-flow strip positions
    ``(strips, 1)``.  Shape: (state, batch), (control, batch) -> (state, batch)."""
    return torch.stack(rhs_rows(y.unbind(0), cmd.unbind(0), p, xi, terms), 0)


def rhs_rows(y: tuple, cmd: tuple, p: VehicleParams, xi: torch.Tensor | None, terms: Terms = Terms()) -> tuple:
    """:func:`rhs` on tuples of ``(batch,)`` rows; ``xi=None`` uses the unrolled cross-flow sum (for
    ``torch.compile``: then every operation is pointwise over the batch and a whole step fuses into one loop)."""
    _, _, _, phi, theta, psi, u, v, w, pr, q, r, d_r, d_s, n = y
    zero = torch.zeros_like(u)
    X, Y, Z, K, Mm, N = zero, zero, zero, zero, zero, zero
    U2 = u * u + v * v + w * w
    if terms.coriolis:
        mzg = p.mzg
        X = X - (p.m * (q * w - r * v) + mzg * pr * r)
        Y = Y - (p.m * (r * u - pr * w) + mzg * q * r - p.A3 * w * pr)
        Z = Z - (p.m * (pr * v - q * u) - mzg * (pr * pr + q * q) + p.A2 * v * pr)
        K = K - (mzg * (w * pr - u * r) + p.k_vw * v * w + p.k_qr * q * r)
        Mm = Mm - (mzg * (w * q - v * r) + p.k_pr * pr * r)
        N = N - p.k_pq * pr * q
    if terms.damping:
        decay = torch.exp(-p.decay * torch.sqrt(U2))
        X = X - p.d_u * decay * u
        Y = Y - p.d_v * decay * v
        Z = Z - p.d_w * w
        K = K - p.d_p * pr
        Mm = Mm - p.d_q * q
        N = N - p.d_r * r
    if terms.hull:
        X_h, Z_h = hull_lift_drag(u, v, w, p.qS, p.CD_0, p.CL_alpha, p.k_ind)
        Y_c, N_c = cross_flow(v, r, p.L, p.c_Y, xi) if xi is not None else cross_flow_unrolled(v, r, p.L, p.c_Y)
        X, Y, Z, N = X + X_h, Y + Y_c, Z + Z_h, N + N_c
    cf, sf, ct, st = torch.cos(phi), torch.sin(phi), torch.cos(theta), torch.sin(theta)
    if terms.restoring:
        X = X - p.WmB * st
        Y = Y + p.WmB * ct * sf
        Z = Z + p.WmB * ct * cf
        K = K - p.zgW * ct * sf
        Mm = Mm - p.zgW * st
    if terms.actuation:
        X_p, K_p = propeller(n, torch.sqrt(U2), p.a_T, p.b_T, p.a_K, p.b_K)
        X_f, Y_r, Z_s = fins(u, v, w, d_r, d_s, p.q_r, p.q_s)
        X, Y, Z, K = X + X_p + X_f, Y + Y_r, Z + Z_s, K + K_p
        Mm = Mm - p.x_s * Z_s
        N = N + p.x_r * Y_r
    # kinematics: position rates R_zyx nu1, Euler-angle rates T_zyx nu2
    cp, sp = torch.cos(psi), torch.sin(psi)
    a = v * sf + w * cf           # (batch,)
    b = v * cf - w * sf
    h = u * ct + a * st           # body velocity rotated by theta (about y) and phi (about x)
    qr = q * sf + r * cf
    return (
        cp * h - sp * b, sp * h + cp * b, a * ct - u * st,
        pr + qr * (st / ct), q * cf - r * sf, qr / ct,
        p.i_uu * X + p.i_uq * Mm, p.i_vv * Y + p.i_vp * K, p.i_ww * Z,
        p.i_vp * Y + p.i_pp * K, p.i_uq * X + p.i_qq * Mm, p.i_rr * N,
        (cmd[0] - d_r) * p.inv_T_delta, (cmd[1] - d_s) * p.inv_T_delta, (cmd[2] - n) * p.inv_T_n,
    )
