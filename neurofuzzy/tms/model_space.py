"""The target model space of the controlled vehicle: physics-structured fuzzy candidates of increasing rule count,
the honest baselines beside them, every one scored on every split, and the complexity principle.

Candidates: :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` with C = ``tms.rules`` rules, identified on
the training split by :func:`~neurofuzzy.tms.physics_fit.fit_physics_model`. Baselines (``kind="baseline"``):

- ``nominal ODE``: the vehicle simulated at p0 for every parameter vector (what ignoring the uncertainty costs);
- ``secant physics``: the candidates' structure with no rules (g = 0): what the rules add;
- ``ARX``: a linear model of the increments fitted by least squares (:func:`neurofuzzy.tms.baselines.fit_arx`);
- ``MLP``: a plain torch network of about the selected candidate's parameter count, on the same data.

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
from neurofuzzy.tms.scores import Split, score_model, score_predictions
from neurofuzzy.tms.selection import SPLITS, CandidateResult, is_adequate, select
from neurofuzzy.tms.tube_penalty import polish_physics_model

__all__ = ["ModelSpaceResult", "run_model_space", "RESULT_KIND"]

RESULT_KIND = "neurofuzzy.tms.control_candidate"


@dataclass
class ModelSpaceResult:
    results: list[CandidateResult]
    models: dict[str, Any] = field(default_factory=dict)  # name -> fitted model (baselines with a model too)
    selected_index: int | None = None
    proximity: dict | None = None  # eq. 8 for the selected model (neurofuzzy.pipeline.control_proximity)
    infosets: dict | None = None  # its information sets against the inclusion's (InfosetAgreement.to_json())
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


def _scores(rollout: Callable, splits: dict[str, Split], dtype: torch.dtype) -> dict:
    return {name: score_model(rollout, splits[name], dtype=dtype) for name in SPLITS}


def _cached(path: Path, fingerprint: str, build: Callable[[], tuple[CandidateResult, Any]], loader: Callable
            ) -> tuple[CandidateResult, Any]:
    from neurofuzzy.train import load_checkpoint, save_checkpoint

    if path.exists():
        ck = load_checkpoint(path, kind=RESULT_KIND, fingerprint=fingerprint)
        return CandidateResult.from_json(ck["result"]), (loader(ck["model"]) if ck.get("model") else None)
    result, model = build()
    payload = {"result": result.to_json(), "model": None if model is None else model.checkpoint_payload()}
    save_checkpoint(path, payload, kind=RESULT_KIND, fingerprint=fingerprint)
    return result, model


def _line(r: CandidateResult, eps_star: float) -> str:
    eps = " ".join(f"{s} {r.epsilon(s):.3g}" for s in SPLITS)
    tag = r.status if r.kind == "candidate" else "baseline"
    return f"  {r.name:<15s} {r.parameters:>6d} parameters  ε-level: {eps}  ({tag})"


def run_model_space(cfg: Any, train_set: Any, splits: dict[str, Split], checkpoint_dir: Path | None,
                    log_dir: Path | None, echo=None) -> ModelSpaceResult:
    """Fit and score every candidate and baseline; select by the complexity principle (:mod:`..selection`)."""
    from neurofuzzy.train import TensorBoardLogger

    tms, eps_star = cfg.tms, float(cfg.tms.epsilon_star)
    fp = cfg.fingerprint()
    fz = train_set.fuzzy
    base = dict(vehicle=train_set.vehicle, names=fz["names"], lower=fz["lower"], nominal=fz["nominal"],
                upper=fz["upper"], dt=tms.dt, substeps=tms.substeps, premise_states=tms.premise_states,
                knots=tms.knots)
    ckdir = None if checkpoint_dir is None else Path(checkpoint_dir)
    if ckdir is not None:
        ckdir.mkdir(parents=True, exist_ok=True)
    dtype = getattr(torch, tms.dtype)
    # identification in float64; the rollouts (and the exported model) in ``dtype``, judged against the float64 truth
    train = splits["train"]
    fit_data = train.data.subset(torch.nonzero(train.ok).flatten())  # failed trajectories are frozen: left out
    out = ModelSpaceResult(results=[])

    def keep(path_name: str, build, loader=PhysicsFuzzyModel.from_payload):
        cached = ckdir is not None and (ckdir / f"{path_name}.pt").exists()
        if ckdir is None:
            result, model = build()
        else:
            result, model = _cached(ckdir / f"{path_name}.pt", fp, build, loader)
        out.results.append(result)
        if model is not None:
            out.models[result.name] = model
        _say(echo, _line(result, eps_star))
        if cached:  # logged when it was built: a resumed run adds no second copy of its events
            return result, model
        logger = TensorBoardLogger(None if log_dir is None else Path(log_dir) / path_name)
        logger.scalars({f"epsilon/{s}": result.epsilon(s) for s in SPLITS}, 0)
        logger.hparams({"name": result.name, "rules": result.rules or 0, "parameters": result.parameters},
                       {f"epsilon_{s}": result.epsilon(s) for s in SPLITS})
        logger.close()
        return result, model

    for c in tms.rules:
        def build(c=c):
            model = PhysicsFuzzyModel(model_config(**base, n_rules=c))
            t0 = time.perf_counter()
            left = fit_physics_model(model, fit_data, ridge=tms.ridge, max_samples=tms.max_samples,
                                     seed=tms.seed, init=tms.rule_init)
            message = f"force residual left by the rules: {left:.3f} of the secants' (1 = the rules add nothing)"
            model = model.to(dtype)  # as its checkpoint reloads it (from_payload builds the physics in ``dtype``)
            fit_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            scores = {"train": score_model(model.rollout, splits["train"], dtype=dtype)}
            if scores["train"].epsilon > eps_star and tms.polish_epochs:  # eq. 7 binds: train under its penalty
                t1 = time.perf_counter()
                rep = polish_physics_model(model, splits["train"], epsilon_star=eps_star, epochs=tms.polish_epochs,
                                           lam=tms.polish_lam, seed=tms.seed)
                fit_s += time.perf_counter() - t1
                message += f"; {rep.message}"
                scores["train"] = score_model(model.rollout, splits["train"], dtype=dtype)
            else:
                message += ("; eq. 7 penalty inactive (every training state lies in the ε* tube around its "
                            "prediction): no polish")
            kept: list = []
            scores.update({s: score_model(model.rollout, splits[s], dtype=dtype, keep=kept if s == "test" else None)
                           for s in SPLITS if s != "train"})
            out.test_predictions[f"C={c}"] = kept[0]
            ok = is_adequate(scores, eps_star)
            return CandidateResult(name=f"C={c}", kind="candidate", rules=c, parameters=model.num_parameters(),
                                   scores=scores, adequate=ok, status="adequate" if ok else "inadequate",
                                   fit_s=round(fit_s, 3), eval_s=round(time.perf_counter() - t0, 3),
                                   message=message), model
        keep(f"candidate_C{c}", build)
    out.selected_index = select(out.results)

    def nominal():
        t0 = time.perf_counter()
        scores = {s: score_predictions(splits[s].nominal_rows(), splits[s]) for s in SPLITS}
        return CandidateResult(name="nominal ODE", kind="baseline", rules=None, parameters=0, scores=scores,
                               status="baseline", eval_s=round(time.perf_counter() - t0, 3),
                               message="the vehicle simulated at p0 whatever p is"), None

    def secant():
        model = PhysicsFuzzyModel(model_config(**base, n_rules=1), dtype=dtype)  # consequents 0: g = 0
        t0 = time.perf_counter()
        scores = _scores(model.rollout, splits, dtype)
        return CandidateResult(name="secant physics", kind="baseline", rules=0, parameters=0, scores=scores,
                               status="baseline", eval_s=round(time.perf_counter() - t0, 3),
                               message="the candidates' structure without rules (g = 0)"), None

    keep("baseline_nominal", nominal)
    keep("baseline_secant", secant)
    ref = out.selected if out.selected is not None else out.results[0]
    for name in tms.baselines:
        keep(f"baseline_{name}", lambda name=name: _baseline(name, fit_data, splits, ref.parameters, tms),
             loader=_baseline_loader)
    return out


def _baseline_loader(payload: dict) -> Any:
    from neurofuzzy.tms.baselines import ARXModel, MLPModel

    cls = {"ARXModel": ARXModel, "MLPModel": MLPModel}.get(payload.get("model_class"))
    if cls is None:
        raise ValueError(f"unknown baseline model class {payload.get('model_class')!r}")
    return cls.from_payload(payload)


def _baseline(name: str, data: Any, splits: dict[str, Split], n_parameters: int, tms: Any):
    """Fit baseline ``name`` on ``data`` (the ok training trajectories, float64) and score it on every split."""
    from neurofuzzy.tms import baselines

    t0 = time.perf_counter()
    if name == "arx":
        model, label = baselines.fit_arx(data), "ARX"
        msg = "increments linear in the states, controls and p (least squares)"
    else:
        model = baselines.fit_mlp(data, n_parameters=n_parameters, seed=tms.seed, epochs=tms.mlp_epochs)
        label, msg = "MLP", f"tanh network sized to the selected candidate's {n_parameters} parameters"
    fit_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    dtype = getattr(torch, tms.dtype)
    model = model.to(dtype)
    with torch.no_grad():
        scores = _scores(model.rollout, splits, dtype)
    return CandidateResult(name=label, kind="baseline", rules=None, parameters=model.num_parameters(), scores=scores,
                           status="baseline", fit_s=round(fit_s, 3), eval_s=round(time.perf_counter() - t0, 3),
                           message=msg), model
