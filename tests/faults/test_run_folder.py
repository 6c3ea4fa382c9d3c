"""Faults in a run folder (the files of `neurofuzzy run` itself): none ends in exit 0 with a wrong answer.

One finished run of the pipeline tests' tiny config (module fixture) is copied for each case, damaged, then
resumed or re-exported through the command line. Each case must give one line on stderr naming the file, exit
code 2, and write nothing from the damaged input; where the fault is then removed, the run resumes to the same
claims as the undamaged run.
"""

import copy
import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.pipeline import RunConfig
from neurofuzzy.tms.model_space import RESULT_KIND
from neurofuzzy.train import load_checkpoint, save_checkpoint

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "pipeline" / "tiny_control.toml"
TIMES = ("fit_s", "eval_s")


def _counted(cost: dict) -> dict:
    """A result's cost without its measured times (μs per vehicle-step vary from run to run; flops do not)."""
    return {k: v for k, v in cost.items() if not k.startswith("us_")}


@pytest.fixture(scope="module")
def reference(tiny_run):
    torch.set_num_threads(1)
    return tiny_run[1]  # every case copies it


def claims(out: Path) -> dict:
    s = json.loads((out / "summary.json").read_text())
    s["candidates"] = [{k: _counted(v) if k == "cost" else v for k, v in c.items() if k not in TIMES}
                       for c in s["candidates"]]
    return s


def copy_run(reference: Path, tmp_path: Path, undo: tuple[str, ...] = ()) -> Path:
    """A copy of the finished run whose stages ``undo`` are marked not done (their files removed)."""
    from neurofuzzy.pipeline import RUN_FILES, STAGES

    out = tmp_path / "run"
    shutil.copytree(reference, out)
    files = {s.name: s.files for s in STAGES if s.name in ("export", "report")}  # the files those stages write
    record = json.loads((out / "run.json").read_text())
    for stage in undo:
        record["stages"].pop(stage)
        for key in files.get(stage, ()):
            (out / RUN_FILES[key]).unlink(missing_ok=True)
    (out / "run.json").write_text(json.dumps(record))
    return out


def flip(path: Path, where: float = 0.5) -> None:
    """Flip one byte inside the largest tensor record of a torch zip (``.../data/N``), else mid-file."""
    import zipfile

    data = bytearray(path.read_bytes())
    i = int(len(data) * where)
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            tensors = [info for info in z.infolist() if "/data/" in info.filename] or z.infolist()
            big = max(tensors, key=lambda info: info.compress_size)
        i = big.header_offset + 30 + len(big.filename.encode()) + len(big.extra) + big.compress_size // 2
    data[i] ^= 0xFF
    path.write_bytes(bytes(data))


def one_line(capsys, code: int, *needles: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1, err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


def resume(out: Path) -> int:
    return main(["run", str(TINY), "--out", str(out), "--resume", "--quiet"])


@pytest.mark.parametrize("name, stage", [("train.pt", "simulate"), ("test.pt", "simulate"),
                                         ("checkpoints/candidate_physics_C1.pt", "tms")])
def test_a_changed_input_of_a_resumed_run_is_named(reference, tmp_path, capsys, name, stage):
    out = copy_run(reference, tmp_path, undo=("export", "report"))
    flip(out / name)
    line = one_line(capsys, resume(out), f"{out / name}: changed since the {stage} stage wrote it")
    assert "restore it" in line and "delete" not in line
    assert not (out / "predictor.ts").exists() and not (out / "summary.json").exists()


def test_a_damaged_checkpoint_is_named_even_without_the_record(reference, tmp_path, capsys):
    """A stage not yet done has no digests in run.json: the file's own content hash catches the flip."""
    out = copy_run(reference, tmp_path, undo=("tms", "proximity", "infosets", "export", "report"))
    flip(out / "checkpoints" / "candidate_physics_C1.pt")
    line = one_line(capsys, resume(out), "candidate_physics_C1.pt", "content hash mismatch")
    assert "delete" not in line and not (out / "predictor.ts").exists()


def test_weights_that_disagree_with_their_result_stop_the_export(reference, tmp_path, capsys):
    """A checkpoint whose weights were changed and whose hash was made anew (an edit, not damage) is caught by
    re-evaluating the selected model before export: its ε-level is not the reported one."""
    out = copy_run(reference, tmp_path, undo=("tms", "proximity", "infosets", "export", "report"))
    path = out / "checkpoints" / "candidate_physics_C1.pt"
    fp = RunConfig.from_toml(TINY).fingerprint()
    ck = load_checkpoint(path, kind=RESULT_KIND, fingerprint=fp)
    ck = {"result": copy.deepcopy(ck["result"]), "model": copy.deepcopy(ck["model"])}  # the payload, no header
    model = ck["model"]
    key = next(k for k, v in model["state_dict"].items() if torch.is_tensor(v) and v.is_floating_point()
               and "consequent" in k)
    model["state_dict"][key] = model["state_dict"][key] + 0.05
    save_checkpoint(path, ck, kind=RESULT_KIND, fingerprint=fp)
    one_line(capsys, resume(out), "candidate_physics_C1.pt", "the weights and the reported result disagree")
    assert not (out / "predictor.ts").exists() and not (out / "predictor.pt2").exists()


def test_a_damaged_run_record_is_one_line_without_a_loop(reference, tmp_path, capsys):
    out = copy_run(reference, tmp_path)
    (out / "run.json").write_text('{"format": "neurofuzzy-run", "stages": ')
    line = one_line(capsys, resume(out), "run.json: the run record is damaged", "another --out")
    assert "--resume" not in line.split("cannot be resumed")[1]  # no advice to add or drop --resume
    (out / "run.json").write_text("[1, 2]")
    one_line(capsys, resume(out), "run.json: not a neurofuzzy run record")


def test_a_damaged_selected_model_is_not_re_exported(reference, tmp_path, capsys):
    out = copy_run(reference, tmp_path)
    flip(out / "selected.pt")
    before = {n: (out / n).read_bytes() for n in ("predictor.ts", "predictor.pt2")}
    one_line(capsys, main(["export", str(out / "selected.pt"), "--out", str(tmp_path / "again")]),
             "selected.pt", "content hash mismatch")
    assert not (tmp_path / "again" / "predictor.ts").exists()
    assert before == {n: (out / n).read_bytes() for n in before}


def test_a_full_disk_during_export_leaves_nothing_half_written_and_the_run_resumes(reference, tmp_path, capsys,
                                                                                  monkeypatch):
    import neurofuzzy.utils.files as files

    out = copy_run(reference, tmp_path, undo=("export", "report"))
    real = files._atomic_write

    def full(path, write):
        if Path(path).name == "predictor.pt2":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, write)

    monkeypatch.setattr(files, "_atomic_write", full)
    one_line(capsys, resume(out), "predictor.pt2: no space left on the device")
    assert not (out / "predictor.ts").exists() and not (out / "predictor.pt2").exists()  # both or neither
    assert not [p for p in out.rglob("*.tmp")]
    monkeypatch.setattr(files, "_atomic_write", real)
    assert resume(out) == 0
    assert claims(out) == claims(reference)


def _race(out: Path, config: Path) -> list[subprocess.Popen]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "neurofuzzy", "run", str(config), "--out", str(out), "--quiet"]
    return [subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]


def _one_race(tmp_path: Path, i: int) -> None:
    out = tmp_path / f"race{i}"
    procs = _race(out, TINY)
    deadline = time.monotonic() + 120
    while all(p.poll() is None for p in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    done = [p for p in procs if p.poll() is not None]
    assert len(done) >= 1, "neither process finished or was refused within 120 s"
    loser = done[0]
    _, err = loser.communicate()
    lines = err.strip().splitlines()
    assert loser.returncode == 2 and len(lines) == 1 and "is in use by another neurofuzzy process: pid" in lines[0], \
        err
    winner = next(p for p in procs if p is not loser)
    assert winner.poll() is None or winner.returncode == 0, "the process holding the folder failed"
    winner.kill()
    winner.communicate()


def test_two_runs_racing_on_one_folder(tmp_path):
    """Started together: one holds the folder, the other exits 2 at once with one line naming the holder (one round
    here; 20 in the slow test below)."""
    _one_race(tmp_path, 0)


@pytest.mark.slow
def test_two_runs_racing_on_one_folder_20_times(tmp_path):
    for i in range(20):
        _one_race(tmp_path, i)


def test_export_from_a_folder_another_process_holds_is_refused(reference, tmp_path, capsys):
    from neurofuzzy.utils.lock import RunFolderLock

    out = copy_run(reference, tmp_path)
    before = (out / "predictor.ts").read_bytes()
    with RunFolderLock(out, command="run"):  # a run still writing this folder (the lock is not re-entrant)
        one_line(capsys, main(["export", str(out)]), "is in use by another neurofuzzy process", "'run'")
    assert (out / "predictor.ts").read_bytes() == before
    with RunFolderLock(out, command="check"):  # free again once the holder lets go (exports that succeed: elsewhere)
        pass
