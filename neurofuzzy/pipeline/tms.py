"""Stage 2, ``tms``: the target model space fitted and scored, and the complexity principle
(:func:`neurofuzzy.tms.model_space.run_model_space`).

Each candidate and baseline is written to ``checkpoints/<name>.pt`` as soon as it is known, so the stage resumes by
running again: what is on disk is read back, the rest is fitted. Under torchrun the candidates, then the
baselines, are spread over the ranks; every rank ends with the same :class:`~neurofuzzy.tms.ModelSpaceResult`.
"""

from __future__ import annotations

from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.simulate import Datasets
from neurofuzzy.tms.model_space import ModelSpaceResult, run_model_space

__all__ = ["run", "load"]


def run(ctx: RunContext, data: Datasets) -> ModelSpaceResult:
    space = run_model_space(ctx.config, data.train, data.splits, ctx.path("checkpoints"), ctx.path("tensorboard"),
                            echo=ctx.echo if ctx.executor.is_main else None, executor=ctx.executor)
    if ctx.record is not None:
        ctx.record.note("tms", selected=None if space.selected is None else space.selected.name)
    return space


load = run  # a resumed run reads every result from its checkpoint
