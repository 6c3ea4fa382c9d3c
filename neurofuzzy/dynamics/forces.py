"""Hydrodynamic and actuator forces of the REMUS 100 model, elementwise on (batch,) tensors.

Each function takes body velocities and the per-vehicle constants that :mod:`neurofuzzy.dynamics.params`
precomputes (products of coefficients folded once per simulation), and returns force components in N, moments in
N m. Propeller speed ``n`` is in rpm, angles in rad.

Shape:
    every input and output is ``(batch,)`` (or broadcastable to it); ``xi`` is ``(strips, 1)``.
"""

from __future__ import annotations

import torch

__all__ = ["hull_lift_drag", "cross_flow", "cross_flow_unrolled", "propeller", "fins", "strip_positions",
           "N_STRIPS", "STRIP_FRACTIONS"]

#: number of cross-flow strips: x_k = -L/2 + k L/20, k = 0..20
N_STRIPS = 21
#: xi_k = x_k / L = -1/2 + k/20
STRIP_FRACTIONS: tuple[float, ...] = tuple(-0.5 + k / (N_STRIPS - 1) for k in range(N_STRIPS))


def strip_positions(dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Strip positions as fractions of L, xi_k = -1/2 + k/20.  Shape: (strips, 1)."""
    return torch.linspace(-0.5, 0.5, N_STRIPS, dtype=dtype).unsqueeze(1)


def hull_lift_drag(u, v, w, qS, CD_0, CL_alpha, k_ind):
    """Hull as a wing at angle of attack alpha = atan2(w, u):

        C_L = C_La alpha, C_D = C_D0 + k_ind C_L^2 (k_ind = 1/(pi e AR)), F = qS U^2 C (qS = rho S / 2)
        X = -cos(alpha) F_drag + sin(alpha) F_lift,  Z = -sin(alpha) F_drag - cos(alpha) F_lift

    Returns ``(X, Z)``."""
    alpha = torch.atan2(w, u)
    q = qS * (u * u + v * v + w * w)
    CL = CL_alpha * alpha
    F_drag = q * (CD_0 + k_ind * CL * CL)
    F_lift = q * CL
    h = torch.sqrt(u * u + w * w)  # cos(alpha) = u/h, sin(alpha) = w/h; alpha = 0 when u = w = 0
    ca, sa = torch.where(h > 0, u / h, 1.0), torch.where(h > 0, w / h, 0.0)
    return sa * F_lift - ca * F_drag, -(sa * F_drag + ca * F_lift)


def cross_flow(v, r, L, c_Y, xi):
    """Strip-theory cross-flow drag, f_k = v + x_k r with x_k = xi_k L:

        Y = c_Y sum_k |f_k| f_k,  N = c_Y L sum_k xi_k |f_k| f_k,   c_Y = -rho D C_d2D (L/20) / 2

    Returns ``(Y, N)``."""
    f = v + xi * (L * r)  # (strips, batch)
    g = f * f.abs()
    return c_Y * g.sum(0), c_Y * L * (xi * g).sum(0)


def cross_flow_unrolled(v, r, L, c_Y):
    """:func:`cross_flow` written as 21 explicit pointwise terms (no (strips, batch) tensor), so that
    ``torch.compile`` fuses a whole Runge-Kutta step into one loop over the batch. Returns ``(Y, N)``."""
    Lr = L * r
    Y = N = None
    for xi_k in STRIP_FRACTIONS:
        f = v + xi_k * Lr
        g = f * f.abs()
        Y = g if Y is None else Y + g
        N = xi_k * g if N is None else N + xi_k * g
    return c_Y * Y, c_Y * L * N


def propeller(n, U, a_T, b_T, a_K, b_K):
    """Propeller thrust and torque, n in rpm, advance speed folded into ``b_*`` (V_a = wake_factor U):

        X = a_T |n| n + b_T U max(n, 0),  K = a_K |n| n + b_K U max(n, 0)

    with a_T = rho D_p^4 K_T0 / 60^2 and b_T = rho D_p^3 wake_factor (K_Tmax - K_T0) / (J_max 60) (the torque
    uses D_p^5, D_p^4 and K_Q); the linear-in-J term acts only for n > 0, as in the reference.
    Returns ``(X, K)``."""
    n_abs = n.abs()
    n_pos = torch.relu(n)
    return a_T * n_abs * n + b_T * U * n_pos, a_K * n_abs * n + b_K * U * n_pos


def fins(u, v, w, delta_r, delta_s, q_r, q_s):
    """Rudder and stern-plane lift and drag, q_r = rho A_r CL_delta_r / 2, q_s = rho A_s CL_delta_s / 2:

        Y_r = -q_r (u^2 + v^2) delta_r,  Z_s = -q_s (u^2 + w^2) delta_s
        X_r = Y_r delta_r,  X_s = Z_s delta_s

    Returns ``(X_r + X_s, Y_r, Z_s)``."""
    Y_r = -q_r * (u * u + v * v) * delta_r
    Z_s = -q_s * (u * u + w * w) * delta_s
    return Y_r * delta_r + Z_s * delta_s, Y_r, Z_s
