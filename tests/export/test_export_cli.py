"""``neurofuzzy export``: every argument checked before anything is loaded or written; both files or neither; the
re-exported files' metadata equal to the original's, every key."""

import pytest

from neurofuzzy.cli import main
from neurofuzzy.export import load_predictor
from tests.export.test_files import _predictor


@pytest.fixture
def run_dir(tmp_path, monkeypatch):
    """A run folder whose selected.pt the (patched) reader turns into the small test predictor; counts reads."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "selected.pt").write_bytes(b"stand-in")
    reads = []

    def fake(path, dataset=None):
        reads.append(path)
        return _predictor(), 0

    import neurofuzzy.pipeline.export as stage

    monkeypatch.setattr(stage, "predictor_from_checkpoint", fake)
    return run, reads


def _one_line(capsys, code, pattern):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert pattern in err[0], err[0]


@pytest.mark.parametrize("horizon", ["0", "-1", "1.5", "x"])
def test_a_bad_horizon_is_refused_before_anything_is_read_or_written(run_dir, capsys, horizon):
    run, reads = run_dir
    _one_line(capsys, main(["export", str(run), "--horizon", horizon]),
              f"--horizon must be a whole number of model steps >= 1, got '{horizon}'; leave it out")
    assert reads == [] and sorted(p.name for p in run.iterdir()) == ["selected.pt"]


def test_bad_paths_and_stems_are_refused_first(run_dir, tmp_path, capsys):
    run, reads = run_dir
    _one_line(capsys, main(["export", str(tmp_path / "none")]), "none does not exist; give a run folder or its "
                                                                "selected.pt")
    (tmp_path / "empty").mkdir()
    _one_line(capsys, main(["export", str(tmp_path / "empty")]), "empty is a folder without selected.pt")
    _one_line(capsys, main(["export", str(run), "--stem", "../x"]), "--stem must be a plain file name")
    (tmp_path / "file").write_text("")
    code = main(["export", str(run), "--out", str(tmp_path / "file")])
    assert code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1
    assert reads == [] and sorted(p.name for p in run.iterdir()) == ["selected.pt"]


def test_writes_both_files_with_the_original_metadata(run_dir, capsys):
    run, reads = run_dir
    assert main(["export", str(run)]) == 0
    assert "one model step" in capsys.readouterr().out
    _, ts_meta = load_predictor(run / "predictor.ts")
    _, pt2_meta = load_predictor(run / "predictor.pt2")
    original = _predictor().metadata()
    assert ts_meta == original  # every key, vehicle and controls included
    assert pt2_meta == dict(original, export_method="step", export_horizon=None)
    assert main(["export", str(run / "selected.pt"), "--horizon", "3", "--stem", "r3"]) == 0
    assert load_predictor(run / "r3.pt2")[1]["export_horizon"] == 3


def test_both_files_or_neither(run_dir, monkeypatch, capsys):
    run, _ = run_dir
    assert main(["export", str(run)]) == 0
    before = (run / "predictor.ts").read_bytes(), (run / "predictor.pt2").read_bytes()
    import neurofuzzy.export.files as files

    real = files.atomic_write_bytes

    def fail_on_pt2(path, data):
        if str(path).endswith(".pt2"):
            raise OSError(28, "No space left on device", str(path))
        return real(path, data)

    monkeypatch.setattr(files, "atomic_write_bytes", fail_on_pt2)
    assert main(["export", str(run)]) == 2  # one line (the CLI's OSError message)
    assert ((run / "predictor.ts").read_bytes(), (run / "predictor.pt2").read_bytes()) == before  # the old pair
    assert main(["export", str(run), "--stem", "new"]) == 2
    assert not (run / "new.ts").exists() and not (run / "new.pt2").exists()  # neither
    # no temporary files left (the folder's lock file stays: see neurofuzzy.utils.lock)
    assert not [p for p in run.iterdir() if p.name.startswith(".") and p.name != ".neurofuzzy.lock"]
