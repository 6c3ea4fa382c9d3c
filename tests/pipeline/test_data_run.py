"""A run on trajectories from outside ([data], neurofuzzy.pipeline.data_source): the tiny run's four splits written
as CSV datasets and read back as data give that run's figures, bit for bit while the data carries neurofuzzy's
maneuver table, and without it (a foreign simulator's files) the same on every open-loop maneuver, the closed-loop
ones replayed on their recorded commands; experiments/check_run.py reproduces the data run's claims; bad [data]
sections stop with one line."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from neurofuzzy.cli import main as cli_main
from neurofuzzy.data.csv_format import write_csv_dataset
from neurofuzzy.data.maneuver_set import load_maneuver_set
from neurofuzzy.dynamics import remus100
from neurofuzzy.pipeline import RunConfig, run_pipeline
from neurofuzzy.pipeline.files import RUN_FILES
from neurofuzzy.tms.selection import SPLITS
from neurofuzzy.utils import read_toml, write_toml

ROOT = Path(__file__).resolve().parents[2]
TINY = Path(__file__).with_name("tiny_control.toml")
ACTUATORS = ("L", "T_delta", "T_n", "delta_max", "n_max")


def _eps(result) -> dict:
    return {c.name: {s: c.epsilon(s) for s in SPLITS} for c in result.results}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The tiny run without its physics candidates (the built-in way: simulated), its four splits written as CSV,
    and two data runs on them: with the files' neurofuzzy.json (vehicle, maneuver table) and without (the [data]
    vehicle instead). ε* = 1000: the Takagi–Sugeno candidate is selected and exported."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("data_run")
    tiny = read_toml(TINY)
    tiny["tms"].update(rules=[], baselines=[], epsilon_star=1000.0)
    write_toml(tiny, root / "builtin.toml")
    cfg = RunConfig.from_toml(root / "builtin.toml")
    builtin = run_pipeline(cfg, root / "builtin", progress=False, echo=None)
    for name in SPLITS:
        write_csv_dataset(load_maneuver_set(root / "builtin" / RUN_FILES[name]), root / "csv" / name)
    tms = {k: v for k, v in tiny["tms"].items() if k != "rules"}
    body = {"description": "the tiny run's splits, read back", "tube": tiny["tube"], "tms": tms,
            "report": tiny["report"]}
    write_toml({**body, "data": {n: f"csv/{n}" for n in SPLITS}}, root / "data.toml")
    shutil.copytree(root / "csv", root / "foreign")
    for n in SPLITS:
        (root / "foreign" / n / "neurofuzzy.json").unlink()  # what another simulator writes: no neurofuzzy table
    v = remus100()
    write_toml({**body, "data": {**{n: f"foreign/{n}" for n in SPLITS},
                                 "vehicle": {k: float(v[k]) for k in ACTUATORS}}}, root / "foreign.toml")
    data = run_pipeline(RunConfig.from_toml(root / "data.toml"), root / "data", progress=False, echo=None)
    foreign = run_pipeline(RunConfig.from_toml(root / "foreign.toml"), root / "foreign_run", progress=False,
                           echo=None)
    return root, builtin, data, foreign


def test_the_round_trip_gives_the_built_in_figures(runs):
    root, builtin, data, _ = runs
    assert data.selected is not None and data.selected.name == builtin.selected.name == "TS physical C=1"
    assert _eps(data) == _eps(builtin)  # every split, the candidate and the nominal baseline, bit for bit
    summary = json.loads((root / "data" / RUN_FILES["summary"]).read_text())
    assert summary["source"]["kind"] == "data" and summary["proximity"]["source"] == "given vectors"
    assert all(summary["source"]["digests"][n] for n in SPLITS)
    for key in ("torchscript", "export", "selected", "report", "fig_complexity"):
        assert (root / "data" / RUN_FILES[key]).is_file(), key


def test_foreign_files_replay_the_closed_loops_and_keep_the_rest(runs):
    root, builtin, _, foreign = runs
    assert foreign.selected is not None and foreign.selected.name == "TS physical C=1"
    ms = json.loads((root / "foreign_run" / RUN_FILES["summary"]).read_text())
    assert "replayed on their recorded commands" in " ".join(ms["source"]["without_a_simulator"])
    closed = json.loads((root / "csv" / "test" / "neurofuzzy.json").read_text())["maneuvers"]
    from neurofuzzy.dynamics.library import ManeuverBatch

    loops = ManeuverBatch.from_dict(closed).closed_loop
    assert any(loops) and not all(loops)
    got = foreign.selected.scores["test"].per_maneuver
    want = builtin.selected.scores["test"].per_maneuver
    for m, is_closed in enumerate(loops):
        if not is_closed:  # on the recorded commands either way: the same flight
            assert got[m] == want[m]
    nominal = {c.name: c for c in foreign.results}["nominal ODE"]  # the recorded trajectory of the nominal vector
    assert nominal.epsilon("test") == {c.name: c for c in builtin.results}["nominal ODE"].epsilon("test")
    report = (root / "foreign_run" / RUN_FILES["report"]).read_text()
    assert "neurofuzzy's simulator is not used" in report and "sampled, not searched" in report


def test_check_run_reproduces_a_data_runs_claims(runs):
    root = runs[0]  # the foreign run: eq. 8 from given vectors, every maneuver on its recorded commands
    res = subprocess.run([sys.executable, str(ROOT / "experiments" / "check_run.py"), str(root / "foreign_run")],
                         cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "BAD" not in res.stdout, res.stdout[-3000:] + res.stderr[-2000:]
    assert "given vectors, flown from their rows" in res.stdout


def _config(root: Path, data: dict, tms: dict | None = None, **extra) -> Path:
    path = root / "bad.toml"
    write_toml({"data": data, "tms": {"takagi_sugeno": ["physical:1"], **(tms or {})}, **extra}, path)
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.pop("validation"), "data.validation: missing"),
    (lambda d: d.update(test="nowhere"), "data.test: no such folder"),
    (lambda d: d.update(vehicle={"L": 2.0}), "data.vehicle: the train folder"),
    (lambda d: d.update(vehicle={"mass": 2.0}), "data.vehicle.mass: unknown key"),
])
def test_bad_data_sections_stop_with_one_line(runs, tmp_path, capsys, edit, message):
    root = runs[0]
    data = {n: str(root / "foreign" / n) for n in SPLITS}
    edit(data)
    out = tmp_path / "run"
    assert cli_main(["run", str(_config(tmp_path, data)), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not any(out.glob("*.pt")) if out.exists() else True


@pytest.mark.parametrize("tms, extra, message", [
    ({"rules": [1]}, {}, "tms.rules: the physics-structured candidates evaluate neurofuzzy's vehicle model"),
    ({"baselines": ["secant"]}, {}, "tms.baselines: the secant baseline"),
    ({}, {"library": {"train": {"zigzag": 1}}}, "library: a [data] run brings its vehicle"),
])
def test_what_a_data_run_cannot_have_is_refused(runs, tmp_path, capsys, tms, extra, message):
    data = {n: str(runs[0] / "csv" / n) for n in SPLITS}
    assert cli_main(["config", "--check", str(_config(tmp_path, data, tms, **extra))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_a_changed_folder_is_named(runs, tmp_path):
    root = runs[0]
    shutil.copytree(root / "csv", tmp_path / "csv")
    cfg = RunConfig.from_toml(_config(tmp_path, {n: f"csv/{n}" for n in SPLITS}))
    written = cfg.to_dict()  # what run.json keeps: the folders' digests
    traj = next((tmp_path / "csv" / "test" / "trajectories").iterdir())
    traj.write_text(traj.read_text().replace("0", "1", 1))
    with pytest.raises(ValueError, match=r"data.test: the folder .* changed since this config was written"):
        RunConfig.from_dict(written)


def _nan_cell(path: Path) -> str:
    """The trajectory file with its third row's u_mps cell made NaN: -> the column."""
    lines = path.read_text().splitlines()
    cols = lines[0].split(",")
    j = [c.strip() for c in cols].index("u_mps")
    row = lines[2].split(",")
    row[j] = "nan"
    lines[2] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    return "u_mps"


def _drop_column(path: Path) -> str:
    lines = path.read_text().splitlines()
    cols = [c.strip() for c in lines[0].split(",")]
    j = cols.index("q_radps")
    path.write_text("\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != j) for line in lines) + "\n")
    return "q_radps"


def _wrong_unit(path: Path) -> str:
    text = path.read_text()
    path.write_text(text.replace("u_mps", "u_kn", 1))
    return "u_kn"


def _time_backwards(path: Path) -> str:
    lines = path.read_text().splitlines()
    j = [c.strip() for c in lines[0].split(",")].index("time_s")
    a, b = lines[3].split(","), lines[4].split(",")
    b[j] = a[j]  # the fourth sample at the third's time
    lines[4] = ",".join(b)
    path.write_text("\n".join(lines) + "\n")
    return "time_s"


def _ragged(path: Path) -> str:
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-3]) + "\n")
    return ""  # the file is named; its length is the fault


def _outside_support(path: Path) -> str:
    """vectors.csv of the trajectory's folder: the second vector's C_d beyond its support."""
    vectors = path.parent.parent / "vectors.csv"
    lines = vectors.read_text().splitlines()
    j = [c.strip() for c in lines[0].split(",")].index("C_d")
    row = lines[2].split(",")
    row[j] = "9.5"
    lines[2] = ",".join(row)
    vectors.write_text("\n".join(lines) + "\n")
    return "C_d"


@pytest.mark.parametrize("damage, words", [(_nan_cell, "not a finite number"), (_drop_column, "missing"),
                                           (_wrong_unit, "unit"), (_time_backwards, "is not after"),
                                           (_ragged, "rows"), (_outside_support, "support")])
def test_a_bad_trajectory_file_stops_the_run_with_one_line(runs, tmp_path, capsys, damage, words):
    """A data folder's bad cell, missing column, wrong unit suffix, time that goes back, ragged file or vector
    outside its fuzzy support: exit 2 and one line naming the file and the column (and the row), before any model
    is fitted; the user's files are left as they were."""
    shutil.copytree(runs[0] / "foreign", tmp_path / "foreign")
    traj = sorted((tmp_path / "foreign" / "validation" / "trajectories").iterdir())[1]
    column = damage(traj)
    named = "vectors.csv" if damage is _outside_support else traj.name
    before = {p: p.read_bytes() for p in (tmp_path / "foreign").rglob("*") if p.is_file()}
    v = remus100()
    data = {**{n: str(tmp_path / "foreign" / n) for n in SPLITS}, "vehicle": {k: float(v[k]) for k in ACTUATORS}}
    out = tmp_path / "run"
    assert cli_main(["run", str(_config(tmp_path, data)), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0] and column in err[0] and words in err[0], err
    assert not (out / "checkpoints").exists() or not any((out / "checkpoints").iterdir())
    assert {p: p.read_bytes() for p in (tmp_path / "foreign").rglob("*") if p.is_file()} == before
