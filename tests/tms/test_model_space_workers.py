"""The target model space fitted in forked worker processes (``tms.workers``) gives the results of one process:
every candidate's fit is seeded and single-threaded; the models come back from their payloads."""

import json
from dataclasses import replace
from pathlib import Path

import torch

from neurofuzzy.pipeline import RunConfig
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.executor import LocalExecutor
from neurofuzzy.pipeline.simulate import run as simulate
from neurofuzzy.tms.model_space import run_model_space

TINY = Path(__file__).resolve().parents[1] / "pipeline" / "tiny_control.toml"
_VARIABLE = {"fit_s": 0, "eval_s": 0, "cost": 0}  # wall times and the measured μs


def test_two_workers_give_the_results_of_one_process(tmp_path):
    torch.set_num_threads(1)
    cfg = RunConfig.from_toml(TINY)
    data = simulate(RunContext(config=cfg, out=tmp_path, executor=LocalExecutor(), progress=False, echo=None))
    runs = {w: run_model_space(replace(cfg, tms=replace(cfg.tms, workers=w)), data.train, data.splits, None, None)
            for w in (1, 2)}
    one, two = ([json.dumps(r.to_json() | _VARIABLE, sort_keys=True) for r in runs[w].results] for w in (1, 2))
    assert one == two
    assert [r.cost.get("flops") for r in runs[1].results] == [r.cost.get("flops") for r in runs[2].results]
    assert runs[2].selected.name == runs[1].selected.name
    split = data.splits["test"]
    d = split.data
    for name, model in runs[1].models.items():  # the shipped models are the same functions
        with torch.no_grad():
            a = model.rollout(d.states[:4, 0], d.controls[:4], d.params[:4])
            b = runs[2].models[name].rollout(d.states[:4, 0], d.controls[:4], d.params[:4])
        assert torch.equal(a, b), name
