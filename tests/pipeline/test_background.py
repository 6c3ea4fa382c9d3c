"""A background stage (neurofuzzy.pipeline.orchestrator: infosets and export run in forked processes beside the
stages before them) says its lines at its own turn and gives its error back, class and message, to the run."""

import os
import sys
import types

import pytest

from neurofuzzy.pipeline import RunConfig
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.executor import LocalExecutor
from neurofuzzy.pipeline.orchestrator import Stage, _Background

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="needs a fork start method")


def _stage(run) -> Stage:
    return Stage("fake", types.SimpleNamespace(run=run, load=None), background=True)


def _ctx(said: list) -> RunContext:
    return RunContext(config=RunConfig.from_toml(), out=None, executor=LocalExecutor(), echo=said.append)


def _works(ctx, x):
    ctx.say(f"  got {x} in process {os.getpid()}")
    ctx.say("  done")


def _fails(ctx, x):
    ctx.say("  half way")
    raise ValueError(f"{x}: damaged; restore it")


def test_a_background_stage_says_its_lines_at_its_turn():
    said: list = []
    job = _Background(_ctx(said), _stage(_works), [7])
    lines, seconds = job.join()
    assert said == []  # nothing printed while it ran
    assert lines[0].startswith("  got 7 in process ") and lines[0] != f"  got 7 in process {os.getpid()}"
    assert lines[1:] == ["  done"] and isinstance(seconds, float) and seconds >= 0


def test_a_background_stage_gives_its_error_back():
    lines, error = _Background(_ctx([]), _stage(_fails), ["selected.pt"]).join()
    assert lines == ["  half way"]
    assert isinstance(error, ValueError) and str(error) == "selected.pt: damaged; restore it"
