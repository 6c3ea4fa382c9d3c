"""Rebuild an exported predictor from a checkpoint: ``neurofuzzy export CHECKPOINT``.

Accepted checkpoints:
- ``selected.pt`` of a run (kind ``selected-model``): carries the predictor's metadata (a maneuver-library run's
  physics-structured model is re-exported with its envelope, its ``.pt2`` one model step);
- a candidate's ``checkpoints/<name>.result.pt`` (kind ``tms-result``): the fuzzy specs and names are read from the
  run's ``dataset.pt`` (found two folders up, or given), Δτ from the model, ε* from the stored TMS config.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from neurofuzzy.export import FuzzyPredictor

__all__ = ["predictor_from_checkpoint"]


def predictor_from_checkpoint(path: str | os.PathLike, *, dataset: str | os.PathLike | None = None
                              ) -> tuple[FuzzyPredictor, int]:
    """(predictor, export horizon in model steps; 0: export one step) from a checkpoint file (see the module
    docstring)."""
    from neurofuzzy.pipeline.stages import SELECTED_KIND
    from neurofuzzy.tms import FuzzyDynamicModel
    from neurofuzzy.tms.trainer import RESULT_KIND
    from neurofuzzy.train import load_checkpoint

    path = Path(path)
    ckpt = load_checkpoint(path)
    kind = ckpt.get("kind")
    if kind == SELECTED_KIND and ckpt.get("model_kind") == "physics":  # a maneuver-library run: a step program
        from neurofuzzy.pipeline.control_export import predictor_from_selected

        return predictor_from_selected(ckpt), 0
    model = FuzzyDynamicModel.from_payload(ckpt)
    if kind == SELECTED_KIND:
        meta = json.loads(ckpt["predictor_metadata"])
        fz = meta["fuzzy"]
        names = meta["param_names"]
        pred = FuzzyPredictor(model, fuzzy_lower=[fz[n][0] for n in names], fuzzy_nominal=[fz[n][1] for n in names],
                              fuzzy_upper=[fz[n][2] for n in names], state_names=meta["state_names"],
                              control_names=meta["control_names"], param_names=names, dt=meta["dt"],
                              epsilon_level=meta["epsilon_level"], epsilon_star=meta["epsilon_star"],
                              rules=meta["rules"])
        return pred, int(ckpt["export_horizon"])
    if kind == RESULT_KIND:
        from neurofuzzy.data import load_dataset
        from neurofuzzy.tms.resample import model_times

        ds_path = Path(dataset) if dataset is not None else path.resolve().parent.parent / "dataset.pt"
        if not ds_path.is_file():
            raise FileNotFoundError(f"{path} is a candidate checkpoint: its fuzzy parameter specs come from the "
                                    f"run's dataset, not found at {ds_path}; pass --dataset")
        ds = load_dataset(ds_path)
        fv = ds.fuzzy
        row = ckpt["row"]
        eps = row.get("holdout_epsilon")
        pred = FuzzyPredictor(model, fuzzy_lower=fv.lower, fuzzy_nominal=fv.nominal, fuzzy_upper=fv.upper,
                              state_names=ds.state_names, control_names=ds.control_names, param_names=fv.names,
                              dt=model.dt, epsilon_level=float("nan") if eps is None else float(eps),
                              epsilon_star=float(ckpt["tms_config"]["epsilon_star"]), rules=int(row["rules"]))
        horizon = int(model_times(ds.t.double(), model.dt).shape[0] - 1)
        return pred, horizon
    raise ValueError(f"{path}: a {kind!r} checkpoint cannot be exported; give a run's selected.pt or a "
                     f"candidate's .result.pt")
