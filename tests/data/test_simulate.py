"""simulate_dataset and the ``neurofuzzy simulate`` command on a tiny job (9 vehicles, 1 s)."""

import tomllib

import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.data import SimulationConfig, load_dataset, simulate_dataset
from neurofuzzy.dynamics import STATE_NAMES, make_maneuver, remus100, simulate

from tests.data.helpers import TINY_TOML


@pytest.fixture(scope="module")
def tiny_dataset():
    return simulate_dataset(SimulationConfig.from_dict(tomllib.loads(TINY_TOML)), progress=False)


def test_shapes_and_metadata(tiny_dataset):
    ds = tiny_dataset
    assert len(ds) == 9 and ds.steps == 20 and ds.t.shape == (21,)
    assert ds.states.shape == (9, 21, 12) and ds.commands.shape == (9, 21, 3) and ds.actuators.shape == (9, 21, 3)
    assert ds.states.dtype == torch.float64 and ds.status.dtype == torch.int8
    assert ds.state_names == tuple(STATE_NAMES) and ds.fuzzy.names == ("z_g", "C_d")
    assert ds.n_ok == 9 and ds.nominal_index == 4
    assert ds.vehicle["name"] == "remus100" and ds.config["maneuver"]["name"] == "turn_dive"
    assert SimulationConfig.from_dict(ds.config) == SimulationConfig.from_dict(tomllib.loads(TINY_TOML))
    assert torch.allclose(ds.t, torch.arange(21, dtype=torch.float64) * 0.05, rtol=0, atol=1e-12)
    assert ds.states[:, 0, STATE_NAMES.index("u")].eq(1.5).all()


def test_rows_are_the_parameter_vectors(tiny_dataset):
    """Row w of the batch is the vehicle with parameters ps.values[w]: compare with single-vehicle runs."""
    ds = tiny_dataset
    t = ds.t
    controls = make_maneuver("turn_dive", t)
    x0 = ds.states[0, 0]
    for w in (ds.nominal_index, 0, 8):
        single = remus100(**{n: float(v) for n, v in zip(ds.params.names, ds.params.values[w])})
        ref = simulate(single, x0, controls, t).states[0]
        torch.testing.assert_close(ds.states[w], ref, rtol=0, atol=1e-12)
    nominal = simulate(remus100(), x0, controls, t).states[0]
    torch.testing.assert_close(ds.nominal_trajectory, nominal, rtol=0, atol=1e-12)
    # the fuzzy parameters matter: the cloud has spread at the end
    assert float(ds.states[:, -1].std(0).max()) > 0


def test_saved_dataset_loads_identically(tiny_dataset, tmp_path):
    path = tiny_dataset.save(tmp_path / "tiny.pt")
    back = load_dataset(path)
    for name in ("t", "states", "commands", "actuators", "status"):
        assert torch.equal(getattr(back, name), getattr(tiny_dataset, name)), name
    assert torch.equal(back.params.values, tiny_dataset.params.values)
    assert back.vehicle == tiny_dataset.vehicle and back.config == tiny_dataset.config
    assert torch.load(path, weights_only=True)["format"] == "neurofuzzy.interval_dataset"


def test_cli_end_to_end(tmp_path, capsys):
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out = tmp_path / "out" / "tiny.pt"
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    line = captured.out.strip()
    assert line.count("\n") == 0 and line.startswith(f"wrote {out}: Q = 9 trajectories, N = 20 steps")
    assert "9/9 ok" in line and captured.err == ""
    assert len(load_dataset(out)) == 9
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "p.pt")]) == 0  # with the progress bar
    assert (tmp_path / "p.pt").is_file()


@pytest.mark.parametrize("mutate,expect", [
    (lambda p: None, "no such config file"),
    (lambda p: p.write_text(TINY_TOML.replace("points = 3", "pionts = 3")), "sampling.pionts: unknown key"),
    (lambda p: p.write_text(TINY_TOML.replace("[0.016, 0.02, 0.024]", "[0.03, 0.02, 0.024]")),
     "fuzzy.z_g: lower bound 0.03 exceeds nominal 0.02"),
    (lambda p: p.write_text(TINY_TOML.replace("points = 3", "points = 3\nmax_size = 5")), "Q = 9 parameter vectors"),
    (lambda p: p.write_text("not toml ["), "not valid TOML"),
    (lambda p: p.write_text(TINY_TOML.replace("[0.016, 0.02, 0.024]", "[-0.01, 0.02, 0.024]")),
     "fuzzy: the parameter set gives an invalid vehicle: coefficient 'z_g'"),
])
def test_cli_bad_input_is_one_line_and_exit_2(tmp_path, capsys, mutate, expect):
    cfg = tmp_path / "job.toml"
    mutate(cfg)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "x.pt"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("neurofuzzy simulate: error: ") and err.count("\n") == 1 and expect in err
    assert not (tmp_path / "x.pt").exists()


def test_cli_out_is_a_directory(tmp_path, capsys):
    cfg = tmp_path / "job.toml"
    cfg.write_text(TINY_TOML)
    assert main(["simulate", str(cfg), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "is a directory" in err or "is a folder where a file is needed" in err  # (the output-path check's words)


def test_cli_strict_failure_is_one_line(tmp_path, capsys, monkeypatch):
    from neurofuzzy.dynamics import SimulationError

    def failing(cfg, progress=True):
        raise SimulationError("trajectory 3 became non-finite at t = 0.5 s")

    monkeypatch.setattr("neurofuzzy.data.simulate_dataset", failing)
    cfg = tmp_path / "job.toml"
    cfg.write_text(TINY_TOML)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "x.pt"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == "neurofuzzy simulate: error: simulation failed (strict mode): trajectory 3 became non-finite " \
                  "at t = 0.5 s\n"


def test_float32_and_sobol(tmp_path):
    d = tomllib.loads(TINY_TOML)
    d["simulation"]["dtype"] = "float32"
    d["sampling"] = {"method": "sobol", "n": 4, "seed": 1}
    ds = simulate_dataset(SimulationConfig.from_dict(d), progress=False)
    assert len(ds) == 5 and ds.nominal_index == 0 and ds.states.dtype == torch.float32 and ds.n_ok == 5
    back = load_dataset(ds.save(tmp_path / "f32.pt"))
    assert torch.equal(back.states, ds.states) and back.states.dtype == torch.float32


def test_record_step_keeps_every_kth_state(tiny_dataset, tmp_path, capsys):
    d = tomllib.loads(TINY_TOML)
    d["simulation"]["record_step"] = 0.25
    cfg = SimulationConfig.from_dict(d)
    assert cfg.simulation.record_every == 5 and SimulationConfig.from_dict(cfg.to_dict()) == cfg
    ds = simulate_dataset(cfg, progress=False)
    assert ds.t.tolist() == pytest.approx([0.0, 0.25, 0.5, 0.75, 1.0])
    for name in ("states", "actuators", "commands"):
        assert torch.equal(getattr(ds, name), getattr(tiny_dataset, name)[:, ::5]), name
    # the command line overrides the config
    job = tmp_path / "tiny.toml"
    job.write_text(TINY_TOML)
    out = tmp_path / "r.pt"
    assert main(["simulate", str(job), "--out", str(out), "--quiet", "--record-step", "0.5"]) == 0
    line = capsys.readouterr().out
    assert "N = 20 steps of h = 0.05 s, stored every 0.5 s (3 time points)" in line
    assert load_dataset(out).states.shape == (9, 3, 12)
    assert main(["simulate", str(job), "--out", str(out), "--quiet", "--record-step", "0.07"]) == 2
    assert "--record-step: simulation.record_step: 0.07 s is not a multiple" in capsys.readouterr().err


def test_cli_threads_option(tmp_path, capsys):
    from neurofuzzy.utils import threads

    job = tmp_path / "tiny.toml"
    job.write_text(TINY_TOML)
    assert main(["simulate", str(job), "--out", str(tmp_path / "a.pt"), "--quiet", "--threads", "1"]) == 0
    assert threads._override is None  # the command's setting ends with it
    assert main(["simulate", str(job), "--out", str(tmp_path / "b.pt"), "--quiet", "--threads", "0"]) == 2
    assert "--threads must be a positive integer, got 0" in capsys.readouterr().err
