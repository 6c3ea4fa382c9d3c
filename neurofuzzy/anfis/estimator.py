"""``ANFISRegressor``: the ANFIS model and its training behind scikit-learn's estimator protocol.

It follows scikit-learn's conventions without importing scikit-learn (numpy and torch only), so it plugs into
``Pipeline``, ``cross_val_score``, ``GridSearchCV`` and is checked by ``sklearn.utils.estimator_checks``:

- ``__init__`` stores its keyword arguments unchanged (validation happens in ``fit``); ``get_params`` /
  ``set_params`` read and write them, so ``sklearn.base.clone`` works;
- ``fit(X, y)`` validates the data, builds the rule base (clustered: ``n_rules`` rules placed by ``init``; or a grid
  of ``mfs_per_input`` MFs per input, MATLAB's ``genfis1``), trains it (:mod:`neurofuzzy.anfis.train`) and sets the
  fitted attributes ``model_`` (the :class:`~neurofuzzy.anfis.model.ANFIS`), ``history_``
  (:class:`~neurofuzzy.anfis.train.TrainResult`), ``n_features_in_`` and ``n_outputs_``; it returns ``self``;
- ``predict(X)`` gives ŷ ``(batch,)`` for a 1-D ``y`` at fit time, ``(batch, outputs)`` for a 2-D one;
- ``score(X, y)`` is the coefficient of determination, averaged over outputs,

      R² = 1 − Σ_i w_i (y_i − ŷ_i)² / Σ_i w_i (y_i − ȳ)²,     ȳ = Σ_i w_i y_i / Σ_i w_i

  (1 for a perfect fit of a constant target, 0 for an imperfect one, as scikit-learn's ``r2_score``).

Inputs are not rescaled: clustering and the grid place the MFs over each input's own range, so wildly different
input scales only matter to the gradient step (``step_size``/``lr``); put a ``StandardScaler`` in front in a
``Pipeline`` when they do.

Shape:
    X ``(batch, inputs)``; y ``(batch,)`` or ``(batch, outputs)``.
"""

from __future__ import annotations

import inspect
import sys
from typing import Any, Dict, Optional, Sequence, Union

import numpy as np
import torch

__all__ = ["ANFISRegressor", "NotFittedError"]


class NotFittedError(ValueError, AttributeError):
    """``predict``/``score`` before ``fit`` (a ValueError and an AttributeError, as scikit-learn's own)."""


def _not_fitted_error() -> type:
    """scikit-learn's ``NotFittedError`` when scikit-learn is already loaded (its checks expect that class; it is
    also a ValueError and an AttributeError), else :class:`NotFittedError`: never imports scikit-learn itself."""
    if "sklearn" in sys.modules:
        from sklearn.exceptions import NotFittedError as SklearnNotFittedError

        return SklearnNotFittedError
    return NotFittedError


def _is_sparse(X: Any) -> bool:
    return type(X).__module__.startswith("scipy.sparse") or hasattr(X, "tocsr")


def _as_float_array(X: Any, what: str, ndim: Optional[int] = None) -> np.ndarray:
    """``X`` as a fresh C-contiguous float64 array (a copy: read-only and memory-mapped inputs are fine)."""
    if _is_sparse(X):
        raise TypeError(f"ANFISRegressor does not accept sparse input {what}; convert it with {what}.toarray()")
    arr = np.asarray(X)
    if arr.dtype.kind == "c":
        raise ValueError(f"Complex data not supported in {what}; pass its real part (np.real) or its modulus")
    arr = np.array(arr, dtype=np.float64, order="C", copy=True)
    if ndim == 2 and arr.ndim != 2:
        raise ValueError(f"Expected a 2D array for {what}, got a {arr.ndim}D array of shape {arr.shape}. Reshape your "
                         f"data with {what}.reshape(-1, 1) for a single feature or {what}.reshape(1, -1) for a single "
                         f"sample")
    if not np.isfinite(arr).all():
        bad = "NaN" if np.isnan(arr).any() else "infinity"
        raise ValueError(f"Input {what} contains {bad}; remove or impute those entries before fitting or predicting")
    return arr


def _check_X(X: Any) -> np.ndarray:
    arr = _as_float_array(X, "X", ndim=2)
    if arr.shape[0] < 1:
        raise ValueError(f"Found array with 0 sample(s) (shape={arr.shape}) while a minimum of 1 is required.")
    if arr.shape[1] < 1:
        raise ValueError(f"Found array with 0 feature(s) (shape={arr.shape}) while a minimum of 1 is required.")
    return arr


def _check_y(y: Any, n: int) -> np.ndarray:
    if y is None:
        raise ValueError("ANFISRegressor requires y to be passed, but the target y is None")
    arr = _as_float_array(y, "y")
    if arr.ndim not in (1, 2) or arr.shape[0] != n or (arr.ndim == 2 and arr.shape[1] < 1):
        raise ValueError(f"y must have shape ({n},) or ({n}, outputs) to match X's {n} samples, got {arr.shape}")
    return arr


def _r2(y: np.ndarray, pred: np.ndarray, sample_weight: Optional[np.ndarray]) -> float:
    y, pred = y.reshape(len(y), -1), pred.reshape(len(pred), -1)
    w = np.ones(len(y)) if sample_weight is None else np.asarray(sample_weight, dtype=np.float64).reshape(-1)
    if w.shape != (len(y),):
        raise ValueError(f"sample_weight must have shape ({len(y)},), got {w.shape}")
    mean = (w[:, None] * y).sum(0) / w.sum()
    num = (w[:, None] * (y - pred) ** 2).sum(0)
    den = (w[:, None] * (y - mean) ** 2).sum(0)
    scores = np.where(den > 0, 1.0 - num / np.where(den > 0, den, 1.0), np.where(num == 0, 1.0, 0.0))
    return float(scores.mean())


class ANFISRegressor:
    """A Takagi–Sugeno (ANFIS) regressor with scikit-learn's ``fit``/``predict``/``score``.

    Args:
        n_rules: rules of a clustered rule base (ignored when ``mfs_per_input`` is given); each rule owns one MF per
            input, placed by ``init``.
        mfs_per_input: a grid partition instead: MFs per input (an int for all, or one per input); rules = Π.
        mf: membership family (``gaussmf``, ``gbellmf``, ``trimf`` …, MATLAB's names).
        order: consequents 0 (constant) or 1 (affine in all inputs).
        init: clustering of the rule centres: ``kmeans``, ``fcm`` or ``subtractive``.
        tnorm: fuzzy AND, ``prod`` or ``min``.
        optimizer: ``hybrid`` (Jang: least-squares consequents + MATLAB gradient steps), ``adam`` or ``varpro``
            (L-BFGS on the premises with least-squares consequents).
        epochs: training epochs (the best one is kept); step_size: hybrid's initial step; lr: Adam's rate;
        ridge: λ of the least-squares steps; patience: early stopping (epochs without improvement; None = off).
        max_rules: a grid above this many rules is refused.
        random_state: seed of the clustering and of Adam's mini-batch order (an int; None means 0).
        dtype: ``"float64"`` (default) or ``"float32"`` for the model and its training.
        num_threads: torch threads during ``fit`` and ``predict`` (the caller's setting is restored after);
            1 is the fastest for models this small; None leaves torch's setting alone.
    """

    _estimator_type = "regressor"  # scikit-learn < 1.6 reads this

    def __init__(self, n_rules: int = 3, mfs_per_input: Union[int, Sequence[int], None] = None,
                 mf: str = "gaussmf", order: int = 1, init: str = "kmeans", tnorm: str = "prod",
                 optimizer: str = "hybrid", epochs: int = 20, step_size: float = 0.01, lr: float = 0.01,
                 ridge: float = 0.0, patience: Optional[int] = None, max_rules: int = 1024,
                 random_state: Optional[int] = 0, dtype: str = "float64", num_threads: Optional[int] = 1) -> None:
        self.n_rules = n_rules
        self.mfs_per_input = mfs_per_input
        self.mf = mf
        self.order = order
        self.init = init
        self.tnorm = tnorm
        self.optimizer = optimizer
        self.epochs = epochs
        self.step_size = step_size
        self.lr = lr
        self.ridge = ridge
        self.patience = patience
        self.max_rules = max_rules
        self.random_state = random_state
        self.dtype = dtype
        self.num_threads = num_threads

    # ---- parameters (scikit-learn's protocol) -----------------------------------------------------------------
    @classmethod
    def _param_names(cls):
        return [p for p in inspect.signature(cls.__init__).parameters if p != "self"]

    def get_params(self, deep: bool = True) -> Dict[str, Any]:
        """The ``__init__`` keyword arguments as stored (``deep`` is accepted for scikit-learn; there are no
        nested estimators)."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params) -> "ANFISRegressor":
        """Set ``__init__`` keyword arguments; returns self."""
        valid = self._param_names()
        for name, value in params.items():
            if name not in valid:
                raise ValueError(f"Invalid parameter {name!r} for estimator ANFISRegressor. Valid parameters are: "
                                 f"{valid!r}.")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = {k: p.default for k, p in inspect.signature(type(self).__init__).parameters.items() if k != "self"}
        changed = [f"{k}={v!r}" for k, v in self.get_params().items() if not _same(v, defaults[k])]
        return f"{type(self).__name__}({', '.join(changed)})"

    def __sklearn_tags__(self):
        """Called by scikit-learn only, so importing it here adds no runtime dependency."""
        from sklearn.utils import InputTags, RegressorTags, Tags, TargetTags

        return Tags(estimator_type="regressor", target_tags=TargetTags(required=True, multi_output=True),
                    regressor_tags=RegressorTags(), input_tags=InputTags(allow_nan=False))

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, "model_")

    # ---- fit / predict ----------------------------------------------------------------------------------------
    def _torch_dtype(self) -> torch.dtype:
        if self.dtype not in ("float64", "float32"):
            raise ValueError(f"dtype must be 'float64' or 'float32', got {self.dtype!r}")
        return getattr(torch, self.dtype)

    def _build(self, x: torch.Tensor, n_outputs: int):
        from neurofuzzy.anfis.model import ANFIS

        seed = 0 if self.random_state is None else int(self.random_state)
        if self.mfs_per_input is not None:
            mfs = self.mfs_per_input if isinstance(self.mfs_per_input, int) else tuple(self.mfs_per_input)
            return ANFIS.from_grid(x, mfs, n_outputs=n_outputs, mf=self.mf, order=self.order, tnorm=self.tnorm,
                                   max_rules=self.max_rules, dtype=x.dtype)
        if not isinstance(self.n_rules, (int, np.integer)) or self.n_rules < 1:
            raise ValueError(f"n_rules must be a positive integer, got {self.n_rules!r}")
        if x.shape[0] < self.n_rules:
            raise ValueError(f"n_samples = {x.shape[0]} is fewer than n_rules = {self.n_rules}; clustering needs at "
                             f"least one sample per rule (lower n_rules or pass more data)")
        return ANFIS.from_clusters(x, int(self.n_rules), n_outputs=n_outputs, mf=self.mf, order=self.order,
                                   init=self.init, seed=seed, tnorm=self.tnorm, dtype=x.dtype)

    def _train(self, model, x: torch.Tensor, y: torch.Tensor):
        from neurofuzzy.anfis.train import train_gradient, train_hybrid, train_varpro

        if not isinstance(self.epochs, (int, np.integer)) or self.epochs < 1:
            raise ValueError(f"epochs must be a positive integer, got {self.epochs!r}")
        common = dict(epochs=int(self.epochs), ridge=float(self.ridge), patience=self.patience)
        if self.optimizer == "hybrid":
            return train_hybrid(model, x, y, step_size=float(self.step_size), **common)
        if self.optimizer == "adam":
            seed = 0 if self.random_state is None else int(self.random_state)
            return train_gradient(model, x, y, lr=float(self.lr), lse_init=True, seed=seed, **common)
        if self.optimizer == "varpro":
            return train_varpro(model, x, y, **common)
        raise ValueError(f"optimizer must be 'hybrid', 'adam' or 'varpro', got {self.optimizer!r}")

    def fit(self, X, y) -> "ANFISRegressor":
        """Build and train the model on X ``(batch, inputs)`` and y ``(batch,)`` or ``(batch, outputs)``."""
        Xa = _check_X(X)
        ya = _check_y(y, Xa.shape[0])
        dtype = self._torch_dtype()
        with _threads(self.num_threads):
            x = torch.from_numpy(Xa).to(dtype)
            yt = torch.from_numpy(ya.reshape(len(ya), -1)).to(dtype)
            model = self._build(x, yt.shape[1])
            history = self._train(model, x, yt)
        self.model_ = model.requires_grad_(False).eval()
        self.history_ = history
        self.n_features_in_ = Xa.shape[1]
        self.n_outputs_ = yt.shape[1]
        self._y_1d = ya.ndim == 1
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise _not_fitted_error()("This ANFISRegressor instance is not fitted yet. Call 'fit' with appropriate "
                                 "arguments before using this estimator.")

    def predict(self, X) -> np.ndarray:
        """ŷ for the rows of X: ``(batch,)`` if ``fit`` saw a 1-D y, else ``(batch, outputs)``; float64."""
        self._check_fitted()
        Xa = _check_X(X)
        if Xa.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {Xa.shape[1]} features, but ANFISRegressor is expecting {self.n_features_in_} "
                             f"features as input.")
        with _threads(self.num_threads), torch.no_grad():
            out = self.model_(torch.from_numpy(Xa).to(self.model_.consequent.dtype)).to(torch.float64).numpy()
        return out[:, 0].copy() if self._y_1d else out

    def score(self, X, y, sample_weight=None) -> float:
        """R² of ``predict(X)`` against y (module docstring), averaged over outputs."""
        pred = self.predict(X)
        ya = _check_y(y, pred.shape[0])
        return _r2(ya, pred, sample_weight)


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b) and type(a) is type(b)
    except (TypeError, ValueError):  # arrays and the like
        return a is b


class _threads:
    """Run a block with ``n`` torch threads (None: unchanged), restoring the caller's count afterwards."""

    def __init__(self, n: Optional[int]) -> None:
        if n is not None and (not isinstance(n, (int, np.integer)) or n < 1):
            raise ValueError(f"num_threads must be a positive integer or None, got {n!r}")
        self.n, self.before = n, None

    def __enter__(self) -> None:
        if self.n is not None:
            self.before = torch.get_num_threads()
            torch.set_num_threads(int(self.n))

    def __exit__(self, *exc) -> None:
        if self.before is not None:
            torch.set_num_threads(self.before)
