"""The ARX and MLP baselines beside the fuzzy candidates: models of the controlled vehicle from the commands, each
as strong as its kind allows, their structure chosen on the validation split.

- :mod:`neurofuzzy.tms.baseline_models`: :class:`ARXModel` and :class:`MLPModel` (the command interface of
  :class:`~neurofuzzy.tms.flight.CommandModel`: 15 states, the actuator block in front, TorchScript);
- :mod:`neurofuzzy.tms.baseline_fit`: :func:`fit_arx` (ridge least squares) and :func:`fit_mlp` (one-step warm
  start, then rollout windows of growing horizon in the tube's units), the inputs from the commands through the
  model's own actuators;
- :mod:`neurofuzzy.tms.baseline_tuning`: the feature set, frame and ridge of the ARX model, the width and epochs
  of the MLP, chosen on validation.

:func:`fit_baseline` is what the target model space calls: fit and tune one baseline, score it on every split
(from the commands: closed-loop maneuvers with their law around the model) and say in its
:class:`~neurofuzzy.tms.selection.CandidateResult` how it was tuned, what was chosen and where it diverged (a
diverged rollout is NaN from the step it left the model's divergence box: its ε-level is inf).
:func:`baseline_from_payload` rebuilds one from its checkpoint.
"""

from __future__ import annotations

import time
from typing import Any

import torch

from neurofuzzy.tms.baseline_fit import MLPTraining, fit_arx, fit_mlp, init_mlp
from neurofuzzy.tms.baseline_models import (FEATURES, FRAMES, REGRESSOR_STATES, STATE_NAMES, ARXModel, BaselineConfig,
                                            MLPModel)
from neurofuzzy.tms.baseline_tuning import ARX_FEATURES, ARX_FRAMES, ARX_RIDGES, tune_arx, tune_mlp
from neurofuzzy.utils.threads import intra_op_threads

__all__ = ["BaselineConfig", "ARXModel", "MLPModel", "MLPTraining", "fit_arx", "fit_mlp", "init_mlp", "tune_arx",
           "tune_mlp", "FEATURES", "FRAMES", "STATE_NAMES", "REGRESSOR_STATES", "fit_baseline",
           "baseline_from_payload", "divergence"]

_CLASSES = {"ARXModel": ARXModel, "MLPModel": MLPModel}
_FRAME_WORDS = {"kinematic": "known kinematics", "heading": "heading-frame increments"}
_KEY_WORDS = "finite on every maneuver, then the median ε over maneuvers, then the ε-level"


def baseline_from_payload(payload: dict) -> Any:
    """The baseline model of a checkpoint payload (:meth:`checkpoint_payload`)."""
    cls = _CLASSES.get(payload.get("model_class"))
    if cls is None:
        raise ValueError(f"unknown baseline model class {payload.get('model_class')!r}; valid: {sorted(_CLASSES)}")
    return cls.from_payload(payload)


def divergence(pred: torch.Tensor, split: Any) -> str | None:
    """Where the predictions (batch, time, state) of ``split``'s rows first stop being finite (the model marks a
    diverged rollout NaN): "t = 12.3 s on prbs#1 (3 of 231 rows)", or None when every ok row stays finite."""
    bad = ~torch.isfinite(pred).all(-1) & split.ok.reshape(-1)[:, None]  # (batch, time)
    rows = bad.any(1)
    if not bool(rows.any()):
        return None
    first = torch.where(bad, torch.arange(bad.shape[1]).expand_as(bad), torch.full_like(bad, bad.shape[1],
                                                                                         dtype=torch.long))
    first = first.amin(1)  # (batch,)
    row = int(torch.argmin(first))
    t = float(split.data.t[int(first[row])] - split.data.t[0])
    return (f"t = {t:.1f} s on {split.maneuver_names[row // split.n_vectors]} ({int(rows.sum())} of "
            f"{int(split.ok.sum())} rows)")


def _worst(pred: torch.Tensor, split: Any, score: Any, k: int = 2) -> str:
    """The split's median ε over maneuvers beside the nominal ODE's, and its ``k`` worst maneuvers with the state
    that dominates each one's ε-level: "median 0.81 (nominal ODE 2.3); worst turning_circle#1 143 (z), ..."."""
    import statistics

    from neurofuzzy.tms.scores import score_predictions

    nominal = score_predictions(split.nominal_rows(), split)
    err = (pred.double() - split.data.states.double()).square() / split.eps_add_rows()[:, None, :]
    err = torch.nan_to_num(err, nan=float("inf"))  # (batch, time, state)
    W, words = split.n_vectors, []
    for m in sorted(range(split.n_maneuvers), key=lambda m: -score.per_maneuver[m])[:k]:
        q = err[m * W:(m + 1) * W]
        flat = int(q.sum(-1).reshape(-1).argmax())
        state = STATE_NAMES[int(q.reshape(-1, q.shape[-1])[flat].argmax())]
        words.append(f"{split.maneuver_names[m]} {score.per_maneuver[m]:.3g} ({state})")
    return (f"median ε {statistics.median(score.per_maneuver):.3g} over maneuvers (nominal ODE "
            f"{statistics.median(nominal.per_maneuver):.3g}); worst " + ", ".join(words))


def _tube_weights(data: Any, train: Any) -> torch.Tensor | None:
    """1/ε_add of each training row's maneuver (batch, 12) when ``data`` is ``train``'s ok rows, else None."""
    rows = torch.nonzero(train.ok.reshape(-1)).flatten()
    if rows.numel() != data.n_batch or not torch.equal(train.data.states[rows, 0].to(data.states.dtype),
                                                       data.states[:, 0]):
        return None
    return 1.0 / train.eps_add_rows()[rows]


def _arx(data: Any, splits: Any, tms: Any, base: dict, dtype: torch.dtype) -> tuple[Any, str]:
    features, frames, ridges = ARX_FEATURES, ARX_FRAMES, ARX_RIDGES
    model, trials, chosen = tune_arx(data, splits["validation"], vehicle=base["vehicle"], param_names=base["names"],
                                     features=features, frames=frames, ridges=ridges, dtype=dtype, seed=tms.seed)
    c = model.config
    ridge = chosen.label.rsplit("ridge ", 1)[1]
    return model, (f"ARX: ridge {ridge}, regressors '{c.features}', {_FRAME_WORDS[c.frame]}; chosen on validation "
                   f"({_KEY_WORDS}) among {len(trials)} (feature sets {list(features)} × "
                   f"frames {list(frames)}, then the ridges {[float(f'{r:g}') for r in ridges]}): validation "
                   f"median {chosen.median:.3g}, ε-level {chosen.epsilon:.3g}")


def _mlp_schedule(data: Any, epochs: int, n_widths: int) -> MLPTraining:
    """:class:`MLPTraining` for ``data``: at most 30 passes over its one-step rows in the warm start (the default
    2000 steps of 1024 rows are 3 passes over the default run's 680 000; a small data set gets fewer steps, at
    least 200), validated at its end (and at a quarter, where ``n_widths`` > 1 widths are screened there); then at
    most ``epochs`` rollout epochs, validated every 5 (and at the last), stopped at the first validation that does
    not improve on the best; windows no longer than the data."""
    steps, rows = data.n_steps, data.n_batch * data.n_steps
    d = MLPTraining()
    warm = max(200, min(d.warm_steps, 30 * rows // d.batch))
    return MLPTraining(warm_steps=warm, warm_validate_every=warm, epochs=epochs,
                       validate_every=max(1, min(5, epochs)), horizon_start=min(d.horizon_start, steps),
                       horizon_end=min(d.horizon_end, steps), patience=1)


def _mlp(data: Any, splits: Any, tms: Any, base: dict, dtype: torch.dtype, n_parameters: int | None,
         widths: tuple[int, ...], schedule: MLPTraining | None) -> tuple[Any, str]:
    weights = _tube_weights(data, splits["train"])
    if schedule is None:
        schedule = _mlp_schedule(data, int(tms.mlp_epochs), len(widths))
    done: list = []
    model, trials, chosen = tune_mlp(data, splits["validation"], vehicle=base["vehicle"], param_names=base["names"],
                                     widths=widths, schedule=schedule, weights=weights, seed=tms.seed, dtype=dtype,
                                     trainers=done)
    trainer = done[0]
    c = model.config
    stage = dict(part.split(" ") for part in chosen.label.split("/")[1:])  # {"warm": N, "rollout": M}
    units = "ε_add (the tube's units)" if weights is not None else "1/var of each state"
    ran = (f"; the rollouts stopped after {trainer.epochs_done} epochs: validation stopped improving"
           if trainer.stopped_early else "")
    among = (f"widths {list(widths)} after a quarter of the warm start, then the checkpoints of the best"
             if len(widths) > 1 else f"the checkpoints of width {widths[0]}, the one width tried")
    return model, (f"MLP: known kinematics (a tanh network of the body-velocity increments, regressors "
                   f"'{c.features}'), width {c.hidden} ({model.num_parameters()} parameters"
                   f"{'' if n_parameters is None else f'; the selected candidate has {n_parameters}'}), "
                   f"{stage['warm']} of {schedule.warm_steps} one-step warm-start "
                   f"steps then {stage.get('rollout', 0)} of {schedule.epochs} rollout epochs (windows of "
                   f"{schedule.horizon_start} to {schedule.horizon_end} steps, loss in {units}{ran}); chosen on "
                   f"validation ({_KEY_WORDS}) among {len(trials)} ({among}): validation median "
                   f"{chosen.median:.3g}, ε-level {chosen.epsilon:.3g}")


def fit_baseline(name: str, data: Any, splits: Any, *, n_parameters: int | None = None, tms: Any, base: dict,
                 mlp_widths: tuple[int, ...] = (128,), mlp_schedule: MLPTraining | None = None):
    """Fit baseline ``name`` ("arx" or "mlp") on ``data`` (the ok training trajectories, float64; controls the
    commands), its structure chosen on ``splits["validation"]``, and score it on every split: -> (CandidateResult,
    model in ``tms.dtype``). ``base``: the candidates' model-config keywords (vehicle, names, ...); ``tms`` the
    run's [tms] section (seed, mlp_epochs: the MLP's rollout-epoch budget, dtype); ``n_parameters`` a candidate's size
    to report beside the MLP's (None: not reported; it is not the MLP's size); ``mlp_widths`` the MLP's width grid (default
    128 alone: it beat 64 on validation by a factor of 3 in the median in the built-in run) and ``mlp_schedule`` its
    training (default: :class:`MLPTraining` sized to the data, at most ``tms.mlp_epochs`` rollout epochs)."""
    if name not in ("arx", "mlp"):
        raise ValueError(f"unknown baseline {name!r}; valid: ['arx', 'mlp']")
    with intra_op_threads(data.n_batch):  # one thread for these small operations (neurofuzzy.utils.threads)
        return _fit_and_score(name, data, splits, n_parameters, tms, base, mlp_widths, mlp_schedule)


def _fit_and_score(name, data, splits, n_parameters, tms, base, mlp_widths, mlp_schedule):
    from neurofuzzy.export.compiled import fast_model
    from neurofuzzy.tms.flight import fly
    from neurofuzzy.tms.scores import score_predictions
    from neurofuzzy.tms.selection import SPLITS, CandidateResult

    dtype = getattr(torch, tms.dtype)
    t0 = time.perf_counter()
    if name == "arx":
        model, message = _arx(data, splits, tms, base, dtype)
    else:
        model, message = _mlp(data, splits, tms, base, dtype, None if n_parameters is None else int(n_parameters),
                              tuple(mlp_widths), mlp_schedule)
    model = model.to(dtype).eval()
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    scores, diverged = {}, []
    flown = fast_model(model)  # its TorchScript form: the same bits, less overhead a step
    with torch.no_grad():
        for s in SPLITS:
            pred = fly(flown, splits[s], dtype=dtype)[..., :12]
            scores[s] = score_predictions(pred, splits[s])
            where = divergence(pred, splits[s])
            if where is not None:
                diverged.append(f"diverged at {where} ({s})")
            if s == "test":
                test = _worst(pred, splits[s], scores[s])
    message += f"; test: {test}"
    if diverged:
        message += "; " + "; ".join(diverged) + " (ε-level inf)"
    return CandidateResult(name=name.upper(), kind="baseline", rules=None, parameters=model.num_parameters(),
                           scores=scores, status="baseline", fit_s=round(fit_s, 3),
                           eval_s=round(time.perf_counter() - t0, 3), message=message), model
