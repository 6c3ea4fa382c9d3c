"""Eq. 3 matrices: M against the reference, symmetry, C(nu) skew-symmetric, the fast RHS against the dense
form."""

import pytest
import torch

from neurofuzzy.dynamics import Terms, remus100
from neurofuzzy.dynamics import matrices as mt
from tests.dynamics.dense import DenseModel
from neurofuzzy.dynamics.forces import strip_positions
from neurofuzzy.dynamics.params import pack
from neurofuzzy.dynamics.rhs import rhs
from tests.dynamics.problems import REMUS

F64 = torch.float64


def _batched_vehicle():
    return remus100(z_g=torch.tensor([0.01, 0.02, 0.04, 0.02]), B=torch.tensor([300.0, 304.4, 310.0, 305.0]),
                    C_d=torch.tensor([0.3, 0.42, 0.5, 0.45]), CL_delta_s=torch.tensor([0.5, 0.7, 0.9, 0.6]))


def test_mass_diagonal_matches_reference():
    M = mt.mass(remus100())[0]
    # the reference prints 4-5 significant digits (0.1580 for 0.15803): half a unit of the last digit is
    # 3.2e-4
    torch.testing.assert_close(torch.diagonal(M), torch.tensor(REMUS["M_diag"], dtype=F64), rtol=4e-4, atol=0)
    # off-diagonal CG coupling, typed from M_RB = H^T diag H with r_bg = [0, 0, z_g]
    mzg = remus100()["m"] * 0.02
    assert M[0, 4] == pytest.approx(mzg) and M[1, 3] == pytest.approx(-mzg)
    torch.testing.assert_close(M, M.T)
    assert bool((torch.linalg.eigvalsh(M) > 0).all())


def test_coriolis_is_skew_symmetric():
    v = _batched_vehicle()
    nu = torch.randn(4, 6, dtype=F64, generator=torch.Generator().manual_seed(1))
    for C in (mt.coriolis_rigid_body(v, nu), mt.coriolis_added(v, nu)):
        torch.testing.assert_close(C, -C.transpose(-1, -2), rtol=0, atol=1e-14)
        assert (nu.unsqueeze(1) @ C @ nu.unsqueeze(-1)).abs().max() < 1e-12  # nu^T C nu = 0
    assert bool((mt.coriolis_added(v, nu)[:, 4, 0] == 0).all())  # a Munk entry


@pytest.mark.parametrize("terms", [Terms(), Terms.conservative(), Terms(hull=False), Terms(coriolis=False)])
def test_fast_rhs_equals_dense_form(terms):
    v = _batched_vehicle()
    g = torch.Generator().manual_seed(2)
    y = 0.4 * torch.randn(4, 15, dtype=F64, generator=g)
    y[:, 6] += 1.5
    y[:, 12:14] = 0.2 * torch.randn(4, 2, dtype=F64, generator=g)
    y[:, 14] = torch.tensor([-300.0, 0.0, 800.0, 1525.0])
    cmd = torch.tensor([[0.1, -0.2, 1000.0]], dtype=F64).expand(4, 3)
    dense = DenseModel(v, 4, terms=terms)(y, cmd)
    fast = rhs(y.T.contiguous(), cmd.T.contiguous(), pack(v, 4), strip_positions(), terms).T
    torch.testing.assert_close(fast, dense, rtol=1e-12, atol=1e-12)


def test_kinematics_matches_rotation_matrix():
    eta = torch.tensor([[0, 0, 0, 0.3, -0.4, 1.2]], dtype=F64)
    J = mt.kinematics(eta)[0]
    R = J[:3, :3]
    torch.testing.assert_close(R @ R.T, torch.eye(3, dtype=F64))
    # R_zyx = Rz(psi) Ry(theta) Rx(phi), typed independently
    import math
    c, s = math.cos, math.sin
    Rx = torch.tensor([[1, 0, 0], [0, c(0.3), -s(0.3)], [0, s(0.3), c(0.3)]], dtype=F64)
    Ry = torch.tensor([[c(-0.4), 0, s(-0.4)], [0, 1, 0], [-s(-0.4), 0, c(-0.4)]], dtype=F64)
    Rz = torch.tensor([[c(1.2), -s(1.2), 0], [s(1.2), c(1.2), 0], [0, 0, 1]], dtype=F64)
    torch.testing.assert_close(R, Rz @ Ry @ Rx)
