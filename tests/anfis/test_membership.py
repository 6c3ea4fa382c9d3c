import math

import numpy as np
import pytest
import torch
from scipy.special import expit

from neurofuzzy.anfis import MEMBERSHIP_FUNCTIONS, MembershipFunction, get_membership, register_membership

KEYS = sorted(MEMBERSHIP_FUNCTIONS)
XS = np.linspace(-4.0, 6.0, 201)


def make(key, **nat):
    mf = MEMBERSHIP_FUNCTIONS[key]((1,), dtype=torch.float64)
    mf.set_natural(**{k: torch.tensor([v], dtype=torch.float64) for k, v in nat.items()})
    return mf


def mu(mf, xs=XS):
    with torch.no_grad():
        return mf.membership(torch.tensor(xs).reshape(-1, 1)).numpy().ravel()


def s_ref(t):  # MATLAB's spline, written from its definition, piecewise with numpy
    t = np.clip(t, 0, 1)
    return np.where(t <= 0.5, 2 * t ** 2, 1 - 2 * (1 - t) ** 2)


# references independent of the implementation: np.interp for piecewise-linear, scipy's expit for sigmoids,
# known points for the bell, a Gaussian pdf ratio for Gaussians
def test_trimf_matches_interp():
    np.testing.assert_allclose(mu(make("trimf", a=-1, b=0.5, c=3)), np.interp(XS, [-1, 0.5, 3], [0, 1, 0]), atol=1e-12)


def test_trapmf_matches_interp():
    np.testing.assert_allclose(mu(make("trapmf", a=-2, b=0, c=1, d=4)),
                               np.interp(XS, [-2, 0, 1, 4], [0, 1, 1, 0]), atol=1e-12)


def test_gaussmf_matches_normal_pdf_ratio():
    from scipy.stats import norm
    ref = norm.pdf(XS, loc=1.0, scale=0.7) / norm.pdf(1.0, loc=1.0, scale=0.7)
    np.testing.assert_allclose(mu(make("gaussmf", sigma=0.7, c=1.0)), ref, rtol=1e-10, atol=1e-300)


def test_gbellmf_known_points():
    a, b, c = 1.5, 2.5, 0.5
    m = make("gbellmf", a=a, b=b, c=c)
    pts = np.array([c, c - a, c + a, c + 2 * a])
    np.testing.assert_allclose(mu(m, pts), [1.0, 0.5, 0.5, 1.0 / (1.0 + 4.0 ** b)], rtol=1e-12)


def test_gauss2mf_flanks_and_plateau():
    from scipy.stats import norm
    m = make("gauss2mf", sigma1=0.5, c1=-1.0, sigma2=1.5, c2=2.0)
    ref = np.where(XS < -1, norm.pdf(XS, -1, 0.5) / norm.pdf(-1, -1, 0.5),
                   np.where(XS > 2, norm.pdf(XS, 2, 1.5) / norm.pdf(2, 2, 1.5), 1.0))
    np.testing.assert_allclose(mu(m), ref, rtol=1e-10)


def test_sigmoids_match_expit():
    np.testing.assert_allclose(mu(make("sigmf", a=2.0, c=1.0)), expit(2.0 * (XS - 1.0)), rtol=1e-10)
    np.testing.assert_allclose(mu(make("psigmf", a1=3.0, c1=-1.0, a2=-2.0, c2=2.0)),
                               expit(3 * (XS + 1)) * expit(-2 * (XS - 2)), rtol=1e-10, atol=1e-300)
    ref = np.maximum(expit(3 * (XS + 1)) - expit(2 * (XS - 2)), 0)
    np.testing.assert_allclose(mu(make("dsigmf", a1=3.0, c1=-1.0, a2=2.0, c2=2.0)), ref, atol=1e-12)


def test_splines():
    np.testing.assert_allclose(mu(make("smf", a=-1.0, b=3.0)), s_ref((XS + 1) / 4), atol=1e-12)
    np.testing.assert_allclose(mu(make("zmf", a=-1.0, b=3.0)), 1 - s_ref((XS + 1) / 4), atol=1e-12)
    ref = s_ref((XS + 2) / 2) * (1 - s_ref((XS - 3) / 2))
    np.testing.assert_allclose(mu(make("pimf", a=-2.0, b=0.0, c=3.0, d=5.0)), ref, atol=1e-12)
    m = make("smf", a=0.0, b=2.0)
    np.testing.assert_allclose(mu(m, np.array([0.0, 1.0, 2.0])), [0.0, 0.5, 1.0], atol=1e-12)


@pytest.mark.parametrize("key", KEYS)
def test_natural_round_trip(key):
    mf = MEMBERSHIP_FUNCTIONS[key]((3, 2), dtype=torch.float64)
    nat = mf.natural()
    again = MEMBERSHIP_FUNCTIONS[key]((3, 2), dtype=torch.float64)
    again.set_natural(**nat)
    for k in mf.PARAMS:
        torch.testing.assert_close(again.natural()[k], nat[k], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("key", KEYS)
def test_centre_placement_crosses_half(key):
    """init_from_centres: μ(c ± h) = ½ for bump-shaped families; monotone ones cross ½ at c."""
    mf = MEMBERSHIP_FUNCTIONS[key]((1,), dtype=torch.float64)
    mf.init_from_centres(torch.tensor([1.0]), torch.tensor([0.5]))
    if key in ("sigmf", "smf", "zmf"):
        np.testing.assert_allclose(mu(mf, np.array([1.0])), [0.5], atol=1e-9)
    elif key in ("dsigmf", "psigmf"):  # sigmoid edges at c ± h: ½ of each edge, times the other ~1
        v = mu(mf, np.array([0.5, 1.5]))
        np.testing.assert_allclose(v, [0.5, 0.5], atol=0.02)
    else:
        np.testing.assert_allclose(mu(mf, np.array([0.5, 1.0, 1.5])), [0.5, 1.0, 0.5], atol=1e-9)


@pytest.mark.parametrize("key", KEYS)
def test_gradcheck_float64(key):
    """Gradients in the (raw) parameters and the input agree with finite differences, off the kinks."""
    mf = MEMBERSHIP_FUNCTIONS[key]((2,), dtype=torch.float64)
    mf.init_from_centres(torch.tensor([0.0, 1.0]), torch.tensor([0.8, 1.3]))
    # points chosen away from the kinks of the piecewise families (corners of trimf/trapmf/pimf, spline joins)
    x = torch.tensor([[0.33, 0.71], [-0.47, 1.9], [0.61, 0.4]], dtype=torch.float64, requires_grad=True)
    params = tuple(mf.parameters())

    def f(xx, *ps):
        return torch.func.functional_call(mf, dict(zip([n for n, _ in mf.named_parameters()], ps)), (xx,))

    assert torch.autograd.gradcheck(f, (x, *params), eps=1e-6, atol=1e-6)


@pytest.mark.parametrize("key", KEYS)
def test_constraints_hold_under_any_raw_values(key):
    mf = MEMBERSHIP_FUNCTIONS[key]((50,), dtype=torch.float64)
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for p in mf.parameters():
            p.copy_(10 * torch.randn(p.shape, generator=g, dtype=torch.float64))
    nat = mf.natural()
    for k in ("sigma", "sigma1", "sigma2"):
        if k in nat:
            assert bool((nat[k] > 0).all())
    if key == "gbellmf":
        assert bool((nat["a"] > 0).all()) and bool((nat["b"] > 0).all())
    order = {"trimf": "abc", "trapmf": "abcd", "pimf": "abcd", "smf": "ab", "zmf": "ab"}.get(key)
    if order:
        for lo, hi in zip(order, order[1:]):
            assert bool((nat[lo] <= nat[hi]).all())
    if key == "gauss2mf":
        assert bool((nat["c1"] <= nat["c2"]).all())
    out = mf(torch.linspace(-50, 50, 50, dtype=torch.float64))
    assert bool(torch.isfinite(out).all()) and bool((out <= 1e-12).all())


@pytest.mark.parametrize("key", KEYS)
def test_log_membership_finite_far_away_and_at_centre(key):
    for dtype in (torch.float32, torch.float64):
        mf = MEMBERSHIP_FUNCTIONS[key]((1,), dtype=dtype)
        x = torch.tensor([0.0, 1e4, -1e4], dtype=dtype, requires_grad=True)
        out = mf(x)
        out.sum().backward()
        assert bool(torch.isfinite(out).all()), (key, out)
        assert bool(torch.isfinite(x.grad).all())
        assert all(bool(torch.isfinite(p.grad).all()) for p in mf.parameters())


def test_registry_errors_and_aliases():
    assert get_membership("gbell") is MEMBERSHIP_FUNCTIONS["gbellmf"]
    with pytest.raises(ValueError, match="unknown membership function 'nope'; valid: .*gaussmf"):
        get_membership("nope")
    with pytest.raises(TypeError, match="MembershipFunction subclass"):
        register_membership("bad", int)
    with pytest.raises(ValueError, match=r"has parameters \['sigma', 'c'\], not \['q'\]"):
        MEMBERSHIP_FUNCTIONS["gaussmf"]((1,)).set_natural(q=1.0)


def test_register_custom_family():
    class Cauchy(MembershipFunction):
        PARAMS = ("w", "c")
        RAW = ("w", "c")

        def forward(self, x):
            return -torch.log1p(((x - self.c) / self.w).square())

        def natural(self):
            return {"w": self.w.detach(), "c": self.c.detach()}

        def _raw_from_natural(self, nat):
            return dict(nat)

        def _natural_from_centres(self, c, h):
            return {"w": h, "c": c}

    register_membership("cauchymf", Cauchy)
    try:
        m = MEMBERSHIP_FUNCTIONS["cauchymf"]((1,), dtype=torch.float64)
        assert math.isclose(float(m.membership(torch.tensor([1.0], dtype=torch.float64)).detach()), 0.5)
    finally:
        MEMBERSHIP_FUNCTIONS.unregister("cauchymf")
