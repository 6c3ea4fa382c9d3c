
import pytest
import torch

from neurofuzzy.anfis import ANFIS, ANFISConfig, MEMBERSHIP_FUNCTIONS, fit_consequents

from tests.anfis import problems as P


def test_two_rule_tsk_by_hand():
    model = P.two_rule_model()
    x = torch.tensor([P.TWO_RULE_X], dtype=torch.float64)
    w = model.firing_strengths(x)[0].detach()
    assert [float(v) for v in w] == pytest.approx([float(f) for f in P.TWO_RULE_WEIGHTS], abs=1e-14)
    assert float(model(x).detach()) == pytest.approx(float(P.TWO_RULE_Y), abs=1e-14)
    assert float(P.two_rule_model(order=0)(x).detach()) == pytest.approx(float(P.TWO_RULE_Y), abs=1e-14)
    assert float(P.two_rule_model(tnorm="min")(x).detach()) == pytest.approx(float(P.TWO_RULE_Y_MIN), abs=1e-14)


def test_firing_strengths_rows_sum_to_one_and_shapes():
    g = torch.Generator().manual_seed(0)
    X = torch.rand(40, 5, generator=g, dtype=torch.float64)
    model = ANFIS.from_clusters(X, n_rules=4, n_outputs=3, premise_inputs=[1, 3])
    w = model.firing_strengths(X)
    assert w.shape == (40, 4)
    torch.testing.assert_close(w.sum(1), torch.ones(40, dtype=torch.float64))
    assert model(X).shape == (40, 3) and model(X).dtype == torch.float64
    assert (model.n_rules, model.n_inputs, model.n_outputs, model.premise_inputs) == (4, 5, 3, [1, 3])
    # premises on 2 inputs x 4 rules x 2 gauss params + consequents 4 x (5 + 1) x 3
    assert model.num_parameters() == 4 * 2 * 2 + 4 * 6 * 3


def test_jang_mackey_glass_structure_has_104_parameters():
    X = torch.rand(30, 4, dtype=torch.float64)
    model = ANFIS.from_grid(X, mfs_per_input=2, mf="gbellmf")
    assert model.n_rules == 16 and model.num_parameters() == 104


def test_grid_rules_match_matlab_order_and_memberships():
    X = torch.tensor([[0.0, 0.0], [2.0, 3.0]], dtype=torch.float64)
    model = ANFIS.from_grid(X, mfs_per_input=[2, 3], mf="trimf", order=0)
    assert model.n_rules == 6
    # rule r uses MF (r // 3) of x1 and MF (r % 3) of x2; grid centres at 0, 2 (x1) and 0, 1.5, 3 (x2)
    nat = model.mf.natural()
    torch.testing.assert_close(nat["b"], torch.tensor([0.0, 2.0, 0.0, 1.5, 3.0], dtype=torch.float64))
    x = torch.tensor([[2.0, 1.5]], dtype=torch.float64)  # exactly the centres of x1's MF 2 and x2's MF 2
    w = model.firing_strengths(x)[0]
    torch.testing.assert_close(w, torch.eye(6, dtype=torch.float64)[4])


def test_grid_refused_above_limit_with_rule_count():
    X = torch.rand(20, 12)
    with pytest.raises(ValueError, match=r"2 MFs on each of 12 inputs gives 4096 rules .*max_rules=1024.*clustering"):
        ANFIS.from_grid(X, mfs_per_input=2)


def test_tiny_memberships_are_stable():
    """A point far from every rule: all memberships underflow in the linear domain, not in the log domain."""
    for mf in ("gaussmf", "gbellmf", "trimf"):
        model = P.two_rule_model() if mf == "trimf" else ANFIS(n_inputs=2, n_rules=2, mf=mf, dtype=torch.float32)
        model = model.to(torch.float32)
        x = torch.tensor([[1e3, -1e3], [60.0, 60.0]], dtype=torch.float32, requires_grad=True)
        w = model.firing_strengths(x)
        y = model(x)
        y.sum().backward()
        assert bool(torch.isfinite(w).all()) and bool(torch.isfinite(y).all())
        torch.testing.assert_close(w.sum(1), torch.ones(2))
        assert bool(torch.isfinite(x.grad).all())
        assert all(bool(torch.isfinite(p.grad).all()) for p in model.parameters())
    # the product of 12 memberships of 1e-20 each is 1e-240: zero in float32, yet the strengths stay exact
    model = ANFIS(n_inputs=12, n_rules=2, mf="gaussmf", dtype=torch.float32)
    model.mf.set_natural(c=torch.stack([torch.zeros(12), torch.ones(12)]), sigma=torch.ones(2, 12))
    x = torch.full((1, 12), 10.0)
    log_w = model.log_firing_strengths(x)[0].double()
    expect = torch.tensor([-0.5 * 100 * 12, -0.5 * 81 * 12], dtype=torch.float64)
    # float32 guarantees a few ulps here, not exactness: σ = softplus(raw) + 1e-6 comes back from set_natural within
    # ~3 ulps of 1, each term ((x − c)/σ)² doubles that and adds two roundings (≤ 8 ulps, all of one sign), and the
    # 12-term sum adds ≤ 4 more (the vectorised kernels sum in another order than the scalar one: AVX2 gives -600,
    # default and AVX-512 -600 - 1 ulp). 16 ulps of the magnitude compared; an underflow would be off by 600.
    ulp = torch.finfo(torch.float32).eps
    torch.testing.assert_close(log_w, expect, rtol=16 * ulp, atol=0)
    torch.testing.assert_close(model.firing_strengths(x)[0].double(), torch.softmax(expect, 0), atol=1e-6, rtol=0)


def test_one_rule_is_a_linear_model():
    g = torch.Generator().manual_seed(0)
    X = torch.randn(50, 3, generator=g, dtype=torch.float64)
    y = X @ torch.tensor([[1.0], [-2.0], [0.5]], dtype=torch.float64) + 3.0
    model = ANFIS.from_clusters(X, n_rules=1, y=y)
    torch.testing.assert_close(model.firing_strengths(X), torch.ones(50, 1, dtype=torch.float64))
    torch.testing.assert_close(model(X), y)
    empty = ANFIS(n_inputs=3, n_rules=1, premise_inputs=(), dtype=torch.float64)
    fit_consequents(empty, X, y)
    torch.testing.assert_close(empty(X), y)


@pytest.mark.parametrize("partition", ["grid", "cluster"])
@pytest.mark.parametrize("mf", sorted(MEMBERSHIP_FUNCTIONS))
def test_state_dict_round_trip_rebuilds_from_config(tmp_path, partition, mf):
    g = torch.Generator().manual_seed(0)
    X = torch.rand(30, 3, generator=g, dtype=torch.float64)
    y = torch.rand(30, 2, generator=g, dtype=torch.float64)
    if partition == "grid":
        model = ANFIS.from_grid(X, [2, 3], n_outputs=2, mf=mf, premise_inputs=[0, 2], y=y)
    else:
        model = ANFIS.from_clusters(X, 3, n_outputs=2, mf=mf, premise_inputs=[2, 1], y=y)
    path = tmp_path / "m.pt"
    torch.save({"config": model.config().to_dict(), "state": model.state_dict()}, path)
    blob = torch.load(path, weights_only=True)
    fresh = ANFIS.from_config(blob["config"], dtype=torch.float64)
    assert not torch.equal(fresh.consequent, model.consequent)
    fresh.load_state_dict(blob["state"])
    for (n1, t1), (n2, t2) in zip(model.state_dict().items(), fresh.state_dict().items()):
        assert n1 == n2 and torch.equal(t1, t2)
    torch.testing.assert_close(fresh(X), model(X), rtol=0, atol=0)
    assert fresh.config() == model.config()


def test_config_validation_messages():
    with pytest.raises(ValueError, match="order must be 0"):
        ANFISConfig(n_inputs=2, n_rules=2, order=2)
    with pytest.raises(ValueError, match=r"premise_inputs \[5\] out of range for 3 inputs"):
        ANFISConfig(n_inputs=3, n_rules=2, premise_inputs=(0, 5))
    with pytest.raises(ValueError, match="unknown t-norm 'max'"):
        ANFISConfig(n_inputs=3, n_rules=2, tnorm="max")
    with pytest.raises(ValueError, match="needs n_rules >= 1"):
        ANFISConfig(n_inputs=3)
    with pytest.raises(ValueError, match="unknown ANFIS config keys"):
        ANFISConfig.from_dict({"n_inputs": 2, "n_rule": 3})


def test_input_checks():
    model = ANFIS(n_inputs=3, n_rules=2, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"shape \(batch, 3\), got \(4, 2\)"):
        model(torch.zeros(4, 2, dtype=torch.float64))
    with pytest.raises(TypeError, match="dtype torch.float32 differs from the model's torch.float64"):
        model(torch.zeros(4, 3))


def test_cluster_forward_is_one_broadcast_op_like_a_reference_loop():
    g = torch.Generator().manual_seed(3)
    X = torch.randn(25, 4, generator=g, dtype=torch.float64)
    model = ANFIS.from_clusters(X, 5, n_outputs=2, premise_inputs=[0, 3], mf="gbellmf", y=X[:, :2].sin())
    nat = model.mf.natural()
    a, b, c = nat["a"], nat["b"], nat["c"]
    out = torch.zeros(25, 2, dtype=torch.float64)
    for i in range(25):  # reference: rule by rule, input by input, in the linear domain
        ws, fs = [], []
        for r in range(5):
            w = 1.0
            for k, j in enumerate([0, 3]):
                w *= 1.0 / (1.0 + abs((X[i, j] - c[r, k]) / a[r, k]) ** (2 * b[r, k]))
            ws.append(w)
            fs.append(torch.cat([X[i], torch.ones(1, dtype=torch.float64)]) @ model.consequent[r].detach())
        tot = sum(ws)
        out[i] = sum(w / tot * f for w, f in zip(ws, fs))
    torch.testing.assert_close(model(X).detach(), out)
