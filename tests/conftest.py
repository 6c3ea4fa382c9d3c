"""Fixtures shared across test packages.

``tiny_run``: one run of the pipeline on ``tests/pipeline/tiny_control.toml`` (about 20 s here), made once per test
session and shared by the pipeline, fault and README tests. Tests that change a run folder copy it first.
"""

from pathlib import Path

import pytest
import torch

TINY = Path(__file__).resolve().parent / "pipeline" / "tiny_control.toml"


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """(config, folder, RunResult) of the shared tiny run (do not modify the folder: copy it)."""
    from neurofuzzy.pipeline import RunConfig, run_pipeline

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cfg = RunConfig.from_toml(TINY)
        out = tmp_path_factory.mktemp("tiny_run") / "run"
        result = run_pipeline(cfg, out, progress=False, echo=None)
    finally:
        torch.set_num_threads(threads)
    return cfg, out, result
