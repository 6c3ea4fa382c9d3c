import pytest
import torch

from neurofuzzy.anfis import RULE_INITIALISERS, ANFIS, check_grid, get_rule_initialiser, register_rule_initialiser

from tests.anfis import problems as P


@pytest.mark.parametrize("init", sorted(RULE_INITIALISERS))
def test_clusterers_find_known_centres(init):
    pts, centres = P.blobs()
    found, spreads = get_rule_initialiser(init)(pts, 3, seed=0)
    assert found.shape == (3, 2) and spreads.shape == (3, 2)
    # each true centre has a found centre within 0.3 (the blob std is 0.3; 60 points per blob)
    d = torch.cdist(centres, found)
    assert float(d.min(1).values.max()) < 0.3, (init, found)
    assert bool((spreads > 0).all())


@pytest.mark.parametrize("init", sorted(RULE_INITIALISERS))
def test_clusterers_deterministic_and_chosen_count(init):
    g = torch.Generator().manual_seed(0)
    z = torch.rand(200, 3, generator=g, dtype=torch.float64)
    for c in (1, 2, 5, 16):
        a = get_rule_initialiser(init)(z, c, seed=7)
        b = get_rule_initialiser(init)(z, c, seed=7)
        assert a[0].shape == (c, 3)
        torch.testing.assert_close(a[0], b[0], rtol=0, atol=0)


def test_cluster_errors():
    with pytest.raises(ValueError, match="unknown rule initialiser 'dbscan'; valid: .*fcm"):
        get_rule_initialiser("dbscan")
    with pytest.raises(ValueError, match="8 rules need at least 8 data points"):
        ANFIS.from_clusters(torch.rand(5, 2), 8)
    with pytest.raises(TypeError, match=r"^rule initialiser 'x': expected a callable, got int$"):
        register_rule_initialiser("x", 3)


def test_custom_initialiser_is_used():
    def corners(z, n_rules, *, seed=0):
        return z[:n_rules].clone(), torch.ones(n_rules, z.shape[1], dtype=z.dtype)

    register_rule_initialiser("first_points", corners)
    try:
        X = torch.rand(10, 2, dtype=torch.float64)
        model = ANFIS.from_clusters(X, 3, init="first_points")
        torch.testing.assert_close(model.mf.natural()["c"], X[:3])
    finally:
        RULE_INITIALISERS.unregister("first_points")


def test_check_grid_counts_and_refuses():
    assert check_grid([2, 3, 4]) == 24
    with pytest.raises(ValueError, match=r"MFs \[3, 4, 5\] gives 60 rules .*max_rules=50"):
        check_grid([3, 4, 5], max_rules=50)
