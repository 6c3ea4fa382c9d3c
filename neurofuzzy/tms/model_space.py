"""The target model space of the controlled vehicle: physics-structured fuzzy candidates of increasing rule count,
the honest baselines beside them, every one scored on every split, and the complexity principle.

Candidates: :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` with C = ``tms.rules`` rules, identified on
the training split by :func:`~neurofuzzy.tms.physics_fit.fit_physics_model`. Baselines (``kind="baseline"``):

- ``nominal ODE``: the vehicle simulated at p0 for every parameter vector (what ignoring the uncertainty costs);
- ``secant physics``: the candidates' structure with no rules (g = 0): what the rules add;
- ``ARX``: increments linear in the states, the actuators and p (and physical products), least squares, its
  features, frame and ridge chosen on the validation split (:func:`neurofuzzy.tms.baselines.fit_baseline`);
- ``MLP``: a tanh network of the body-velocity increments with the kinematics integrated, its width and checkpoint
  chosen on validation.

Every model takes the commands (its actuators inside it) and is scored by flying the splits' maneuvers
(:mod:`neurofuzzy.tms.flight`: closed-loop maneuvers with their law around the model).

Each result is written to ``checkpoints/<name>.pt`` (the model and its :class:`CandidateResult`) as soon as it is
known; a resumed run reads them back instead of refitting.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import torch

from neurofuzzy.tms.physics_fit import fit_physics_model
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config
from neurofuzzy.tms.scores import Splits, score_model, score_predictions
from neurofuzzy.tms.selection import SPLITS, CandidateResult, is_adequate, select
from neurofuzzy.tms.tube_penalty import polish_physics_model

__all__ = ["ModelSpaceResult", "run_model_space", "RESULT_KIND"]

RESULT_KIND = "neurofuzzy.tms.control_candidate"


@dataclass(frozen=True, eq=False)
class ModelSpaceResult:
    """Every candidate's and baseline's :class:`CandidateResult` in complexity order (candidates first), the fitted
    models by name, and which candidate the complexity principle selected."""

    results: tuple[CandidateResult, ...]
    models: dict[str, Any] = field(default_factory=dict)  # name -> fitted model (baselines with a model too)
    selected_index: int | None = None
    test_predictions: dict[str, torch.Tensor] = field(default_factory=dict)  # candidates fitted in this process

    @property
    def selected(self) -> CandidateResult | None:
        return None if self.selected_index is None else self.results[self.selected_index]

    @property
    def selected_model(self) -> PhysicsFuzzyModel | None:
        return None if self.selected is None else self.models[self.selected.name]


def _say(echo, line: str) -> None:
    if echo is not None:
        echo(line)


def _scores(model: Any, splits: Splits, dtype: torch.dtype) -> dict:
    return {name: score_model(model, splits[name], dtype=dtype) for name in SPLITS}


def _line(r: CandidateResult, eps_star: float) -> str:
    eps = " ".join(f"{s} {r.epsilon(s):.3g}" for s in SPLITS)
    tag = r.status if r.kind == "candidate" else "baseline"
    return f"  {r.name:<15s} {r.parameters:>6d} parameters  ε-level: {eps}  ({tag})"


class _Local:
    world_size = 1

    def map(self, fn, items, what):
        return [fn(x) for x in items]


@dataclass(frozen=True, eq=False)
class _Job:
    """What every candidate's and baseline's fit needs (sent to whichever rank computes it)."""

    cfg: Any
    base: dict
    fit_data: Any
    splits: Splits
    checkpoint_dir: Path | None
    log_dir: Path | None
    ship: bool  # results cross ranks: send the model's payload, not the module, and no predictions
    echo: Any = None  # each result's line as soon as it is known (one process only)

    def keep(self, path_name: str, build: Callable, loader: Callable = PhysicsFuzzyModel.from_payload,
             curve: list | None = None) -> tuple[CandidateResult, Any, Any, bool]:
        """(result, model or its payload, test predictions or None, cached) of one entry, from its checkpoint when
        one exists (a resumed run), else built, written and logged to TensorBoard (:func:`_log_result`; ``curve``:
        the (epoch, values) of eq. 7's polish that ``build`` filled, if it ran)."""
        from neurofuzzy.train import load_checkpoint, save_checkpoint

        path = None if self.checkpoint_dir is None else self.checkpoint_dir / f"{path_name}.pt"
        fp = self.cfg.fingerprint()
        kept: list = []
        if path is not None and path.exists():
            ck = load_checkpoint(path, kind=RESULT_KIND, fingerprint=fp)
            result, payload = CandidateResult.from_json(ck["result"]), ck.get("model")
            model = None if payload is None else payload if self.ship else loader(payload)
            _say(self.echo, _line(result, float(self.cfg.tms.epsilon_star)))
            return result, model, None, True
        result, model = build(kept)
        payload = None if model is None else model.checkpoint_payload()
        if path is not None:
            save_checkpoint(path, {"result": result.to_json(), "model": payload}, kind=RESULT_KIND, fingerprint=fp)
        if self.log_dir is not None:
            _log_result(Path(self.log_dir), path_name, result, self.cfg, curve or [])
        _say(self.echo, _line(result, float(self.cfg.tms.epsilon_star)))
        if self.ship:
            return result, payload, None, False
        return result, model, (kept[0] if kept else None), False

    def candidate(self, c: int):
        tms, eps_star, splits = self.cfg.tms, float(self.cfg.tms.epsilon_star), self.splits
        dtype = getattr(torch, tms.dtype)

        curve: list = []  # (epoch, values) of the polish, for TensorBoard

        def build(kept: list):
            model = PhysicsFuzzyModel(model_config(**self.base, n_rules=c))
            t0 = time.perf_counter()
            left = fit_physics_model(model, self.fit_data, ridge=tms.ridge, max_samples=tms.max_samples,
                                     seed=tms.seed, init=tms.rule_init)
            message = f"force residual left by the rules: {left:.3f} of the secants' (1 = the rules add nothing)"
            model = model.to(dtype)  # as its checkpoint reloads it (from_payload builds the physics in ``dtype``)
            fit_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            scores = {"train": score_model(model, splits["train"], dtype=dtype)}
            if scores["train"].epsilon > eps_star and tms.polish_epochs:  # eq. 7 binds: train under its penalty
                t1 = time.perf_counter()
                rep = polish_physics_model(model, splits["train"], epsilon_star=eps_star, epochs=tms.polish_epochs,
                                           lam=tms.polish_lam, seed=tms.seed,
                                           on_epoch=lambda epoch, values: curve.append((epoch, values)))
                fit_s += time.perf_counter() - t1
                message += f"; {rep.message}"
                scores["train"] = score_model(model, splits["train"], dtype=dtype)
            else:
                message += ("; eq. 7 penalty inactive (every training state lies in the ε* tube around its "
                            "prediction): no polish")
            scores.update({s: score_model(model, splits[s], dtype=dtype, keep=kept if s == "test" else None)
                           for s in SPLITS if s != "train"})
            ok = is_adequate(scores, eps_star)
            return CandidateResult(name=f"C={c}", kind="candidate", rules=c, parameters=model.num_parameters(),
                                   scores=scores, adequate=ok, status="adequate" if ok else "inadequate",
                                   fit_s=round(fit_s, 3), eval_s=round(time.perf_counter() - t0, 3),
                                   message=message), model
        return self.keep(f"candidate_C{c}", build, curve=curve)

    def baseline(self, item: tuple[str, int]):
        name, n_parameters = item
        splits, tms = self.splits, self.cfg.tms
        dtype = getattr(torch, tms.dtype)
        if name == "nominal":
            def build(kept):
                t0 = time.perf_counter()
                scores = {s: score_predictions(splits[s].nominal_rows(), splits[s]) for s in SPLITS}
                return CandidateResult(name="nominal ODE", kind="baseline", rules=None, parameters=0, scores=scores,
                                       status="baseline", eval_s=round(time.perf_counter() - t0, 3),
                                       message="the vehicle simulated at p0 whatever p is"), None
            return self.keep("baseline_nominal", build)
        if name == "secant":
            def build(kept):
                model = PhysicsFuzzyModel(model_config(**self.base, n_rules=1), dtype=dtype)  # consequents 0: g = 0
                t0 = time.perf_counter()
                scores = _scores(model, splits, dtype)
                return CandidateResult(name="secant physics", kind="baseline", rules=0, parameters=0, scores=scores,
                                       status="baseline", eval_s=round(time.perf_counter() - t0, 3),
                                       message="the candidates' structure without rules (g = 0)"), None
            return self.keep("baseline_secant", build)
        from neurofuzzy.tms.baselines import baseline_from_payload, fit_baseline

        return self.keep(f"baseline_{name}",
                         lambda kept: fit_baseline(name, self.fit_data, splits, n_parameters=n_parameters, tms=tms,
                                                   base=self.base),
                         loader=baseline_from_payload)


#: the hparams session status of each result status (TensorBoard's HParams tab colours and filters by it)
_SESSION_STATUS = {"adequate": "STATUS_SUCCESS", "inadequate": "STATUS_FAILURE", "failed": "STATUS_FAILURE",
                   "baseline": "STATUS_UNKNOWN"}
SCALE_RUN = "scale_of_complexity"  # the TensorBoard run that holds every entry's ε-levels against the rule count


def _log_result(log_dir: Path, path_name: str, result: CandidateResult, cfg: Any, curve: list) -> None:
    """One entry's TensorBoard record, in ``log_dir/<path_name>``:

    - ``epsilon/<split>`` at step = its rule count (0 for a baseline without rules), every split;
    - ``polish/{loss, fit, excess, epsilon}`` at step = epoch when eq. 7's polish ran (window values, see
      :func:`~neurofuzzy.tms.tube_penalty.polish_physics_model`);
    - hparams ``name``, ``kind``, ``status`` (adequate / inadequate / baseline), ``rules``, ``parameters`` with the
      metrics ``hparam/epsilon_<split>``, the session ending SUCCESS for an adequate candidate, FAILURE for an
      inadequate (or failed) one and UNKNOWN for a baseline;

    and in the shared run ``log_dir/scale_of_complexity`` the scale itself: ``epsilon_<split>/candidates`` at
    step = rules, each baseline's ``epsilon_<split>/<path_name>`` and ``epsilon_<split>/epsilon_star`` at every
    rule count of ``tms.rules`` (flat reference lines on the same chart)."""
    from torch.utils.tensorboard import SummaryWriter

    eps = {s: result.epsilon(s) for s in SPLITS}
    step = int(result.rules or 0)
    with SummaryWriter(str(log_dir / path_name)) as w:
        for s, v in eps.items():
            w.add_scalar(f"epsilon/{s}", v, step)
        for epoch, values in curve:
            for k, v in values.items():
                w.add_scalar(f"polish/{k}", v, epoch)
        hp = {"name": result.name, "kind": result.kind, "status": result.status or "unknown",
              "rules": int(result.rules or 0), "parameters": int(result.parameters)}
        for summary in _hparams_summaries(hp, {f"hparam/epsilon_{s}": v for s, v in eps.items()},
                                          _SESSION_STATUS.get(result.status, "STATUS_UNKNOWN")):
            w.file_writer.add_summary(summary)
        for s, v in eps.items():
            w.add_scalar(f"hparam/epsilon_{s}", v)
    with SummaryWriter(str(log_dir / SCALE_RUN), filename_suffix=f".{path_name}") as w:
        steps = [step] if result.kind == "candidate" else list(cfg.tms.rules)
        for s, v in eps.items():
            for c in steps:
                w.add_scalar(f"epsilon_{s}/candidates" if result.kind == "candidate" else f"epsilon_{s}/{path_name}",
                             v, c)
                if result.kind == "candidate":
                    w.add_scalar(f"epsilon_{s}/epsilon_star", float(cfg.tms.epsilon_star), c)


def _hparams_summaries(hparams: dict, metrics: dict, status: str) -> tuple:
    """The experiment, session-start and session-end summaries of TensorBoard's hparams plugin, the session ending
    with ``status`` (torch's ``add_hparams`` always writes STATUS_SUCCESS)."""
    from tensorboard.compat.proto.summary_pb2 import Summary, SummaryMetadata
    from tensorboard.plugins.hparams.api_pb2 import Status
    from tensorboard.plugins.hparams.metadata import PLUGIN_DATA_VERSION, PLUGIN_NAME, SESSION_END_INFO_TAG
    from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData, SessionEndInfo
    from torch.utils.tensorboard.summary import hparams as hparams_summary

    domains = {"status": sorted(set(_SESSION_STATUS) | {hparams["status"]}), "kind": ["baseline", "candidate"]}
    exp, ssi, _ = hparams_summary(hparams, metrics, domains)
    content = HParamsPluginData(session_end_info=SessionEndInfo(status=Status.Value(status)),
                                version=PLUGIN_DATA_VERSION)
    meta = SummaryMetadata(plugin_data=SummaryMetadata.PluginData(plugin_name=PLUGIN_NAME,
                                                                  content=content.SerializeToString()))
    return exp, ssi, Summary(value=[Summary.Value(tag=SESSION_END_INFO_TAG, metadata=meta)])


def run_model_space(cfg: Any, train_set: Any, splits: Splits, checkpoint_dir: Path | None, log_dir: Path | None,
                    echo=None, executor: Any = None) -> ModelSpaceResult:
    """Fit and score every candidate and baseline; select by the complexity principle (:mod:`..selection`).

    ``executor`` (:mod:`neurofuzzy.pipeline.executor`; default: this process) spreads the candidates, then the
    baselines, over its ranks; every rank returns the same result (the models rebuilt from their payloads)."""
    tms, eps_star = cfg.tms, float(cfg.tms.epsilon_star)
    executor = executor or _Local()
    fz = train_set.fuzzy
    base = dict(vehicle=train_set.vehicle, names=fz["names"], lower=fz["lower"], nominal=fz["nominal"],
                upper=fz["upper"], dt=tms.dt, substeps=tms.substeps, premise_states=tms.premise_states,
                knots=tms.knots)
    ckdir = None if checkpoint_dir is None else Path(checkpoint_dir)
    if ckdir is not None:
        ckdir.mkdir(parents=True, exist_ok=True)
    # identification in float64; the rollouts (and the exported model) in ``dtype``, judged against the float64 truth
    train = splits["train"]
    fit_data = train.data.subset(torch.nonzero(train.ok).flatten())  # failed trajectories are frozen: left out
    job = _Job(cfg=cfg, base=base, fit_data=fit_data, splits=splits, checkpoint_dir=ckdir, log_dir=log_dir,
               ship=executor.world_size > 1, echo=None if executor.world_size > 1 else echo)
    entries = list(executor.map(job.candidate, list(tms.rules), "the TMS candidates"))
    results = [e[0] for e in entries]
    selected = select(results)
    ref = results[selected] if selected is not None else results[0]
    names = ["nominal", "secant", *tms.baselines]
    entries += executor.map(job.baseline, [(n, ref.parameters) for n in names], "the baselines")
    models, predictions = {}, {}
    for (result, model, pred, _), kind in zip(entries, ["candidate"] * len(tms.rules) + names):
        if model is not None:
            if job.ship:  # a payload from whichever rank built it
                from neurofuzzy.tms.baselines import baseline_from_payload

                model = PhysicsFuzzyModel.from_payload(model) if kind == "candidate" else baseline_from_payload(model)
            models[result.name] = model
        if pred is not None:
            predictions[result.name] = pred
        if job.ship:
            _say(echo, _line(result, eps_star))
    return ModelSpaceResult(results=tuple(e[0] for e in entries), models=models, selected_index=selected,
                            test_predictions=predictions)
