"""The target model space of the controlled vehicle: candidates of two classes spanning complexity and cost, the
honest baselines beside them, every one scored on every split, the complexity principle and the scale of
complexity.

Candidates (``kind="candidate"``), in complexity order (counted flops per vehicle-step, :mod:`neurofuzzy.tms.cost`):

- ``TS <features> C=<c>``: :class:`~neurofuzzy.tms.takagi_sugeno.TakagiSugenoModel` (eq. 2 read literally: local
  affine consequents, the rules are the model) for each ``tms.takagi_sugeno`` entry, identified by one-step least
  squares and refined on rollout windows under eq. 7's penalty (:mod:`neurofuzzy.tms.takagi_sugeno_fit`);
- ``physics C=<c>``: :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` (the nominal physics, the fuzzy
  parameters' secants, TSK gains: the top of the scale) for each of ``tms.rules``, identified by
  :func:`~neurofuzzy.tms.physics_fit.fit_physics_model` and polished under eq. 7 where the tube binds.

Baselines (``kind="baseline"``):

- ``nominal ODE``: the vehicle simulated at p0 for every parameter vector (what ignoring the uncertainty costs);
- ``secant physics`` (optional): the physics candidates' structure with no rules (g = 0): what the rules add;
- ``ARX``: increments linear in the states, the actuators and p (and physical products), least squares, its
  features, frame and ridge chosen on the validation split (:func:`neurofuzzy.tms.baselines.fit_baseline`);
- ``MLP``: a tanh network of the body-velocity increments with the kinematics integrated, its width and checkpoint
  chosen on validation.

Every model takes the commands (its actuators inside it) and is scored by flying the splits' maneuvers
(:mod:`neurofuzzy.tms.flight`: closed-loop maneuvers with their law around the model). Each result carries its
class and its cost (``{"flops", "us_b1", "us_b256"}``).

Each result is written to ``checkpoints/<checkpoint>.pt`` (the model and its :class:`CandidateResult`) as soon as it
is known; a resumed run reads them back instead of refitting.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import torch

from neurofuzzy.export.compiled import fast_model
from neurofuzzy.tms.cost import model_cost
from neurofuzzy.tms.model_classes import model_from_payload
from neurofuzzy.tms.physics_fit import fit_physics_model
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config
from neurofuzzy.tms.scores import Splits, score_model, score_predictions
from neurofuzzy.tms.selection import SPLITS, CandidateResult, complexity_order, is_adequate, select
from neurofuzzy.tms.tube_penalty import polish_physics_model, tube_level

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
    def selected_model(self) -> Any:
        return None if self.selected is None else self.models[self.selected.name]


def _say(echo, line: str) -> None:
    if echo is not None:
        echo(line)


def _scores(model: Any, splits: Splits, dtype: torch.dtype) -> dict:
    return {name: score_model(model, splits[name], dtype=dtype) for name in SPLITS}


def _line(r: CandidateResult, eps_star: float) -> str:
    eps = " ".join(f"{s} {r.epsilon(s):.3g}" for s in SPLITS)
    tag = r.status if r.kind == "candidate" else "baseline"
    flops = f"{r.cost['flops']:>7.0f} flops" if "flops" in r.cost else " " * 13
    return f"  {r.name:<18s} {r.parameters:>6d} parameters {flops}  ε-level: {eps}  ({tag})"


def _ts_base(base: dict) -> dict:
    return dict(vehicle=base["vehicle"], param_names=tuple(base["names"]), lower=tuple(map(float, base["lower"])),
                nominal=tuple(map(float, base["nominal"])), upper=tuple(map(float, base["upper"])), dt=base["dt"])


class _Local:
    world_size, is_main = 1, True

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

    def keep(self, path_name: str, build: Callable, loader: Callable = model_from_payload,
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
            _log_result(Path(self.log_dir), path_name, result, self.cfg, curve or [], model)
        _say(self.echo, _line(result, float(self.cfg.tms.epsilon_star)))
        if self.ship:
            return result, payload, None, False
        return result, model, (kept[0] if kept else None), False

    def candidate(self, spec: tuple):
        """One candidate: ("physics", C) or ("takagi_sugeno", features, C)."""
        return self.physics(spec[1]) if spec[0] == "physics" else self.takagi_sugeno(spec[1], spec[2])

    def _result(self, name: str, rules: int, model: Any, scores: dict, fit_s: float, t_eval: float, message: str,
                checkpoint: str) -> CandidateResult:
        ok = is_adequate(scores, float(self.cfg.tms.epsilon_star))
        return CandidateResult(name=name, kind="candidate", rules=rules, parameters=model.num_parameters(),
                               scores=scores, adequate=ok, status="adequate" if ok else "inadequate",
                               fit_s=round(fit_s, 3), eval_s=round(time.perf_counter() - t_eval, 3),
                               message=message, model_class=type(model).__name__, checkpoint=checkpoint,
                               cost=model_cost(model, self.base["lower"], self.base["upper"]))

    def physics(self, c: int):
        tms, eps_star, splits = self.cfg.tms, float(self.cfg.tms.epsilon_star), self.splits
        dtype = getattr(torch, tms.dtype)
        checkpoint = f"candidate_physics_C{c}"
        curve: list = []  # (epoch, values) of the polish, for TensorBoard

        def build(kept: list):
            model = PhysicsFuzzyModel(model_config(**self.base, n_rules=c))
            t0 = time.perf_counter()
            left = fit_physics_model(model, self.fit_data, ridge=tms.ridge, max_samples=tms.max_samples,
                                     seed=tms.seed, init=tms.rule_init)
            message = f"force residual left by the rules: {left:.3f} of the secants' (1 = the rules add nothing)"
            if 1.0 - left < tms.rules_min_gain:  # the rules do no measurable work: the secant structure alone
                model = PhysicsFuzzyModel(replace(model.config, rules_active=False))
                message += (f"; rules dropped (they remove {100 * (1 - left):.2g} % of it, below "
                            f"tms.rules_min_gain = {100 * tms.rules_min_gain:g} %): g = 0, the secant physics alone, "
                            f"its linear parameters folded into one right-hand side")
            model = model.to(dtype)  # as its checkpoint reloads it (from_payload builds the physics in ``dtype``)
            fit_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            flown = fast_model(model)  # its compiled twin when it has no rules (the same function, far cheaper)
            if flown is not model:
                message += "; its splits flown by its compiled twin (neurofuzzy.export.compiled: the same model to 1e-9)"
            scores = {"train": score_model(flown, splits["train"], dtype=dtype)}
            if not model.rules_active:
                message += "; no eq. 7 polish (no learned values)"
            elif scores["train"].epsilon > eps_star and tms.polish_epochs:  # eq. 7 binds: train under its penalty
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
            scores.update({s: score_model(flown, splits[s], dtype=dtype, keep=kept if s == "test" else None)
                           for s in SPLITS if s != "train"})
            return self._result(f"physics C={c}", c, model, scores, fit_s, t0, message, checkpoint), model
        return self.keep(checkpoint, build, curve=curve)

    def takagi_sugeno(self, features: str, c: int):
        from neurofuzzy.tms.takagi_sugeno import TakagiSugenoConfig, TakagiSugenoModel
        from neurofuzzy.tms.takagi_sugeno_fit import FlightTwin, fit_takagi_sugeno, refine_takagi_sugeno

        tms, eps_star, splits = self.cfg.tms, float(self.cfg.tms.epsilon_star), self.splits
        dtype = getattr(torch, tms.dtype)
        checkpoint = f"candidate_ts_{features}_C{c}"
        curve: list = []
        held = _held_out_rows(splits["validation"])
        twin: list = []  # the model's FlightTwin (TorchScript: the same flight, cheaper), made at the first epoch

        def build(kept: list):
            model = TakagiSugenoModel(TakagiSugenoConfig(**_ts_base(self.base), n_rules=c, features=features))
            t0 = time.perf_counter()
            left = fit_takagi_sugeno(model, self.fit_data, ridge=tms.ridge, max_samples=tms.max_samples,
                                     seed=tms.seed, init=tms.rule_init)
            message = (f"{features} regressors, {c} rule(s); one-step least squares leaves {left:.3f} of the "
                       f"increments' RMS")
            if tms.refine_epochs:
                def on_epoch(epoch: int, values: dict) -> None:  # the held-out ε-level beside the window values
                    if not twin:
                        twin.append(FlightTwin(model))
                    curve.append((epoch, {**values, "held_out_epsilon": held(twin[0])}))

                rep = refine_takagi_sugeno(model, splits["train"], epsilon_star=eps_star, epochs=tms.refine_epochs,
                                           lam=1.0, ridge=tms.ridge, seed=tms.seed, on_epoch=on_epoch)
                message += f"; {rep.message}"
            model = model.to(dtype).eval()
            fit_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            flown = fast_model(model)  # its TorchScript form: the same bits, less overhead a step
            scores = {s: score_model(flown, splits[s], dtype=dtype, keep=kept if s == "test" else None)
                      for s in SPLITS}
            name = f"TS {features} C={c}"
            return self._result(name, c, model, scores, fit_s, t0, message, checkpoint), model
        return self.keep(checkpoint, build, curve=curve)

    def entry(self, item: tuple) -> tuple:
        """One entry of the pool: ("candidate", spec) or ("baseline", name)."""
        return self.candidate(item[1]) if item[0] == "candidate" else self.baseline(item[1])

    def baseline(self, name: str):
        splits, tms = self.splits, self.cfg.tms
        dtype = getattr(torch, tms.dtype)
        if name == "nominal":
            def build(kept):
                t0 = time.perf_counter()
                scores = {s: score_predictions(splits[s].nominal_rows(), splits[s]) for s in SPLITS}
                return CandidateResult(name="nominal ODE", kind="baseline", rules=None, parameters=0, scores=scores,
                                       status="baseline", eval_s=round(time.perf_counter() - t0, 3),
                                       message="the vehicle's trajectory at p0 whatever p is (simulated, or "
                                               "recorded in a [data] run)"), None
            return self.keep("baseline_nominal", build)
        if name == "secant":
            def build(kept):
                model = PhysicsFuzzyModel(model_config(**self.base, n_rules=1), dtype=dtype)  # consequents 0: g = 0
                t0 = time.perf_counter()
                scores = _scores(model, splits, dtype)
                return CandidateResult(name="secant physics", kind="baseline", rules=0, parameters=0, scores=scores,
                                       status="baseline", eval_s=round(time.perf_counter() - t0, 3),
                                       message="the physics candidates' structure without rules (g = 0)",
                                       model_class="PhysicsFuzzyModel", cost=model_cost(model, self.base["lower"], self.base["upper"])), None
            return self.keep("baseline_secant", build)
        from neurofuzzy.tms.baselines import fit_baseline

        def build(kept):
            result, model = fit_baseline(name, self.fit_data, splits, tms=tms, base=self.base)
            return replace(result, model_class=type(model).__name__, checkpoint=f"baseline_{name}",
                           cost=model_cost(model, self.base["lower"], self.base["upper"])), model
        return self.keep(f"baseline_{name}", build)


def _expected_cost(item: tuple) -> float:
    """A rough order of the entries' fit and scoring times (seconds, from the default run's fit_s + eval_s: the MLP
    88, the ARX 11, a physics candidate 7, a Takagi–Sugeno one 17-25 growing with its rules), to start the longest
    first; only the order matters."""
    kind, x = item
    if kind == "baseline":
        return {"mlp": 88.0, "arx": 11.0, "secant": 5.0}.get(x, 0.5)
    return 7.0 if x[0] == "physics" else 16.0 + x[2]


def _workers(tms: Any, executor: Any, n_items: int) -> int:
    """Worker processes for the candidates: ``tms.workers``, or for 0 (auto) the usable cores (at most 2: each
    candidate is one thread of small tensor operations); 1 without a fork start method or under torchrun (whose
    ranks spread the candidates already)."""
    import multiprocessing
    import os

    if executor.world_size > 1 or "fork" not in multiprocessing.get_all_start_methods():
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    want = int(tms.workers) if tms.workers else min(2, cores)
    return max(1, min(want, n_items))


_POOL_JOB: tuple | None = None  # (job, method) of the running pool: its forked workers read it


def _pool_call(item: Any) -> Any:
    job, method = _POOL_JOB
    return getattr(job, method)(item)


def _pool_map(job: "_Job", method: str, items: list, workers: int) -> list:
    """``[getattr(job, method)(x) for x in items]`` in ``workers`` forked processes (each on one torch thread),
    in order; ``job.ship`` is set, so each result carries its model's payload (rebuilt by the caller). Every item's
    work is seeded and single-threaded, so the results are those of one process."""
    import multiprocessing

    import torch._dynamo  # noqa: F401  (an optimizer's first construction imports it, ~1.7 s: once, before the fork)

    global _POOL_JOB
    _POOL_JOB = (job, method)
    try:
        with multiprocessing.get_context("fork").Pool(workers, initializer=torch.set_num_threads,
                                                       initargs=(1,)) as pool:
            return pool.map(_pool_call, items, chunksize=1)
    finally:
        _POOL_JOB = None


def _held_out_rows(split: Any, per_maneuver: int = 3) -> Callable[[Any], float]:
    """model -> its ε-level on the first ``per_maneuver`` parameter vectors of every maneuver of ``split`` (the
    validation split: maneuvers the model is not fitted on), replayed on the recorded commands: the held-out curve
    of a refinement in TensorBoard, never used to fit or to choose."""
    ok, w = split.ok.reshape(-1), split.n_vectors
    rows = torch.tensor([m * w + j for m in range(split.n_maneuvers) for j in range(min(per_maneuver, w))
                         if bool(ok[m * w + j])], dtype=torch.long)
    data, eps_add = split.data.subset(rows), split.eps_add_rows()[rows]

    @torch.no_grad()
    def level(model: Any) -> float:  # a model or its FlightTwin
        d = data.to(model.dtype)
        pred = model.rollout(d.states[:, 0], d.controls, d.params)[..., :12]
        return float(torch.nan_to_num(tube_level(pred, d.states, eps_add.to(d.states.dtype)), nan=math.inf).amax())
    return level


#: the hparams session status of each result status (TensorBoard's HParams tab colours and filters by it)
_SESSION_STATUS = {"adequate": "STATUS_SUCCESS", "inadequate": "STATUS_FAILURE", "failed": "STATUS_FAILURE",
                   "baseline": "STATUS_UNKNOWN"}
SCALE_RUN = "scale_of_complexity"  # the TensorBoard run of the scale of complexity (:func:`_log_scale`)


def _membership_figure(model: Any) -> Any:
    """The premises of a Takagi–Sugeno model of more than one rule: each rule's Gaussian membership over each
    premise variable in its physical unit (±3 standard deviations of the training data), or None."""
    if type(model).__name__ != "TakagiSugenoModel" or model.n_rules < 2:
        return None
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(model.config.premise_states)
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 2.6), squeeze=False)
    with torch.no_grad():
        m, sd = model.z_mean.double(), model.z_scale.double()
        c, sig = model.centres.double(), torch.exp(model.log_sigma.double())
        zbar = torch.linspace(-3, 3, 200, dtype=torch.float64)
        for j, (ax, name) in enumerate(zip(axes[0], names)):
            for k in range(model.n_rules):
                mu = torch.exp(-0.5 * ((zbar - c[k, j]) / sig[k, j]) ** 2)
                ax.plot((m[j] + sd[j] * zbar).numpy(), mu.numpy(), label=f"rule {k + 1}")
            ax.set_xlabel(name)
            ax.set_ylim(0, 1.05)
        axes[0][0].set_ylabel("membership")
        axes[0][-1].legend(fontsize=6)
    fig.tight_layout()
    return fig


def _log_result(log_dir: Path, path_name: str, result: CandidateResult, cfg: Any, curve: list,
                model: Any = None) -> None:
    """One entry's TensorBoard record, in ``log_dir/<path_name>``:

    - ``epsilon/<split>`` at step = its counted flops per vehicle-step (0 for the nominal ODE), every split;
    - ``refine/{loss, fit, excess, epsilon, held_out_epsilon}`` (a Takagi–Sugeno candidate's rollout refinement)
      or ``polish/{loss, fit, excess, epsilon}`` (a physics candidate's eq. 7 polish) at step = epoch: the loss, its
      fit and eq. 7's penalty term over the epoch's windows, their largest q, and the ε-level on held-out
      (validation) maneuvers;
    - hparams ``name``, ``kind``, ``model_class``, ``status`` (adequate / inadequate / baseline), ``rules``,
      ``parameters``, ``flops`` with the metrics ``hparam/epsilon_<split>``, the session ending SUCCESS for an
      adequate candidate, FAILURE for an inadequate (or failed) one and UNKNOWN for a baseline;
    - ``premises/membership_functions``: a Takagi–Sugeno candidate's rules' memberships (C > 1).

    The scale of complexity itself is logged once every result is known (:func:`_log_scale`)."""
    from torch.utils.tensorboard import SummaryWriter

    eps = {s: result.epsilon(s) for s in SPLITS}
    step = int(result.cost.get("flops", 0))
    tag = "refine" if result.model_class == "TakagiSugenoModel" else "polish"
    with SummaryWriter(str(log_dir / path_name)) as w:
        for s, v in eps.items():
            w.add_scalar(f"epsilon/{s}", v, step)
        for epoch, values in curve:
            for k, v in values.items():
                w.add_scalar(f"{tag}/{k}", v, epoch)
        hp = {"name": result.name, "kind": result.kind, "model_class": result.model_class or "none",
              "status": result.status or "unknown", "rules": int(result.rules or 0),
              "parameters": int(result.parameters), "flops": step}
        for summary in _hparams_summaries(hp, {f"hparam/epsilon_{s}": v for s, v in eps.items()},
                                          _SESSION_STATUS.get(result.status, "STATUS_UNKNOWN")):
            w.file_writer.add_summary(summary)
        for s, v in eps.items():
            w.add_scalar(f"hparam/epsilon_{s}", v)
        fig = _membership_figure(model)
        if fig is not None:
            w.add_figure("premises/membership_functions", fig, 0)


def _log_scale(log_dir: Path, results: tuple, eps_star: float) -> None:
    """The run ``log_dir/scale_of_complexity``: each candidate's largest selecting ε-level
    (``candidates/selecting_epsilon``) at step = its counted flops, ε* as a line over the same steps, and the scale
    of complexity (``scale/selected_flops``: the flops of the simplest candidate adequate at ε, step = the index of
    ε in :data:`~neurofuzzy.tms.selection.SCALE_EPSILONS`, with the table as text)."""
    from torch.utils.tensorboard import SummaryWriter

    from neurofuzzy.tms.selection import SCALE_EPSILONS, scale_of_complexity

    by_name = {r.name: r for r in results}
    rows = scale_of_complexity(results)
    with SummaryWriter(str(log_dir / SCALE_RUN)) as w:
        for r in results:
            if r.kind == "candidate":
                step = int(r.cost.get("flops", 0))
                w.add_scalar("candidates/selecting_epsilon", min(r.selecting_level(), 1e30), step)
                w.add_scalar("candidates/epsilon_star", eps_star, step)
        for i, row in enumerate(rows):
            pick = by_name.get(row["selected"])
            w.add_scalar("scale/selected_flops", 0 if pick is None else int(pick.cost.get("flops", 0)), i)
        table = ["| ε | simplest adequate candidate |", "|---|---|"]
        table += [f"| {e:g} | {row['selected'] or '(none)'} |" for e, row in zip(SCALE_EPSILONS, rows)]
        w.add_text("scale_of_complexity", "\n".join(table))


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
    from neurofuzzy.pipeline.config import ts_specs

    specs = [("takagi_sugeno", f, c) for f, c in ts_specs(tms)] + [("physics", c) for c in tms.rules]
    names = ["nominal", *tms.baselines]
    items = [("candidate", spec) for spec in specs] + [("baseline", n) for n in names]
    workers = _workers(tms, executor, len(items))
    pooled = workers > 1
    if pooled:  # this machine's cores: candidates and baselines side by side in forked worker processes
        job = replace(job, ship=True)
        first = sorted(range(len(items)), key=lambda i: _expected_cost(items[i]), reverse=True)  # longest first
        done = _pool_map(job, "entry", [items[i] for i in first], workers)
        out = [None] * len(items)
        for i, e in zip(first, done):
            out[i] = e
    else:
        out = list(executor.map(job.candidate, specs, "the TMS candidates"))
        out += executor.map(job.baseline, names, "the baselines")
    cands, bases = out[:len(specs)], out[len(specs):]
    order = complexity_order([e[0] for e in cands])  # simplest first
    entries = [cands[i] for i in order] + list(bases)
    results = [e[0] for e in entries]
    selected = select(results)
    models, predictions = {}, {}
    for result, model, pred, _ in entries:
        if model is not None:
            if job.ship:  # a payload from whichever rank or worker built it
                model = model_from_payload(model)
            models[result.name] = model
        if pred is not None:
            predictions[result.name] = pred
        if job.ship and not pooled:  # (a worker process said its line when it finished)
            _say(echo, _line(result, eps_star))
    results = tuple(e[0] for e in entries)
    if log_dir is not None and executor.is_main and not all(e[3] for e in entries):  # (resumed: logged already)
        _log_scale(Path(log_dir), results, eps_star)
    return ModelSpaceResult(results=results, models=models, selected_index=selected, test_predictions=predictions)
