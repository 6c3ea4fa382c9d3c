"""Stage 5, ``export``: the selected model as ``predictor.ts`` (TorchScript) and ``predictor.pt2`` (``torch.export``
of one step), each carrying its envelope, and ``selected.pt`` (its weights, result and metadata, for re-export).

The model takes the commands [δ_r, δ_s, n] and carries its actuators (saturation and lags) in its state: the
predictor's 15 states are the vehicle's 12 and the 3 actuator positions (``neurofuzzy.tms.actuators``). The envelope
is the range of the training data in those terms (min and max over the ok training trajectories): every vehicle
state it visited, the actuator positions the model's own actuators take along the training commands, and the
training **commands** (the model's input, as the data records them: their mean over each model step). x, y, z and ψ
are left unbounded (±inf): the model is invariant in them by construction (they enter only through the kinematics),
so a vehicle elsewhere or heading elsewhere is not outside what it knows.

Before anything is written, the selected model is rebuilt from the weights in its checkpoint
(``checkpoints/candidate_C<rules>.pt``) and rolled out again on the test split: its ε-level there (the figure the
run reports for it) must equal the reported one (to 1e-6 relative), else the run stops. What is exported is that
rebuilt model. (The other splits' figures decided the selection; ``experiments/check_run.py`` recomputes all of them
from the files. Re-scoring every split here would add about 20 s to the default run.)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from neurofuzzy.dynamics import CONTROL_NAMES, STATE_NAMES
from neurofuzzy.tms.actuators import MODEL_STATE_NAMES
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.files import RUN_FILES
from neurofuzzy.pipeline.simulate import Datasets
from neurofuzzy.tms.model_space import ModelSpaceResult

__all__ = ["ExportedPredictor", "run", "load", "training_envelope", "predictor_from_selected", "SELECTED_KIND",
           "INVARIANT_STATES", "predictor_from_checkpoint"]

INVARIANT_STATES = ("x", "y", "z", "psi")
SELECTED_KIND = "selected-model"


@dataclass(frozen=True, eq=False)
class ExportedPredictor:
    """The stage's output: the selected model's predictor (eager, in this process) and the files written."""

    predictor: Any  # neurofuzzy.export.FuzzyPredictor
    files: tuple[str, ...]  # relative to the run folder


#: what the predictor's metadata says its model is, by class
MODEL_DESCRIPTIONS = {
    "PhysicsFuzzyModel": "physics-structured fuzzy model (neurofuzzy.tms.physics_model): RK4 of the nominal physics "
                         "with the fuzzy parameters' secants and TSK gains, the actuators' saturation and lags in "
                         "front of it",
    "TakagiSugenoModel": "Takagi-Sugeno fuzzy model (neurofuzzy.tms.takagi_sugeno): rules with local affine "
                         "consequents in the states, the actuators and p (eq. 2), the kinematics integrated exactly "
                         "by the midpoint rule, the actuators' saturation and lags in front of it",
}


def training_envelope(split, actuators: Any, dt: float) -> dict[str, list[float]]:
    """Ranges of the ok training trajectories (``FuzzyPredictor``'s ``envelope`` argument): the 12 vehicle states,
    the 3 actuator positions of the model's ``actuators`` (:class:`~neurofuzzy.tms.actuators.ActuatorLags`) along
    the recorded commands from the first one (:func:`~neurofuzzy.tms.flight.model_tracks`), and the commands."""
    from neurofuzzy.tms.flight import model_tracks

    ok = split.ok
    x = model_tracks(actuators, split.data, dt)[0][ok]  # (batch, time, 15)
    u = split.data.controls[ok]  # (batch, time - 1, control): the commands
    lo, hi = x.amin(dim=(0, 1)), x.amax(dim=(0, 1))
    for s in INVARIANT_STATES:
        i = STATE_NAMES.index(s)
        lo[i], hi[i] = -float("inf"), float("inf")
    return {"state_lo": lo.tolist(), "state_hi": hi.tolist(), "control_lo": u.amin(dim=(0, 1)).tolist(),
            "control_hi": u.amax(dim=(0, 1)).tolist()}


def verified_model(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> Any:
    """The selected model rebuilt from its checkpoint's weights, its reported (test) ε-level recomputed and equal to
    the one in its result (else ValueError naming the checkpoint)."""
    import torch

    from neurofuzzy.export.compiled import fast_model
    from neurofuzzy.tms.model_classes import model_from_payload
    from neurofuzzy.tms.model_space import RESULT_KIND
    from neurofuzzy.tms.scores import score_model
    from neurofuzzy.tms.selection import REPORTING
    from neurofuzzy.train import load_checkpoint

    sel, cfg = space.selected, ctx.config
    path = ctx.path("checkpoints") / f"{sel.checkpoint}.pt"
    ck = load_checkpoint(path, kind=RESULT_KIND, fingerprint=cfg.fingerprint())
    model = model_from_payload(ck["model"]).eval()
    dtype = getattr(torch, cfg.tms.dtype)
    split = REPORTING
    # flown as the model space flew it (a physics model without rules by its compiled twin: the same function)
    got, want = score_model(fast_model(model), data.splits[split], dtype=dtype).epsilon, sel.epsilon(split)
    # the same rollout of the same weights in the same dtype and chunks gives the same bits (measured: equal to the
    # last bit on the default run); 1e-6 leaves room only for a different thread count between the scoring and this
    # check, far below what an edit does (+0.05 on the consequents: test ε 0.0078 -> 0.88 there)
    if not math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-300):
        raise ValueError(f"{path}: {sel.name} rebuilt from these weights has {split} ε-level {got:.7g}, but the "
                         f"run reports {want:.7g}: the weights and the reported result disagree (the file was "
                         f"damaged or edited); nothing was exported. Start a new run in another --out")
    return model


def make_predictor(ctx: RunContext, data: Datasets, space: ModelSpaceResult, model: Any = None) -> Any:
    """The selected model's predictor: the commands in, the 15 model states out, the training envelope."""
    from neurofuzzy.export import FuzzyPredictor

    cfg, result = ctx.config, space.selected
    model = space.selected_model if model is None else model
    fz = data.train.fuzzy
    scores = {k: v.epsilon for k, v in result.scores.items()}
    return FuzzyPredictor(
        model, fuzzy_lower=fz["lower"], fuzzy_nominal=fz["nominal"], fuzzy_upper=fz["upper"],
        state_names=MODEL_STATE_NAMES, control_names=CONTROL_NAMES, param_names=fz["names"], dt=cfg.tms.dt,
        epsilon_level=scores.get("test", float("nan")), epsilon_star=cfg.tms.epsilon_star, rules=result.rules,
        envelope=training_envelope(data.splits.train, model.actuators, cfg.tms.dt),
        extra_metadata={"vehicle": data.train.vehicle.get("name", ""),
                        "model": MODEL_DESCRIPTIONS.get(type(model).__name__, type(model).__name__),
                        "model_class": type(model).__name__, "candidate": result.name,
                        "epsilon_levels": scores, "epsilon_level_split": "test",
                        "envelope_config": None if cfg.envelope is None else cfg.envelope.to_dict(),
                        "invariant_states": list(INVARIANT_STATES)}).eval()


def run(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> ExportedPredictor | None:
    """Write ``predictor.ts``, ``predictor.pt2`` and ``selected.pt`` (None when nothing is selected)."""
    from neurofuzzy.export import save_predictor
    from neurofuzzy.train import save_checkpoint

    result = space.selected
    if result is None:
        ctx.say("  no candidate is adequate: nothing to export")
        return None
    model = verified_model(ctx, data, space)
    predictor = make_predictor(ctx, data, space, model)
    save_predictor(predictor, ctx.path("torchscript"), ctx.path("export"), method="step")  # both, or neither
    save_checkpoint(ctx.path("selected"),
                    {**model.checkpoint_payload(), "result": result.to_json(),
                     "predictor_metadata": predictor.metadata(),
                     "envelope": predictor.metadata()["envelope"]}, kind=SELECTED_KIND,
                    fingerprint=ctx.config.fingerprint())
    ctx.say(f"  wrote predictor.ts and predictor.pt2 (one step of {ctx.config.tms.dt:g} s) for {result.name}")
    files = ("predictor.ts", "predictor.pt2", "selected.pt") + _compiled(ctx, model)
    return ExportedPredictor(predictor=predictor, files=files)


def _compiled(ctx: RunContext, model: Any) -> tuple[str, ...]:
    """The compiled predictor of a physics-structured model without rules (its TorchScript costs several times the
    simulator it stands in for; :mod:`neurofuzzy.export.compiled`): the files written, none for another model or
    without a C compiler (said in one line)."""
    if type(model).__name__ != "PhysicsFuzzyModel" or model.rules_active:
        return ()
    from neurofuzzy.export.compiled import compile_physics_predictor

    path = compile_physics_predictor(model, ctx.path("compiled"), verbose=False)
    if path is None:
        ctx.say("  no C compiler: no compiled predictor (predictor.ts is the predictor)")
        return ()
    ctx.say(f"  wrote {RUN_FILES['compiled']} (the same model compiled: load it with "
            f"{RUN_FILES['compiled_loader']}, no neurofuzzy needed) and its source {RUN_FILES['compiled_source']}")
    return tuple(RUN_FILES[k] for k in ("compiled", "compiled_source", "compiled_loader"))


def load(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> ExportedPredictor | None:
    """A resumed run: the files are written; the report needs only the eager predictor."""
    if space.selected is None:
        return None
    compiled = tuple(RUN_FILES[k] for k in ("compiled", "compiled_source", "compiled_loader")
                     if ctx.path(k).is_file())
    return ExportedPredictor(predictor=make_predictor(ctx, data, space),
                             files=("predictor.ts", "predictor.pt2", "selected.pt") + compiled)


def predictor_from_selected(ckpt: dict) -> Any:
    """The predictor of a run's ``selected.pt`` (its model, metadata and envelope as exported)."""
    from neurofuzzy.export import FuzzyPredictor
    from neurofuzzy.tms.model_classes import model_from_payload

    return FuzzyPredictor.from_metadata(model_from_payload(ckpt), ckpt["predictor_metadata"]).eval()


def predictor_from_checkpoint(path: str | os.PathLike) -> tuple[Any, int]:
    """``(predictor, horizon)`` of a run's ``selected.pt`` for ``neurofuzzy export`` (horizon 0: the ``.pt2`` is one
    model step)."""
    from neurofuzzy.train import load_checkpoint

    import zipfile

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (give a run's selected.pt)")
    try:
        is_zip = zipfile.is_zipfile(path)
    except (zipfile.BadZipFile, OSError):
        is_zip = False
    if not is_zip:  # a CSV, a TOML, a .ts...: say what was expected, not how to repair a checkpoint
        raise ValueError(f"{path}: not a run's selected.pt (not a neurofuzzy checkpoint file); give the run folder "
                         f"or the selected.pt that `neurofuzzy run` wrote beside predictor.ts")
    return predictor_from_selected(load_checkpoint(path, kind=SELECTED_KIND)), 0
