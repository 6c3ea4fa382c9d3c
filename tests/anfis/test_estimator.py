"""ANFISRegressor: scikit-learn's own estimator checks and model selection, and no scikit-learn at runtime."""

import subprocess
import sys
import warnings

import numpy as np
import pytest
import torch

from neurofuzzy.anfis import ANFISRegressor, evaluate, read_fis, write_fis


def _data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 2))
    return X, np.sin(2 * X[:, 0]) * np.cos(1.5 * X[:, 1]) + 0.3 * X[:, 1]


def test_check_estimator_passes():
    pytest.importorskip("sklearn", reason="scikit-learn is a test extra (pip install -e .[test])")
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        # it warns that the class does not inherit BaseEstimator: on purpose, scikit-learn is not a dependency
        warnings.filterwarnings("ignore", message=".*does not inherit from `sklearn.base.BaseEstimator`")
        check_estimator(ANFISRegressor(epochs=3))


def test_cross_validation_and_grid_search():
    pytest.importorskip("sklearn", reason="scikit-learn is a test extra (pip install -e .[test])")
    from sklearn.base import clone
    from sklearn.model_selection import GridSearchCV, KFold, cross_val_score

    X, y = _data()
    scores = cross_val_score(ANFISRegressor(n_rules=4, epochs=10), X, y, cv=KFold(4, shuffle=True, random_state=0))
    assert scores.shape == (4,) and scores.min() > 0.9, scores
    # on an affine target y = 2 x1 - x2 + 0.5 first-order consequents are exact and constant ones are not
    lin = 2 * X[:, 0] - X[:, 1] + 0.5
    search = GridSearchCV(ANFISRegressor(epochs=3), {"order": [0, 1], "n_rules": [2, 3]}, cv=3).fit(X, lin)
    assert search.best_params_["order"] == 1 and search.best_score_ > 1 - 1e-9
    twin = clone(ANFISRegressor(n_rules=5, mf="gbellmf"))
    assert twin.get_params() == ANFISRegressor(n_rules=5, mf="gbellmf").get_params()


def test_score_is_r2_and_predict_is_the_model():
    X, y = _data()
    est = ANFISRegressor(n_rules=3, epochs=5).fit(X, y)
    pred = est.predict(X)
    with torch.no_grad():
        np.testing.assert_allclose(pred, est.model_(torch.from_numpy(X)).numpy()[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pred, evaluate(est.model_, X)[:, 0], rtol=0, atol=1e-9)
    r2 = 1 - ((y - pred) ** 2).sum() / ((y - y.mean()) ** 2).sum()
    assert est.score(X, y) == pytest.approx(r2, abs=1e-12)
    assert est.n_features_in_ == 2 and est.n_outputs_ == 1 and est.history_.epochs >= 1
    Y = np.c_[y, 2 * y + X[:, 0]]
    multi = ANFISRegressor(epochs=3).fit(X, Y)
    assert multi.predict(X).shape == (120, 2) and multi.model_.n_outputs == 2


def test_fitted_model_exports_as_fis(tmp_path):
    X, y = _data()
    est = ANFISRegressor(mfs_per_input=3, mf="gbellmf", epochs=3).fit(X, y)
    again = read_fis(write_fis(est.model_, tmp_path / "est.fis"))
    with torch.no_grad():
        np.testing.assert_allclose(again(torch.from_numpy(X)).numpy()[:, 0], est.predict(X), rtol=0, atol=1e-9)


def test_parameters_and_errors():
    est = ANFISRegressor(n_rules=4)
    assert est.get_params()["n_rules"] == 4 and est.set_params(epochs=7, mf="trimf") is est
    assert repr(est) == "ANFISRegressor(n_rules=4, mf='trimf', epochs=7)"
    with pytest.raises(ValueError, match="Invalid parameter 'rules' for estimator ANFISRegressor"):
        est.set_params(rules=3)
    with pytest.raises(ValueError, match="not fitted yet"):
        est.predict(np.zeros((2, 2)))
    X, y = _data(30)
    with pytest.raises(ValueError, match="optimizer must be 'hybrid', 'adam' or 'varpro', got 'sgd'"):
        ANFISRegressor(optimizer="sgd").fit(X, y)
    with pytest.raises(ValueError, match=r"n_samples = 30 is fewer than n_rules = 40"):
        ANFISRegressor(n_rules=40).fit(X, y)
    est = ANFISRegressor(epochs=2).fit(X, y)
    with pytest.raises(ValueError, match="X has 3 features, but ANFISRegressor is expecting 2 features as input"):
        est.predict(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="Input X contains NaN"):
        est.predict(np.full((2, 2), np.nan))


def test_fit_uses_its_threads_and_restores_the_callers():
    X, y = _data(40)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        seen = []
        est = ANFISRegressor(epochs=2, num_threads=1)
        original = est._train
        est._train = lambda *a: (seen.append(torch.get_num_threads()), original(*a))[1]
        est.fit(X, y)
        assert seen == [1] and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_runtime_does_not_import_sklearn():
    code = ("import sys, numpy as np\n"
            "from neurofuzzy.anfis import ANFISRegressor\n"
            "X = np.random.default_rng(0).uniform(size=(30, 2)); y = X.sum(1)\n"
            "est = ANFISRegressor(epochs=2).fit(X, y); est.score(X, y)\n"
            "try:\n    ANFISRegressor().predict(X)\nexcept ValueError:\n    pass\n"
            "assert not any(m == 'sklearn' or m.startswith('sklearn.') for m in sys.modules), 'sklearn imported'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
