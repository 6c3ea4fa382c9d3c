"""Every config in experiments/ is valid, and `extends` lays a variant over its base key by key."""

from pathlib import Path

import pytest

from neurofuzzy.data import SimulationConfig
from neurofuzzy.dynamics import load_vehicle
from neurofuzzy.pipeline import RunConfig
from neurofuzzy.utils import write_toml

EXP = Path(__file__).resolve().parents[2] / "experiments"
RUN_CONFIGS = sorted(p for p in EXP.glob("*.toml") if p.name not in ("simulate_remus100.toml", "my_vehicle.toml"))


@pytest.mark.parametrize("path", RUN_CONFIGS, ids=lambda p: p.stem)
def test_run_configs_are_valid(path):
    cfg = RunConfig.from_toml(path)
    assert cfg.tms.epsilon_star > 0 and cfg.simulation.description


def test_dataset_config_and_vehicle_file_are_valid():
    assert SimulationConfig.from_toml(EXP / "simulate_remus100.toml").sampling.method == "grid"
    assert load_vehicle(EXP / "my_vehicle.toml").name == "survey-auv-1.9m"
    cfg = RunConfig.from_toml(EXP / "own_vehicle.toml")
    assert cfg.simulation.vehicle.preset is None and cfg.simulation.vehicle.file.endswith("my_vehicle.toml")


def test_extends_merges_key_by_key(tmp_path):
    base = RunConfig.from_toml()
    write_toml({"extends": "default", "tms": {"rules": [1, 3]}, "fuzzy": {"B": {"spread": 0.01}}},
               tmp_path / "v.toml")
    v = RunConfig.from_toml(tmp_path / "v.toml")
    assert v.tms.rules == (1, 3) and base.tms.rules != (1, 3)
    assert v.tms.epsilon_star == base.tms.epsilon_star  # untouched keys come from the base
    assert list(v.simulation.fuzzy) == list(base.simulation.fuzzy) + ["B"]


def test_extends_errors_are_clear(tmp_path):
    write_toml({"extends": "missing.toml"}, tmp_path / "a.toml")
    with pytest.raises(ValueError, match="extends: no such config file"):
        RunConfig.from_toml(tmp_path / "a.toml")
    write_toml({"extends": "b.toml"}, tmp_path / "b.toml")
    with pytest.raises(ValueError, match="cycle"):
        RunConfig.from_toml(tmp_path / "b.toml")
