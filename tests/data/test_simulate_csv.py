"""``neurofuzzy simulate CONFIG --csv FOLDER``: a run config's four splits written as the CSV datasets a run
config's ``[data]`` names, read back bit for bit equal to the ManeuverSets the run's simulate stage makes; a
simulation config's one maneuver as one folder; every refusal one line, nothing written."""

import os
import re

import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.data import load_dataset
from neurofuzzy.data.csv_format import read_csv_dataset
from neurofuzzy.dynamics.library import KINDS
from neurofuzzy.pipeline import RunConfig
from neurofuzzy.pipeline import simulate as stage
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.executor import LocalExecutor
from neurofuzzy.tms.selection import SPLITS
from neurofuzzy.utils import write_toml

from tests.data.helpers import TINY_TOML

TENSORS = ("t", "states", "commands", "actuators", "status", "params")
# 2 fuzzy coefficients on a 2-point grid (+ the nominal: 9 vectors), 5 s, two training maneuvers (a closed-loop
# zigzag, an open-loop PRBS), one each for validation and test (7 vectors: nominal, 4 vertices, 2 draws)
TINY_RUN = {
    "description": "tiny --csv run", "vehicle": {"preset": "remus100"},
    "fuzzy": {"C_d": {"spread": 0.15}, "z_g": [0.016, 0.02, 0.024]},
    "sampling": {"method": "grid", "points": 2},
    "simulation": {"duration": 5.0, "step": 0.05},
    "envelope": {"depth": [5.0, 20.0], "speed": [1.0, 1.8]},
    "library": {"train": {"zigzag": 1, "prbs": 1}, "validation": {"turning_circle": 1},
                "test": {"depth_heading": 1}, "holdout_vectors": 2, "chunk": 2},
    "tms": {"dt": 0.2},
}


@pytest.fixture(scope="module")
def run_toml(tmp_path_factory):
    return write_toml(TINY_RUN, tmp_path_factory.mktemp("cfg") / "run.toml")


@pytest.fixture(scope="module")
def stage_sets(run_toml, tmp_path_factory):
    """The four splits as the run's simulate stage makes them (its ``run``, as ``neurofuzzy run`` calls it)."""
    ctx = RunContext(config=RunConfig.from_toml(run_toml), out=tmp_path_factory.mktemp("run"),
                     executor=LocalExecutor(), progress=False, echo=None)
    sets = stage.run(ctx)
    assert all(ctx.path(name).is_file() for name in SPLITS)  # the stage saved each split as it went
    return sets


def snapshot(root):
    return {os.path.relpath(os.path.join(d, f), root): open(os.path.join(d, f), "rb").read()
            for d, _, files in os.walk(root) for f in files}


def one_line_error(capsys, argv, *parts):
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.count("\n") == 0 and err.startswith("neurofuzzy simulate: error: "), err
    assert re.search(".*".join(re.escape(p) for p in parts), err), err
    return err


def test_run_config_writes_the_stages_four_splits(run_toml, stage_sets, tmp_path, capsys):
    out = tmp_path / "csv"
    assert main(["simulate", str(run_toml), "--csv", str(out), "--quiet"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert sorted(os.listdir(out)) == sorted(SPLITS)
    assert sorted(os.listdir(tmp_path)) == ["csv"]
    for name, line in zip(SPLITS, lines):
        a, b = stage_sets[name], read_csv_dataset(out / name)
        for field in TENSORS:
            x, y = getattr(a, field), getattr(b, field)
            assert x.dtype == y.dtype and torch.equal(x, y), (name, field)
        assert (a.names, a.kinds, a.roles, a.nominal_index) == (b.names, b.kinds, b.roles, b.nominal_index)
        assert a.fuzzy == b.fuzzy and a.vehicle == b.vehicle and a.maneuvers == b.maneuvers
        timeless = ("simulate_wall_s", "csv")  # the wall time is the run's own; csv: what the reader adds
        assert {k: v for k, v in a.info.items() if k not in timeless} == \
            {k: v for k, v in b.info.items() if k not in timeless}
        assert b.info["csv"]["closed_loop"] == [KINDS[k].law is not None for k in a.kinds]
        assert line == f"{name}: {a.summary()} -> {out / name}"
        assert f"× {a.n_vectors} parameter vectors, 50 steps of 0.1 s" in line
    assert [stage_sets[s].n_vectors for s in SPLITS] == [9, 3, 7, 7]
    assert stage_sets["train"].kinds == ("zigzag", "prbs") and stage_sets["test"].kinds == ("depth_heading",)
    data = ", ".join(f'{s} = "{(out / s).resolve()}"' for s in SPLITS)
    assert len(lines) == 5 and lines[-1].startswith(f"wrote {out} [") and lines[-1].endswith(f"[data] section: {data}")


def test_an_empty_folder_is_taken(run_toml, tmp_path, capsys, monkeypatch):
    """The current folder too (it is filled, not replaced)."""
    out = tmp_path / "empty"
    out.mkdir()
    monkeypatch.chdir(out)
    assert main(["simulate", str(run_toml), "--csv", ".", "--quiet"]) == 0
    assert sorted(os.listdir(out)) == sorted(SPLITS) and os.getcwd() == str(out)
    assert f'train = "{out.resolve() / "train"}", holdout_vectors = ' in capsys.readouterr().out


def test_simulation_config_writes_its_maneuver_as_one_folder(tmp_path, capsys):
    """Stored every step it is the --out dataset's trajectories; every 0.1 s the states sampled there and the
    commands averaged over each interval (here two steps of 0.05 s each)."""
    cfg = tmp_path / "sim.toml"
    cfg.write_text(TINY_TOML)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "ds.pt"), "--quiet"]) == 0
    ds = load_dataset(tmp_path / "ds.pt")
    assert main(["simulate", str(cfg), "--csv", str(tmp_path / "every"), "--quiet"]) == 0
    assert main(["simulate", str(cfg), "--csv", str(tmp_path / "tenth"), "--quiet", "--record-step", "0.1"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith(f"wrote {tmp_path / 'tenth'}: maneuver turn_dive, 1 maneuver (turn_dive) × 9 "
                                "parameter vectors, 10 steps of 0.1 s [")
    every, tenth = read_csv_dataset(tmp_path / "every"), read_csv_dataset(tmp_path / "tenth")
    assert sorted(os.listdir(tmp_path / "every")) == ["fuzzy.csv", "maneuvers.csv", "neurofuzzy.json", "trajectories",
                                                      "vectors.csv"]
    for ms in (every, tenth):
        assert (ms.names, ms.kinds, ms.info["csv"]["closed_loop"]) == (("turn_dive",), ("turn_dive",), [False])
        assert ms.nominal_index == ds.nominal_index and ms.roles[ds.nominal_index] == "nominal"
        assert torch.equal(ms.params, ds.params.values) and list(ms.fuzzy["names"]) == list(ds.fuzzy.names)
        assert ms.roles.count("vertex") == 4 and set(ms.roles) == {"nominal", "vertex", "grid"}
    assert torch.equal(every.states[0], ds.states) and torch.equal(every.commands[0], ds.commands[:, :-1])
    assert torch.equal(tenth.states[0], ds.states[:, ::2])
    # the mean of two floats: exact to an ulp of the command (rpm ~ 1e3, fins ~ 0.2 rad)
    pairs = 0.5 * (ds.commands[:, 0:-1:2] + ds.commands[:, 1::2])
    torch.testing.assert_close(tenth.commands[0], pairs, rtol=1e-15, atol=0.0)
    torch.testing.assert_close(tenth.t, torch.arange(11, dtype=torch.float64) * 0.1, rtol=0.0, atol=1e-15)


# ------------------------------------------------------------------------------------------------------ refusals
def test_a_non_empty_folder_is_refused_and_left_alone(run_toml, tmp_path, capsys):
    out = tmp_path / "used"
    (out / "train").mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    before = snapshot(out)
    one_line_error(capsys, ["simulate", str(run_toml), "--csv", str(out), "--quiet"], f"--csv {out}",
                   "not empty", "nothing is overwritten")
    assert snapshot(out) == before and sorted(os.listdir(out)) == ["notes.txt", "train"]


def test_a_file_is_refused(run_toml, tmp_path, capsys):
    path = tmp_path / "file"
    path.write_text("x")
    one_line_error(capsys, ["simulate", str(run_toml), "--csv", str(path)], f"--csv {path}", "is a file")
    assert path.read_text() == "x"


@pytest.mark.parametrize("extra, flag", [(["--maneuver", "zigzag#0"], "--maneuver"),
                                         (["--record-step", "0.1"], "--record-step")])
def test_a_run_configs_csv_takes_no_maneuver_or_record_step(run_toml, tmp_path, capsys, extra, flag):
    one_line_error(capsys, ["simulate", str(run_toml), "--csv", str(tmp_path / "x"), *extra], flag,
                   "four splits")
    assert not (tmp_path / "x").exists()


def test_a_simulation_config_takes_no_maneuver(tmp_path, capsys):
    cfg = tmp_path / "sim.toml"
    cfg.write_text(TINY_TOML)
    one_line_error(capsys, ["simulate", str(cfg), "--csv", str(tmp_path / "x"), "--maneuver", "zigzag#0"],
                   "--maneuver", "only for a run config")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("where", [[], ["--out", "d.pt", "--csv", "d"]])
def test_exactly_one_of_out_and_csv(run_toml, tmp_path, capsys, where):
    with pytest.raises(SystemExit) as e:
        main(["simulate", str(run_toml), *where])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and "--csv" in err
    assert ("not allowed with" if where else "one of the arguments") in err


def test_a_failed_write_leaves_nothing(run_toml, tmp_path, capsys, monkeypatch):
    """The folders appear whole or not at all: an error while writing the third split removes what was written."""
    import neurofuzzy.data.csv_format as csv_format

    real, calls = csv_format.write_csv_dataset, []

    def failing(ms, folder, **kw):
        calls.append(folder)
        if len(calls) == 3:
            raise OSError(28, "No space left on device", str(folder / "fuzzy.csv"))
        return real(ms, folder, **kw)

    monkeypatch.setattr(csv_format, "write_csv_dataset", failing)
    one_line_error(capsys, ["simulate", str(run_toml), "--csv", str(tmp_path / "out"), "--quiet"],
                   "no space left on the device")
    assert len(calls) == 3 and os.listdir(tmp_path) == []
