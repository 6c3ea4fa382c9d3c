"""Fitting the ARX and MLP baselines (:mod:`neurofuzzy.tms.baseline_models`) from trajectories driven by commands.

The training inputs come from the commands only: the model's own actuator block is run along each trajectory's
recorded commands (:func:`neurofuzzy.tms.flight.model_tracks`), which gives the actuator columns of the 15-column
states and the mean actuator positions ā over every step; no simulator actuator state is read.

- :func:`fit_arx`: one-step ridge least squares of the normalised increments, in float64, on a seeded subsample
  of the one-step rows; :func:`fit_arx_path` shares one Gram matrix over several ridges.
- :func:`fit_mlp`: Adam on one-step rows (a warm start), then on rollout windows of growing horizon with the loss
  mean(Σ_i w_i (x̂_i − x_i)²) (w per row and state: 1/ε_add, the tube's units, when given); the state kept is the
  one with the best validation score among the checkpoints (the epochs chosen on validation) when a validation
  function is given.

Shape:
    data.states (batch, time + 1, 12), data.controls (batch, time, control) (commands), data.params (batch, param);
    weights (batch, 12); one-step rows x (rows, 15), ā (rows, control), p (rows, param)
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import torch

from neurofuzzy.tms.baseline_models import (_N_LINEAR, _N_PHYSICAL, FEATURES, REGRESSOR_STATES, STATE_NAMES, ARXModel,
                                            BaselineConfig, MLPModel, n_features,
                                            _CommandBaseline)
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.flight import model_tracks
from neurofuzzy.utils.threads import intra_op_threads

__all__ = ["fit_arx", "fit_arx_path", "fit_arx_grid", "fit_mlp", "init_mlp", "MLPTraining", "MLPTrainer"]

_N_VEHICLE, _PSI = 12, 5
_CHUNK = 100_000  # one-step rows per chunk of the Gram matrix


# --- data -----------------------------------------------------------------------------------------------------
def _check_data(data: Any) -> float:
    """The data's uniform step dt; ValueError for anything the baselines cannot fit."""
    if not isinstance(data, TrajectoryData):
        raise TypeError(f"data must be a TrajectoryData, got {type(data).__name__}")
    if data.n_states != _N_VEHICLE or data.n_controls != 3:
        raise ValueError(f"the baselines need the AUV layout of {_N_VEHICLE} states {list(STATE_NAMES)} and 3 "
                         f"commands [delta_r, delta_s, n]; got {data.n_states} states and {data.n_controls} controls")
    t = data.t.double()
    dt = float(t[-1] - t[0]) / data.n_steps
    # 1e-3 dt: far below any real irregularity, far above float32 rounding of t (~1e-7 |t|)
    if float(((t[1:] - t[:-1]) - dt).abs().max()) > 1e-3 * dt:
        raise ValueError("the data's time grid t is not uniform; resample it first (neurofuzzy.tms.resample)")
    return dt


def _config(data: TrajectoryData, vehicle: dict, param_names: Sequence[str] | None, **kw: Any) -> BaselineConfig:
    dt = _check_data(data)
    names = tuple(param_names if param_names is not None else data.param_names)
    if len(names) != data.n_params:
        raise ValueError(f"give one name per fuzzy parameter of the data: {data.n_params} columns in p, "
                         f"{len(names)} names {list(names)} (param_names= or data.param_names)")
    return BaselineConfig(vehicle=vehicle, param_names=names, dt=dt, **kw)


@dataclass(frozen=True, eq=False)
class _Tracks:
    """The data with the model's own actuators: states (batch, time + 1, 15), ā (batch, time, control)."""

    states: torch.Tensor
    a_mean: torch.Tensor
    commands: torch.Tensor
    params: torch.Tensor

    @property
    def n_steps(self) -> int:
        return self.a_mean.shape[1]

    def rows(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(x(τ) (rows, 15), ā(τ), p, x(τ+1) (rows, 12)) at flat indices idx = b · n_steps + τ."""
        b, k = idx // self.n_steps, idx % self.n_steps
        return self.states[b, k], self.a_mean[b, k], self.params[b], self.states[b, k + 1, :_N_VEHICLE]


def _tracks(model: _CommandBaseline, data: TrajectoryData) -> _Tracks:
    d = data.to(model.d_mean.dtype)
    with torch.no_grad():
        states, means = model_tracks(model.actuators, d, model.dt)
    return _Tracks(states, means, d.controls, d.params)


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


def _targets(model: _CommandBaseline, x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
    """The increment d the model learns: Δν (kinematic frame) or Δʰ (heading frame) (rows, outputs)."""
    if model.kinematic:
        return x_next[:, 6:12] - x[:, 6:12]
    d = x_next - x[:, :_N_VEHICLE]
    c, s = torch.cos(x[:, _PSI]), torch.sin(x[:, _PSI])
    dxy = torch.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], dim=1)  # R(−ψ) [Δx, Δy]
    return torch.cat([dxy, d[:, 2:3], _wrap(d[:, 3:6]), d[:, 6:]], dim=1)


def _scale(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and standard deviation over rows; a constant column gets scale 1 (it normalises to 0)."""
    mean = v.mean(dim=0)
    std = v.std(dim=0) if v.shape[0] > 1 else torch.ones_like(mean)
    return mean, torch.where(std > 1e-9 * (1.0 + mean.abs()), std, torch.ones_like(std))


def _sample(tr: _Tracks, max_rows: int, seed: int) -> torch.Tensor:
    """Flat one-step row indices: all of them, or a seeded subsample of ``max_rows`` without replacement."""
    total = tr.states.shape[0] * tr.n_steps
    if total <= max_rows:
        return torch.arange(total)
    return torch.randperm(total, generator=torch.Generator().manual_seed(int(seed)))[:max_rows].sort().values


@torch.no_grad()
def _normalise(model: _CommandBaseline, data: TrajectoryData, tr: _Tracks, idx: torch.Tensor) -> None:
    """m, s of p, of the features and of the increments (on the rows ``idx``) and the divergence box (the whole
    data's range of φ, θ, u .. r widened by twice its width on each side)."""
    mean, scale = _scale(tr.params)
    model.p_mean.copy_(mean)
    model.p_scale.copy_(scale)
    feats, targets = [], []
    for chunk in idx.split(_CHUNK):
        x, a, p, xn = tr.rows(chunk)
        feats.append(model.features(x[:, :_N_VEHICLE], a, p))
        targets.append(_targets(model, x, xn))
    for name, v in (("f", torch.cat(feats)), ("d", torch.cat(targets))):
        mean, scale = _scale(v)
        getattr(model, f"{name}_mean").copy_(mean)
        getattr(model, f"{name}_scale").copy_(scale)
    states = data.states.to(model.d_mean.dtype)
    lo, hi = states.amin(dim=(0, 1)), states.amax(dim=(0, 1))
    width = 2.0 * (hi - lo).clamp_min(1e-3)  # a constant column still gets a box
    keep = torch.zeros(_N_VEHICLE, dtype=torch.bool)
    keep[list(REGRESSOR_STATES)] = True
    model.bound_low.copy_(torch.where(keep, lo - width, torch.full_like(lo, -math.inf)))
    model.bound_high.copy_(torch.where(keep, hi + width, torch.full_like(hi, math.inf)))


def _normalised_targets(model: _CommandBaseline, d: torch.Tensor) -> torch.Tensor:
    b = model.increment_bound
    return ((d - model.d_mean) / model.d_scale).clamp(-b, b)


# --- ARX ------------------------------------------------------------------------------------------------------
def fit_arx_path(data: TrajectoryData, *, vehicle: dict, param_names: Sequence[str] | None = None,
                 features: str = "physical_p", frame: str = "kinematic", ridges: Sequence[float] = (1e-4,),
                 max_rows: int = 100_000, seed: int = 0) -> list[ARXModel]:
    """One :class:`ARXModel` per relative ridge in ``ridges`` (one Gram matrix for all; see :func:`fit_arx`)."""
    if not ridges or any(not r >= 0 for r in ridges):
        raise ValueError(f"ridges must be >= 0 (at least one), got {list(ridges)}")
    with intra_op_threads(data.n_batch):  # one thread for these small operations (neurofuzzy.utils.threads)
        return _fit_arx_path(data, vehicle, param_names, features, frame, ridges, max_rows, seed)


def fit_arx_grid(data: TrajectoryData, *, vehicle: dict, param_names: Sequence[str] | None = None,
                 features: Sequence[str] = ("physical_p",), frames: Sequence[str] = ("kinematic",),
                 ridges: Sequence[float] = (1e-4,), max_rows: int = 100_000, seed: int = 0
                 ) -> dict[tuple[str, str], list[ARXModel]]:
    """{(feature set, frame): one :class:`ARXModel` per relative ridge in ``ridges``} from one pass over the rows
    (one Gram matrix for all: the feature sets are nested and Δν is part of Δʰ; see :func:`fit_arx`)."""
    if not ridges or any(not r >= 0 for r in ridges):
        raise ValueError(f"ridges must be >= 0 (at least one), got {list(ridges)}")
    if not features or not frames:
        raise ValueError("give at least one feature set and one frame")
    with intra_op_threads(data.n_batch):  # one thread for these small operations (neurofuzzy.utils.threads)
        return _fit_arx_grid(data, vehicle, param_names, tuple(features), tuple(frames), ridges, max_rows, seed)


@torch.no_grad()
def _fit_arx_path(data: TrajectoryData, vehicle: dict, param_names: Sequence[str] | None, features: str,
                  frame: str, ridges: Sequence[float], max_rows: int, seed: int) -> list[ARXModel]:
    return _fit_arx_grid(data, vehicle, param_names, (features,), (frame,), ridges, max_rows, seed)[(features, frame)]


def _columns(features: str, superset: str, n_params: int) -> list[int]:
    """The columns of ``features``'s regressors inside those of the larger ``superset`` (the feature sets are
    nested: linear ⊂ physical ⊂ physical_p, each column normalised on its own)."""
    n_base = {"linear": _N_LINEAR, "physical": _N_LINEAR + _N_PHYSICAL}
    sup_base = n_base.get(superset, _N_LINEAR + _N_PHYSICAL)
    own = n_base.get(features, _N_LINEAR + _N_PHYSICAL)
    if features == superset:
        return list(range(n_features(superset, n_params)))
    return list(range(own)) + list(range(sup_base, sup_base + n_params))


@torch.no_grad()
def _fit_arx_grid(data: TrajectoryData, vehicle: dict, param_names: Sequence[str] | None,
                  features: Sequence[str], frames: Sequence[str], ridges: Sequence[float], max_rows: int,
                  seed: int) -> dict[tuple[str, str], list[ARXModel]]:
    """Every (feature set, frame) for every ridge from one pass over the rows: the regressors of the largest
    feature set and the increments of the widest frame (Δν is the last six columns of Δʰ) give one Gram matrix
    and right-hand side, whose blocks are each structure's (the same rows, the same per-column normalisation as
    a separate fit: equal up to the rounding of the sums)."""
    for f in features:
        if f not in FEATURES:
            raise ValueError(f"unknown features {f!r}; valid: {list(FEATURES)}")
    superset = max(features, key=FEATURES.index)
    wide = "heading" if "heading" in frames else frames[0]
    cfg = _config(data, vehicle, param_names, features=superset, frame=wide)
    model = ARXModel(cfg, dtype=torch.float64)
    tr = _tracks(model, data)
    idx = _sample(tr, int(max_rows), seed)
    _normalise(model, data, tr, idx)
    n_terms = cfg.n_inputs + 1
    gram = torch.zeros(n_terms, n_terms, dtype=torch.float64)
    rhs = torch.zeros(n_terms, cfg.n_outputs, dtype=torch.float64)
    for chunk in idx.split(_CHUNK):
        x, a, p, xn = tr.rows(chunk)
        phi = torch.cat([model.regressors(x[:, :_N_VEHICLE], a, p), torch.ones(x.shape[0], 1, dtype=x.dtype)], 1)
        gram += phi.T @ phi
        rhs += phi.T @ _normalised_targets(model, _targets(model, x, xn))
    out: dict[tuple[str, str], list[ARXModel]] = {}
    for feats in features:
        cols = _columns(feats, superset, cfg.n_params)
        terms = torch.tensor(cols + [n_terms - 1])
        g = gram[terms][:, terms]
        for frame in frames:
            outs = slice(None) if frame == wide else slice(cfg.n_outputs - 6, None)  # Δν: the last six of Δʰ
            r = rhs[terms][:, outs]
            base = ARXModel(_config(data, vehicle, param_names, features=feats, frame=frame), dtype=torch.float64)
            for name in ("p_mean", "p_scale", "bound_low", "bound_high"):
                getattr(base, name).copy_(getattr(model, name))
            base.f_mean.copy_(model.f_mean[cols])
            base.f_scale.copy_(model.f_scale[cols])
            base.d_mean.copy_(model.d_mean[outs])
            base.d_scale.copy_(model.d_scale[outs])
            models = []
            for ridge in ridges:
                if ridge > 0:
                    lam = ridge * float(g.diagonal().mean().clamp_min(1e-12))
                    theta = torch.linalg.solve(g + lam * torch.eye(len(cols) + 1, dtype=torch.float64), r)
                else:
                    theta = torch.linalg.lstsq(g, r, driver="gelsd").solution
                m = copy.deepcopy(base)
                m.linear.weight.copy_(theta[:-1].T)
                m.linear.bias.copy_(theta[-1])
                models.append(m.to(data.states.dtype))
            out[(feats, frame)] = models
    return out


def fit_arx(data: TrajectoryData, *, vehicle: dict, param_names: Sequence[str] | None = None,
            features: str = "physical_p", frame: str = "kinematic", ridge: float = 1e-4, max_rows: int = 100_000,
            seed: int = 0) -> ARXModel:
    """Least-squares ARX baseline: min_Θ Σ ‖Θ [v, 1] − G‖² + λ‖Θ‖² over the one-step rows (all of them, or a
    seeded subsample of ``max_rows``), in float64.

    G = clamp((d − m_d)/s_d, −b, b) is the normalised increment of the frame (Δν or Δʰ), v the regressors of the
    feature set, with the model's own actuators along the commands; λ = ``ridge`` · mean(diag ΦᵀΦ) with Φ the rows
    [v, 1] (relative, so it means the same at any scale); ``ridge = 0`` solves by the rank-revealing least squares.
    ``vehicle`` (``Vehicle.to_dict()``) and ``param_names`` (default ``data.param_names``) build the actuators.
    The model has the data's dtype and step."""
    return fit_arx_path(data, vehicle=vehicle, param_names=param_names, features=features, frame=frame,
                        ridges=(ridge,), max_rows=max_rows, seed=seed)[0]


# --- MLP ------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MLPTraining:
    """The MLP's training schedule (see :class:`MLPTrainer`).

    Warm start: ``warm_steps`` Adam steps on batches of ``batch`` one-step rows drawn from a seeded subsample of
    ``warm_rows`` (their regressors computed once), loss the normalised increment's squared error, lr ``lr``
    along a half cosine to lr/10; validated (when a validation function is given) every ``warm_validate_every``
    steps and at its end. Rollouts: ``epochs`` epochs of ``steps_per_epoch`` Adam steps on ``windows`` windows
    each, the horizon growing geometrically from ``horizon_start`` to ``horizon_end`` steps over the epochs; a
    ``start_fraction`` of the windows begin at τ = 0 (every maneuver is judged from its true x(0), start-up
    transient included, which uniformly drawn windows would see in one row of every ``n_steps``); lr
    ``rollout_lr`` along a half cosine, the gradient norm clipped at ``clip``; validated every ``validate_every``
    epochs and at the last; they stop early after ``patience`` validations in a row that do not improve on the
    best one so far (0: never early). The best validated state is kept."""

    warm_steps: int = 6000  # 2000 measured: validation median 0.85 against 0.60, and 2 test rows diverging
    batch: int = 1024
    warm_rows: int = 100_000
    lr: float = 3e-3
    warm_validate_every: int = 1500
    epochs: int = 60
    steps_per_epoch: int = 1
    windows: int = 128
    horizon_start: int = 10
    horizon_end: int = 60
    rollout_lr: float = 1e-4
    clip: float = 1.0
    validate_every: int = 15
    start_fraction: float = 0.25
    patience: int = 1

    def __post_init__(self) -> None:
        for name in ("batch", "warm_rows", "warm_validate_every", "steps_per_epoch", "windows", "horizon_start",
                     "horizon_end", "validate_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("warm_steps", "epochs", "patience"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("lr", "rollout_lr", "clip"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= float(self.start_fraction) <= 1.0:
            raise ValueError(f"start_fraction must be in [0, 1], got {self.start_fraction}")
        if self.horizon_end < self.horizon_start:
            raise ValueError(f"horizon_end ({self.horizon_end}) must be >= horizon_start ({self.horizon_start})")

    def horizon(self, epoch: int) -> int:
        """Steps of the rollout windows in ``epoch`` (0-based)."""
        if self.epochs <= 1:
            return self.horizon_end
        f = epoch / (self.epochs - 1)
        return int(round(self.horizon_start * (self.horizon_end / self.horizon_start) ** f))


def _cosine(opt: torch.optim.Optimizer, lr: float, i: int, n: int) -> None:
    """lr(i) from ``lr`` down to lr/10 along a half cosine over n steps."""
    for group in opt.param_groups:
        group["lr"] = lr * (0.1 + 0.45 * (1.0 + math.cos(math.pi * i / max(n, 1))))


def init_mlp(data: TrajectoryData, *, vehicle: dict, param_names: Sequence[str] | None = None, hidden: int = 64,
             features: str = "physical_p", seed: int = 0, max_rows: int = 100_000) -> MLPModel:
    """The untrained MLP (known kinematics): normalisation from the data (the model's own actuators along the
    commands), torch's default init from a generator seeded ``seed`` (the last layer scaled by 0.1); in the
    data's dtype."""
    return _init_mlp(data, vehicle, param_names, hidden, features, seed, max_rows)[0]


def _init_mlp(data: TrajectoryData, vehicle: dict, param_names: Sequence[str] | None, hidden: int, features: str,
              seed: int, max_rows: int) -> tuple[MLPModel, _Tracks, torch.Tensor]:
    """:func:`init_mlp`'s model, its tracks (the data's dtype) and the rows of its normalisation."""
    cfg = _config(data, vehicle, param_names, hidden=int(hidden), features=features, frame="kinematic")
    model = MLPModel(cfg, dtype=data.states.dtype)
    tr = _tracks(model, data)
    idx = _sample(tr, int(max_rows), seed)
    _normalise(model, data, tr, idx)
    model.reset_parameters(torch.Generator().manual_seed(int(seed)))
    return model, tr, idx


class MLPTrainer:
    """One MLP baseline in training (known kinematics: the network predicts only the body-velocity increments),
    on the model's own actuators along the commands: the one-step warm start in ``warm_dtype`` (float32 by
    default: its minibatch products are arithmetic-bound, twice as fast as in float64 here, and their rounding is
    far below the minibatches' noise), the rollouts and what :meth:`model` returns in ``dtype`` (float32 by
    default; the run passes its tms.dtype). (Training through the model's TorchScript form is not
    faster here on one thread, and its optimising executor changes the rounding between a process's first calls
    and its later ones, which would make a fit depend on what ran before it.)

    :meth:`warm_start` (one-step rows; resumable: ``until`` a step of its schedule), then :meth:`rollouts`
    (windows from random (trajectory, start), rolled out from the true state; loss mean over windows and steps of
    Σ_i w_i (x̂_i − x_i)² with ``weights`` (batch, 12) per row and state, e.g. 1/ε_add of each row's maneuver (the
    tube's units), default 1/var of each state over the data). :meth:`validate` scores the current state with a
    caller's function (smaller is better) and keeps the best; :meth:`model` is the best state seen (the last one
    when nothing was validated). ``warm_rows_from``: another trainer on the same data, features and seed whose
    warm-start rows (the same normalisation) this one reuses. Deterministic for a seed (on one thread)."""

    def __init__(self, data: TrajectoryData, *, vehicle: dict, param_names: Sequence[str] | None = None,
                 hidden: int = 64, features: str = "physical_p", seed: int = 0,
                 schedule: MLPTraining | None = None, weights: torch.Tensor | None = None,
                 dtype: torch.dtype = torch.float32, warm_rows_from: "MLPTrainer | None" = None,
                 warm_dtype: torch.dtype = torch.float32) -> None:
        self.schedule = schedule or MLPTraining()
        self.dtype, self.warm_dtype = dtype, warm_dtype
        if self.schedule.horizon_end > data.n_steps:
            raise ValueError(f"horizon_end must be <= {data.n_steps} (the data's steps), got "
                             f"{self.schedule.horizon_end}")
        if weights is None:
            weights = 1.0 / _scale(data.states.reshape(-1, _N_VEHICLE))[1].square().expand(data.n_batch, -1)
        if tuple(weights.shape) != (data.n_batch, _N_VEHICLE):
            raise ValueError(f"weights must have shape (batch, 12) = {(data.n_batch, _N_VEHICLE)}, got "
                             f"{tuple(weights.shape)}")
        with intra_op_threads(data.n_batch):  # one thread for these small operations
            model, tr64, idx = _init_mlp(data, vehicle, param_names, hidden, features, seed, 100_000)
            if warm_rows_from is not None:
                self._v, self._g = warm_rows_from._v, warm_rows_from._g
            else:
                if self.schedule.warm_rows != idx.numel():  # else the normalisation's rows (the same sample)
                    idx = _sample(tr64, self.schedule.warm_rows, seed)
                with torch.no_grad():  # the warm start's regressors and targets, once
                    v, g = [], []
                    for chunk in idx.split(_CHUNK):
                        x, a, p, xn = tr64.rows(chunk)
                        v.append(model.regressors(x[:, :_N_VEHICLE], a, p).to(warm_dtype))
                        g.append(_normalised_targets(model, _targets(model, x, xn)).to(warm_dtype))
                    self._v, self._g = torch.cat(v), torch.cat(g)
            self._model = model.to(warm_dtype)  # to ``dtype`` when the rollouts start (:meth:`_in_dtype`)
            self._tracks = _Tracks(*(t.to(dtype) for t in (tr64.states, tr64.a_mean, tr64.commands, tr64.params)))
        self._weights = weights.to(dtype)
        self._gen = torch.Generator().manual_seed(int(seed) + 1)  # the sampling stream, apart from the init's
        self._warm_opt = torch.optim.Adam(list(self._model.parameters()), lr=self.schedule.lr)
        self._best: tuple | None = None
        self.warm_done = 0  # warm-start steps done
        self.epochs_done = 0  # rollout epochs done
        self.stopped_early = False  # the rollouts stopped before their last epoch (validation did not improve)
        self.history: list[tuple[str, tuple]] = []  # (stage, key) of every validation

    @property
    def stage(self) -> str:
        """Where the training stands: "warm <steps>" or "warm <steps>/rollout <epochs>"."""
        return f"warm {self.warm_done}" + (f"/rollout {self.epochs_done}" if self.epochs_done else "")

    def warm_start(self, until: int | None = None, validate: Callable[[Any], tuple] | None = None) -> None:
        """The warm start's steps up to ``until`` (default: all of them), validated every
        ``warm_validate_every`` steps and at ``until`` when ``validate`` is given."""
        sched = self.schedule
        until = sched.warm_steps if until is None else min(int(until), sched.warm_steps)
        with intra_op_threads(sched.batch):  # one thread for these small operations
            while self.warm_done < until:
                stop = min(until, (self.warm_done // sched.warm_validate_every + 1) * sched.warm_validate_every)
                self._warm_steps(stop)
                if validate is not None and (stop == until or stop % sched.warm_validate_every == 0):
                    self.validate(validate)

    def _warm_steps(self, stop: int) -> None:
        sched, model, opt = self.schedule, self._model, self._warm_opt
        for i in range(self.warm_done, stop):
            rows = torch.randint(self._v.shape[0], (sched.batch,), generator=self._gen)
            loss = (model.increment(self._v[rows]) - self._g[rows]).square().mean()
            _cosine(opt, sched.lr, i, sched.warm_steps)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        self.warm_done = stop

    def _in_dtype(self) -> MLPModel:
        """The model in ``dtype``: the model itself once the rollouts have started, else a copy of the warm
        start's."""
        if next(self._model.parameters()).dtype == self.dtype:
            return self._model
        return copy.deepcopy(self._model).to(self.dtype)

    def validate(self, fn: Callable[[Any], tuple]) -> tuple:
        """key = fn(model in ``dtype``) (smaller is better); the best state is kept."""
        with torch.no_grad():
            key = tuple(fn(self._in_dtype()))
        self.history.append((self.stage, key))
        if self._best is None or key < self._best[0]:
            self._best = (key, self.stage, {k: v.detach().clone() for k, v in self._model.state_dict().items()})
        return key

    def rollouts(self, validate: Callable[[Any], tuple] | None = None) -> None:
        """The rollout epochs of the schedule, validated every ``validate_every`` epochs and at the last; they
        stop after ``patience`` validations in a row that do not improve on the best (:attr:`stopped_early`)."""
        with intra_op_threads(self.schedule.windows):  # one thread for these small operations
            self._rollouts(validate)

    def _rollouts(self, validate: Callable[[Any], tuple] | None) -> None:
        self._model = self._in_dtype()
        sched, tr = self.schedule, self._tracks
        params = list(self._model.parameters())
        opt = torch.optim.Adam(params, lr=sched.rollout_lr)
        n_opt = sched.epochs * sched.steps_per_epoch
        worse = 0  # validations in a row that did not improve on the best
        for epoch in range(sched.epochs):
            horizon = min(sched.horizon(epoch), tr.n_steps)
            for i in range(sched.steps_per_epoch):
                loss = _window_loss(self._model, tr, self._weights, self._gen, sched.windows, horizon,
                                    sched.start_fraction)
                _cosine(opt, sched.rollout_lr, epoch * sched.steps_per_epoch + i, n_opt)
                opt.zero_grad(set_to_none=True)
                if torch.isfinite(loss):  # a window that ran off (θ near ±90°) is skipped, not learned from
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(params, sched.clip)
                    opt.step()
            self.epochs_done += 1
            if validate is not None and ((epoch + 1) % sched.validate_every == 0 or epoch + 1 == sched.epochs):
                before = self._best[0] if self._best is not None else None
                key = self.validate(validate)
                worse = worse + 1 if before is not None and not key < before else 0
                if sched.patience and worse >= sched.patience and epoch + 1 < sched.epochs:
                    self.stopped_early = True
                    return

    @property
    def best(self) -> tuple | None:
        """(key, stage, state) of the best validation, or None."""
        return self._best

    def model(self) -> MLPModel:
        """A copy of the model at its best validated state (the current one when none was validated)."""
        m = copy.deepcopy(self._model).to(self.dtype)
        if self._best is not None:
            m.load_state_dict(self._best[2])
        return m.eval()


def _window_loss(model: MLPModel, tr: _Tracks, weights: torch.Tensor, gen: torch.Generator, n: int,
                 horizon: int, start_fraction: float = 0.0) -> torch.Tensor:
    """mean over n windows (the first ``start_fraction`` of them from τ = 0) and their steps of
    Σ_i w_i (x̂_i − x_i)², each window rolled out (without the
    divergence mark) from its true state with the actuators' means ā along its recorded commands (the model's
    own actuator block gave them: the actuators do not depend on the vehicle's state)."""
    b = torch.randint(tr.states.shape[0], (n,), generator=gen)
    k0 = torch.randint(tr.n_steps - horizon + 1, (n,), generator=gen)
    k0[: int(round(start_fraction * n))] = 0  # windows from the maneuvers' starts
    k = k0[:, None] + torch.arange(horizon + 1)  # (windows, horizon + 1)
    truth = tr.states[b[:, None], k, :_N_VEHICLE]  # (windows, horizon + 1, 12)
    a, p, w = tr.a_mean[b[:, None], k[:, :-1]], tr.params[b], weights[b]
    x, loss = truth[:, 0], truth.new_zeros(())
    for j in range(horizon):
        x = model.vehicle_step(x, a[:, j], p)
        loss = loss + (w * (x - truth[:, j + 1]).square()).sum(1).mean()
    return loss / horizon


def fit_mlp(data: TrajectoryData, *, vehicle: dict, param_names: Sequence[str] | None = None, hidden: int = 64,
            features: str = "physical_p", seed: int = 0, schedule: MLPTraining | None = None,
            weights: torch.Tensor | None = None, validate: Callable[[Any], tuple] | None = None,
            history: list | None = None, dtype: torch.dtype = torch.float32) -> MLPModel:
    """MLP baseline of width ``hidden``: :class:`MLPTrainer`'s warm start and rollouts, validated (when
    ``validate`` is given) along both, the best state kept (the epochs chosen on validation); ``history`` gets
    (stage, key) of every validation. In ``dtype``."""
    trainer = MLPTrainer(data, vehicle=vehicle, param_names=param_names, hidden=hidden, features=features,
                         seed=seed, schedule=schedule, weights=weights, dtype=dtype)
    trainer.warm_start(validate=validate)
    trainer.rollouts(validate)
    if history is not None:
        history.extend(trainer.history)
    return trainer.model()
