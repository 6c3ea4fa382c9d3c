"""Bad run configs fail at start with one clear line naming the key, and the built-in default round-trips."""

import copy
import re

import pytest

from neurofuzzy.cli import main
from neurofuzzy.pipeline import RunConfig, default_config_path
from neurofuzzy.utils import read_toml, write_toml


def _base() -> dict:
    return read_toml(default_config_path())


def test_default_config_reads_and_round_trips(tmp_path):
    cfg = RunConfig.from_toml()
    assert cfg.tms.epsilon_star > 0
    cfg.to_toml(tmp_path / "again.toml")
    again = RunConfig.from_toml(tmp_path / "again.toml")
    assert again.to_dict() == cfg.to_dict()
    assert again.fingerprint() == cfg.fingerprint()


@pytest.mark.parametrize("edit, key", [
    (lambda d: d.update(bogus=1), "bogus"),
    (lambda d: d["tms"].update(epsilon_star=0.0), "epsilon_star"),
    (lambda d: d["tms"].update(epsilon_star=-1.0), "epsilon_star"),
    (lambda d: d["tms"].update(epsilon_star="small"), "epsilon_star"),
    (lambda d: d["tms"].update(rules=[0, 1]), "rules"),
    (lambda d: d["tms"].update(colour="red"), "tms.*colour"),
    (lambda d: d["tms"].update(premise_states=["depth"]), "tms.premise_states"),
    (lambda d: d["tms"].update(dt=0.03), "tms.dt"),
    (lambda d: d.setdefault("tube", {}).update(spread_factor=-1.0), "tube.spread_factor"),
    (lambda d: d.setdefault("tube", {}).update(tolerances={"z": 0.1}), "tube.tolerances"),
    (lambda d: d["library"].update(holdout_vectors=0), "library.holdout_vectors"),
    (lambda d: d["library"]["train"].update(loop_the_loop=2), "library.train.loop_the_loop"),
    (lambda d: d["envelope"].update(rpm=[1500.0, 600.0]), "envelope"),
    (lambda d: d.setdefault("report", {}).update(states=["zz"]), "report.states"),
    (lambda d: d.setdefault("report", {}).update(alphas=[1.5]), "report.alphas"),
    (lambda d: d["simulation"].update(duration=-5.0), "simulation.duration"),
    (lambda d: d["sampling"].update(points="three"), "sampling.points"),
    (lambda d: d["fuzzy"].update(Cd=[0.3, 0.4, 0.5]), "fuzzy.Cd"),
])
def test_bad_configs_name_the_key(tmp_path, capsys, edit, key):
    d = copy.deepcopy(_base())
    edit(d)
    path = write_toml(d, tmp_path / "bad.toml")
    with pytest.raises(ValueError, match=key):
        RunConfig.from_toml(path)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(key, err[0])
    assert not out.exists()  # failed before any work


def test_missing_config_file_is_one_line(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no such config file" in capsys.readouterr().err


def test_a_toml_syntax_error_names_the_file_once(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[tms\nrules = [1]\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].count(str(bad)) == 1 and "not valid TOML" in err[0], err


def test_export_of_a_file_that_is_not_a_checkpoint_says_what_it_wants(tmp_path, capsys):
    csv = tmp_path / "train.csv"
    csv.write_text("a,b\n1,2\n")
    assert main(["export", str(csv), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a run's selected.pt" in err[0] and "delete" not in err[0] \
        and "move this one file away" not in err[0], err
    assert csv.read_text() == "a,b\n1,2\n" and not (tmp_path / "o" / "predictor.ts").exists()
