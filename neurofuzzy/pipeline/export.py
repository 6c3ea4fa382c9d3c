"""Stage 5, ``export``: the selected model as ``predictor.ts`` (TorchScript) and ``predictor.pt2`` (``torch.export``
of one step), each carrying its envelope, and ``selected.pt`` (its weights, result and metadata, for re-export).

The envelope is the range of the training data: every state and actuator value the identification data visited
(min and max over the ok training trajectories). x, y, z and ψ are left unbounded (±inf): the model is invariant in
them by construction (they enter only through the kinematics), so a vehicle elsewhere or heading elsewhere is not
outside what it knows.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from neurofuzzy.dynamics import CONTROL_NAMES, STATE_NAMES
from neurofuzzy.pipeline.context import RunContext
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


def training_envelope(split) -> dict[str, list[float]]:
    """State and control ranges of the ok training trajectories (``FuzzyPredictor``'s ``envelope`` argument)."""
    ok = split.ok
    x, u = split.data.states[ok], split.data.controls[ok]
    lo, hi = x.amin(dim=(0, 1)), x.amax(dim=(0, 1))
    for s in INVARIANT_STATES:
        i = STATE_NAMES.index(s)
        lo[i], hi[i] = -float("inf"), float("inf")
    return {"state_lo": lo.tolist(), "state_hi": hi.tolist(), "control_lo": u.amin(dim=(0, 1)).tolist(),
            "control_hi": u.amax(dim=(0, 1)).tolist()}


def make_predictor(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> Any:
    from neurofuzzy.export import FuzzyPredictor

    cfg, result, model = ctx.config, space.selected, space.selected_model
    fz = data.train.fuzzy
    scores = {k: v.epsilon for k, v in result.scores.items()}
    return FuzzyPredictor(
        model, fuzzy_lower=fz["lower"], fuzzy_nominal=fz["nominal"], fuzzy_upper=fz["upper"],
        state_names=STATE_NAMES, control_names=CONTROL_NAMES, param_names=fz["names"], dt=cfg.tms.dt,
        epsilon_level=scores.get("test", float("nan")), epsilon_star=cfg.tms.epsilon_star, rules=result.rules,
        envelope=training_envelope(data.splits.train),
        extra_metadata={"vehicle": data.train.vehicle.get("name", ""),
                        "controls": "actual actuator values [delta_r (rad), delta_s (rad), n (rpm)], averaged over "
                                    "each model step",
                        "model": "physics-structured fuzzy model (neurofuzzy.tms.physics_model): RK4 of the nominal "
                                 "physics with the fuzzy parameters' secants and TSK gains",
                        "epsilon_levels": scores, "epsilon_level_split": "test",
                        "envelope_config": cfg.envelope.to_dict(),
                        "invariant_states": list(INVARIANT_STATES)}).eval()


def run(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> ExportedPredictor | None:
    """Write ``predictor.ts``, ``predictor.pt2`` and ``selected.pt`` (None when nothing is selected)."""
    from neurofuzzy.export import save_program, save_torchscript
    from neurofuzzy.train import save_checkpoint

    result, model = space.selected, space.selected_model
    if result is None:
        ctx.say("  no candidate is adequate: nothing to export")
        return None
    predictor = make_predictor(ctx, data, space)
    save_torchscript(predictor, ctx.path("torchscript"))
    save_program(predictor, ctx.path("export"), method="step")
    save_checkpoint(ctx.path("selected"),
                    {**model.checkpoint_payload(), "result": result.to_json(),
                     "predictor_metadata": json.loads(predictor.metadata_json),
                     "envelope": training_envelope(data.splits.train)}, kind=SELECTED_KIND,
                    fingerprint=ctx.config.fingerprint())
    ctx.say(f"  wrote predictor.ts and predictor.pt2 (one step of {ctx.config.tms.dt:g} s) for {result.name}")
    return ExportedPredictor(predictor=predictor, files=("predictor.ts", "predictor.pt2", "selected.pt"))


def load(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> ExportedPredictor | None:
    """A resumed run: the files are written; the report needs only the eager predictor."""
    if space.selected is None:
        return None
    return ExportedPredictor(predictor=make_predictor(ctx, data, space),
                             files=("predictor.ts", "predictor.pt2", "selected.pt"))


_BUILT_IN = {"format", "format_version", "state_names", "control_names", "param_names", "p_dim", "dt",
             "epsilon_level", "epsilon_star", "rules", "dtype", "fuzzy", "envelope"}


def predictor_from_selected(ckpt: dict) -> Any:
    """The predictor of a run's ``selected.pt`` (its model, metadata and envelope as exported)."""
    from neurofuzzy.export import FuzzyPredictor
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel

    model = PhysicsFuzzyModel.from_payload(ckpt)
    meta = ckpt["predictor_metadata"]
    fz, names = meta["fuzzy"], meta["param_names"]
    return FuzzyPredictor(model, fuzzy_lower=[fz[n][0] for n in names], fuzzy_nominal=[fz[n][1] for n in names],
                          fuzzy_upper=[fz[n][2] for n in names], state_names=meta["state_names"],
                          control_names=meta["control_names"], param_names=names, dt=meta["dt"],
                          epsilon_level=meta["epsilon_level"], epsilon_star=meta["epsilon_star"],
                          rules=meta["rules"], envelope=ckpt["envelope"],
                          extra_metadata={k: v for k, v in meta.items() if k not in _BUILT_IN}).eval()


def predictor_from_checkpoint(path: str | os.PathLike, dataset: Any = None) -> tuple[Any, int]:
    """``(predictor, horizon)`` of a run's ``selected.pt`` for ``neurofuzzy export`` (horizon 0: the ``.pt2`` is one
    model step). ``dataset`` is not needed (the file carries the envelope and metadata) and must be None."""
    from neurofuzzy.train import load_checkpoint

    if dataset is not None:
        raise ValueError("--dataset is not needed: selected.pt carries everything the predictor needs")
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (give a run's selected.pt)")
    return predictor_from_selected(load_checkpoint(path, kind=SELECTED_KIND)), 0
