import numpy as np
import pytest
import torch

from neurofuzzy.cli import main


def _write(path, rows, header=None):
    lines = ([",".join(header)] if header else []) + [",".join(str(v) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture
def tables(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (80, 2))
    y = np.sin(2 * X[:, 0]) * X[:, 1]
    train = _write(tmp_path / "train.csv", np.c_[X, y].tolist(), header=["a", "b", "target"])
    check = _write(tmp_path / "check.csv", np.c_[X[:30] * 0.9, y[:30]].tolist())
    xonly = _write(tmp_path / "x.csv", X[:7].tolist())
    return tmp_path, train, check, xonly, X


def _one_error_line(capsys, code, pattern):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("neurofuzzy anfis: error: ")
    assert pattern in err[0], err[0]


def test_fit_then_predict_round_trip(tables, capsys):
    tmp, train, check, xonly, X = tables
    out = tmp / "model.ts"
    assert main(["anfis", "fit", train, "--check", check, "--mfs", "3", "--epochs", "15", "--out", str(out),
                 "--print-rules", "--plot", str(tmp / "mf.png")]) == 0
    text = capsys.readouterr().out
    assert "9 rules" in text and "train RMSE" in text and "check RMSE" in text and "NDEI" in text
    assert "rule 1: if a is A1 and b is B1 then target =" in text
    assert (tmp / "mf.png").read_bytes()[:4] == b"\x89PNG"
    pred = tmp / "pred.csv"
    assert main(["anfis", "predict", str(out), xonly, "--out", str(pred)]) == 0
    got = np.loadtxt(pred).reshape(-1)
    module = torch.jit.load(str(out))
    expect = module(torch.tensor(X[:7], dtype=torch.float32)).reshape(-1).numpy()
    np.testing.assert_allclose(got, expect, rtol=1e-6, atol=1e-7)
    assert module(torch.zeros(4, 2)).shape == (4, 1)


def test_fit_clustered_and_adam(tables, capsys):
    tmp, train, check, xonly, X = tables
    for init in ("fcm", "subtractive", "kmeans"):
        assert main(["anfis", "fit", train, "--rules", "3", "--init", init, "--mf", "gauss", "--order", "0",
                     "--epochs", "5", "--optimizer", "adam", "--out", str(tmp / f"{init}.ts")]) == 0
    assert "3 rules (kmeans clusters, gaussmf, order 0)" in capsys.readouterr().out


def _train_rmse(text):
    return float(text.split("train RMSE ")[-1].split()[0])


def test_fit_varpro_and_polish(tables, capsys):
    """--optimizer varpro trains; --polish after the hybrid rule lowers the training error it printed."""
    tmp, train, check, xonly, X = tables
    assert main(["anfis", "fit", train, "--mfs", "3", "--epochs", "10", "--optimizer", "varpro",
                 "--out", str(tmp / "vp.ts")]) == 0
    assert "train RMSE" in capsys.readouterr().out
    assert main(["anfis", "fit", train, "--mfs", "3", "--epochs", "10", "--out", str(tmp / "h.ts")]) == 0
    hybrid = _train_rmse(capsys.readouterr().out)
    assert main(["anfis", "fit", train, "--mfs", "3", "--epochs", "10", "--polish", "--out", str(tmp / "p.ts")]) == 0
    text = capsys.readouterr().out
    assert "then variable projection" in text
    assert _train_rmse(text) < 0.9 * hybrid  # measured: 0.006 x hybrid
    assert main(["anfis", "fit", train, "--ridge", "-1", "--out", str(tmp / "r.ts")]) == 2
    assert "--ridge must be >= 0" in capsys.readouterr().err


@pytest.mark.parametrize("content,pattern", [
    ("1,2,3\n4,nan,6\n", "line 2, column 2: 'nan' is not a finite number"),
    ("1,2,3\n4,abc,6\n", "line 2, column 2: 'abc' is not a number"),
    ("1\n2\n3\n", "1 column(s); training data needs at least 2"),
    ("1,2,3\n4,5\n", "line 2: 2 columns, expected 3"),
    ("", "no numeric rows"),
])
def test_fit_bad_files(tmp_path, capsys, content, pattern):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    code = main(["anfis", "fit", str(bad), "--out", str(tmp_path / "m.ts"), "--epochs", "1"])
    _one_error_line(capsys, code, pattern)
    assert not (tmp_path / "m.ts").exists()


def test_fit_refuses_big_grid_and_missing_file(tmp_path, capsys):
    rows = np.random.default_rng(0).uniform(size=(20, 13)).tolist()
    train = _write(tmp_path / "wide.csv", rows)
    _one_error_line(capsys, main(["anfis", "fit", train, "--out", str(tmp_path / "m.ts")]), "gives 4096 rules")
    _one_error_line(capsys, main(["anfis", "fit", str(tmp_path / "none.csv"), "--out", "m.ts"]),
                    "no such training data file")


def test_predict_bad_files(tables, capsys):
    tmp, train, check, xonly, X = tables
    model = tmp / "model.ts"
    assert main(["anfis", "fit", train, "--epochs", "2", "--out", str(model)]) == 0
    capsys.readouterr()
    wrong = _write(tmp / "wrong.csv", [[1, 2, 3, 4]])
    _one_error_line(capsys, main(["anfis", "predict", str(model), wrong]), "has 4 column(s); the model takes 2 input(s)")
    nan = _write(tmp / "nan.csv", [[1, "NaN"]])
    _one_error_line(capsys, main(["anfis", "predict", str(model), nan]), "not a finite number")
    text = _write(tmp / "text.csv", [[1, 2], ["x", 3]])
    _one_error_line(capsys, main(["anfis", "predict", str(model), text]), "'x' is not a number")
    one = _write(tmp / "one.csv", [[1], [2]])
    _one_error_line(capsys, main(["anfis", "predict", str(model), one]), "has 1 column(s)")
    _one_error_line(capsys, main(["anfis", "predict", xonly, xonly]), "unknown predictor file kind '.csv'")
    # with a target column: predictions plus the RMSE
    assert main(["anfis", "predict", str(model), train]) == 0
    captured = capsys.readouterr()
    assert len(captured.out.strip().splitlines()) == 80 and "RMSE" in captured.err
