"""Information-set agreement: the trust-region solver against an S-lemma SDP, sampling and closed forms; the
ratios and containment on hand-built splits whose answers are known."""

import json
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.infoset_agreement import InfosetAgreement, ball_max_quadratic, infoset_agreement
from neurofuzzy.tms.scores import Split

F64 = torch.float64
N = 12


# ------------------------------------------------------------------------------------------------ references
def _sdp_max(a: np.ndarray, B: np.ndarray) -> float:
    """max_{|y|<=1} |a + B y|^2 by the S-lemma: min t s.t. [[nu I - BᵀB, -Bᵀa], [-aᵀB, t - |a|^2 - nu]] ⪰ 0,
    nu >= 0 (t - f(y) >= nu (1 - |y|^2) for all y; exact, the ball has an interior)."""
    import cvxpy as cp

    n = a.shape[0]
    H, g = B.T @ B, B.T @ a
    t, nu = cp.Variable(), cp.Variable()
    corner = cp.reshape(t - a @ a - nu, (1, 1), order="C")
    S = cp.bmat([[nu * np.eye(n) - H, -g[:, None]], [-g[None, :], corner]])
    cp.Problem(cp.Minimize(t), [0.5 * (S + S.T) >> 0, nu >= 0]).solve(solver="CLARABEL")
    return float(t.value)


def _split(states: torch.Tensor, eps_add: torch.Tensor, ok: torch.Tensor | None = None, nominal_index: int = 0,
           dt: float = 0.1) -> Split:
    """A hand-built split from states (maneuver, vector, time, state)."""
    M, W, T1, n = states.shape
    data = TrajectoryData(t=torch.arange(T1, dtype=F64) * dt, states=states.reshape(M * W, T1, n),
                          controls=torch.zeros(M * W, T1 - 1, 3, dtype=F64),
                          params=torch.randn(W, 2, dtype=F64).repeat(M, 1))
    ok = torch.ones(M * W, dtype=torch.bool) if ok is None else ok.reshape(-1)
    return Split(name="synthetic", data=data, maneuver_names=tuple(f"m{m}" for m in range(M)),
                 kinds=("k",) * M, roles=("nominal",) + ("random",) * (W - 1), eps_add=eps_add, ok=ok,
                 nominal_index=nominal_index)


def _cloud_split(M=2, W=40, T=20, seed=0) -> tuple[Split, torch.Tensor]:
    """Full-dimensional clouds growing in time about a nominal trajectory (row 0); returns (split, x_nom rows)."""
    g = torch.Generator().manual_seed(seed)
    eps = torch.rand(M, N, generator=g, dtype=F64) * 10 + 0.1
    t = torch.arange(T + 1, dtype=F64) / T
    nom = torch.randn(M, 1, 1, N, generator=g, dtype=F64) + t[None, None, :, None] * 3.0
    xi = torch.randn(M, W, 1, N, generator=g, dtype=F64)
    xi[:, 0] = 0.0
    mix = torch.eye(N, dtype=F64) + 0.3 * torch.randn(N, N, generator=g, dtype=F64)
    states = nom + (0.2 + t)[None, None, :, None] * (xi @ mix) * eps.sqrt()[:, None, None, :]
    split = _split(states, eps)
    return split, split.nominal_rows()


# ---------------------------------------------------------------------------------------- the trust region
@pytest.mark.parametrize("seed, a_scale", [(0, 0.0), (1, 1e-6), (2, 0.1), (3, 1.0), (4, 30.0)])
def test_ball_max_matches_sdp(seed, a_scale):
    g = torch.Generator().manual_seed(seed)
    n = 6
    B = torch.randn(n, n, generator=g, dtype=F64) * (0.3 + seed)
    a = torch.randn(n, generator=g, dtype=F64) * a_scale
    value, y = ball_max_quadratic(a[None], B[None])
    ref = _sdp_max(a.numpy(), B.numpy())
    assert value.item() == pytest.approx(ref, rel=1e-6)  # Clarabel's interior point reaches ~1e-8 here
    assert y.norm().item() == pytest.approx(1.0, abs=1e-12)
    assert ((a + B @ y[0]) ** 2).sum().item() == pytest.approx(value.item(), rel=1e-12)


def test_ball_max_hard_case_closed_form_and_sdp():
    # BᵀB = diag(1, 4, 9, 9); a has no component on the top eigenspace and z(μ_max) is inside the ball:
    # ν = μ_max = 9 and c = |a|² + 9 + Σ b_i²/(9 − μ_i) with b = Bᵀa = (0.1, 0.4, 0, 0)
    B = torch.diag(torch.tensor([1.0, 2.0, 3.0, 3.0], dtype=F64))
    a = torch.tensor([0.1, 0.2, 0.0, 0.0], dtype=F64)
    exact = 0.05 + 9 + 0.01 / 8 + 0.16 / 5
    for shift in (0.0, 1e-9):  # the hard case and a nearly hard one
        aa = a + torch.tensor([0.0, 0.0, shift, 0.0], dtype=F64)
        value, y = ball_max_quadratic(aa[None], B[None])
        assert value.item() == pytest.approx(exact, rel=1e-8)
        assert ((aa + B @ y[0]) ** 2).sum().item() == pytest.approx(value.item(), rel=1e-12)
        assert value.item() == pytest.approx(_sdp_max(aa.numpy(), B.numpy()), rel=1e-7)


@pytest.mark.parametrize("r, a", [(0.5, [0.0, 0.0, 0.0]), (0.5, [0.3, -0.4, 0.0]), (2.0, [10.0, 0.0, 1.0])])
def test_ball_in_ball_closed_form(r, a):
    # E(a, r² I) in the unit-shape ball about 0: the farthest point is at |a| + r
    a = torch.tensor(a, dtype=F64)
    value, _ = ball_max_quadratic(a[None], r * torch.eye(3, dtype=F64)[None])
    assert value.item() == pytest.approx((a.norm().item() + r) ** 2, rel=1e-12)


def test_ball_max_against_sampling():
    # a lower bound from 400k points of the unit sphere in 3-D must lie below the value and within 1e-3 of it
    g = torch.Generator().manual_seed(7)
    Y = torch.randn(400_000, 3, generator=g, dtype=F64)
    Y = Y / Y.norm(dim=1, keepdim=True)
    for _ in range(5):
        B = torch.randn(3, 3, generator=g, dtype=F64)
        a = torch.randn(3, generator=g, dtype=F64)
        value, _ = ball_max_quadratic(a[None], B[None])
        sampled = ((a + Y @ B.T) ** 2).sum(1).max().item()
        assert sampled <= value.item() * (1 + 1e-12)
        assert sampled >= value.item() * (1 - 1e-3)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 8), st.integers(0, 2 ** 31 - 1), st.floats(1e-3, 1e3), st.floats(0.0, 1e2))
def test_ball_max_is_attained_and_bounds_every_point(n, seed, b_scale, a_scale):
    g = torch.Generator().manual_seed(seed)
    B = torch.randn(1, n, n, generator=g, dtype=F64) * b_scale
    a = torch.randn(1, n, generator=g, dtype=F64) * a_scale
    value, y = ball_max_quadratic(a, B)
    Y = torch.randn(200, n, generator=g, dtype=F64)
    Y = Y / Y.norm(dim=1, keepdim=True).clamp_min(1.0)
    f = ((a + Y @ B[0].T) ** 2).sum(1)
    assert bool((f <= value * (1 + 1e-10)).all())
    assert ((a + (B @ y.unsqueeze(-1)).squeeze(-1)) ** 2).sum().item() == pytest.approx(value.item(), rel=1e-9)


def test_ball_max_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"a must be \(batch, n\) and B \(batch, n, n\); got \(2, 3\) and \(2, 3, 2\)"):
        ball_max_quadratic(torch.zeros(2, 3), torch.zeros(2, 3, 2))
    with pytest.raises(ValueError, match="a and B must be finite"):
        ball_max_quadratic(torch.full((1, 2), math.nan), torch.zeros(1, 2, 2))


# ------------------------------------------------------------------------------------------ the agreement
def test_identical_predictions_give_ratio_one():
    split, _ = _cloud_split()
    r = infoset_agreement(split, split.data.states.clone(), every_steps=5, epsilon_star=0.25)
    assert r.times == pytest.approx((0.5, 1.0, 1.5, 2.0))
    for rr in r.j1_ratio + r.semi_axis_ratio:
        assert (rr.min, rr.median, rr.max) == pytest.approx((1.0, 1.0, 1.0), abs=1e-12)
    assert r.containment == pytest.approx(r.inclusion_containment, rel=1e-12)
    assert r.finite == (True, True)


def test_predictions_scaled_toward_the_nominal_quarter_the_j1():
    split, nom = _cloud_split()
    pred = nom + 0.5 * (split.data.states - nom)
    tol = 1e-4
    r = infoset_agreement(split, pred, every_steps=4, epsilon_star=0.25, tol=tol)
    # each J1 is within a factor 1 + tol above its optimum, and the optimum scales exactly by 0.25
    for rr in r.j1_ratio:
        for v in (rr.min, rr.median, rr.max):
            assert v == pytest.approx(0.25, rel=2 * tol)
    for rr in r.semi_axis_ratio:  # the largest semi-axis moves by at most the shape's own (1 + tol)
        assert rr.median == pytest.approx(0.5, rel=2 * tol)
    assert r.padded == 0.0


def _ball_split(r: float, offset: float, M: int = 1, T: int = 6):
    """Inclusion: the nominal and the 24 points nominal ± r √ε_i e_i (their min-trace ellipsoid is the ball of
    radius r in tube units); predictions: the truth shifted by ``offset`` tube half-widths along state 0."""
    eps = torch.linspace(0.5, 4.0, N, dtype=F64).repeat(M, 1)
    nom = torch.linspace(-1, 1, T + 1, dtype=F64)[:, None] * torch.arange(1, N + 1, dtype=F64)  # (time, state)
    pts = torch.cat([torch.zeros(1, N, dtype=F64), r * torch.eye(N, dtype=F64), -r * torch.eye(N, dtype=F64)])
    states = nom[None, None] + (pts[None, :, None, :] * eps.sqrt()[:, None, None, :])
    split = _split(states, eps)
    shift = torch.zeros(N, dtype=F64)
    shift[0] = offset
    return split, split.data.states + shift * eps[0].sqrt()


@pytest.mark.parametrize("offset, scale, contained", [(0.1, None, True), (0.3, None, False), (0.3, 0.5, True)])
def test_containment_of_a_ball_in_the_models_tube(offset, scale, contained):
    split, pred = _ball_split(r=0.3, offset=offset)
    res = infoset_agreement(split, pred, every_steps=2, epsilon_star=0.25, scale=scale)
    assert res.containment[0] == pytest.approx((0.3 + offset) ** 2, rel=3e-4)  # min-trace tol 1e-4 on the ball
    assert res.inclusion_containment[0] == pytest.approx(0.09, rel=3e-4)
    assert res.contained == (contained,)
    assert res.scale == (0.25 if scale is None else scale)
    assert res.j1_ratio[0].median == pytest.approx(1.0, abs=1e-9)  # a shift changes no size


def test_failed_rows_are_left_out():
    split, _ = _cloud_split(M=2)
    states = split.data.states.clone()
    states[3] += 1e3  # row 3 (maneuver 0) diverged
    ok = split.ok.clone()
    ok[3] = False
    bad = Split(name=split.name, data=TrajectoryData(t=split.data.t, states=states, controls=split.data.controls,
                                                     params=split.data.params),
                maneuver_names=split.maneuver_names, kinds=split.kinds, roles=split.roles, eps_add=split.eps_add,
                ok=ok, nominal_index=0)
    ref_states = split.data.states.clone()
    ref_states[3] = ref_states[0]  # the same cloud without row 3: a duplicate of the nominal changes nothing
    ref = Split(name=split.name, data=TrajectoryData(t=split.data.t, states=ref_states, controls=split.data.controls,
                                                     params=split.data.params),
                maneuver_names=split.maneuver_names, kinds=split.kinds, roles=split.roles, eps_add=split.eps_add,
                ok=split.ok, nominal_index=0)
    pred = states * 1.01
    pred_ref = ref_states * 1.01
    a = infoset_agreement(bad, pred, every_steps=10, epsilon_star=0.25)
    b = infoset_agreement(ref, pred_ref, every_steps=10, epsilon_star=0.25)
    assert a.to_json() == b.to_json()
    ok[0] = False
    nominal_failed = Split(name="s", data=bad.data, maneuver_names=bad.maneuver_names, kinds=bad.kinds,
                           roles=bad.roles, eps_add=bad.eps_add, ok=ok, nominal_index=0)
    with pytest.raises(ValueError, match="the nominal row of maneuver 'm0' failed"):
        infoset_agreement(nominal_failed, pred, every_steps=10, epsilon_star=0.25)


def test_non_finite_predictions_mark_the_maneuver():
    split, _ = _cloud_split(M=2)
    pred = split.data.states.clone()
    pred[45, 7:] = math.nan  # maneuver 1, from step 7
    r = infoset_agreement(split, pred, every_steps=5, epsilon_star=0.25)
    assert r.finite == (True, False)
    assert r.contained[1] is False and math.isinf(r.containment[1]) and math.isinf(r.j1_ratio[1].median)
    assert r.j1_ratio[0].median == pytest.approx(1.0, abs=1e-12)
    assert math.isfinite(r.inclusion_containment[1])


def test_json_round_trip():
    split, nom = _cloud_split()
    r = infoset_agreement(split, nom + 0.7 * (split.data.states - nom), every_steps=5, epsilon_star=0.25)
    back = InfosetAgreement.from_json(json.loads(json.dumps(r.to_json())))
    assert back == r
    assert back.all_contained == all(back.contained)


@pytest.mark.parametrize("kwargs, match", [
    (dict(every_steps=0), r"every_steps must be an integer in 1..20 \(the split's time steps\), got 0"),
    (dict(every_steps=21), r"every_steps must be an integer in 1..20 \(the split's time steps\), got 21"),
    (dict(every_steps=2.0), r"every_steps must be an integer in 1..20 \(the split's time steps\), got 2.0"),
    (dict(every_steps=2, epsilon_star=0.0), r"epsilon_star must be a finite number > 0, got 0.0"),
    (dict(every_steps=2, scale=math.nan), r"scale must be a finite number > 0, got nan"),
])
def test_bad_arguments(kwargs, match):
    split, _ = _cloud_split(M=1, W=5)
    kwargs = {"epsilon_star": 0.25, **kwargs}
    with pytest.raises(ValueError, match=match):
        infoset_agreement(split, split.data.states, **kwargs)


def test_bad_prediction_shape():
    split, _ = _cloud_split(M=1, W=5)
    with pytest.raises(ValueError, match=r"predictions have shape \(5, 20, 12\), the split's trajectories "
                                         r"\(5, 21, 12\)"):
        infoset_agreement(split, split.data.states[:, 1:], every_steps=2, epsilon_star=0.25)
