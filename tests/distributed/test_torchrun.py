"""Two CPU ranks under torchrun (gloo, loopback) against one process: the one orchestrator
(:func:`neurofuzzy.pipeline.run_pipeline`) with a :class:`~neurofuzzy.pipeline.executor.TorchrunExecutor`.

- the simulation's chunks and the TMS candidates spread over the ranks give the single-process splits (bit for
  bit), scale of complexity, selection, eq. 8, information sets and predictor;
- a rank that dies mid-TMS stops the whole launch with a non-zero exit within a bounded time, torchrun names it,
  the finished stages and candidates are on disk, and ``--resume`` (two ranks, or one process) completes the run
  with the same results;
- an error on rank 0 (a folder holding another run) reaches every rank as one line and exit code 2.
"""

import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import pytest
import torch

from neurofuzzy.data.maneuver_set import load_maneuver_set

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "tests/pipeline/tiny_control.toml"  # chunk = 1: its maneuvers and candidates spread over 2 ranks
JOB = ROOT / "tests/distributed/job.py"
LIMIT_S = 150  # a launch that takes longer than this is hanging (each needs ~5-15 s here)


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(**extra) -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "NEUROFUZZY_DIST_TIMEOUT": "60",
            **extra}


# What libstdc++ prints when a rank aborts in the process group's teardown, after the job's last file was written
# (on either rank): about 1 two-rank launch in 100-200 here, with or without the barrier the ranks now meet at
# before leaving the group (1 in a CI run and 0 in 24 local launches before it, 1 in 206 after). The abort is below
# Python; NF_TEST_TRACE_EXIT=1 makes job.py dump the Python stack (faulthandler) if it happens again.
TEARDOWN_ABORT = "terminate called without an active exception"


class Launch:
    """A torchrun launch of ``args``, started when made; :meth:`result` waits for it. ``done``: the file the job
    writes last; a launch that failed only by a teardown abort after writing it is reported as a warning and
    returned as exit 0 (its outputs are then checked by the test as usual)."""

    def __init__(self, *args, nproc: int = 2, env: dict | None = None, done: Path | None = None) -> None:
        self.args, self.done = args, done
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", str(nproc), "--master-addr",
               "127.0.0.1", "--master-port", str(_port()), *map(str, args)]
        self._out, self._err = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
        self.start = time.perf_counter()
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env or _env(), stdout=self._out, stderr=self._err, text=True,
                                     start_new_session=True)  # its own group: the conftest can stop it and its ranks

    def result(self) -> tuple[subprocess.CompletedProcess, float]:
        try:
            self.proc.wait(timeout=max(1.0, LIMIT_S - (time.perf_counter() - self.start)))
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise
        seconds = time.perf_counter() - self.start
        self._out.seek(0)
        self._err.seek(0)
        proc = subprocess.CompletedProcess(self.proc.args, self.proc.returncode, self._out.read(), self._err.read())
        done = self.done
        if proc.returncode != 0 and done is not None and Path(done).exists() and TEARDOWN_ABORT in proc.stderr:
            warnings.warn(f"torchrun {' '.join(map(str, self.args))}: a rank aborted in process-group teardown "
                          f"after {Path(done).name} was written", RuntimeWarning)
            proc = subprocess.CompletedProcess(proc.args, 0, proc.stdout, proc.stderr)
        return proc, seconds


def torchrun(*args, nproc: int = 2, env: dict | None = None, done: Path | None = None
             ) -> tuple[subprocess.CompletedProcess, float]:
    """Launch ``args`` under torchrun and wait for it (see :class:`Launch`)."""
    return Launch(*args, nproc=nproc, env=env, done=done).result()


def two_rank_run(base: Path) -> Launch:
    """The two-rank run of CONFIG into ``base / "two"`` (the conftest starts it with the session)."""
    out = Path(base) / "two"
    return Launch(JOB, CONFIG, out, done=out / "summary.json")


def single(*args) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, *map(str, args)], cwd=ROOT, env=_env(), capture_output=True, text=True,
                          timeout=LIMIT_S)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


TIMES = ("fit_s", "eval_s")  # wall times (and the cost's measured μs, below): the only things allowed to differ


def _counted(cost: dict) -> dict:
    """A result's cost without its measured times (μs per vehicle-step vary from run to run; flops do not)."""
    return {k: v for k, v in cost.items() if not k.startswith("us_")}


def _results(out: Path) -> dict:
    """Everything a run claims, wall times left out."""
    summary = json.loads((out / "summary.json").read_text())
    cands = [{k: _counted(v) if k == "cost" else v for k, v in c.items() if k not in TIMES}
             for c in summary.pop("candidates")]
    for split in summary["splits"].values():
        split.pop("simulate_wall_s", None)
    meta = torch.jit.load(str(out / "predictor.ts")).metadata_json
    return {"summary": summary, "candidates": cands, "meta": json.loads(meta),
            "proximity": json.loads((out / "proximity.json").read_text()),
            "infosets": json.loads((out / "information_sets.json").read_text())}


def _same_splits(a: Path, b: Path) -> None:
    for name in ("train", "holdout_vectors", "validation", "test"):
        x, y = load_maneuver_set(a / f"{name}.pt"), load_maneuver_set(b / f"{name}.pt")
        for key in ("states", "actuators", "commands", "status", "params"):
            assert torch.equal(getattr(x, key), getattr(y, key)), (name, key)


@pytest.fixture(scope="module")
def reference_run(tiny_run):
    """The one-process run of CONFIG (the session's shared tiny run, made by the same run_pipeline call job.py
    makes); read only."""
    return tiny_run[1]


def test_two_ranks_give_the_single_process_run(request, reference_run):
    from tests.conftest import background

    launch = background(request.config, "two_ranks")  # started with the session: it runs beside the other tests
    out = launch.args[2]
    proc, _ = launch.result()
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "on 2 ranks" in proc.stdout and proc.stdout.count("[report]") == 1  # rank 0 alone reports
    _same_splits(reference_run, out)
    assert _results(out) == _results(reference_run)


def _killed_mid_tms(out: Path) -> None:
    """A two-rank launch whose rank 1 dies after its candidate: stopped, named, the finished work on disk."""
    env = _env(NF_TEST_DIE_RANK="1", NF_TEST_DIE_WHEN="candidate_physics_C2.pt")  # rank 1 dies after its candidate
    proc, seconds = torchrun(JOB, CONFIG, out, env=env)
    assert proc.returncode != 0 and seconds < LIMIT_S
    assert "injected fault" in proc.stderr
    assert "rank      : 1" in proc.stderr and "exitcode  : 1" in proc.stderr  # torchrun's summary names it
    record = json.loads((out / "run.json").read_text())
    assert set(record["stages"]) == {"simulate"}  # the finished stage is kept ...
    assert (out / "checkpoints/candidate_physics_C2.pt").exists()  # ... and the finished candidate
    assert not (out / "summary.json").exists()


def test_dead_rank_stops_the_run_and_one_process_resumes_it(tmp_path, reference_run):
    """Checkpoints do not depend on the rank count: a two-rank launch that died is finished by a plain process
    (this one: the call job.py makes, as the shared reference run was made, without a second interpreter's start)."""
    from neurofuzzy.pipeline import RunConfig, run_pipeline

    out = tmp_path / "run"
    _killed_mid_tms(out)
    said: list[str] = []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as job.py and the reference run
    try:
        run_pipeline(RunConfig.from_toml(CONFIG), out, resume=True, progress=False, echo=said.append)
    finally:
        torch.set_num_threads(threads)
    assert "[simulate] (resumed)" in said
    _same_splits(reference_run, out)
    assert _results(out) == _results(reference_run)


@pytest.mark.slow
def test_dead_rank_stops_the_run_and_two_ranks_resume_it(tmp_path, reference_run):
    out = tmp_path / "run"
    _killed_mid_tms(out)
    proc, _ = torchrun(JOB, CONFIG, out, "--resume", done=out / "summary.json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "[simulate] (resumed)" in proc.stdout
    _same_splits(reference_run, out)
    assert _results(out) == _results(reference_run)


def test_error_on_rank0_reaches_every_rank_as_one_line(reference_run):
    # the reference folder holds a finished run: rank 0 refuses it (no --resume); rank 1 must not hang
    proc, seconds = torchrun("-m", "neurofuzzy", "run", CONFIG, "--out", reference_run, "--quiet")
    assert proc.returncode != 0 and seconds < LIMIT_S
    # rank 1 learns rank 0's error through the broadcast; rank 0's own line may be cut by torchrun's SIGTERM
    lines = re.findall(r"neurofuzzy run: error: [^\n]*raised on rank 0[^\n]*", proc.stderr)
    assert len(lines) == 1, proc.stderr[-3000:]
    assert "holds an earlier run" in lines[0] and "during opening the run record" in lines[0]
    assert f'File "{ROOT / "neurofuzzy"}' not in proc.stderr  # no traceback from our ranks (torchrun prints its own)


@pytest.mark.slow
def test_stuck_rank_times_out_with_a_clear_message(tmp_path):
    # rank 1 hangs before its first collective: rank 0 gives up after the timeout instead of waiting for ever
    env = _env(NEUROFUZZY_DIST_TIMEOUT="5", NF_TEST_HANG_RANK="1")
    proc, seconds = torchrun(JOB, CONFIG, tmp_path / "run", env=env)
    assert proc.returncode != 0 and seconds < 60
    assert "another rank has probably died or is stuck" in proc.stderr, proc.stderr[-3000:]
