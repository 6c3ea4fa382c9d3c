"""Tube-constrained training of one candidate: least-squares start, rollout curriculum, evaluation, checkpoints.

1. :func:`neurofuzzy.tms.identify.initialise` (normalisation, premise k-means, one-step least squares).
2. :func:`neurofuzzy.train.train_loop` on the loss of eq. 7 (:mod:`neurofuzzy.tms.losses`): each optimiser step
   takes ``batch_size`` training trajectories and, for each, a window of H(e) model steps starting at a random
   time (at full horizon H = T: the whole trajectory from x(0)), rolled out from the true state at its start.
3. Every ``eval_every`` epochs: the training ε-level of full rollouts from x(0); the best such state is kept (the
   model that is evaluated on held-out data at the end), and the early-abandonment rungs are checked.
4. Training state (model, Adam, RNG, best state, history) goes atomically to ``state_path`` every
   ``checkpoint_every`` epochs; a rerun with the same path continues from it and ends in the same model.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.tms.config import TMSConfig
from neurofuzzy.tms.data import TrajectoryData, TubeSpec
from neurofuzzy.tms.epsilon import coverage, epsilon_level, scenario_statement
from neurofuzzy.tms.figures import tube_figure
from neurofuzzy.tms.identify import initialise
from neurofuzzy.tms.losses import quadratic_form, tube_loss
from neurofuzzy.tms.model import FuzzyDynamicModel
from neurofuzzy.tms.proximity import fuzzy_proximity
from neurofuzzy.tms.resample import resample, resample_tube
from neurofuzzy.tms.space import Candidate
from neurofuzzy.train import (CheckpointError, LoopState, NonFiniteLossError, TensorBoardLogger, load_checkpoint,
                              make_optimizer, save_checkpoint, train_loop)
from neurofuzzy.utils import Progress

__all__ = ["Problem", "prepare", "evaluate", "nominal_tube_level", "train_candidate", "STATE_KIND", "RESULT_KIND"]

STATE_KIND = "neurofuzzy.tms.candidate_state"
RESULT_KIND = "neurofuzzy.tms.candidate_result"


@dataclass(frozen=True, eq=False)
class Problem:
    """Training and held-out data resampled to Δτ, the tube on that grid, and the run's fingerprint."""

    train: TrajectoryData
    holdout: TrajectoryData
    tube: TubeSpec
    fingerprint: str

    @property
    def inv_d(self) -> torch.Tensor:
        return 1.0 / self.tube.eps_add


def _digest(h: Any, t: torch.Tensor | None) -> None:
    if t is not None:
        h.update(str(tuple(t.shape)).encode())
        h.update(t.detach().to(torch.float64).contiguous().numpy().tobytes())


def prepare(train_data: TrajectoryData, holdout_data: TrajectoryData, tube: Any, config: TMSConfig) -> Problem:
    tube = TubeSpec.from_any(tube)
    dims = (train_data.n_states, train_data.n_controls, train_data.n_params)
    hdims = (holdout_data.n_states, holdout_data.n_controls, holdout_data.n_params)
    if dims != hdims:
        raise ValueError(f"training data has (states, controls, params) = {dims}, held-out data {hdims}")
    if tube.axis.shape[1] != dims[0]:
        raise ValueError(f"the tube has {tube.axis.shape[1]} states, the data {dims[0]}")
    if holdout_data.t.shape != train_data.t.shape or not torch.allclose(holdout_data.t, train_data.t):
        raise ValueError("training and held-out data must share the time grid t (same maneuver and horizon)")
    dtype = torch.float64 if config.dtype == "float64" else torch.float32
    h = hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True).encode())
    for d in (train_data, holdout_data):
        for v in (d.t, d.states, d.controls, d.params):
            _digest(h, v)
    _digest(h, tube.axis)
    _digest(h, tube.eps_add)
    return Problem(train=resample(train_data, config.dt).to(dtype), holdout=resample(holdout_data, config.dt).to(dtype),
                   tube=resample_tube(tube, train_data.t, config.dt).to(dtype), fingerprint=h.hexdigest())


@torch.no_grad()
def evaluate(model: FuzzyDynamicModel, data: TrajectoryData, tube: TubeSpec, config: TMSConfig,
             full: bool = True) -> dict[str, Any]:
    model.eval()
    pred = model.rollout(data.states[:, 0], data.controls, data.params)
    eps = epsilon_level(pred, data.states, tube.eps_add)
    out: dict[str, Any] = {"epsilon": eps.level, "pred": pred,
                           "violation_share": float((quadratic_form(pred[:, 1:] - data.states[:, 1:], 1.0 / tube.eps_add)
                                                     > config.epsilon_star).double().mean())}
    if full:
        viol = int((eps.per_trajectory > config.epsilon_star).sum())
        prox = fuzzy_proximity(eps.per_trajectory, data.membership, config.epsilon_star)
        out.update(worst=eps, coverage=coverage(eps.per_trajectory, config.epsilon_star), proximity=prox,
                   scenario=scenario_statement(data.n_batch, viol, beta=config.beta))
    return out


@torch.no_grad()
def nominal_tube_level(model: FuzzyDynamicModel, problem: Problem) -> float | None:
    """max_τ (x̂(τ; p0) − x*(τ))ᵀ D_add⁻¹ (x̂(τ; p0) − x*(τ)): the model's nominal rollout against the tube of eq. 7
    (≤ 1: inside). ``None`` when the training data does not mark its nominal row."""
    d = problem.train
    if d.nominal_index is None:
        return None
    w = d.nominal_index
    model.eval()
    pred = model.rollout(d.states[w:w + 1, 0], d.controls[w:w + 1], d.params[w:w + 1])[0]  # (time, state)
    return float(quadratic_form(pred - problem.tube.axis, problem.inv_d).max())


class _Run:
    """The callbacks of one candidate's training loop (batches, loss, evaluation, logging, checkpoints)."""

    def __init__(self, cand: Candidate, problem: Problem, config: TMSConfig, state_path: Path | None,
                 logger: TensorBoardLogger) -> None:
        self.cand, self.problem, self.config, self.state_path, self.logger = cand, problem, config, state_path, logger
        self.best_state: dict[str, torch.Tensor] | None = None
        self.best_eps = float("inf")
        self.rungs_done = 0
        self.abandoned_at: int | None = None
        self.elapsed = 0.0
        self.one_step_rms = float("nan")
        self.t_start = time.perf_counter()

    def batches(self, epoch: int, gen: torch.Generator):
        data = self.problem.train
        q, n = data.n_batch, data.n_steps
        horizon = self.config.horizon_at(epoch, n)
        perm = torch.randperm(q, generator=gen)
        bs = self.config.train.batch_size
        for i in range(0, q, bs):
            idx = perm[i:i + bs]
            starts = torch.randint(0, n - horizon + 1, (idx.shape[0],), generator=gen)
            yield idx, starts, horizon

    def loss(self, model: FuzzyDynamicModel, batch, epoch: int) -> dict[str, torch.Tensor]:
        idx, starts, horizon = batch
        data = self.problem.train
        tidx = starts[:, None] + torch.arange(horizon + 1)  # (batch, horizon + 1)
        x = data.states[idx[:, None], tidx]  # (batch, horizon + 1, state)
        u = data.controls[idx[:, None], tidx[:, :-1]]  # (batch, horizon, control)
        pred = model.rollout(x[:, 0], u, data.params[idx])
        parts = tube_loss(pred, x, self.problem.inv_d, self.config.lam, self.config.epsilon_star)
        parts["horizon"] = torch.tensor(float(horizon))
        return parts

    def on_epoch_end(self, epoch: int, means: dict[str, float], state: LoopState) -> bool:
        cfg, model, log = self.config, state.model, self.logger
        log.scalars({f"loss/{k}": means[k] for k in ("loss", "fit", "tube") if k in means}, epoch)
        log.scalars({"train/violation_share_batch": means.get("violation_share", 0.0), "train/lr": means["lr"],
                     "train/horizon": means.get("horizon", 0.0), "train/grad_norm": means.get("grad_norm", 0.0)},
                    epoch)
        last = state.epoch == cfg.train.epochs
        stop = False
        if (epoch + 1) % cfg.eval_every == 0 or last:
            ev = evaluate(model, self.problem.train, self.problem.tube, cfg, full=False)
            log.scalars({"epsilon/train": ev["epsilon"], "tube/violation_share": ev["violation_share"]}, epoch)
            if ev["epsilon"] < self.best_eps:
                self.best_eps = ev["epsilon"]
                self.best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            while self.rungs_done < len(cfg.abandon) and state.epoch >= cfg.abandon[self.rungs_done][0] * \
                    cfg.train.epochs:
                factor = cfg.abandon[self.rungs_done][1]
                self.rungs_done += 1
                if self.best_eps > factor * cfg.epsilon_star and not last:
                    self.abandoned_at = state.epoch
                    stop = True
                    break
            if cfg.figure_every and ((epoch + 1) % cfg.figure_every == 0 or last or stop):
                self._figures(model, ev["pred"], epoch)
        model.train()
        return stop

    def _figures(self, model: FuzzyDynamicModel, pred: torch.Tensor, epoch: int) -> None:
        if not self.logger.enabled:
            return
        for name, values in model.anfis.mf.natural().items():  # MATLAB's parameters of the premise MFs
            self.logger.histogram(f"mf/{name}", values, epoch)
        self.logger.histogram("consequents/theta", model.anfis.consequent, epoch)
        d, s = self.problem.train, self.config.figure_state
        if s < d.n_states:
            name = d.state_names[s] if d.state_names else ""
            self.logger.figure("tube", tube_figure(d.t, self.problem.tube.axis, self.problem.tube.eps_add,
                                                   d.states, pred, s, name), epoch)

    def payload(self, state: LoopState) -> dict[str, Any]:
        return {"candidate": {"index": self.cand.index, "rules": self.cand.rules,
                              "parameters": self.cand.parameters},
                **state.model.checkpoint_payload(), "optimizer": state.optimizer.state_dict(),
                "generator": state.generator.get_state(), "epoch": state.epoch, "history": state.history,
                "best_state": self.best_state, "best_eps": self.best_eps, "rungs_done": self.rungs_done,
                "abandoned_at": self.abandoned_at, "one_step_rms": self.one_step_rms,
                "elapsed": self.elapsed + time.perf_counter() - self.t_start, "tms_config": self.config.to_dict()}

    def save(self, state: LoopState) -> None:
        if self.state_path is not None:
            save_checkpoint(self.state_path, self.payload(state), kind=STATE_KIND,
                            fingerprint=self.problem.fingerprint)


def _restore(run: _Run, ckpt: dict[str, Any], state: LoopState) -> None:
    state.model.load_state_dict(ckpt["state_dict"])
    state.optimizer.load_state_dict(ckpt["optimizer"])
    state.generator.set_state(ckpt["generator"])
    state.epoch, state.history = int(ckpt["epoch"]), list(ckpt["history"])
    state.last_saved_epoch = state.epoch
    run.best_state, run.best_eps = ckpt["best_state"], float(ckpt["best_eps"])
    run.rungs_done, run.abandoned_at = int(ckpt["rungs_done"]), ckpt["abandoned_at"]
    run.one_step_rms, run.elapsed = float(ckpt["one_step_rms"]), float(ckpt["elapsed"])


def train_candidate(cand: Candidate, problem: Problem, config: TMSConfig, *, state_path: Path | None = None,
                    log_dir: Path | None = None, progress: bool = False) -> tuple[dict[str, Any], FuzzyDynamicModel]:
    """Train (or resume) one candidate and evaluate it; returns its table row and the trained model."""
    dtype = problem.train.states.dtype
    model = FuzzyDynamicModel(cand.model_config, dtype=dtype)
    state = LoopState(model=model, optimizer=make_optimizer(model, config.train),
                      generator=torch.Generator().manual_seed(config.train.seed + 1000 * cand.index))
    ckpt = None
    if state_path is not None and state_path.exists():
        ckpt = load_checkpoint(state_path, kind=STATE_KIND, fingerprint=problem.fingerprint)
    logger = TensorBoardLogger(None if log_dir is None else log_dir / cand.name,
                               purge_step=None if ckpt is None else int(ckpt["epoch"]))
    run = _Run(cand, problem, config, state_path, logger)
    if ckpt is not None:
        _restore(run, ckpt, state)
    else:
        run.one_step_rms = initialise(model, problem.train, ridge=config.ridge, seed=config.train.seed,
                                      init=config.rule_init, min_width=config.min_width)
        ev = evaluate(model, problem.train, problem.tube, config, full=False)
        run.best_eps = ev["epsilon"]
        run.best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        logger.scalars({"epsilon/train": ev["epsilon"], "tube/violation_share": ev["violation_share"]}, -1)
        run.save(state)
        state.last_saved_epoch = 0
    status, message = None, ""
    bar = Progress(config.train.epochs, f"C={cand.rules:<3d}", enabled=progress)
    bar.n = state.epoch
    try:
        if run.abandoned_at is None:
            train_loop(state, config.train, run.batches, run.loss, on_epoch_end=run.on_epoch_end, save=run.save,
                       progress=bar)
    except NonFiniteLossError as exc:
        status, message = "failed", f"{exc} (checkpoint: {state_path})"
        if state_path is not None and state_path.exists():
            good = load_checkpoint(state_path, kind=STATE_KIND, fingerprint=problem.fingerprint)
            run.best_state = good["best_state"]
    finally:
        bar.close()
    if run.best_state is not None:
        model.load_state_dict(run.best_state)
    elapsed = run.elapsed + time.perf_counter() - run.t_start
    row = _row(cand, model, problem, config, run, state, status, message, elapsed)
    logger.hparams({"rules": cand.rules, "parameters": cand.parameters, "lam": config.lam, "dt": config.dt,
                    "lr": config.train.lr, "epochs": config.train.epochs},
                   {"holdout_epsilon": row["holdout_epsilon"], "train_epsilon": row["train_epsilon"],
                    "coverage": row["coverage"]})
    logger.close()
    return row, model


def _row(cand: Candidate, model: FuzzyDynamicModel, problem: Problem, config: TMSConfig, run: _Run,
         state: LoopState, status: str | None, message: str, elapsed: float) -> dict[str, Any]:
    tr = evaluate(model, problem.train, problem.tube, config, full=False)
    ho = evaluate(model, problem.holdout, problem.tube, config, full=True)
    adequate = bool(ho["epsilon"] <= config.epsilon_star)
    if status is None:
        status = "abandoned" if run.abandoned_at is not None else ("adequate" if adequate else "inadequate")
    if status == "abandoned":
        message = (f"abandoned after epoch {run.abandoned_at}: best training ε-level {run.best_eps:.4g} above the "
                   f"rung's limit")
    return {"index": cand.index, "name": cand.name, "rules": cand.rules, "parameters": cand.parameters,
            "train_epsilon": tr["epsilon"], "holdout_epsilon": ho["epsilon"],
            "adequate": adequate and status not in ("abandoned", "failed"),
            "coverage": ho["coverage"], "proximity_necessity": ho["proximity"].necessity,
            "proximity_possibility": ho["proximity"].possibility, "proximity": ho["proximity"].to_dict(),
            "worst_deviation": ho["worst"].worst_deviation.tolist(),
            "worst_deviation_tube": ho["worst"].worst_deviation_tube.tolist(),
            "tube_violation_share": ho["violation_share"], "scenario": ho["scenario"],
            "nominal_tube_level": nominal_tube_level(model, problem),
            "one_step_rms": run.one_step_rms, "epochs": state.epoch, "abandoned_at": run.abandoned_at,
            "status": status, "message": message, "time_s": elapsed}


def load_result(path: Path, fingerprint: str) -> tuple[dict[str, Any], FuzzyDynamicModel]:
    ckpt = load_checkpoint(path, kind=RESULT_KIND, fingerprint=fingerprint)
    return dict(ckpt["row"]), FuzzyDynamicModel.from_payload(ckpt)


def save_result(path: Path, row: dict[str, Any], model: FuzzyDynamicModel, fingerprint: str,
                config: TMSConfig) -> None:
    save_checkpoint(path, {"row": row, **model.checkpoint_payload(), "tms_config": config.to_dict()},
                    kind=RESULT_KIND, fingerprint=fingerprint)


__all__ += ["load_result", "save_result", "CheckpointError"]
