"""Atomic writes: file modes from the umask, errors that name the target (never the temporary file), a full disk
(simulated, and real on a tiny tmpfs where the system allows one)."""

import errno
import os
import shutil
import stat
import subprocess
import sys

import pytest
import torch

from neurofuzzy.utils import atomic_torch_save, atomic_write_bytes, current_umask, load_torch_file
from neurofuzzy.utils import files as files_mod


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


@pytest.fixture
def umask():
    old = os.umask(0o022)
    os.umask(old)

    def set_mask(mask):
        os.umask(mask)
    yield set_mask
    os.umask(old)


@pytest.mark.parametrize("mask,expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_files_get_the_umask(tmp_path, umask, mask, expected):
    umask(mask)
    assert current_umask() == mask
    for p in (atomic_write_bytes(tmp_path / "a.txt", b"x"), atomic_torch_save({"w": torch.ones(2)}, tmp_path / "b.pt")):
        assert _mode(p) == expected, oct(_mode(p))
    plain = tmp_path / "plain"
    plain.write_bytes(b"x")  # what open() gives: the reference
    assert _mode(plain) == expected


def test_a_replaced_file_keeps_its_mode(tmp_path, umask):
    umask(0o022)
    p = atomic_write_bytes(tmp_path / "predictor.ts", b"1")
    os.chmod(p, 0o640)
    atomic_write_bytes(p, b"2")
    assert _mode(p) == 0o640 and p.read_bytes() == b"2"


def test_current_umask_fallback(monkeypatch, umask):
    umask(0o027)
    real_open = open

    def no_proc(path, *a, **k):
        if str(path) == "/proc/self/status":
            raise OSError(errno.ENOENT, "no /proc")
        return real_open(path, *a, **k)

    monkeypatch.setattr("builtins.open", no_proc)
    assert current_umask() == 0o027
    assert os.umask(0o027) == 0o027  # left as it was


def _no_temps(folder):
    return [p.name for p in folder.iterdir() if files_mod.TEMP_PATTERN.match(p.name)] == []


def test_enospc_while_writing_names_the_target_and_leaves_the_old_file(tmp_path, monkeypatch):
    target = atomic_torch_save({"w": torch.zeros(3)}, tmp_path / "dataset.pt")
    before = target.read_bytes()
    written = [0]

    def full(self, b):
        written[0] += len(b)
        if written[0] > 300:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._fh.write(b)

    monkeypatch.setattr(files_mod._RecordingWriter, "write", full)
    with pytest.raises(OSError) as info:
        atomic_torch_save({"w": torch.randn(10_000)}, target)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(target)
    assert target.read_bytes() == before and _no_temps(tmp_path)


def test_torch_hiding_the_cause_is_read_as_a_full_disk(tmp_path, monkeypatch):
    def failing_save(obj, fh):  # what torch.save raises when its C++ writer hits a full disk
        fh.write(b"PK\x03\x04 partial")
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 3840 vs 3736")

    monkeypatch.setattr(torch, "save", failing_save)
    with pytest.raises(OSError, match=r"unexpected pos 3840 vs 3736\): disk full\?") as info:
        atomic_torch_save({"w": torch.randn(10)}, tmp_path / "x.pt")
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(tmp_path / "x.pt")
    assert list(tmp_path.iterdir()) == []


def test_rename_failure_names_the_target(tmp_path):
    (tmp_path / "out").mkdir()  # a folder where the file should go: the rename fails
    with pytest.raises(IsADirectoryError) as info:
        atomic_write_bytes(tmp_path / "out", b"x")
    assert info.value.filename == str(tmp_path / "out") and ".tmp" not in str(info.value)
    assert _no_temps(tmp_path)


_TMPFS_SCRIPT = r"""
import errno, os, sys, torch
from neurofuzzy.utils import atomic_torch_save
d = sys.argv[1]
try:
    atomic_torch_save({"w": torch.randn(20_000, dtype=torch.float64)}, os.path.join(d, "big.pt"))  # 160 kB
except OSError as exc:
    print(exc.errno == errno.ENOSPC, exc.filename, sorted(os.listdir(d)))
else:
    print("written")
"""


@pytest.mark.skipif(not sys.platform.startswith("linux") or shutil.which("unshare") is None,
                    reason="needs Linux and unshare")
def test_real_full_disk_on_a_tiny_tmpfs(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    # a private mount namespace: the 64 kB tmpfs exists for this one process and vanishes with it
    cmd = ["unshare", "-m", "sh", "-c", f'mount -t tmpfs -o size=64k tmpfs "{mnt}" && exec "$0" -c "$1" "{mnt}"',
           sys.executable, _TMPFS_SCRIPT]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=os.getcwd())
    if res.returncode != 0 and ("mount" in res.stderr or "unshare" in res.stderr):
        pytest.skip(f"no private tmpfs here ({res.stderr.strip().splitlines()[-1][:80]})")
    assert res.stdout.strip() == f"True {mnt}/big.pt []", res.stdout + res.stderr


def test_load_after_failed_write_still_reads_the_old_file(tmp_path, monkeypatch):
    target = atomic_torch_save({"w": torch.arange(3.0)}, tmp_path / "c.pt")
    monkeypatch.setattr(os, "fsync", lambda fd: (_ for _ in ()).throw(OSError(errno.EIO, "I/O error")))
    with pytest.raises(OSError, match="I/O error"):
        atomic_torch_save({"w": torch.arange(4.0)}, target)
    monkeypatch.undo()
    assert torch.equal(load_torch_file(target)["w"], torch.arange(3.0)) and _no_temps(tmp_path)
