"""Full disk, read-only folder, a file where a folder is needed, a folder where a file is needed: one line, exit
code 2, nothing computed before the check and nothing half-written; a write that failed for lack of space succeeds
afterwards with the same content."""

import errno
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from neurofuzzy.cli import main
from neurofuzzy.utils import files as files_mod
from tests.data.helpers import TINY_TOML
from tests.faults.kinds import KINDS
from tests.faults.test_flipped_bytes import same
from tests.utils.test_paths import ROOT, read_only_folder_run

# every writing command with an output path; the inputs do not exist, so an output check that did not come first
# would fail on the input instead (proof that nothing was read or computed before it). export checks that its
# checkpoint exists first (its default output folder is the checkpoint's): it gets an empty "selected.pt", which it
# must not read before refusing the output path.
COMMANDS = {
    "simulate": (["simulate", "missing.toml", "--out"], "file"),
    "infosets": (["infosets", "missing.pt", "--out"], "file"),
    "plot": (["plot", "missing.pt", "--out"], "file"),
    "anfis fit": (["anfis", "fit", "missing.csv", "--out"], "file"),
    "anfis predict": (["anfis", "predict", "missing.ts", "missing.csv", "--out"], "file"),
    "predict": (["predict", "missing.ts", "missing.csv", "--out"], "file"),
    "run": (["run", "--out"], "folder"),
    "export": (["export", "selected.pt", "--out"], "folder"),
}


def _leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_output_under_a_file_and_wrong_kind_of_path(tmp_path, capsys, monkeypatch, name):
    argv, kind = COMMANDS[name]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "selected.pt").write_bytes(b"")
    blocker = tmp_path / "f"
    blocker.write_bytes(b"user data")
    folder = tmp_path / "d"
    folder.mkdir()
    suffix = {"plot": "t.png"}.get(name, "x.out")
    cases = [(str(blocker / suffix) if kind == "file" else str(blocker / "run"), "is a file, so no"),
             (str(blocker), "is a file where a folder is needed") if kind == "folder" else
             (str(folder), "is a folder where a file is needed")]
    for out, expected in cases:
        assert main(argv + [out]) == 2, out
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err and "missing" not in err, err
    assert blocker.read_bytes() == b"user data" and _leftovers(tmp_path) == ["d", "f", "selected.pt"]


_READ_ONLY_CLI = r"""
import sys, io, contextlib
from neurofuzzy.cli import main
ro = sys.argv[1]
open("selected.pt", "wb").close()
for argv in ({argvs}):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(argv)
    print(rc, err.getvalue().strip().replace("\n", " | "))
"""


def test_read_only_output_folder_for_every_command(tmp_path):
    argvs = [argv + (["{ro}/run"] if kind == "folder" else ["{ro}/x.png" if "plot" in argv else "{ro}/x.out"])
             for argv, kind in COMMANDS.values()]
    script = _READ_ONLY_CLI.replace("{argvs}", ", ".join(
        "[" + ", ".join(f"'{a}'" if "{ro}" not in a else f"'{a}'.replace('{{ro}}', ro)" for a in argv) + "]"
        for argv in argvs))
    ro, res = read_only_folder_run(tmp_path, script, cwd=tmp_path)
    lines = res.stdout.strip().splitlines()
    assert len(lines) == len(COMMANDS), res.stdout + res.stderr
    for line in lines:
        assert line.startswith("2 neurofuzzy ") and " | " not in line and f"the folder {ro} " in line, line
        assert "missing" not in line and ".tmp" not in line and "probe" not in line, line


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_full_disk_while_saving_each_kind(tmp_path, monkeypatch, kind):
    make = KINDS[kind]
    path, load = make(tmp_path)
    before, value = path.read_bytes(), load(path)
    written = [0]

    def full(self, b):
        written[0] += len(b)
        if written[0] > 1000:
            raise OSError(errno.ENOSPC, "No space left on device")
        return self._fh.write(b)

    monkeypatch.setattr(files_mod._RecordingWriter, "write", full)
    with pytest.raises(OSError) as info:
        make(tmp_path)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(path)
    assert path.read_bytes() == before  # the old file, whole
    assert not [p for p in tmp_path.rglob(".*.tmp")]  # nothing half-written
    monkeypatch.undo()  # space again: the same write now succeeds, with the same content
    path2, _ = make(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert path2 == path and same(value, load(path))


@pytest.mark.skipif(not sys.platform.startswith("linux") or shutil.which("unshare") is None,
                    reason="needs Linux and unshare")
def test_simulate_on_a_really_full_disk(tmp_path):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    mnt = tmp_path / "small"
    mnt.mkdir()
    script = (f'mount -t tmpfs -o size=16k tmpfs "{mnt}" && "$0" -m neurofuzzy simulate "{cfg}" --out "{mnt}/ds.pt" '
              f'--quiet; echo "rc=$?"; ls -A "{mnt}"')
    res = subprocess.run(["unshare", "-m", "sh", "-c", script, sys.executable], capture_output=True, text=True,
                         timeout=300, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    if "rc=" not in res.stdout:
        pytest.skip(f"no private tmpfs here ({res.stderr.strip()[-80:]})")
    assert res.stdout.strip() == "rc=2", res.stdout + res.stderr  # and nothing left in the folder
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0] == (f"neurofuzzy simulate: error: {mnt}/ds.pt: no space left on the device; free "
                                        "some space or write elsewhere (--out), then run the command again"), err
