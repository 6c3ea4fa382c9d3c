"""Output paths checked before any work: under a file, a folder for a file, a file for a folder, read-only."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from neurofuzzy.utils import OutputPathError, check_output_file, check_output_folder

ROOT = Path(__file__).resolve().parents[2]


def test_good_paths_pass_and_create_nothing(tmp_path):
    (tmp_path / "old.pt").write_bytes(b"x")
    for p in (tmp_path / "new.pt", tmp_path / "a" / "b" / "new.pt", tmp_path / "old.pt"):
        assert check_output_file(p) == p
    for p in (tmp_path, tmp_path / "run", tmp_path / "a" / "b"):
        assert check_output_folder(p) == p
    assert sorted(x.name for x in tmp_path.iterdir()) == ["old.pt"]  # no probe, no folder left behind
    assert check_output_file(None) is None and check_output_folder(None) is None


def test_path_mistakes(tmp_path):
    f = tmp_path / "f"
    f.write_bytes(b"x")
    with pytest.raises(OutputPathError, match=r"^--out .*f/x\.pt: .*f is a file, so no file can be created under it"):
        check_output_file(f / "x.pt")
    with pytest.raises(OutputPathError, match=r"f is a file, so no folder can be created under it"):
        check_output_folder(f / "a" / "b")
    with pytest.raises(OutputPathError, match=r"^--out .* is a folder where a file is needed; give a file name, "
                                              r"e\.g\. .*/dataset\.pt$"):
        check_output_file(tmp_path, example="dataset.pt")
    with pytest.raises(OutputPathError, match=r"^--plot .*f is a file where a folder is needed"):
        check_output_folder(f, flag="--plot")
    with pytest.raises(ValueError, match=r"^/?[^-].*f is a file where a folder"):  # flag=None: just the path
        check_output_folder(f, flag=None)


_READ_ONLY = r"""
import sys
from neurofuzzy.utils import OutputPathError, check_output_file, check_output_folder
ro = sys.argv[1]
for check, path in ((check_output_file, ro + "/x.pt"), (check_output_folder, ro + "/run"), (check_output_folder, ro),
                    (check_output_file, ro + "/a/b/x.pt")):
    try:
        check(path)
        print("accepted", path)
    except OutputPathError as exc:
        print(exc)
"""


def read_only_folder_run(tmp_path, script, cwd=ROOT):
    """Run ``script FOLDER`` with FOLDER read-only for it: mode 0o555 for a normal user; for root (whom modes do not
    stop) a read-only tmpfs in a private mount namespace (``unshare -m``). Returns (folder, completed process), or
    skips the test when neither is possible."""
    ro = tmp_path / "ro"
    ro.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if os.geteuid() != 0:
        os.chmod(ro, 0o555)
        try:
            return ro, subprocess.run([sys.executable, "-c", script, str(ro)], capture_output=True, text=True,
                                      timeout=120, cwd=cwd, env=env)
        finally:
            os.chmod(ro, 0o755)
    if shutil.which("unshare") is None:
        pytest.skip("running as root without unshare: no way to make a folder read-only for this process")
    cmd = ["unshare", "-m", "sh", "-c", f'mount -t tmpfs -o ro,size=64k tmpfs "{ro}" && exec "$0" -c "$1" "{ro}"',
           sys.executable, script]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd, env=env)
    if res.returncode != 0 and ("mount" in res.stderr or "unshare" in res.stderr):
        pytest.skip(f"running as root and no private read-only mount here ({res.stderr.strip()[-80:]})")
    return ro, res


@pytest.mark.skipif(not hasattr(os, "geteuid"), reason="POSIX file modes")
def test_read_only_folder(tmp_path):
    ro, res = read_only_folder_run(tmp_path, _READ_ONLY)
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 4 and not any(line.startswith("accepted") for line in lines), res.stdout + res.stderr
    why = "is on a read-only file system" if os.geteuid() == 0 else "is not writable (Permission denied)"
    what = "choose a folder on a writable disk" if os.geteuid() == 0 else "choose a folder you can write to"
    assert all(f"the folder {ro} {why}; {what}" in line for line in lines), lines
    assert ".neurofuzzy-write-probe" not in res.stdout and os.listdir(ro) == []
