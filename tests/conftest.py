"""Fixtures shared across test packages.

``tiny_run``: one run of the pipeline on ``tests/pipeline/tiny_control.toml`` (about 20 s here), made once per test
session and shared by the pipeline, fault and README tests. Tests that change a run folder copy it first.

The tutorial notebook and the two-rank torchrun run start as their own processes when the session starts (see
``BACKGROUND`` below) and run beside the tests; their tests wait for them.
"""

import os
import signal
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


# ------------------------------------------------------------ long subprocess checks, started with the session
# The suite is single-threaded (one torch thread), so a second core mostly idles. The tutorial notebook and the
# two-rank torchrun run are their own processes and need nothing from the tests: they start when the session does
# (when their tests are selected) and the tests wait for them and check what they left.
BACKGROUND = {
    "notebook": "tests/test_notebook.py",
    "two_ranks": "tests/distributed/test_torchrun.py::test_two_ranks_give_the_single_process_run",
}


def _start(config, name: str):
    import subprocess
    import sys
    import tempfile

    base = Path(tempfile.mkdtemp(prefix=f"nf_{name}_"))
    if name == "notebook":
        root = Path(__file__).resolve().parents[1]
        work, out, log = base / "work", base / "executed.ipynb", base / "stderr.txt"
        work.mkdir()
        with open(log, "w") as err:
            proc = subprocess.Popen([sys.executable, str(root / "tests" / "notebook_runner.py"), str(work),
                                     str(out)], cwd=root, stdout=subprocess.DEVNULL, stderr=err,
                                    start_new_session=True)
        handle = (work, out, proc, log)
    else:
        from tests.distributed.test_torchrun import two_rank_run

        handle = two_rank_run(base)
    config._nf_background = getattr(config, "_nf_background", {})
    config._nf_background[name] = (base, handle)


@pytest.hookimpl(trylast=True)  # after -m/-k have deselected: start only what will run
def pytest_collection_modifyitems(session, config, items):
    import importlib.util

    if config.option.collectonly:
        return
    ids = [item.nodeid for item in items]
    for name, prefix in BACKGROUND.items():
        if not any(i.startswith(prefix) for i in ids):
            continue
        if name == "notebook" and not all(importlib.util.find_spec(m) for m in ("nbclient", "nbformat", "ipykernel")):
            continue
        _start(config, name)


def background(config, name: str):
    """The handle of a background check (started now if the session did not start it)."""
    if name not in getattr(config, "_nf_background", {}):
        _start(config, name)
    return config._nf_background[name][1]


def notebook_run(config):
    """(work folder, executed notebook path, the process, its stderr file) of the tutorial's run."""
    return background(config, "notebook")


def pytest_unconfigure(config):
    import shutil

    for base, handle in getattr(config, "_nf_background", {}).values():
        proc = handle[2] if isinstance(handle, tuple) else handle.proc
        if proc.poll() is None:  # a session that ended early: stop the job and its children (kernel, ranks)
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()
        shutil.rmtree(base, ignore_errors=True)
