"""Stage 4, ``infosets``: the selected model's information sets (eqs. 4-6) against the inclusion's on the test
maneuvers, every second (:func:`neurofuzzy.tms.infoset_agreement.infoset_agreement`; ``information_sets.json``)."""

from __future__ import annotations

import torch

from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.files import read_json, write_json
from neurofuzzy.pipeline.simulate import Datasets
from neurofuzzy.tms.flight import fly
from neurofuzzy.tms.infoset_agreement import InfosetAgreement, infoset_agreement
from neurofuzzy.tms.model_space import ModelSpaceResult

__all__ = ["run", "load"]


@torch.no_grad()
def run(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> InfosetAgreement | None:
    """The agreement for the selected model (None when nothing is selected)."""
    model, cfg = space.selected_model, ctx.config
    result = None
    if model is not None:
        split = data.splits.test
        d, dtype = split.data, model.z_mean.dtype
        pred = space.test_predictions.get(space.selected.name)  # from the scoring; a resumed run flies again
        if pred is None:
            from neurofuzzy.export.compiled import fast_model

            pred = fly(fast_model(model), split, dtype=dtype)[..., :12]
        every = max(1, int(round(1.0 / cfg.tms.dt)))
        result = infoset_agreement(split, pred.to(d.states.dtype), every_steps=every,
                                   epsilon_star=cfg.tms.epsilon_star)
    if ctx.executor.is_main:
        write_json(ctx.path("infosets"), None if result is None else result.to_json())
    return result


def load(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> InfosetAgreement | None:
    body = read_json(ctx.path("infosets"), "the infosets stage's result")
    return None if body is None else InfosetAgreement.from_json(body)
