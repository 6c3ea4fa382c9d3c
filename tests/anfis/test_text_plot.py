import torch

from neurofuzzy.anfis import ANFIS, membership_table, plot_memberships, rules_to_text

from tests.anfis import problems as P


def test_rules_to_text_two_rule_system():
    text = rules_to_text(P.two_rule_model())
    assert text.splitlines() == [
        "rule 1: if x1 is A1 and x2 is B1 then y = 2*x1 + 3*x2 + 1",
        "rule 2: if x1 is A2 and x2 is B2 then y = 1*x1 - 1*x2 - 1",
    ]
    table = membership_table(P.two_rule_model())
    assert "x2: B2 = trimf(a=1, b=1.75, c=2.5)" in table.splitlines()


def test_rules_to_text_grid_subset_and_names():
    X = torch.rand(20, 3, dtype=torch.float64)
    model = ANFIS.from_grid(X, [2, 2], premise_inputs=[0, 2], order=0)
    lines = rules_to_text(model, input_names=["u", "v", "w"], output_names=["out"]).splitlines()
    assert lines[1] == "rule 2: if u is A1 and w is C2 then out = 0"
    assert len(lines) == 4


def test_plot_writes_png(tmp_path):
    X = torch.rand(20, 2, dtype=torch.float64)
    model = ANFIS.from_grid(X, 3, mf="gbellmf")
    before = ANFIS.from_grid(X, 3, mf="gbellmf")
    model.mf.set_natural(c=model.mf.natural()["c"] + 0.1)
    path = plot_memberships(model, tmp_path / "mf.png", data=X, before=before, title="t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    clustered = ANFIS.from_clusters(X, 2)
    assert plot_memberships(clustered, tmp_path / "c.png", ranges=[(0, 1), (0, 1)]).stat().st_size > 1000


def test_plot_refuses_lists_of_the_wrong_length(tmp_path):
    import pytest

    model = ANFIS.from_grid(torch.rand(20, 2, dtype=torch.float64), 2, mf="gbellmf")
    for kw, what in (({"ranges": [(0, 1)]}, "ranges must give one entry per premise input (2), got 1"),
                     ({"input_names": ["a"]}, "input_names must give one entry per model input (2), got 1"),
                     ({"units": ["m", "s", "x"]}, "units must give one entry per model input (2), got 3")):
        with pytest.raises(ValueError, match=__import__("re").escape(what)):
            plot_memberships(model, tmp_path / "mf.png", **kw)
    assert not (tmp_path / "mf.png").exists()
