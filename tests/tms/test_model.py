import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
import torch

from neurofuzzy.tms import DynamicModelConfig, FuzzyDynamicModel, initialise
from neurofuzzy.train import load_checkpoint, save_checkpoint
from tests.tms.systems import every, problem


def _model(rules=3, **kw):
    torch.manual_seed(0)
    m = FuzzyDynamicModel(DynamicModelConfig(2, 1, 1, rules, **kw), dtype=torch.float64)
    with torch.no_grad():
        m.anfis.consequent.normal_()
        m.anfis.mf.c.normal_()
    return m


def _inputs(b=5, t=7):
    g = torch.Generator().manual_seed(1)
    return (torch.randn(b, 2, generator=g, dtype=torch.float64), torch.randn(b, t, 1, generator=g,
                                                                            dtype=torch.float64),
            torch.randn(b, 1, generator=g, dtype=torch.float64))


def test_rollout_is_repeated_step_and_firing_is_normalised():
    m = _model()
    x0, u, p = _inputs()
    traj = m.rollout(x0, u, p)
    assert traj.shape == (5, 8, 2)
    x = x0
    for k in range(7):
        x = m.step(x, u[:, k], p)
        torch.testing.assert_close(traj[:, k + 1], x)
    w = m.firing_strengths(torch.full((3, 2), 1e30, dtype=torch.float64), p[:3])
    assert torch.isfinite(w).all() and torch.allclose(w.sum(1), torch.ones(3, dtype=torch.float64))


def test_least_squares_start_recovers_exact_linear_discretisation():
    """One rule on the linear system: the one-step map must equal the ZOH discretisation computed by expm."""
    train, _ = problem("linear")
    data = every(train, 5)
    m = FuzzyDynamicModel(DynamicModelConfig(2, 1, 1, 1), dtype=torch.float64)
    initialise(m, data)
    a = np.array([[0.0, 1.0], [-1.0, -0.6]])
    b = np.array([[0.0], [1.0]])
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2:] = a, b
    e = scipy.linalg.expm(aug * 0.25)
    phi, gam = e[:2, :2], e[:2, 2:]
    rng = np.random.default_rng(0)
    x, u, p = rng.uniform(-1, 1, (20, 2)), rng.uniform(-1, 1, (20, 1)), rng.uniform(-0.5, 0.5, (20, 1))
    ref = x @ phi.T + (u + p) @ gam.T
    got = m.step(*(torch.tensor(v) for v in (x, u, p))).detach().numpy()
    np.testing.assert_allclose(got, ref, atol=1e-6)  # LS on simulated data (rtol 1e-9 integrator)


def test_long_rollouts_stay_finite_and_bounded():
    m = _model(rules=4)
    with torch.no_grad():
        m.anfis.consequent.mul_(1e6)
    x0, _, p = _inputs(b=3)
    u = torch.randn(3, 300, 1, dtype=torch.float64) * 1e3
    with torch.no_grad():
        m.dx_mean.fill_(0.3)
        traj = m.rollout(x0, u, p)
    bound = 300 * m.increment_bound * m.dx_scale  # |x(T) − x(0) − T m_Δ| ≤ T b s_Δ
    assert torch.isfinite(traj).all()
    assert ((traj[:, -1] - x0 - 300 * m.dx_mean).abs() <= bound + 1e-6).all()


def test_scripted_model_matches_eager_and_survives_save_load(tmp_path):
    m = _model(rules=2, premise_states=(0,), premise_params=True, consequent_states=(1,))
    s = torch.jit.script(m)
    x0, u, p = _inputs()
    torch.testing.assert_close(s.rollout(x0, u, p), m.rollout(x0, u, p), rtol=0, atol=0)
    torch.testing.assert_close(s.step(x0, u[:, 0], p), m(x0, u[:, 0], p))
    s.save(str(tmp_path / "m.pt"))
    torch.save((x0, u, p, m.rollout(x0, u, p)), tmp_path / "io.pt")
    code = ("import sys, torch; sys.modules['neurofuzzy'] = None\n"
            f"m = torch.jit.load(r'{tmp_path / 'm.pt'}'); x0, u, p, y = torch.load(r'{tmp_path / 'io.pt'}')\n"
            "assert torch.equal(m.rollout(x0, u, p), y)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr


def test_rebuilt_from_weights_only_checkpoint(tmp_path):
    m = _model(rules=3, premise_states=(1,))
    save_checkpoint(tmp_path / "m.pt", m.checkpoint_payload(), kind="model")
    m2 = FuzzyDynamicModel.from_payload(load_checkpoint(tmp_path / "m.pt", kind="model"))
    assert m2.config == m.config and m2.num_parameters() == m.config.num_parameters()
    x0, u, p = _inputs()
    assert torch.equal(m2.rollout(x0, u, p), m.rollout(x0, u, p))


def test_gradcheck_of_step():
    m = _model(rules=2)
    x0, u, p = _inputs(b=2)
    x0.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: m.step(x, u[:, 0], p), (x0,))


@pytest.mark.parametrize("kw, match", [
    ({"premise_states": (0, 5)}, r"premise_states must be distinct state indices in \[0, 2\)"),
    ({"premise_states": (), "premise_params": False}, "premises need at least one input"),
    ({"dt": 0.0}, "dt must be > 0"),
])
def test_config_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        DynamicModelConfig(2, 1, 1, 2, **kw)


def test_one_step_map_is_an_anfis_and_its_memberships_plot(tmp_path):
    """F(z, u, p) is a neurofuzzy.anfis.ANFIS: premises on the premise states, first-order consequents over the
    regressors, one output per state; the increment is m_Δ + s_Δ ⊙ ANFIS(v)."""
    from neurofuzzy.anfis import ANFIS, plot_memberships

    m = _model(rules=3, premise_states=(1,), consequent_states=(0,))
    assert isinstance(m.anfis, ANFIS)
    cfg = m.anfis.config()
    assert (cfg.n_inputs, cfg.n_outputs, cfg.n_rules, cfg.order) == (2 + 1 + 1, 2, 3, 1)  # v = [x̄0, x̄1, ū, p̄]
    assert m.anfis.premise_inputs == [1]
    assert m.num_parameters() == m.config.num_parameters() == m.anfis.num_parameters()
    x0, u, p = _inputs()
    with torch.no_grad():
        m.dx_mean.fill_(0.1)
        m.dx_scale.fill_(2.0)
        v = torch.cat([x0, u[:, 0], p], dim=1)  # normalisation buffers are identity here (κ clamps nothing)
        torch.testing.assert_close(m.step(x0, u[:, 0], p), x0 + 0.1 + 2.0 * m.anfis(v).clamp(-8, 8))
    names = m.anfis_input_names(("x1", "x2"), ("u",), ("p",))
    assert names == ["x1", "x2", "u", "p"]
    png = plot_memberships(m.anfis, tmp_path / "mf.png", input_names=names)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_initialisation_places_rules_by_clustering_and_fits_by_least_squares():
    from neurofuzzy.anfis import solve_least_squares

    train, _ = problem("blended")
    data = every(train, 5)
    m = FuzzyDynamicModel(DynamicModelConfig(2, 1, 1, 2, premise_states=(0,)), dtype=torch.float64)
    rms = initialise(m, data, ridge=0.0, init="fcm")
    centres = m.anfis.mf.natural()["c"][:, 0]
    assert centres.min() < 0 < centres.max()  # two rules on either side of x1 = 0 (x1 tanh x1 blends there)
    # the consequents are the (unweighted) least-squares solution for Φ = w̄ ⊗ [v, 1] and the centred increments
    x, u, p, xn = (t.reshape(-1, t.shape[-1]) for t in (data.states[:, :-1], data.controls,
                                                        data.params[:, None].expand(-1, data.n_steps, 1),
                                                        data.states[:, 1:]))
    phi = m.design(x, u, p)
    theta = solve_least_squares(phi, (xn - x - m.dx_mean) / m.dx_scale)
    torch.testing.assert_close(m.anfis.consequent.reshape(-1, 2), theta.to(torch.float64), rtol=1e-6, atol=1e-8)
    assert rms < 0.2  # normalised units: over Δτ the blended map is close to, not exactly, a 2-rule TSK map
