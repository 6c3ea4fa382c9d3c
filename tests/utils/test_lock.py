"""The run-folder lock: two racing processes, a killed holder, stale temporary files."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from neurofuzzy.utils import FolderLockedError, RunFolderLock, atomic_write_bytes, remove_stale_temps
from neurofuzzy.utils.files import TEMP_PATTERN
from neurofuzzy.utils.lock import _TEMP_PATTERN, LOCK_NAME

HOLDER = Path(__file__).with_name("lock_holder.py")


def _spawn(folder, command):
    # -S: no site packages (the holder needs only the standard library), so it starts in milliseconds
    return subprocess.Popen([sys.executable, "-S", str(HOLDER), str(folder), command], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _start(folder, *commands):
    procs = [_spawn(folder, c) for c in commands]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    return procs


def test_two_racing_processes_twenty_times(tmp_path):
    for i in range(20):
        folder = tmp_path / f"run{i}"
        a, b = _start(folder, "run", "export")
        for p in (a, b):  # both are waiting on stdin: the start signal goes out to both at once
            p.stdin.write("go\n")
            p.stdin.flush()
        first = {a: a.stdout.readline().strip(), b: b.stdout.readline().strip()}  # "locked" or "" (exited)
        winners = [p for p, line in first.items() if line == "locked"]
        assert len(winners) == 1, f"round {i}: {len(winners)} processes got the lock"
        winner, loser = winners[0], b if winners[0] is a else a
        assert loser.wait(timeout=10) == 2
        err = loser.stderr.read()
        assert err.count("\n") == 1, err  # one line
        command = "run" if winner is a else "export"
        assert re.search(rf"is in use by another neurofuzzy process: pid {winner.pid} \('{command}', started "
                         r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\)", err), err
        winner.stdin.close()
        assert winner.wait(timeout=10) == 0
        for p in (a, b):
            p.stdout.close()
            p.stderr.close()


def test_a_killed_holder_leaves_the_folder_free(tmp_path):
    (p,) = _start(tmp_path, "run")
    p.stdin.write("go\n")
    p.stdin.flush()
    assert p.stdout.readline().strip() == "locked"
    with pytest.raises(FolderLockedError, match=f"pid {p.pid}"):
        RunFolderLock(tmp_path).acquire()
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=10)
    with RunFolderLock(tmp_path, command="run") as lock:  # free again, at once
        assert lock.held and (tmp_path / LOCK_NAME).exists()
    for s in (p.stdin, p.stdout, p.stderr):
        s.close()


def test_in_process_lock_is_exclusive_and_released(tmp_path):
    with RunFolderLock(tmp_path / "new", command="run"):  # a missing folder is created
        with pytest.raises(FolderLockedError, match=rf"pid {os.getpid()} \('run'"):
            RunFolderLock(tmp_path / "new", command="export").acquire()
    with RunFolderLock(tmp_path / "new", command="export"):
        pass
    assert (tmp_path / "new" / LOCK_NAME).read_text() == ""  # no stale holder details once released


def test_remove_stale_temps(tmp_path):
    (tmp_path / "checkpoints").mkdir()
    stale = [tmp_path / ".dataset.pt.a1b2c3d4.tmp", tmp_path / "checkpoints" / ".C2.pt.x_y9z8w7.tmp"]
    keep = [tmp_path / "dataset.pt", tmp_path / ".hidden.tmp", tmp_path / "notes.a1b2c3d4.tmp",
            tmp_path / ".x.short.tmp"]
    for p in stale + keep:
        p.write_bytes(b"x")
    with pytest.raises(RuntimeError, match="needs the folder's RunFolderLock"):
        remove_stale_temps(tmp_path)
    with RunFolderLock(tmp_path) as lock:
        assert lock.remove_stale_temps() == sorted(stale)
    assert all(p.exists() for p in keep) and not any(p.exists() for p in stale)


def test_temp_pattern_matches_the_atomic_writes(tmp_path, monkeypatch):
    assert TEMP_PATTERN.pattern == _TEMP_PATTERN.pattern
    seen = []
    real_replace = os.replace

    def spy(src, dst):
        seen.append(Path(src).name)
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    atomic_write_bytes(tmp_path / "report.md", b"x")
    assert len(seen) == 1 and TEMP_PATTERN.match(seen[0]) and TEMP_PATTERN.match(seen[0])["name"] == "report.md"
