"""The textbook dense matrices of eq. 3 (Fossen's vector form), batched: M_RB, M_A, M, C_RB, C_A, D, g, J.

They are written straight from ``shared/reference/remus100.md`` with generic 6x6 algebra (H(r), S(r), the
C(M, nu) formula, the Munk-moment zeroing) and serve as the readable reference that the fast right-hand side
(:mod:`neurofuzzy.dynamics.rhs`, explicit sparse structure) is tested against.

    M = M_RB + M_A,  M_RB = H(r_bg)^T diag(m, m, m, I_x, I_y, I_z) H(r_bg),  H(r) = [[I3, S(r)^T], [0, I3]]
    C(M, nu) = [[0, -S(d1)], [-S(d1), -S(d2)]],  d1 = M11 nu1 + M12 nu2,  d2 = M21 nu1 + M22 nu2

Shape:
    vehicle coefficients broadcast to ``(batch,)``; ``nu``, ``eta`` are ``(batch, 6)``; matrices
    ``(batch, 6, 6)``; ``g`` is ``(batch, 6)``.
"""

from __future__ import annotations

import torch

from neurofuzzy.dynamics.vehicle import Vehicle

__all__ = ["coefficient", "skew", "mass_rigid_body", "mass_added", "mass", "coriolis", "coriolis_rigid_body",
           "coriolis_added", "damping_linear", "restoring", "kinematics"]

#: (row, col) entries of C_A set to zero (0-based): the Munk moments
MUNK_ZEROED = ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5))


def coefficient(vehicle: Vehicle, name: str, batch: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Coefficient ``name`` as a ``(batch,)`` tensor (a float is repeated)."""
    value = vehicle[name]
    return torch.as_tensor(value, dtype=dtype).expand(batch).clone()


def skew(r: torch.Tensor) -> torch.Tensor:
    """Cross-product matrix S(r), S(r) x = r x x.  Shape: (batch, 3) -> (batch, 3, 3)."""
    z = torch.zeros_like(r[:, 0])
    rx, ry, rz = r.unbind(-1)
    return torch.stack([torch.stack([z, -rz, ry], -1), torch.stack([rz, z, -rx], -1),
                        torch.stack([-ry, rx, z], -1)], -2)


def _r_bg(vehicle, batch, dtype):
    z_g = coefficient(vehicle, "z_g", batch, dtype)
    return torch.stack([torch.zeros_like(z_g), torch.zeros_like(z_g), z_g], -1)  # (batch, 3)


def mass_rigid_body(vehicle: Vehicle, batch: int = 1, dtype=torch.float64) -> torch.Tensor:
    """M_RB = H(r_bg)^T diag(m, m, m, I_x, I_y, I_z) H(r_bg).  Shape: (batch, 6, 6)."""
    c = lambda n: coefficient(vehicle, n, batch, dtype)  # noqa: E731
    m = c("m")
    diag = torch.diag_embed(torch.stack([m, m, m, c("I_x"), c("I_y"), c("I_z")], -1))
    eye = torch.eye(3, dtype=dtype).expand(batch, 3, 3)
    H = torch.zeros(batch, 6, 6, dtype=dtype)
    H[:, :3, :3] = eye
    H[:, 3:, 3:] = eye
    H[:, :3, 3:] = skew(_r_bg(vehicle, batch, dtype)).transpose(-1, -2)
    return H.transpose(-1, -2) @ diag @ H


def mass_added(vehicle: Vehicle, batch: int = 1, dtype=torch.float64) -> torch.Tensor:
    """M_A = diag(m k1, m k2, m k2, k_roll I_x, k' I_y, k' I_z).  Shape: (batch, 6, 6)."""
    c = lambda n: coefficient(vehicle, n, batch, dtype)  # noqa: E731
    m = c("m")
    return torch.diag_embed(torch.stack([m * c("k1"), m * c("k2"), m * c("k2"), c("k_roll") * c("I_x"),
                                         c("k_prime") * c("I_y"), c("k_prime") * c("I_z")], -1))


def mass(vehicle: Vehicle, batch: int = 1, dtype=torch.float64) -> torch.Tensor:
    """M = M_RB + M_A.  Shape: (batch, 6, 6)."""
    return mass_rigid_body(vehicle, batch, dtype) + mass_added(vehicle, batch, dtype)


def coriolis(M: torch.Tensor, nu: torch.Tensor) -> torch.Tensor:
    """C(M, nu) = [[0, -S(d1)], [-S(d1), -S(d2)]] for a symmetric M.
    Shape: (batch, 6, 6), (batch, 6) -> (batch, 6, 6)."""
    d = (M @ nu.unsqueeze(-1)).squeeze(-1)  # (batch, 6) = [d1, d2]
    S1, S2 = skew(d[:, :3]), skew(d[:, 3:])
    C = torch.zeros_like(M)
    C[:, :3, 3:] = -S1
    C[:, 3:, :3] = -S1
    C[:, 3:, 3:] = -S2
    return C


def coriolis_rigid_body(vehicle: Vehicle, nu: torch.Tensor) -> torch.Tensor:
    """C_RB(nu) = C(M_RB, nu).  Shape: (batch, 6) -> (batch, 6, 6)."""
    return coriolis(mass_rigid_body(vehicle, nu.shape[0], nu.dtype), nu)


def coriolis_added(vehicle: Vehicle, nu: torch.Tensor) -> torch.Tensor:
    """C_A(nu) = C(M_A, nu) with the Munk-moment entries zeroed (stays skew-symmetric).  Shape as above."""
    C = coriolis(mass_added(vehicle, nu.shape[0], nu.dtype), nu)
    for i, j in MUNK_ZEROED:
        C[:, i, j] = 0.0
    return C


def damping_linear(vehicle: Vehicle, nu: torch.Tensor) -> torch.Tensor:
    """D(nu) = diag(M11/T_surge, M22/T_sway, M33/T_heave, 2 zeta_r w_r M44, 2 zeta_p w_p M55, M66/T_yaw),
    D11 and D22 times exp(-D_decay U_r); w = sqrt(W z_g / M_ii).  Shape: (batch, 6) -> (batch, 6, 6)."""
    batch, dtype = nu.shape[0], nu.dtype
    c = lambda n: coefficient(vehicle, n, batch, dtype)  # noqa: E731
    Md = torch.diagonal(mass(vehicle, batch, dtype), dim1=-2, dim2=-1)  # (batch, 6)
    W, z_g = c("W"), c("z_g")
    w_roll, w_pitch = torch.sqrt(W * z_g / Md[:, 3]), torch.sqrt(W * z_g / Md[:, 4])
    decay = torch.exp(-c("D_decay") * torch.linalg.vector_norm(nu[:, :3], dim=-1))
    d = torch.stack([Md[:, 0] / c("T_surge") * decay, Md[:, 1] / c("T_sway") * decay, Md[:, 2] / c("T_heave"),
                     2 * c("zeta_roll") * w_roll * Md[:, 3], 2 * c("zeta_pitch") * w_pitch * Md[:, 4],
                     Md[:, 5] / c("T_yaw")], -1)
    return torch.diag_embed(d)


def restoring(vehicle: Vehicle, eta: torch.Tensor) -> torch.Tensor:
    """g(eta) for r_bb = 0, r_bg = [0, 0, z_g].  Shape: (batch, 6) -> (batch, 6)."""
    batch, dtype = eta.shape[0], eta.dtype
    W, B, z_g = (coefficient(vehicle, n, batch, dtype) for n in ("W", "B", "z_g"))
    phi, theta = eta[:, 3], eta[:, 4]
    return torch.stack([(W - B) * torch.sin(theta), -(W - B) * torch.cos(theta) * torch.sin(phi),
                        -(W - B) * torch.cos(theta) * torch.cos(phi), z_g * W * torch.cos(theta) * torch.sin(phi),
                        z_g * W * torch.sin(theta), torch.zeros_like(phi)], -1)


def kinematics(eta: torch.Tensor) -> torch.Tensor:
    """J(eta) = diag(R_zyx(phi, theta, psi), T_zyx(phi, theta)).  Shape: (batch, 6) -> (batch, 6, 6)."""
    cf, sf = torch.cos(eta[:, 3]), torch.sin(eta[:, 3])
    ct, st = torch.cos(eta[:, 4]), torch.sin(eta[:, 4])
    cp, sp = torch.cos(eta[:, 5]), torch.sin(eta[:, 5])
    z, o = torch.zeros_like(cf), torch.ones_like(cf)
    R = torch.stack([torch.stack([cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st], -1),
                     torch.stack([sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf], -1),
                     torch.stack([-st, ct * sf, ct * cf], -1)], -2)
    T = torch.stack([torch.stack([o, sf * st / ct, cf * st / ct], -1), torch.stack([z, cf, -sf], -1),
                     torch.stack([z, sf / ct, cf / ct], -1)], -2)
    J = torch.zeros(eta.shape[0], 6, 6, dtype=eta.dtype)
    J[:, :3, :3] = R
    J[:, 3:, 3:] = T
    return J
