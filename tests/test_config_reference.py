"""The config reference is generated from the dataclasses (every key documented, docs/config.md current), the
dataclasses are the one source of defaults, ``neurofuzzy config`` prints and checks configs, and ``neurofuzzy
simulate`` reads a run config."""

import dataclasses
import re
import tomllib
import typing
from pathlib import Path

import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.cli.config import default_toml, reference_markdown, sections
from neurofuzzy.data.config import SimulationConfig
from neurofuzzy.pipeline import RunConfig, default_config_path
from neurofuzzy.utils import read_toml, write_toml

ROOT = Path(__file__).resolve().parents[1]
# The fingerprint of the built-in run (its checkpoints and the README's figures belong to it); it changed from
# 1c1e378f1231c808 when tms.dtype's default became float64, from 5fe1caee65669e57 when physical:8 left the default
# Takagi–Sugeno candidates.
BUILTIN_FINGERPRINT = "fc4adf5f53d1f7ee"


def _config_dataclasses() -> set[type]:
    """Every dataclass reachable from RunConfig and SimulationConfig through the field annotations (a section, or
    the value type of a table such as [fuzzy]), found by walking the types, not from the generator's list."""
    seen, todo = set(), [RunConfig, SimulationConfig]
    while todo:
        cls = todo.pop()
        if cls in seen:
            continue
        seen.add(cls)
        for tp in typing.get_type_hints(cls).values():
            stack = [tp]
            while stack:
                t = stack.pop()
                if dataclasses.is_dataclass(t):
                    todo.append(t)
                stack.extend(typing.get_args(t))
    return seen


def _section_text(md: str, table: str) -> str:
    part = md.split(f"## `[{table}]`", 1)
    assert len(part) == 2, f"no section [{table}] in the reference"
    return part[1].split("\n## ", 1)[0]


def test_every_config_field_has_a_doc_and_a_unit():
    classes = _config_dataclasses()
    assert len(classes) >= 12  # Run/Simulation, 4 simulation sections + FuzzyEntry + Maneuver, Envelope, 4 more
    for cls in classes:
        for f in dataclasses.fields(cls):
            doc, unit = f.metadata.get("doc"), f.metadata.get("unit")
            assert isinstance(doc, str) and len(doc) > 10, f"{cls.__name__}.{f.name}: no doc in its metadata"
            assert isinstance(unit, str), f"{cls.__name__}.{f.name}: no unit in its metadata ('' for none)"


def test_every_key_is_in_the_reference():
    md = reference_markdown()
    listed = {s.cls for s in sections()}
    holders = {RunConfig, SimulationConfig}  # their fields are the sections themselves (and description)
    assert _config_dataclasses() - holders <= listed, "a config dataclass has no section in the reference"
    for s in sections():
        text = _section_text(md, s.table)
        for f in dataclasses.fields(s.cls):
            key = f.metadata.get("key", f.name)
            cell = r"(?:[^|\\]|\\.)+"  # a table cell: anything but an unescaped |
            row = re.search(r"^\| `" + re.escape(key) + rf"` \| {cell} \| {cell} \| {cell} \| (.+)$", text, re.M)
            assert row, f"[{s.table}] {key}: missing from the reference"
            assert f.metadata["doc"].split(" ")[0] in row.group(1)
    for top in ("extends", "description"):
        assert f"| `{top}` |" in md.split("## `[", 1)[0]


def test_docs_config_md_is_generated():
    assert (ROOT / "docs" / "config.md").read_text(encoding="utf-8") == reference_markdown(), \
        "docs/config.md is stale: regenerate it with `neurofuzzy config --reference > docs/config.md`"


def test_reference_shows_defaults_and_the_builtin_choices():
    md = reference_markdown()
    lib = _section_text(md, "library")
    assert re.search(r"^\| `chunk` \| integer \| `8` \| – \| .* \| `16` \|$", lib, re.M)  # default 8, run 16
    assert re.search(r"^\| `seeds` \| \[integer, integer, integer\] \| `\[0, 1, 2\]` \|", lib, re.M)
    tms = _section_text(md, "tms")
    assert re.search(r"^\| `dt` \| float \| `0\.1` \| s \|", tms, re.M)
    assert "\\|p0\\|" in _section_text(md, "fuzzy")  # a | inside a cell is escaped


def _raw_defaults_restated(raw: dict) -> list[str]:
    def norm(v):
        if isinstance(v, (list, tuple)):
            return [norm(x) for x in v]
        if isinstance(v, typing.Mapping):
            return {k: norm(x) for k, x in v.items()}
        return v

    def default(f):
        if f.default is not dataclasses.MISSING:
            return f.default
        return f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING

    by_table = {s.table: s.cls for s in sections()}
    restated = [k for k, v in raw.items() if k == "description" and v == ""]
    for table, body in raw.items():
        if table not in by_table or table == "fuzzy" or not isinstance(body, dict):
            continue
        fields = {f.name: f for f in dataclasses.fields(by_table[table])}
        for key, value in body.items():
            d = default(fields[key])
            if d is not dataclasses.MISSING and norm(value) == norm(d):
                restated.append(f"{table}.{key}")
    return restated


def test_default_toml_states_only_the_jobs_choices():
    raw = read_toml(default_config_path())
    assert _raw_defaults_restated(raw) == [], "default.toml restates dataclass defaults; delete those keys"
    # the check itself can fail: the old default.toml restated most of the defaults
    assert "tms.epsilon_star" in _raw_defaults_restated({"tms": {"epsilon_star": 0.25, "rules": [1, 3]}})


def test_builtin_fingerprint_is_unchanged():
    assert RunConfig.from_toml().fingerprint() == BUILTIN_FINGERPRINT


def _every_key_written(text: str, cfg: RunConfig) -> None:
    data = tomllib.loads(text)
    for s in sections():
        if s.path is None or s.table == "fuzzy":
            continue
        value = cfg
        for name in s.path:
            value = getattr(value, name)
        for f in dataclasses.fields(s.cls):
            if getattr(value, f.name) is None:
                assert f"# {f.name}: unset" in text
            else:
                assert f.name in data[s.table], f"[{s.table}] {f.name}: not written"
    assert set(data["fuzzy"]) == set(cfg.simulation.fuzzy)


@pytest.mark.parametrize("name", [None, "six_coefficients.toml", "sobol_sampling.toml"])
def test_default_toml_is_complete_and_reads_back(tmp_path, name):
    cfg = RunConfig.from_toml(None if name is None else ROOT / "experiments" / name)
    text = default_toml(cfg)
    _every_key_written(text, cfg)
    path = tmp_path / "resolved.toml"
    path.write_text(text, encoding="utf-8")
    assert RunConfig.from_toml(path).fingerprint() == cfg.fingerprint()


def test_default_toml_writes_tolerances_and_point_tables(tmp_path):
    tol = {s: 0.1 for s in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")}
    write_toml({"extends": "default", "tube": {"tolerances": tol},
                "sampling": {"points": {"z_g": 3, "C_d": 2, "CL_delta_s": 1, "CL_delta_r": 1}},
                "vehicle": {"overrides": {"B": 306.0}}, "simulation": {"x0": {"u": 1.2}}}, tmp_path / "v.toml")
    cfg = RunConfig.from_toml(tmp_path / "v.toml")
    (tmp_path / "r.toml").write_text(default_toml(cfg), encoding="utf-8")
    again = RunConfig.from_toml(tmp_path / "r.toml")
    assert again.fingerprint() == cfg.fingerprint() and again.tube.tolerances == tol


def test_config_command(tmp_path, capsys):
    assert main(["config", "--reference"]) == 0
    assert capsys.readouterr().out == reference_markdown()
    assert main(["config", "--default"]) == 0
    out = capsys.readouterr().out
    (tmp_path / "d.toml").write_text(out, encoding="utf-8")
    assert RunConfig.from_toml(tmp_path / "d.toml").fingerprint() == BUILTIN_FINGERPRINT
    assert main(["config", "--check", str(tmp_path / "d.toml")]) == 0
    line = capsys.readouterr().out.strip()
    assert "\n" not in line and f"a valid run config (fingerprint {BUILTIN_FINGERPRINT}): Q = 81" in line
    assert main(["config", "--check", str(ROOT / "experiments" / "simulate_remus100.toml")]) == 0
    assert "a valid simulation config: Q = 243" in capsys.readouterr().out
    write_toml({"extends": "default", "tms": {"epsilon_star": -1.0}}, tmp_path / "bad.toml")
    assert main(["config", "--check", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tms.epsilon_star" in err[0]


# ------------------------------------------------------------------------------------ simulate reads a run config
def _tiny_run(tmp_path: Path) -> Path:
    return write_toml({"extends": "default", "simulation": {"duration": 3.0},
                       "sampling": {"points": {"z_g": 3, "C_d": 2, "CL_delta_s": 1, "CL_delta_r": 1}},
                       "library": {"train": {"zigzag": 1, "turning_circle": 2, "depth_heading": 0, "speed_change": 0,
                                             "multisine": 0, "prbs": 0, "turn_dive": 0}}}, tmp_path / "run.toml")


def test_simulate_flies_a_run_configs_training_maneuver(tmp_path, capsys):
    """The dataset equals the run's own simulation of that maneuver (simulate_maneuver_set, the simulate stage's
    function, flying the whole training batch at once) at the stored times."""
    from neurofuzzy.data import load_dataset
    from neurofuzzy.data.maneuver_set import simulate_maneuver_set
    from neurofuzzy.data.simulate import build_fuzzy, build_parameter_set, build_vehicle
    from neurofuzzy.dynamics.library import draw_maneuvers

    path = _tiny_run(tmp_path)
    for pick, index in ((None, 0), ("turning_circle#1", 2)):
        out = tmp_path / f"d{index}.pt"
        argv = ["simulate", str(path), "--out", str(out), "--quiet", "--record-step", "0.1"]
        assert main(argv + ([] if pick is None else ["--maneuver", pick])) == 0
        line = capsys.readouterr().out.strip()
        name = pick or "zigzag#0"
        assert line.startswith(f"wrote {out}: maneuver {name} (") and "of the run config's 3 training" in line
        ds = load_dataset(out)
        cfg = RunConfig.from_toml(path)
        sim = cfg.simulation
        vehicle = build_vehicle(sim.vehicle)
        fuzzy = build_fuzzy(sim, vehicle)
        grid = build_parameter_set(sim, fuzzy)
        t = torch.arange(sim.simulation.steps + 1, dtype=torch.float64) * sim.simulation.step
        batch = draw_maneuvers(cfg.envelope, cfg.library.train, t, seed=cfg.library.seeds[0])
        ms = simulate_maneuver_set(vehicle, fuzzy, grid.values, batch, roles=("grid",) * len(grid),
                                   nominal_index=grid.nominal_index, store_every=0.1, chunk=8)
        assert len(ds) == len(grid) == 9 and ds.t.shape[0] == ms.t.shape[0] == 31  # z_g 3 × C_d 2 + its nominal
        torch.testing.assert_close(ds.t, ms.t, rtol=0, atol=1e-12)
        # one batched call against the run's chunks of 8 maneuvers: the same arithmetic per vehicle up to rounding
        torch.testing.assert_close(ds.states, ms.states[index], rtol=1e-10, atol=1e-12)
        assert ds.config["maneuver"]["name"] == name and ds.config["maneuver"]["split"] == "train"
        assert ds.config["maneuver"]["x0"] == batch.x0[index].tolist()


def test_simulate_run_config_errors_are_one_line(tmp_path, capsys):
    path = _tiny_run(tmp_path)
    assert main(["simulate", str(path), "--out", str(tmp_path / "d.pt"), "--maneuver", "prbs#0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no training maneuver 'prbs#0'" in err[0] and "zigzag#0" in err[0]
    sim_cfg = ROOT / "experiments" / "simulate_remus100.toml"
    assert main(["simulate", str(sim_cfg), "--out", str(tmp_path / "d.pt"), "--maneuver", "zigzag#0"]) == 2
    assert "only for a run config" in capsys.readouterr().err
    assert not (tmp_path / "d.pt").exists()
