"""System errors at the command line: one line with the path and what to do, exit code 2, no traceback."""

import errno

import pytest

import neurofuzzy.cli.simulate as simulate_cmd
from neurofuzzy.cli import describe_system_error, main
from neurofuzzy.utils import FolderLockedError


@pytest.mark.parametrize("exc,expected", [
    (OSError(errno.ENOSPC, "No space left on device", "out/.dataset.pt.ab12cd34.tmp"),
     "out/dataset.pt: no space left on the device; free some space or write elsewhere (--out)"),
    (OSError(errno.EROFS, "Read-only file system", "/mnt/ro/x.pt"),
     "/mnt/ro/x.pt: read-only file system; give an output path on a writable disk"),
    (PermissionError(errno.EACCES, "Permission denied", "ro/x.pt"), "ro/x.pt: permission denied; choose a folder"),
    (FileExistsError(errno.EEXIST, "File exists", "f"), "f: exists and is a file where a folder is needed"),
    (NotADirectoryError(errno.ENOTDIR, "Not a directory", "f/x"), "f/x: a part of this path is a file, not a folder"),
    (IsADirectoryError(errno.EISDIR, "Is a directory", "out"), "out: is a folder where a file is needed"),
    (OSError(errno.EIO, "Input/output error", "d.pt"), "d.pt: Input/output error (OSError); check the path and the disk"),
    (MemoryError(), "out of memory (MemoryError); try fewer parameter points, a larger simulation step"),
    (RuntimeError("[enforce fail at alloc_cpu.cpp:117] data. DefaultCPUAllocator: not enough memory: you tried to "
                  "allocate 12960000000 bytes."), "out of memory (12.96 GB in one allocation)"),
    (RuntimeError("CUDA out of memory. Tried to allocate 2.00 GiB"), "out of memory: CUDA out of memory"),
    (RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 3840 vs 3736"),
     "a file could not be written (torch: [enforce fail at inline_container.cc:672] . unexpected pos 3840 vs "
     "3736): disk full?"),
])
def test_describe_system_error(exc, expected):
    line = describe_system_error(exc)
    assert expected in line and "\n" not in line and ".tmp" not in line


def test_other_errors_keep_their_traceback():
    assert describe_system_error(RuntimeError("shape mismatch in matmul")) is None
    assert describe_system_error(KeyError("x")) is None


@pytest.mark.parametrize("exc,expected", [
    (OSError(errno.ENOSPC, "No space left on device", "out/.ds.pt.ab12cd34.tmp"), "out/ds.pt: no space left"),
    (MemoryError(), "out of memory"),
    (RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 704 vs 598"), "disk full?"),
    (FileNotFoundError(errno.ENOENT, "No such file or directory", "cfg.toml"), "cfg.toml: no such file or folder"),
    (FileNotFoundError("no such config file: cfg.toml"), "no such config file: cfg.toml"),
    (FolderLockedError("out/run is in use by another neurofuzzy process: pid 7"), "pid 7"),
])
def test_main_prints_one_line_and_exits_2(tmp_path, monkeypatch, capsys, exc, expected):
    def failing(args):
        raise exc

    monkeypatch.setattr(simulate_cmd, "run", failing)
    assert main(["simulate", "cfg.toml", "--out", str(tmp_path / "ds.pt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("neurofuzzy simulate: error: ") and err.count("\n") == 1 and expected in err, err


def test_a_bug_still_shows_its_traceback(tmp_path, monkeypatch):
    monkeypatch.setattr(simulate_cmd, "run", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["simulate", "cfg.toml", "--out", str(tmp_path / "ds.pt")])


_WARNS = """
import sys, warnings
import neurofuzzy.cli.simulate as cmd
from neurofuzzy.cli import main
from neurofuzzy.utils import UnverifiedFileWarning
def warns(args):
    warnings.warn("old.pt: this dataset carries no content hash (...)", UnverifiedFileWarning)
    return 0
cmd.run = warns
sys.exit(main(["simulate", "cfg.toml", "--out", sys.argv[1]]))
"""


def test_an_unhashed_input_is_one_warning_line(tmp_path):
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-c", _WARNS, str(tmp_path / "ds.pt")], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0 and res.stderr == "neurofuzzy: warning: old.pt: this dataset carries no content " \
                                                 "hash (...)\n", res.stderr
