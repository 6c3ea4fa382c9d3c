"""SimulationConfig: the example file, round trips, and validation errors that name the key."""

import tomllib
from pathlib import Path

import pytest

from neurofuzzy.data import SimulationConfig
from neurofuzzy.dynamics import remus100
from neurofuzzy.utils import read_toml

from tests.data.helpers import TINY_TOML

EXAMPLE = Path(__file__).resolve().parents[2] / "experiments" / "simulate_remus100.toml"


def tiny(**changes) -> dict:
    """The tiny config as a dict with ``{"section.key": value}`` changes (``None`` deletes the key)."""
    d = tomllib.loads(TINY_TOML)
    for dotted, value in changes.items():
        *path, last = dotted.split(".")
        table = d
        for key in path:
            table = table.setdefault(key, {})
        if value is None:
            table.pop(last, None)
        else:
            table[last] = value
    return d


def test_example_config_reads_and_meets_the_brief():
    cfg = SimulationConfig.from_toml(EXAMPLE)
    assert len(cfg.fuzzy) >= 4 and cfg.sampling.method == "grid" and cfg.sampling.points == 3
    assert cfg.maneuver.name == "turn_dive"
    assert (cfg.simulation.duration, cfg.simulation.step, cfg.simulation.steps) == (60.0, 0.02, 3000)
    vehicle = remus100()
    fv = cfg.fuzzy_vector(dict(vehicle.coefficients))
    for name, number in fv.items():  # spreads of a few percent to ~25 %, around the preset's value
        nominal = float(vehicle[name])
        assert number.nominal == pytest.approx(nominal)
        assert 0.005 <= (number.upper - number.lower) / (2 * abs(nominal)) <= 0.25, name
    if "B" in fv:  # nearly neutral: B within 2 % of W
        assert abs(fv["B"].upper / float(vehicle["W"]) - 1) <= 0.02


def test_round_trips(tmp_path):
    cfg = SimulationConfig.from_dict(tomllib.loads(TINY_TOML))
    assert SimulationConfig.from_dict(cfg.to_dict()) == cfg
    cfg.to_toml(tmp_path / "c.toml")
    assert SimulationConfig.from_toml(tmp_path / "c.toml") == cfg
    assert read_toml(tmp_path / "c.toml")["fuzzy"]["C_d"] == {"spread": 0.1}
    example = SimulationConfig.from_toml(EXAMPLE)
    assert SimulationConfig.from_dict(example.to_dict()) == example


def test_relative_spreads_resolve_about_the_vehicle():
    d = tiny(**{"fuzzy.B": {"spread": [0.01, 0.02]}, "fuzzy.T_surge": {"nominal": 10.0, "spread": 0.5}})
    cfg = SimulationConfig.from_dict(d)
    vehicle = remus100()
    fv = cfg.fuzzy_vector(dict(vehicle.coefficients))
    w = float(vehicle["W"])  # B is derived (= W) in the preset
    assert fv["B"].to_list() == pytest.approx([0.99 * w, w, 1.02 * w])
    assert fv["T_surge"].to_list() == pytest.approx([5.0, 10.0, 15.0])
    assert fv["z_g"].to_list() == [0.016, 0.02, 0.024]
    assert fv.names == ("z_g", "C_d", "B", "T_surge")


BAD = [
    ({"sampling.points": -1}, r"sampling\.points: expected an integer >= 1, got -1"),
    ({"sampling.points": 2.5}, r"sampling\.points: expected an integer or a table"),
    ({"sampling.points": {"z_g": 3}}, r"sampling\.points: a table must name exactly .*missing \['C_d'\]"),
    ({"sampling.points": {"z_g": 3, "C_d": 3, "zz": 1}}, r"sampling\.points\.zz: unknown vehicle coefficient"),
    ({"sampling.pionts": 3}, r"sampling\.pionts: unknown key \(valid keys in sampling: method, points"),
    ({"sampling.method": "halton"}, r"sampling\.method: unknown value 'halton' \(valid: grid, lhs, random, sobol\)"),
    ({"sampling.method": "sobol"}, r"sampling\.n: method 'sobol' needs n"),
    ({"sampling.n": 5}, r"sampling\.n: not used by method 'grid'"),
    ({"sampling.alpha": 1.5}, r"^sampling\.alpha: expected a number in \[0, 1\], got 1\.5$"),
    ({"sampling.seed": "0"}, r"sampling\.seed: expected an integer, got str"),
    ({"simulation.step": 0.0}, r"^simulation\.step: expected a number in \(0, inf\], got 0$"),
    ({"simulation.step": 0.03}, r"simulation\.duration: 1\.0 s is not a multiple of simulation\.step 0\.03 s"),
    ({"simulation.record_step": 0.07}, r"simulation\.record_step: 0\.07 s is not a multiple of simulation\.step 0\.05"),
    ({"simulation.record_step": 0.15}, r"simulation\.record_step: 0\.15 s does not divide simulation\.duration 1\.0"),
    ({"simulation.record_step": -1.0}, r"^simulation\.record_step: expected a number in \(0, inf\], got -1$"),
    ({"simulation.duration": "60"}, r"simulation\.duration: expected a number, got str"),
    ({"simulation.dtype": "float16"}, r"simulation\.dtype: unknown value 'float16' \(valid: float64, float32\)"),
    ({"simulation.x0": {"speed": 1.0}}, r"simulation\.x0\.speed: unknown state \(valid: x, y, z"),
    ({"simulation.strict": 1}, r"simulation\.strict: expected true or false"),
    ({"fuzzy.z_g": [0.03, 0.02, 0.04]}, r"fuzzy\.z_g: lower bound 0\.03 exceeds nominal 0\.02 for parameter 'z_g'"),
    ({"fuzzy.z_g": [0.01, 0.02]}, r"fuzzy\.z_g: expected \[lower, nominal, upper\], got 2 values"),
    ({"fuzzy.C_d": {"spread": -0.1}}, r"^fuzzy\.C_d\.spread: expected a number in \[0, inf\], got -0\.1$"),
    ({"fuzzy.C_d": {"sprad": 0.1}}, r"fuzzy\.C_d\.sprad: unknown key"),
    ({"fuzzy.Cd": [1, 2, 3]}, r"fuzzy\.Cd: unknown vehicle coefficient 'Cd' \(valid: L, D,"),
    ({"fuzzy": {}}, r"fuzzy: no fuzzy parameters"),
    ({"fuzzy": None}, r"fuzzy: missing section"),
    ({"vehicle.preset": "afalina"}, r"vehicle\.preset: unknown value 'afalina' \(valid: remus100\)"),
    ({"vehicle.overrides": {"C_d": "big"}}, r"vehicle\.overrides\.C_d: expected a number"),
    ({"vehicle.overrides": {"C_d": 0.5}}, r"fuzzy\.C_d: also set in vehicle\.overrides"),
    ({"vehicle.file": "v.toml"}, r"vehicle: give exactly one of preset or file"),
    ({"maneuver.name": "loop"}, r"maneuver\.name: unknown value 'loop'"),
    ({"simulations": {}}, r"simulations: unknown key \(valid keys: description, vehicle, fuzzy"),
]


@pytest.mark.parametrize("changes,match", BAD, ids=[next(iter(c)) + str(i) for i, (c, _) in enumerate(BAD)])
def test_validation_names_the_key(changes, match):
    with pytest.raises(ValueError, match=match):
        SimulationConfig.from_dict(tiny(**changes))


def test_from_toml_prefixes_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TINY_TOML.replace("points = 3", "points = 0"))
    with pytest.raises(ValueError, match=r"bad\.toml: sampling\.points: expected an integer >= 1"):
        SimulationConfig.from_toml(path)
    path.write_text("[sampling\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        SimulationConfig.from_toml(path)


def test_vehicle_file_is_relative_to_the_config(tmp_path):
    remus100(C_d=0.5).save_toml(tmp_path / "vehicles" / "slow.toml")
    (tmp_path / "job.toml").write_text(TINY_TOML.replace('preset = "remus100"', 'file = "vehicles/slow.toml"'))
    cfg = SimulationConfig.from_toml(tmp_path / "job.toml")
    assert Path(cfg.vehicle.file) == tmp_path / "vehicles" / "slow.toml"
    from neurofuzzy.data import build_vehicle

    assert build_vehicle(cfg.vehicle)["C_d"] == 0.5
