"""MATLAB .fis files: hand-computed systems, round trips of trained models, and files written by MATLAB
(tests/anfis/data/README.md says where each comes from)."""

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import torch

from neurofuzzy.anfis import ANFIS, FIS, evaluate, read_fis, train_hybrid, write_fis
from neurofuzzy.anfis.membership import MEMBERSHIP_FUNCTIONS

from tests.anfis import problems as P

DATA = Path(__file__).parent / "data"

# ---- a 2-input, 4-rule grid computed by hand ------------------------------------------------------------------
#  x = (0.5, 1.5); A1 = tri(-2, 0, 2), A2 = tri(0, 2, 4) on x1; B1, B2 the same on x2
#  A1(0.5) = 1.5/2 = 3/4, A2(0.5) = 1/4, B1(1.5) = 1/4, B2(1.5) = 3/4
#  rules (A1,B1) (A1,B2) (A2,B1) (A2,B2): prod w = 3/16, 9/16, 1/16, 3/16 (sum 1)
#  outputs: x1 = 0.5; 2*x2 + 1 = 4; -x1 + x2 = 1; constant 3
#  y = 3/16*0.5 + 9/16*4 + 1/16*1 + 3/16*3 = (1.5 + 36 + 1 + 9)/16 = 47.5/16 = 95/32
#  min: w = 1/4, 3/4, 1/4, 1/4 (sum 3/2); y = (0.125 + 3 + 0.25 + 0.75)/1.5 = 4.125/1.5 = 11/4
#  rule 2 of weight 1/2 (prod): w2 = 9/32, Σw = 23/32, Σwz = 3/32 + 36/32 + 2/32 + 18/32 = 59/32:
#  wtaver 59/23, wtsum 59/32
HAND = """[System]
Name='hand'
Type='sugeno'
Version=2.0
NumInputs=2
NumOutputs=1
NumRules=4
AndMethod='{and_}'
OrMethod='probor'
ImpMethod='prod'
AggMethod='sum'
DefuzzMethod='{defuzz}'

[Input1]
Name='x1'
Range=[-2 4]
NumMFs=2
MF1='A1':'trimf',[-2 0 2]
MF2='A2':'trimf',[0 2 4]

[Input2]
Name='x2'
Range=[-2 4]
NumMFs=2
MF1='B1':'trimf',[-2 0 2]
MF2='B2':'trimf',[0 2 4]

[Output1]
Name='y'
Range=[0 4]
NumMFs=4
MF1='f1':'linear',[1 0 0]
MF2='f2':'linear',[0 2 1]
MF3='f3':'linear',[-1 1 0]
MF4='f4':'constant',[3]

[Rules]
1 1, 1 (1) : 1
1 2, 2 ({w2}) : 1
2 1, 3 (1) : 1
2 2, 4 (1) : 1
"""
HAND_X = [[0.5, 1.5]]


def hand(tmp_path, and_="prod", defuzz="wtaver", w2="1"):
    path = tmp_path / f"hand_{and_}_{defuzz}_{w2}.fis"
    path.write_text(HAND.format(and_=and_, defuzz=defuzz, w2=w2))
    return path


@pytest.mark.parametrize("and_, expected", [("prod", Fraction(95, 32)), ("min", Fraction(11, 4))])
def test_hand_computed_grid_reads_evaluates_and_round_trips(tmp_path, and_, expected):
    path = hand(tmp_path, and_)
    model = read_fis(path)
    assert model.config().partition == "grid" and model.n_rules == 4 and model.config().tnorm == and_
    x = torch.tensor(HAND_X, dtype=torch.float64)
    model.requires_grad_(False)
    assert float(model(x)) == pytest.approx(float(expected), abs=1e-12)
    assert float(evaluate(path, HAND_X)[0, 0]) == pytest.approx(float(expected), abs=1e-12)
    again = read_fis(write_fis(model, tmp_path / "again.fis")).requires_grad_(False)
    assert float(again(x)) == pytest.approx(float(expected), abs=1e-12)
    text = (tmp_path / "again.fis").read_text()
    assert "MF2='A2':'trimf',[0 2 4]" in text and "Name='x2'" in text and "2 1, 3 (1) : 1" in text


def test_hand_computed_weights_and_wtsum_evaluate_but_the_model_refuses(tmp_path):
    for defuzz, expected in (("wtaver", Fraction(59, 23)), ("wtsum", Fraction(59, 32))):
        path = hand(tmp_path, defuzz=defuzz, w2="0.5")
        fis = read_fis(path, as_fis=True)
        assert float(evaluate(fis, HAND_X)[0, 0]) == pytest.approx(float(expected), abs=1e-12)
        assert FIS.from_text(fis.to_text()) == fis  # text round trip of what the model cannot hold
        with pytest.raises(ValueError, match=r"hand_prod_.*\.fis: .*(weight 0.5|wtsum).*cannot express"):
            read_fis(path)


def test_or_not_and_zero_firing_follow_evalfis(tmp_path):
    text = HAND.format(and_="prod", defuzz="wtaver", w2="1").replace("1 1, 1 (1) : 1", "-1 1, 1 (1) : 2")
    fis = FIS.from_text(text, "or.fis")
    # rule 1 is now "x1 is not A1 or x2 is B1": probor(1 - 3/4, 1/4) = 1/4 + 1/4 - 1/16 = 7/16, z = 0.5
    # Σw = 7/16 + 9/16 + 1/16 + 3/16 = 20/16; Σwz = (3.5 + 36 + 1 + 9)/16 = 49.5/16 -> y = 49.5/20
    assert float(evaluate(fis, HAND_X)[0, 0]) == pytest.approx(49.5 / 20, abs=1e-12)
    with pytest.raises(ValueError, match="or.fis: rule 1 is an OR rule"):
        fis.to_model()
    # "not A1" fires far to the right; without it no rule fires there, and evalfis returns the middle of the
    # output range [0, 4]
    assert float(evaluate(fis, [[10.0, 10.0]])[0, 0]) == 10.0  # rule 1 alone: z = x1
    plain = FIS.from_text(HAND.format(and_="prod", defuzz="wtaver", w2="1"))
    assert float(evaluate(plain, [[10.0, 10.0]])[0, 0]) == 2.0


@pytest.mark.parametrize("mf", sorted(MEMBERSHIP_FUNCTIONS))
def test_trained_grid_model_round_trips_and_matches_evaluate(tmp_path, mf):
    g = torch.Generator().manual_seed(0)
    X = torch.rand(60, 2, generator=g, dtype=torch.float64) * 2 - 1
    y = P.smooth_target(X)
    model = ANFIS.from_grid(X, [3, 2], mf=mf, y=y)
    train_hybrid(model, X, y, epochs=3)  # moves the premises off the initial grid
    Xt = torch.rand(200, 2, generator=g, dtype=torch.float64) * 2.4 - 1.2
    with torch.no_grad():
        expect = model(Xt)
    again = read_fis(write_fis(model, tmp_path / f"{mf}.fis"))
    with torch.no_grad():
        assert torch.allclose(again(Xt), expect, atol=1e-6, rtol=0)
    # evaluate re-implements MATLAB's formulas: an independent check of the model's forward pass
    assert torch.allclose(evaluate(model, Xt), expect, atol=1e-9, rtol=0)


@pytest.mark.parametrize("order", [0, 1])
def test_clustered_multi_output_subset_model_round_trips(tmp_path, order):
    g = torch.Generator().manual_seed(1)
    X = torch.rand(80, 3, generator=g, dtype=torch.float64)
    Y = torch.cat([P.smooth_target(X[:, :2]), X[:, 2:] ** 2], 1)
    model = ANFIS.from_clusters(X, 4, n_outputs=2, premise_inputs=[0, 2], order=order, y=Y)
    train_hybrid(model, X, Y, epochs=3)
    path = write_fis(model, tmp_path / "c.fis", input_names=["u", "v", "w"], output_names=["p", "q"])
    fis = read_fis(path, as_fis=True)
    assert [len(v.mfs) for v in fis.inputs] == [4, 0, 4] and fis.rules[2].antecedent == (3, 0, 3)
    again = fis.to_model()
    assert again.config().partition == "cluster" and again.premise_inputs == [0, 2] and again.order == order
    with torch.no_grad():
        assert torch.allclose(again(X), model(X), atol=1e-6, rtol=0)
    assert torch.allclose(evaluate(fis, X), model(X).detach(), atol=1e-9, rtol=0)
    # names travel with the read model and are written again
    assert "Name='w'" in write_fis(again, tmp_path / "d.fis").read_text()


def test_two_rule_problem_matches_its_hand_value():
    assert float(evaluate(P.two_rule_model(), [P.TWO_RULE_X])[0, 0]) == pytest.approx(float(P.TWO_RULE_Y), abs=1e-12)
    assert float(evaluate(P.two_rule_model(tnorm="min"), [P.TWO_RULE_X])[0, 0]) == pytest.approx(
        float(P.TWO_RULE_Y_MIN), abs=1e-12)


# ---- files written by MATLAB ------------------------------------------------------------------------------------
def _gauss_grid_by_hand(text_params, consequents, x):
    """numpy: Σ_r w_r (p_r·x + q_r) / Σ_r w_r over the 3 × 3 gaussmf grid of the kzafeiroudi file."""
    mu = [np.exp(-((x[:, [j]] - np.array([c for _, c in text_params[j]])) ** 2)
                 / (2 * np.array([s for s, _ in text_params[j]]) ** 2)) for j in range(2)]
    w = (mu[0][:, :, None] * mu[1][:, None, :]).reshape(len(x), 9)  # rule (i, k) -> 3 i + k, first input slowest
    z = x @ consequents[:, :2].T + consequents[:, 2]
    return (w * z).sum(1) / w.sum(1)


def test_matlab_anfis_grid_file_loads_as_a_grid_model():
    path = DATA / "kzafeiroudi_anfis.fis"
    model = read_fis(path)
    cfg = model.config()
    assert cfg.partition == "grid" and list(cfg.mfs_per_input) == [3, 3] and cfg.mf == "gaussmf" and cfg.order == 1
    params = [[(80.8820768996031, 0.980874282981497), (80.8973153961977, 191.491778994071),
               (80.9089080073805, 381.993493853348)],
              [(38.2196240374351, 0.00153286005633507), (38.2203509426135, 90.0036180351884),
               (38.2249965558082, 179.997602235082)]]
    fis = read_fis(path, as_fis=True)
    consequents = np.array([mf.params for mf in fis.outputs[0].mfs])
    assert consequents[7].tolist() == [0.0500434539735185, -0.149805409089366, -3.39508723086555]
    x = np.random.default_rng(0).uniform([1, 0], [382, 180], (50, 2))
    expect = _gauss_grid_by_hand(params, consequents, x)
    np.testing.assert_allclose(evaluate(path, x)[:, 0], expect, rtol=1e-12, atol=1e-12)
    with torch.no_grad():
        np.testing.assert_allclose(model(torch.from_numpy(x)).numpy()[:, 0], expect, rtol=1e-10, atol=1e-10)
    assert 0.29 < float(np.median(expect)) < 8.71  # the file's output range


def test_matlab_file_with_absent_inputs_evaluates_and_is_refused_as_a_model(tmp_path):
    path = DATA / "marius_juston_anfis.fis"
    with pytest.raises(ValueError, match=r"marius_juston_anfis.fis: rule 1 leaves out input\(s\) \['theta_near'\]"):
        read_fis(path)
    fis = read_fis(path, as_fis=True)
    assert len(fis.rules) == 25 and fis.rules[5].antecedent == (2, 0, 1)
    # (dis, theta_far, theta_near) = (0.3, 0.5, -0.2): dis is 'zero' 0.875 and 'close_right' 0.125;
    # theta_near is 'close_left' 0.125 and 'zero' 0.875; the rules "3 0 2", "3 0 3", "4 0 2", "4 0 3" fire with
    # 0.109375, 0.765625, 0.015625, 0.109375 (sum 1) on outputs 0.25, 0.375, 0.875, 1 -> 0.4375
    assert float(evaluate(fis, [0.3, 0.5, -0.2])[0]) == pytest.approx(0.4375, abs=1e-12)
    assert FIS.from_text(write_fis(fis, tmp_path / "m.fis").read_text()) == fis


def test_matlab_file_with_mixed_mf_types(tmp_path):
    path = DATA / "alibizhan_sugeno.fis"
    with pytest.raises(ValueError, match=r"alibizhan_sugeno.fis: it mixes membership types \['trapmf', 'trimf'\]"):
        read_fis(path)
    fis = read_fis(path, as_fis=True)
    # (35, 72): az 1/8, orta 1/4 on mKare; iyi 1/2 on konum; rules "1 3 -> orta", "2 3 -> yuksek" fire 1/16, 1/8
    # orta = 0.2*35 + 0.4*72 + 0.59 = 36.39, yuksek = 0.5*35 + 0.63*72 + 0.7 = 63.56
    expect = (36.39 / 16 + 63.56 / 8) / (3 / 16)
    assert float(evaluate(fis, [[35.0, 72.0]])[0, 0]) == pytest.approx(expect, abs=1e-9)
    # the vertical edge of trimf [0 0 40] (a = b): μ(0) = 1, and trapmf [64 80 100 100] is 1 at 100
    assert float(evaluate(fis, [[0.0, 100.0]])[0, 0]) == pytest.approx(0.2 * 0 + 0.4 * 100 + 0.59, abs=1e-12)
    assert FIS.from_text(write_fis(fis, tmp_path / "m.fis").read_text()) == fis


def test_matlab_file_round_trips_through_the_model(tmp_path):
    model = read_fis(DATA / "kzafeiroudi_anfis.fis")
    text = write_fis(model, tmp_path / "k.fis").read_text()
    original = read_fis(DATA / "kzafeiroudi_anfis.fis", as_fis=True)
    assert FIS.from_text(text) == original  # same names, ranges, labels and numbers (to the last digit)


# ---- refusals ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("change, message", [
    (("Type='sugeno'", "Type='mamdani'"), r"bad.fis: Type='mamdani': only Sugeno"),
    (("'trimf',[0 2 4]", "'linsmf',[0 2]"), r"bad.fis: input 'x1' MF 'A2': membership type 'linsmf' is not supp"),
    (("'trimf',[0 2 4]", "'trimf',[0 2]"), r"trimf takes 3 parameters, got 2"),
    (("NumRules=4", "NumRules=5"), r"NumRules=5 but \[Rules\] lists 4"),
    (("2 2, 4 (1) : 1", "2 2, 4 1 : 1"), r"bad.fis: line \d+: expected a rule like"),
    (("2 2, 4 (1) : 1", "2 3, 4 (1) : 1"), r"rule 4 names MF 3 of input 'x2', which has 2"),
    (("AndMethod='prod'", "AndMethod='mymin'"), r"AndMethod='mymin' is not supported"),
    (("'trimf',[0 2 4]", "'trimf',[2 0 4]"), r"MF 'A2' \(trimf \[2.0, 0.0, 4.0\]\) has unordered corners"),
])
def test_bad_files_give_one_clear_error(tmp_path, change, message):
    path = tmp_path / "bad.fis"
    path.write_text(HAND.format(and_="prod", defuzz="wtaver", w2="1").replace(*change, 1))
    with pytest.raises(ValueError, match=message):
        read_fis(path)


def test_dsigmf_is_converted_only_where_matlab_and_the_model_agree(tmp_path):
    text = HAND.format(and_="prod", defuzz="wtaver", w2="1").replace("'trimf',[-2 0 2]", "'dsigmf',[3 -1 3 1]")
    text = text.replace("'trimf',[0 2 4]", "'dsigmf',[3 1 3 3]")
    fis = FIS.from_text(text, "d.fis")
    x = torch.rand(30, 2, dtype=torch.float64) * 6 - 2
    with torch.no_grad():
        assert torch.allclose(fis.to_model()(x), evaluate(fis, x), atol=1e-12)
    crossing = FIS.from_text(text.replace("'dsigmf',[3 1 3 3]", "'dsigmf',[3 1 1 3]", 1), "d.fis")
    with pytest.raises(ValueError, match=r"d.fis: input 'x1' MF 'A2' .* is MATLAB's \|f1 - f2\| and differs .* by up"):
        crossing.to_model()


def test_evaluate_keeps_the_kind_of_its_input():
    model = P.two_rule_model()
    y = evaluate(model, torch.tensor([P.TWO_RULE_X], dtype=torch.float32))
    assert isinstance(y, torch.Tensor) and y.dtype == torch.float32 and y.shape == (1, 1)
    y = evaluate(model, np.array(P.TWO_RULE_X))
    assert isinstance(y, np.ndarray) and y.shape == (1,) and y.dtype == np.float64
    with pytest.raises(ValueError, match=r"X must have shape \(batch, 2\)"):
        evaluate(model, np.zeros((3, 4)))
    with pytest.raises(TypeError, match="evaluate needs a FIS"):
        evaluate("not a model".split(), [[0.0, 0.0]])
    with pytest.raises(FileNotFoundError, match="no such FIS file"):
        read_fis("/nonexistent/x.fis")


# ---- rules as text and the command line ------------------------------------------------------------------------
def test_rules_and_parameters_use_the_files_names():
    from neurofuzzy.anfis import membership_table, rules_to_text

    model = read_fis(DATA / "kzafeiroudi_anfis.fis")
    lines = rules_to_text(model).splitlines()
    assert lines[7].startswith("rule 8: if input1 is in1mf3 and input2 is in2mf2 then output = 0.05004*input1 - ")
    assert "input2: in2mf2 = gaussmf(sigma=38.22, c=90)" in membership_table(model).splitlines()


def test_cli_prints_parameters_writes_fis_and_predicts_from_fis(tmp_path, capsys):
    from neurofuzzy.cli import main

    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (60, 2))
    table = np.c_[X, np.sin(2 * X[:, 0]) * X[:, 1]]
    (tmp_path / "t.csv").write_text("a,b,target\n" + "\n".join(",".join(map(repr, r)) for r in table.tolist()))
    np.savetxt(tmp_path / "x.csv", X[:6], delimiter=",")
    assert main(["anfis", "fit", str(tmp_path / "t.csv"), "--mfs", "2", "--epochs", "3", "--params",
                 "--fis", str(tmp_path / "m.fis"), "--out", str(tmp_path / "m.ts")]) == 0
    out = capsys.readouterr().out
    assert "rule 4: if a is A2 and b is B2 then target =" in out and "membership functions:" in out
    assert "a: A2 = gbellmf(a=" in out and ", b=" in out and ", c=" in out
    fis = read_fis(tmp_path / "m.fis", as_fis=True)
    assert [v.name for v in fis.inputs] == ["a", "b"] and fis.outputs[0].name == "target"
    assert fis.inputs[0].range == (float(X[:, 0].min()), float(X[:, 0].max()))  # the data's range, as anfis
    assert main(["anfis", "predict", str(tmp_path / "m.fis"), str(tmp_path / "x.csv"),
                 "--out", str(tmp_path / "p.csv")]) == 0
    module = torch.jit.load(str(tmp_path / "m.ts"))
    expect = module(torch.tensor(X[:6], dtype=torch.float32)).double().numpy()[:, 0]
    np.testing.assert_allclose(np.loadtxt(tmp_path / "p.csv"), expect, rtol=0, atol=1e-5)  # float32 predictor
    assert main(["anfis", "fit", str(tmp_path / "t.csv"), "--fis", str(tmp_path / "t.csv" / "m.fis"),
                 "--out", str(tmp_path / "n.ts")]) == 2
    assert "--fis" in capsys.readouterr().err and not (tmp_path / "n.ts").exists()


def test_negative_gaussian_width_reads_as_its_absolute_value():
    # MATLAB's gaussmf uses σ², so genfis files with a negative σ (they exist) mean |σ|
    text = HAND.format(and_="prod", defuzz="wtaver", w2="1").replace("'trimf',[-2 0 2]", "'gaussmf',[-1.5 0]")
    text = text.replace("'trimf',[0 2 4]", "'gaussmf',[2 2]")
    fis = FIS.from_text(text, "g.fis")
    x = torch.rand(20, 2, dtype=torch.float64) * 6 - 2
    model = fis.to_model()
    assert float(model.mf.natural()["sigma"][0]) == pytest.approx(1.5, abs=1e-12)
    with torch.no_grad():
        assert torch.allclose(model(x), evaluate(fis, x), atol=1e-12)
