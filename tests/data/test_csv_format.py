"""The CSV format of a trajectory dataset: an exact round trip of a simulated ManeuverSet, and one line naming
the file, the column and the row for every bad input; the writer never touches a user's files."""

import csv
import dataclasses
import json
import math
import os
import re
import shutil

import pytest
import torch

from neurofuzzy.data.csv_format import (CsvDatasetError, actuator_columns, command_columns, read_csv_dataset,
                                        state_columns, write_csv_dataset)
from neurofuzzy.data.maneuver_set import ManeuverSet, simulate_maneuver_set

from tests.conftest import TINY

TENSORS = ("t", "states", "commands", "actuators", "status", "params")
FIRST, OTHER = "zigzag#0__v0.csv", "prbs#0__v2.csv"  # the first trajectory file read, another one


@pytest.fixture(scope="module")
def ms() -> ManeuverSet:
    """2 maneuvers (closed-loop zigzag, open-loop PRBS) × 3 vectors (nominal, a vertex, a random draw), 10 s."""
    from neurofuzzy.pipeline import RunConfig
    from neurofuzzy.pipeline.simulate import _plan

    cfg = RunConfig.from_toml(TINY)
    vehicle, fuzzy, plan = _plan(cfg)
    batch = plan["train"][0].subset([0, 1])
    values, roles = plan["validation"][1], plan["validation"][2]
    pick = [0, 1, 5]
    return simulate_maneuver_set(vehicle, fuzzy, values[pick], batch, roles=tuple(roles[i] for i in pick),
                                 nominal_index=0, store_every=cfg.library.store_every, method="rk4", law_period=cfg.tms.dt)


@pytest.fixture
def folder(ms, tmp_path):
    return write_csv_dataset(ms, tmp_path / "ds")


def assert_same(a: ManeuverSet, b: ManeuverSet, *, info: bool = True) -> None:
    for name in TENSORS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and torch.equal(x, y), name
    assert (a.names, a.kinds, a.roles, a.nominal_index) == (b.names, b.kinds, b.roles, b.nominal_index)
    assert a.fuzzy == b.fuzzy
    if info:
        assert a.vehicle == b.vehicle and a.maneuvers == b.maneuvers
        assert {k: v for k, v in a.info.items() if k != "csv"} == {k: v for k, v in b.info.items() if k != "csv"}


def rows_of(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def edit(path, fn):
    """Rewrite the CSV file at ``path`` with ``fn(rows)`` (rows: lists of cells, the header first)."""
    rows = rows_of(path)
    rows = fn(rows) or rows
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)


def set_cell(path, column, line, value):
    """Set ``column`` at the file's ``line`` (1: the header) to ``value``."""
    def fn(rows):
        rows[line - 1][rows[0].index(column)] = value
    edit(path, fn)


def rename_column(path, old, new):
    edit(path, lambda rows: rows[0].__setitem__(rows[0].index(old), new))


def drop_column(path, column):
    def fn(rows):
        j = rows[0].index(column)
        return [r[:j] + r[j + 1:] for r in rows]
    edit(path, fn)


def snapshot(root):
    return {p: (open(os.path.join(p), "rb").read(), os.stat(p).st_mtime_ns)
            for d, _, files in os.walk(root) for p in (os.path.join(d, f) for f in files)}


def fails(folder, *parts):
    """read_csv_dataset raises one line that holds every part (in order) and leaves the folder as it was."""
    before = snapshot(folder)
    pattern = ".*".join(re.escape(p) for p in parts)
    with pytest.raises(CsvDatasetError, match=pattern) as e:
        read_csv_dataset(folder)
    assert isinstance(e.value, ValueError) and "\n" not in str(e.value)
    assert snapshot(folder) == before
    return str(e.value)


def traj(folder, name=OTHER):
    return folder / "trajectories" / name


# ------------------------------------------------------------------------------------------------- round trips
def test_round_trip_is_exact(ms, folder):
    assert sorted(os.listdir(folder)) == ["fuzzy.csv", "maneuvers.csv", "neurofuzzy.json", "trajectories",
                                          "vectors.csv"]
    assert sorted(os.listdir(folder / "trajectories")) == sorted(
        f"{m}__v{w}.csv" for m in ms.names for w in range(ms.n_vectors))
    back = read_csv_dataset(folder)
    assert_same(ms, back)
    assert back.info["csv"] == {"folder": str(folder), "vectors": ["v0", "v1", "v2"], "closed_loop": [True, False],
                                "actuators": True}
    header = rows_of(traj(folder))[0]
    assert header == ["time_s", *state_columns(), *command_columns(), *actuator_columns()]
    assert header[1:4] == ["x_m", "y_m", "z_m"] and "p_radps" in header and "delta_r_cmd_rad" in header


def test_rows_follow_the_documented_convention(ms, folder):
    """Row k: the states at t_k, the command held over [t_k, t_k+1); the last row repeats the last interval's."""
    rows = rows_of(traj(folder, FIRST))
    assert len(rows) == 1 + ms.t.numel()
    col = {name: [float(r[j]) for r in rows[1:]] for j, name in enumerate(rows[0])}
    for i, c in enumerate(command_columns()):
        assert col[c][:-1] == ms.commands[0, 0, :, i].tolist() and col[c][-1] == col[c][-2]
    for i, c in enumerate(state_columns()):
        assert col[c] == ms.states[0, 0, :, i].tolist()
    assert col["time_s"] == ms.t.tolist()
    assert len(set(col["delta_r_cmd_rad"])) > 1  # the zigzag's rudder moves: the rows are not all alike


def test_rewriting_a_read_set_gives_the_same_files(folder, tmp_path):
    again = write_csv_dataset(read_csv_dataset(folder), tmp_path / "again")
    a, b = snapshot(folder), snapshot(again)
    assert {os.path.relpath(p, folder): v[0] for p, v in a.items()} == \
        {os.path.relpath(p, again): v[0] for p, v in b.items()}


def test_failed_trajectories_travel_in_status_csv(ms, tmp_path):
    status = ms.status.clone()
    status[1, 2] = 2
    bad = dataclasses.replace(ms, status=status)
    folder = write_csv_dataset(bad, tmp_path / "ds")
    assert rows_of(folder / "status.csv") == [["maneuver", "vector", "status"], ["prbs#0", "v2", "2"]]
    assert torch.equal(read_csv_dataset(folder).status, status)


def test_foreign_data_without_sidecar_roles_and_actuators(ms, folder):
    """What a MATLAB user writes: no neurofuzzy.json, no role column, no actuators, the last command empty,
    angles in degrees and extra log columns."""
    os.remove(folder / "neurofuzzy.json")
    drop_column(folder / "vectors.csv", "role")
    for path in (folder / "trajectories").iterdir():
        for c in actuator_columns():
            drop_column(path, c)

        def fn(rows):
            j, k = rows[0].index("psi_rad"), rows[0].index("q_radps")
            rows[0][j], rows[0][k] = "psi_deg", "q_degps"
            for r in rows[1:]:
                r[j], r[k] = repr(math.degrees(float(r[j]))), repr(math.degrees(float(r[k])))
            for c in command_columns():
                rows[-1][rows[0].index(c)] = ""
            return [r + ["0.0", "note"] if i else r + ["u_ref", "comment"] for i, r in enumerate(rows)]
        edit(path, fn)
    back = read_csv_dataset(folder)
    assert back.vehicle == {} and back.maneuvers == {} and back.roles == ("nominal", "vertex", "grid")
    assert back.nominal_index == 0 and back.info["csv"]["actuators"] is False
    assert bool(torch.isnan(back.actuators).all())
    for name in ("t", "commands", "params", "status"):
        assert torch.equal(getattr(back, name), getattr(ms, name)), name
    torch.testing.assert_close(back.states, ms.states, rtol=1e-15, atol=1e-15)
    assert back.states.dtype == torch.float64
    # such a set writes back without actuator columns
    again = write_csv_dataset(back, folder.parent / "again")
    assert not set(actuator_columns()) & set(rows_of(traj(again))[0])
    assert bool(torch.isnan(read_csv_dataset(again).actuators).all())


# ------------------------------------------------------------------------------------------------ the writer
def test_writer_refuses_a_non_empty_folder_and_leaves_it_alone(ms, tmp_path):
    target = tmp_path / "mine"
    target.mkdir()
    (target / "notes.txt").write_text("my notes\n")
    before = snapshot(target)
    with pytest.raises(ValueError, match=re.escape(f"{target}: the folder is not empty")):
        write_csv_dataset(ms, target)
    assert snapshot(target) == before
    a_file = tmp_path / "file.csv"
    a_file.write_text("x\n")
    with pytest.raises(ValueError, match="is not a folder"):
        write_csv_dataset(ms, a_file)
    assert a_file.read_text() == "x\n"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert write_csv_dataset(ms, empty) == empty and (empty / "vectors.csv").is_file()


def test_writer_refuses_what_the_format_cannot_hold(ms, tmp_path):
    states = ms.states.clone()
    states[0, 1, 4, 2] = math.nan
    with pytest.raises(ValueError, match="states holds non-finite"):
        write_csv_dataset(dataclasses.replace(ms, states=states), tmp_path / "a")
    with pytest.raises(ValueError, match="'a b' cannot name a CSV file"):
        write_csv_dataset(ms, tmp_path / "b", vector_ids=["v0", "a b", "v2"])
    with pytest.raises(ValueError, match="cannot name a CSV file"):
        write_csv_dataset(dataclasses.replace(ms, names=("zig__zag", "prbs#0")), tmp_path / "c")
    with pytest.raises(ValueError, match=r"the vectors of role 'nominal' \[\] must be the nominal_index 0"):
        write_csv_dataset(dataclasses.replace(ms, roles=("grid", "vertex", "random")), tmp_path / "d")
    params = ms.params.clone()
    params[2, 0] = 1.0
    with pytest.raises(ValueError, match="parameter vector 2: C_d = 1.0 is outside its support"):
        write_csv_dataset(dataclasses.replace(ms, params=params), tmp_path / "e")
    assert not any(tmp_path.iterdir())  # nothing was written


def test_reader_of_a_missing_folder(tmp_path):
    with pytest.raises(CsvDatasetError, match=re.escape(f"{tmp_path / 'none'}: no such folder")):
        read_csv_dataset(tmp_path / "none")


# ------------------------------------------------------------------------------------------ bad inputs: files
@pytest.mark.parametrize("name", ["fuzzy.csv", "vectors.csv", "maneuvers.csv"])
def test_missing_table(folder, name):
    os.remove(folder / name)
    fails(folder, f"{folder / name}: missing file")


def test_missing_trajectory(folder):
    os.remove(traj(folder))
    fails(folder, f"{traj(folder)}: missing file (every maneuver")


def test_unknown_maneuver_or_vector_in_a_file_name(folder):
    shutil.copy(traj(folder), traj(folder, "dive#0__v1.csv"))
    fails(folder, f"{traj(folder, 'dive#0__v1.csv')}: unknown maneuver 'dive#0'", "column 'maneuver' of maneuvers.csv")
    os.remove(traj(folder, "dive#0__v1.csv"))
    shutil.copy(traj(folder), traj(folder, "prbs#0__v7.csv"))
    fails(folder, f"{traj(folder, 'prbs#0__v7.csv')}: unknown vector 'v7'", "column 'vector' of vectors.csv")
    os.remove(traj(folder, "prbs#0__v7.csv"))
    shutil.copy(traj(folder), folder / "trajectories" / "prbs.csv")
    fails(folder, "prbs.csv: file name is not <maneuver>__<vector>.csv")


def test_unknown_ids_in_status_csv(folder):
    (folder / "status.csv").write_text("maneuver,vector,status\nprbs#0,v9,1\n")
    fails(folder, f"{folder / 'status.csv'}, column 'vector', row 2: unknown vector 'v9'")
    (folder / "status.csv").write_text("maneuver,vector,status\nprbs#0,v1,1\nprbs#0,v1,2\n")
    fails(folder, "status.csv, column 'vector', row 3: duplicate trajectory prbs#0__v1 (first at row 2)")
    (folder / "status.csv").write_text("maneuver,vector,status\nprbs#0,v1,7\n")
    fails(folder, "status.csv, column 'status', row 2: unknown status '7'")


def test_sidecar_must_match_and_parse(folder):
    path = folder / "neurofuzzy.json"
    d = json.loads(path.read_text())
    d["maneuvers"]["maneuvers"].reverse()
    path.write_text(json.dumps(d))
    fails(folder, f"{path}: the maneuver table names")
    path.write_text('{"format": "neurofuzzy.csv_dataset",\n "format_version": 1,,}')
    fails(folder, f"{path}, row 2: not valid JSON")


# ---------------------------------------------------------------------------------------- bad inputs: columns
def test_missing_column(folder):
    drop_column(traj(folder), "q_radps")
    fails(folder, f"{traj(folder)}, column 'q_radps', row 1: missing column (or q_degps)")


def test_missing_command_column(folder):
    drop_column(traj(folder), "n_cmd_rpm")
    fails(folder, f"{traj(folder)}, column 'n_cmd_rpm', row 1: missing column")


def test_partial_actuators(folder):
    drop_column(traj(folder), "delta_s_rad")
    fails(folder, f"{traj(folder)}, column 'delta_s_rad', row 1: missing column (the actuator columns come all three")


def test_actuators_in_some_files_only(folder):
    for c in actuator_columns():
        drop_column(traj(folder), c)
    fails(folder, f"{traj(folder)}, column 'delta_r_rad', row 1: the actuator columns come in every file or in none")


@pytest.mark.parametrize("old, new, what", [("u_mps", "u_kn", "wrong unit suffix '_kn' (expected 'u_mps')"),
                                            ("x_m", "x_ft", "wrong unit suffix '_ft' (expected 'x_m')"),
                                            ("time_s", "time_ms", "wrong unit suffix '_ms' (expected 'time_s')"),
                                            ("theta_rad", "theta_RAD", "wrong unit suffix '_RAD'"),
                                            ("z_m", "z", "no unit suffix (expected 'z_m')"),
                                            ("delta_r_cmd_rad", "delta_r_cmd",
                                             "no unit suffix (expected 'delta_r_cmd_rad' or 'delta_r_cmd_deg')")])
def test_unit_suffix(folder, old, new, what):
    rename_column(traj(folder), old, new)
    fails(folder, f"{traj(folder)}, column {new!r}, row 1: {what}")


def test_duplicate_columns(folder):
    rename_column(traj(folder), "y_m", "x_m")
    fails(folder, f"{traj(folder)}, column 'x_m', row 1: duplicate column (header cells 2 and 3)")


def test_a_quantity_given_twice(folder):
    edit(traj(folder), lambda rows: [r + [r[rows[0].index("theta_rad")]] if i else r + ["theta_deg"]
                                     for i, r in enumerate(rows)])
    fails(folder, f"{traj(folder)}, column 'theta_deg', row 1: theta is given twice (also as 'theta_rad')")


def test_unknown_column_in_vectors(folder):
    edit(folder / "vectors.csv", lambda rows: [r + ["1"] for r in rows])
    fails(folder, f"{folder / 'vectors.csv'}, column '1', row 1: unknown column")


# ------------------------------------------------------------------------------------------- bad inputs: rows
def test_non_increasing_time(folder):
    set_cell(traj(folder), "time_s", 7, "0.4")  # row 7 is t = 0.5; row 6 holds 0.4
    fails(folder, f"{traj(folder)}, column 'time_s', row 7: time 0.4 is not after the previous row's 0.4")


def test_unequal_time_step(folder):
    set_cell(traj(folder), "time_s", 7, "0.55")
    fails(folder, f"{traj(folder)}, column 'time_s', row 7: time step", "differs from the step 0.1")


def test_times_differ_between_files(folder):
    edit(traj(folder), lambda rows: [rows[0]] + [[repr(float(r[0]) + 1.0)] + r[1:] for r in rows[1:]])
    fails(folder, f"{traj(folder)}, column 'time_s', row 2: time 1.0 differs from 0.0 at the same row of {FIRST}")


@pytest.mark.parametrize("name", [OTHER, FIRST])
def test_ragged_length(folder, name):
    """A shorter trajectory is named, the first file read included."""
    edit(traj(folder, name), lambda rows: rows[:-3])  # 101 data rows (lines 2..102) -> 98 (lines 2..99)
    fails(folder, f"{traj(folder, name)}, column 'time_s', row 100: 98 data rows", "have 101", "ragged length")


def test_longer_trajectory(folder):
    edit(traj(folder), lambda rows: rows + [[repr(10.1)] + rows[-1][1:]])
    fails(folder, f"{traj(folder)}, column 'time_s', row 103: 102 data rows")


@pytest.mark.parametrize("text", ["nan", "NaN", "inf", "-inf"])
def test_non_finite(folder, text):
    set_cell(traj(folder), "w_mps", 12, text)
    fails(folder, f"{traj(folder)}, column 'w_mps', row 12: not a finite number ({text!r})")


def test_not_a_number_and_empty_cell(folder):
    set_cell(traj(folder), "r_radps", 9, "abc")
    fails(folder, f"{traj(folder)}, column 'r_radps', row 9: not a number ('abc')")
    set_cell(traj(folder), "r_radps", 9, "")
    fails(folder, f"{traj(folder)}, column 'r_radps', row 9: empty cell")


def test_short_row(folder):
    edit(traj(folder), lambda rows: rows.__setitem__(20, rows[20][:-4]))
    fails(folder, f"{traj(folder)}, column 'n_cmd_rpm', row 21: empty cell")


def test_non_finite_command_in_the_last_row_is_not_read(ms, folder):
    set_cell(traj(folder), "n_cmd_rpm", ms.t.numel() + 1, "nan")
    assert_same(ms, read_csv_dataset(folder))


def test_vector_outside_its_support(folder):
    set_cell(folder / "vectors.csv", "CL_delta_r", 4, "0.6")
    fails(folder, f"{folder / 'vectors.csv'}, column 'CL_delta_r', row 4: 0.6 is outside the support "
                  "[0.45, 0.55] of CL_delta_r in fuzzy.csv")


def test_fuzzy_number_out_of_order(folder):
    set_cell(folder / "fuzzy.csv", "nominal", 2, "0.5")
    fails(folder, f"{folder / 'fuzzy.csv'}, column 'nominal', row 2: C_d: expected lower <= nominal <= upper")


@pytest.mark.parametrize("table, column, line, what", [
    ("vectors.csv", "vector", 4, "duplicate 'v1' (first at row 3)"),
    ("maneuvers.csv", "maneuver", 3, "duplicate 'zigzag#0' (first at row 2)"),
    ("fuzzy.csv", "parameter", 3, "duplicate parameter 'C_d' (first at row 2)")])
def test_duplicate_ids(folder, table, column, line, what):
    rows = rows_of(folder / table)
    set_cell(folder / table, column, line, rows[line - 2][rows[0].index(column)])
    fails(folder, f"{folder / table}, column {column!r}, row {line}: {what}")


def test_bad_id(folder):
    set_cell(folder / "vectors.csv", "vector", 3, "v__1")
    fails(folder, f"{folder / 'vectors.csv'}, column 'vector', row 3: 'v__1' is not an id")


def test_roles_are_checked(folder):
    set_cell(folder / "vectors.csv", "role", 3, "nominal")
    fails(folder, f"{folder / 'vectors.csv'}, column 'role', row 3: a second nominal vector (the first at row 2)")
    set_cell(folder / "vectors.csv", "role", 2, "vertex")
    fails(folder, f"{folder / 'vectors.csv'}, column 'role', row 2: a vertex vector must have every value at an end")


def test_closed_loop_flag(folder):
    set_cell(folder / "maneuvers.csv", "closed_loop", 3, "maybe")
    fails(folder, f"{folder / 'maneuvers.csv'}, column 'closed_loop', row 3: expected true or false")
    set_cell(folder / "maneuvers.csv", "closed_loop", 3, "")
    assert read_csv_dataset(folder).info["csv"]["closed_loop"] == [True, None]
