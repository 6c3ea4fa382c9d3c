"""The CSV format of an interval trajectory dataset: trajectories of a vehicle flown by every vector of S_p.

An engineer whose vehicle lives in another simulator (MATLAB/Simulink, a CFD-derived model, Gazebo) or in logged
trials writes these plain files; :func:`read_csv_dataset` checks them and returns the
:class:`~neurofuzzy.data.maneuver_set.ManeuverSet` that neurofuzzy's own simulator would have made, and
:func:`write_csv_dataset` writes a ManeuverSet in the same format (an example, and an exact round trip).

    folder = write_csv_dataset(ms, "out/example")   # refuses an existing non-empty folder
    ms = read_csv_dataset("out/example")            # a CsvDatasetError (ValueError) names file, column, row

The folder (``format_version`` 1)::

    fuzzy.csv                    one row per fuzzy parameter
    vectors.csv                  one row per parameter vector of S_p
    maneuvers.csv                one row per maneuver
    trajectories/<maneuver>__<vector>.csv   one file per (maneuver, vector): every pair, none other
    status.csv                   optional: the trajectories that failed
    neurofuzzy.json              optional: what only neurofuzzy writes (vehicle, maneuver table, info)

Every file is UTF-8 CSV (a byte-order mark is allowed), comma-separated, with a header row; the column order is
free; cells may carry surrounding spaces; blank lines are skipped. Numbers are decimal (``0.1``, ``-3.5e-2``) and
must be finite: NaN and inf are refused. Ids (maneuver names, vector ids) are letters, digits and ``# . + = -``
joined by single underscores (``zigzag#0``, ``ballast_low``, ``v3``): no ``__``, no leading or trailing ``_``.

``fuzzy.csv``: the fuzzy number ⟨p', p0, p''⟩ of each parameter, columns ``parameter`` (its name, as the vehicle
model calls it: ``C_d``, ``z_g``...), ``lower`` (p'), ``nominal`` (p0), ``upper`` (p''), with
lower <= nominal <= upper. The rows' order is the order of the parameters in the dataset.

``vectors.csv``: columns ``vector`` (its id), one column per parameter of ``fuzzy.csv`` (named as there: its value
in this vector) and optionally ``role`` (``nominal``, ``vertex``, ``grid``, ``random``, ``search``...; at most one
``nominal``, which must equal p0; a ``vertex`` must have every value at an end of its support). Without a
``role`` column each vector's role follows from its values: ``nominal`` (the first vector equal to p0),
``vertex`` (every value at an end of its support) or ``grid``. Each value must lie in its support
[lower, upper] (to 1e-12 relative). The rows' order is the order of the vectors; the ``nominal`` one is the
axis of the tubes (``ManeuverSet.nominal_index``; None without one).

``maneuvers.csv``: columns ``maneuver`` (its id), ``kind`` (a free word: ``zigzag``, ``turning_circle``,
``trial``...) and optionally ``closed_loop`` (``true``/``false``, ``1``/``0``, ``yes``/``no`` or empty for
unknown: the commands came from a law that read the state). The rows' order is the order of the maneuvers.

``trajectories/<maneuver>__<vector>.csv`` (e.g. ``trajectories/zigzag#0__v3.csv``): one row per sample, at a
fixed step (each step equal to the first to 1e-6 of it; any start), the same times in every file: as many rows
(a file of another length than most is refused as ragged) and times equal to 1e-9 of the step (the dataset's
times are those of the first file of the common length, as written). Columns (other columns of a log, ``u_ref`` or ``z_setpoint_m``, are
ignored; a column that names a quantity below with no unit suffix or another unit, ``x`` or ``u_kn``, is refused):

    time_s                                                    time (s), strictly increasing at a fixed step
    x_m  y_m  z_m                                             position in the earth frame (m), z down
    phi_rad  theta_rad  psi_rad                               Euler angles (rad)
    u_mps  v_mps  w_mps                                       body-frame velocities (m/s)
    p_radps  q_radps  r_radps                                 body-frame angular rates (rad/s)
    delta_r_cmd_rad  delta_s_cmd_rad  n_cmd_rpm               the commands: rudder, stern plane (rad), rpm
    delta_r_rad  delta_s_rad  n_rpm                           optional: the actuators' positions

An angle may be given in degrees instead, with the suffix ``_deg`` (``psi_deg``, ``delta_r_cmd_deg``) and an
angular rate with ``_degps`` (``q_degps``); the reader converts them to radians. The row at t_k holds the states
sampled at t_k and the command held over [t_k, t_{k+1}) (its mean over the interval where it changes within it:
what a model holding one command over the step takes); the actuator columns likewise hold the actuators' mean
over [t_k, t_{k+1}) (a log sampled at t_k gives it to first order; no model fits to them: they are kept for
checks). The last row's command and actuator cells are not read (they may be empty); the writer repeats the last
interval's values there. The actuator columns come all three or none, in every file or in none (none: the
ManeuverSet's actuators are NaN).

``status.csv`` (optional): columns ``maneuver``, ``vector``, ``status``: the code of
:mod:`neurofuzzy.dynamics.status` (1 non-finite, 2 pitch singular; 0 or an absent pair: ok) of a trajectory that
failed; a failed trajectory's rows after the failure repeat its last valid state.

``neurofuzzy.json`` (optional): ``{"format": "neurofuzzy.csv_dataset", "format_version": 1, "vehicle": {...},
"maneuvers": {...}, "info": {...}}``: the vehicle's table, the maneuver table that regenerates the closed-loop
laws (:meth:`~neurofuzzy.dynamics.library.ManeuverBatch.to_dict`; its names and kinds must be those of
``maneuvers.csv``) and the ManeuverSet's info. Foreign data leaves it out: vehicle and maneuvers are then ``{}``.

Every check raises :class:`CsvDatasetError` (a ``ValueError``) with one line that names the file, the column and
the row (the file's line number: the header is row 1), e.g.
``data/trajectories/zigzag#0__v3.csv, column 'u_mps', row 42: not a finite number ('nan')``. The reader returns
float64 tensors and keeps in ``info["csv"]`` the folder, the vector ids, each maneuver's ``closed_loop`` (None:
unknown) and whether actuators were given. The writer writes every float as its shortest exact repr, so that
the read set equals the written one bit for bit (a set read back from degrees is exact to rounding).

Shape:
    t (time,)  states (maneuver, vector, time, 12)  commands, actuators (maneuver, vector, time - 1, 3)
    status (maneuver, vector) int8  params (vector, param); a trajectory file has ``time`` rows
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
from pathlib import Path
from typing import Any, Iterable, Sequence

import torch

from neurofuzzy.data.maneuver_set import ManeuverSet
from neurofuzzy.dynamics import CONTROL_NAMES, STATE_NAMES

__all__ = ["CsvDatasetError", "read_csv_dataset", "write_csv_dataset", "state_columns", "command_columns",
           "actuator_columns", "CSV_FORMAT_TAG", "CSV_FORMAT_VERSION", "TIME_COLUMN"]

CSV_FORMAT_TAG = "neurofuzzy.csv_dataset"
CSV_FORMAT_VERSION = 1
TIME_COLUMN = "time_s"
_TRAJECTORIES = "trajectories"
_SEP = "__"
_ID = re.compile(r"[A-Za-z0-9#.+=-]+(?:_[A-Za-z0-9#.+=-]+)*")
_STATE_UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad", "u": "mps", "v": "mps",
                "w": "mps", "p": "radps", "q": "radps", "r": "radps"}
_CONTROL_UNITS = {"delta_r": "rad", "delta_s": "rad", "n": "rpm"}
_DEGREES = {"rad": "deg", "radps": "degps"}  # the unit in degrees accepted instead, converted to radians
# unit words that say a column is meant as a quantity of the format (so a wrong one is refused, not ignored)
_UNIT_WORDS = {"s", "ms", "us", "min", "h", "hr", "m", "mm", "cm", "km", "ft", "nmi", "rad", "mrad", "deg", "mps",
               "kn", "kt", "kts", "knot", "knots", "kmh", "kph", "fps", "ftps", "radps", "degps", "rads", "degs",
               "rps", "rpm", "hz", "pct", "percent"}
_TRUE, _FALSE = {"true", "1", "yes"}, {"false", "0", "no"}
_REL = 1e-12  # the support check's relative tolerance (and the nominal/vertex tests')


def state_columns() -> tuple[str, ...]:
    """The trajectory file's state columns in :data:`~neurofuzzy.dynamics.STATE_NAMES` order (``x_m`` ...)."""
    return tuple(f"{s}_{_STATE_UNITS[s]}" for s in STATE_NAMES)


def command_columns() -> tuple[str, ...]:
    """The command columns in :data:`~neurofuzzy.dynamics.CONTROL_NAMES` order (``delta_r_cmd_rad`` ...)."""
    return tuple(f"{c}_cmd_{_CONTROL_UNITS[c]}" for c in CONTROL_NAMES)


def actuator_columns() -> tuple[str, ...]:
    """The optional actuator columns (``delta_r_rad``, ``delta_s_rad``, ``n_rpm``)."""
    return tuple(f"{c}_{_CONTROL_UNITS[c]}" for c in CONTROL_NAMES)


class CsvDatasetError(ValueError):
    """A dataset folder that breaks the format; the one-line message names the file, the column and the row."""


def _fail(path: Path | str, what: str, column: str | None = None, row: int | None = None) -> CsvDatasetError:
    where = str(path) + (f", column {column!r}" if column is not None else "") + \
        (f", row {row}" if row is not None else "")
    return CsvDatasetError(f"{where}: {what}")


# ------------------------------------------------------------------------------------------------------- reading
class _Table:
    """A CSV file's header (name -> index) and its non-blank data rows with their line numbers."""

    def __init__(self, path: Path, missing: str):
        self.path = path
        if not path.is_file():
            raise _fail(path, f"missing file ({missing})")
        try:
            with open(path, newline="", encoding="utf-8-sig") as f:
                reader = csv.reader(f)
                lines = [(reader.line_num, [c.strip() for c in cells]) for cells in reader]
        except (UnicodeDecodeError, csv.Error) as e:
            raise _fail(path, f"not a readable UTF-8 CSV file ({e})") from None
        lines = [(n, cells) for n, cells in lines if any(cells)]
        if not lines:
            raise _fail(path, "empty file (expected a header row)", row=1)
        self.header_row, header = lines[0]
        self.columns: dict[str, int] = {}
        for j, name in enumerate(header):
            if not name:
                raise _fail(path, f"empty column name (header cell {j + 1})", row=self.header_row)
            if name in self.columns:
                raise _fail(path, f"duplicate column (header cells {self.columns[name] + 1} and {j + 1})",
                            column=name, row=self.header_row)
            self.columns[name] = j
        self.rows = lines[1:]
        for n, cells in self.rows:
            if len(cells) > len(header) and any(cells[len(header):]):
                raise _fail(path, f"{len(cells)} cells, the header has {len(header)}", row=n)

    def require(self, names: Iterable[str], hint: str = "") -> None:
        for name in names:
            if name not in self.columns:
                raise _fail(self.path, f"missing column{hint} (the header has {list(self.columns)})", column=name,
                            row=self.header_row)

    def only(self, names: Iterable[str], what: str) -> None:
        names = list(names)
        for name in self.columns:
            if name not in names:
                raise _fail(self.path, f"unknown column (valid: {', '.join(names)}; {what})", column=name,
                            row=self.header_row)

    def cell(self, row: tuple[int, list[str]], name: str, *, empty_ok: bool = False) -> str:
        n, cells = row
        j = self.columns[name]
        value = cells[j] if j < len(cells) else ""
        if not value and not empty_ok:
            raise _fail(self.path, "empty cell", column=name, row=n)
        return value

    def number(self, row: tuple[int, list[str]], name: str) -> float:
        text = self.cell(row, name)
        try:
            value = float(text)
        except ValueError:
            raise _fail(self.path, f"not a number ({text!r})", column=name, row=row[0]) from None
        if not math.isfinite(value):
            raise _fail(self.path, f"not a finite number ({text!r})", column=name, row=row[0])
        return value

    def ident(self, row: tuple[int, list[str]], name: str, seen: dict[str, int]) -> str:
        value = self.cell(row, name)
        if not _ID.fullmatch(value):
            raise _fail(self.path, f"{value!r} is not an id (letters, digits and '#.+=-' joined by single '_')",
                        column=name, row=row[0])
        if value in seen:
            raise _fail(self.path, f"duplicate {value!r} (first at row {seen[value]})", column=name, row=row[0])
        seen[value] = row[0]
        return value


def _read_fuzzy(folder: Path) -> tuple[list[str], torch.Tensor]:
    tab = _Table(folder / "fuzzy.csv", "the fuzzy numbers: parameter, lower, nominal, upper")
    cols = ("parameter", "lower", "nominal", "upper")
    tab.require(cols)
    tab.only(cols, "one row per fuzzy parameter")
    if not tab.rows:
        raise _fail(tab.path, "no parameter (expected one row per fuzzy parameter)", row=tab.header_row + 1)
    names, seen, bounds = [], {}, []
    for row in tab.rows:
        name = tab.cell(row, "parameter")
        if name in seen:
            raise _fail(tab.path, f"duplicate parameter {name!r} (first at row {seen[name]})", column="parameter",
                        row=row[0])
        seen[name] = row[0]
        lo, nom, hi = (tab.number(row, c) for c in cols[1:])
        if not lo <= nom <= hi:
            raise _fail(tab.path, f"{name}: expected lower <= nominal <= upper, got {lo!r}, {nom!r}, {hi!r}",
                        column="nominal" if lo <= hi else "upper", row=row[0])
        names.append(name)
        bounds.append((lo, nom, hi))
    return names, torch.tensor(bounds, dtype=torch.float64).T.contiguous()  # (3, param)


def _near(a: float, b: float) -> bool:
    return abs(a - b) <= _REL * (1.0 + abs(b))


def _read_vectors(folder: Path, names: list[str], fuzzy: torch.Tensor):
    tab = _Table(folder / "vectors.csv", "the parameter vectors: vector, one column per parameter, role")
    tab.require(["vector", *names], hint=" (one column per parameter of fuzzy.csv)")
    tab.only(["vector", "role", *names], "one column per parameter of fuzzy.csv")
    if not tab.rows:
        raise _fail(tab.path, "no vector (expected one row per parameter vector)", row=tab.header_row + 1)
    lo, nom, hi = (fuzzy[i].tolist() for i in range(3))
    ids, seen, values, rows, roles = [], {}, [], [], []
    for row in tab.rows:
        ids.append(tab.ident(row, "vector", seen))
        v = []
        for i, name in enumerate(names):
            x = tab.number(row, name)
            if not (lo[i] <= x <= hi[i] or _near(x, lo[i]) or _near(x, hi[i])):
                raise _fail(tab.path, f"{x!r} is outside the support [{lo[i]!r}, {hi[i]!r}] of {name} in fuzzy.csv",
                            column=name, row=row[0])
            v.append(x)
        values.append(v)
        rows.append(row[0])
    is_nominal = [all(_near(x, nom[i]) for i, x in enumerate(v)) for v in values]
    is_vertex = [all(_near(x, lo[i]) or _near(x, hi[i]) for i, x in enumerate(v)) for v in values]
    if "role" in tab.columns:
        nominal = None
        for w, row in enumerate(tab.rows):
            role = tab.cell(row, "role")
            if not _ID.fullmatch(role):
                raise _fail(tab.path, f"{role!r} is not a role word (nominal, vertex, grid, random...)",
                            column="role", row=row[0])
            if role == "nominal":
                if nominal is not None:
                    raise _fail(tab.path, f"a second nominal vector (the first at row {rows[nominal]})",
                                column="role", row=row[0])
                if not is_nominal[w]:
                    raise _fail(tab.path, "a nominal vector must equal the nominal values p0 of fuzzy.csv",
                                column="role", row=row[0])
                nominal = w
            if role == "vertex" and not is_vertex[w]:
                raise _fail(tab.path, "a vertex vector must have every value at an end of its support in "
                            "fuzzy.csv", column="role", row=row[0])
            roles.append(role)
    else:
        nominal = next((w for w, b in enumerate(is_nominal) if b), None)
        roles = ["nominal" if w == nominal else ("vertex" if is_vertex[w] else "grid") for w in range(len(ids))]
    return ids, torch.tensor(values, dtype=torch.float64), tuple(roles), nominal


def _flag(tab: _Table, row, name: str) -> bool | None:
    text = tab.cell(row, name, empty_ok=True).lower()
    if not text:
        return None
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    raise _fail(tab.path, f"expected true or false (1/0, yes/no, empty: unknown), got {text!r}", column=name,
                row=row[0])


def _read_maneuvers(folder: Path):
    tab = _Table(folder / "maneuvers.csv", "the maneuvers: maneuver, kind, closed_loop")
    tab.require(["maneuver", "kind"])
    tab.only(["maneuver", "kind", "closed_loop"], "one row per maneuver")
    if not tab.rows:
        raise _fail(tab.path, "no maneuver (expected one row per maneuver)", row=tab.header_row + 1)
    names, kinds, closed, seen = [], [], [], {}
    for row in tab.rows:
        names.append(tab.ident(row, "maneuver", seen))
        kinds.append(tab.cell(row, "kind"))
        closed.append(_flag(tab, row, "closed_loop") if "closed_loop" in tab.columns else None)
    return names, kinds, closed


def _read_status(folder: Path, maneuvers: list[str], vectors: list[str]) -> torch.Tensor:
    status = torch.zeros(len(maneuvers), len(vectors), dtype=torch.int8)
    path = folder / "status.csv"
    if not path.exists():
        return status
    from neurofuzzy.dynamics.status import STATUS_NAMES

    tab = _Table(path, "")
    tab.require(["maneuver", "vector", "status"])
    tab.only(["maneuver", "vector", "status"], "one row per failed trajectory")
    seen: dict[tuple[int, int], int] = {}
    for row in tab.rows:
        m_name, v_name = tab.cell(row, "maneuver"), tab.cell(row, "vector")
        if m_name not in maneuvers:
            raise _fail(path, f"unknown maneuver {m_name!r} (not in maneuvers.csv)", column="maneuver", row=row[0])
        if v_name not in vectors:
            raise _fail(path, f"unknown vector {v_name!r} (not in vectors.csv)", column="vector", row=row[0])
        key = (maneuvers.index(m_name), vectors.index(v_name))
        if key in seen:
            raise _fail(path, f"duplicate trajectory {m_name}{_SEP}{v_name} (first at row {seen[key]})",
                        column="vector", row=row[0])
        seen[key] = row[0]
        text = tab.cell(row, "status")
        if text not in {str(c) for c in STATUS_NAMES}:
            raise _fail(path, f"unknown status {text!r} (valid: "
                        f"{', '.join(f'{c} {n}' for c, n in STATUS_NAMES.items())})", column="status", row=row[0])
        status[key] = int(text)
    return status


def _read_sidecar(folder: Path, maneuvers: list[str], kinds: list[str]) -> tuple[dict, dict, dict]:
    path = folder / "neurofuzzy.json"
    if not path.exists():
        return {}, {}, {}
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise _fail(path, f"not valid JSON ({e.msg}, column {e.colno})", row=e.lineno) from None
    except UnicodeDecodeError as e:
        raise _fail(path, f"not UTF-8 text ({e})") from None
    if not isinstance(d, dict) or d.get("format") != CSV_FORMAT_TAG:
        raise _fail(path, f"not a {CSV_FORMAT_TAG} file (its 'format' key must be {CSV_FORMAT_TAG!r})")
    if d.get("format_version") != CSV_FORMAT_VERSION:
        raise _fail(path, f"format version {d.get('format_version')!r}, this neurofuzzy reads {CSV_FORMAT_VERSION}")
    unknown = [k for k in d if k not in ("format", "format_version", "vehicle", "maneuvers", "info")]
    if unknown:
        raise _fail(path, f"unknown key {unknown[0]!r} (valid: format, format_version, vehicle, maneuvers, info)")
    parts = []
    for key in ("vehicle", "maneuvers", "info"):
        v = d.get(key, {})
        if not isinstance(v, dict):
            raise _fail(path, f"{key!r} must be a table, got {type(v).__name__}")
        parts.append(v)
    table = parts[1].get("maneuvers")
    if table is not None:
        given = [(m.get("name"), m.get("kind")) if isinstance(m, dict) else (None, None) for m in table]
        if given != list(zip(maneuvers, kinds)):
            raise _fail(path, f"the maneuver table names {given}, maneuvers.csv {list(zip(maneuvers, kinds))}")
    return parts[0], parts[1], parts[2]


def _quantities() -> dict[str, tuple[str, ...]]:
    """Each quantity's base name -> its accepted units (the first: the one the writer writes)."""
    q = {"time": ("s",)}
    for s, unit in _STATE_UNITS.items():
        q[s] = (unit,) + ((_DEGREES[unit],) if unit in _DEGREES else ())
    for c, unit in _CONTROL_UNITS.items():
        units = (unit,) + ((_DEGREES[unit],) if unit in _DEGREES else ())
        q[f"{c}_cmd"], q[c] = units, units
    return q


_QUANTITIES = _quantities()
_BASES = sorted(_QUANTITIES, key=len, reverse=True)


def _trajectory_columns(tab: _Table) -> tuple[dict[str, tuple[str, float]], bool]:
    """base -> (column, factor to SI) for every quantity the file gives; whether it gives the actuators."""
    found: dict[str, tuple[str, float]] = {}
    for name in tab.columns:
        base = next((b for b in _BASES if name == b or name.startswith(b + "_")), None)
        if base is None:
            continue
        units = _QUANTITIES[base]
        expected = " or ".join(repr(f"{base}_{u}") for u in units)
        if name == base:
            raise _fail(tab.path, f"no unit suffix (expected {expected})", column=name, row=tab.header_row)
        unit = name[len(base) + 1:]
        if unit not in units:
            if unit.lower() in _UNIT_WORDS or unit.lower() in units:
                raise _fail(tab.path, f"wrong unit suffix '_{unit}' (expected {expected})", column=name,
                            row=tab.header_row)
            continue  # another column of the log (u_ref, z_setpoint_m...): not read
        if base in found:
            raise _fail(tab.path, f"{base} is given twice (also as {found[base][0]!r})", column=name,
                        row=tab.header_row)
        found[base] = (name, math.pi / 180.0 if unit in _DEGREES.values() else 1.0)
    for base in ("time", *STATE_NAMES, *(f"{c}_cmd" for c in CONTROL_NAMES)):
        if base not in found:
            units = _QUANTITIES[base]
            also = f" (or {base}_{units[1]!s})" if len(units) > 1 else ""
            raise _fail(tab.path, f"missing column{also}", column=f"{base}_{units[0]}", row=tab.header_row)
    given = [c for c in CONTROL_NAMES if c in found]
    if given and len(given) < len(CONTROL_NAMES):
        c = next(c for c in CONTROL_NAMES if c not in found)
        raise _fail(tab.path, f"missing column (the actuator columns come all three or none; given: "
                    f"{[found[g][0] for g in given]})", column=f"{c}_{_CONTROL_UNITS[c]}", row=tab.header_row)
    return found, bool(given)


def _read_trajectory(path: Path) -> dict[str, Any]:
    """One file's time (list), states, commands, actuators (None: not given), checked within the file."""
    tab = _Table(path, "every maneuver of maneuvers.csv is flown by every vector of vectors.csv")
    found, has_act = _trajectory_columns(tab)
    rows = tab.rows
    time_col = found["time"][0]
    if len(rows) < 2:
        raise _fail(path, f"{len(rows)} data row(s): a trajectory needs at least two", column=time_col,
                    row=tab.header_row + len(rows) + 1)
    t = [tab.number(r, time_col) for r in rows]
    step = t[1] - t[0]
    for k in range(1, len(t)):
        d = t[k] - t[k - 1]
        if d <= 0:
            raise _fail(path, f"time {t[k]!r} is not after the previous row's {t[k - 1]!r}", column=time_col,
                        row=rows[k][0])
        if abs(d - step) > 1e-6 * step:
            raise _fail(path, f"time step {d!r} differs from the step {step!r} of the first rows (a fixed step is "
                        "needed)", column=time_col, row=rows[k][0])

    def block(bases: Sequence[str], n_rows: int) -> torch.Tensor:
        out = torch.empty(n_rows, len(bases), dtype=torch.float64)
        for j, base in enumerate(bases):
            col, factor = found[base]
            v = torch.tensor([tab.number(r, col) for r in rows[:n_rows]], dtype=torch.float64)
            out[:, j] = v * factor if factor != 1.0 else v
        return out

    return {"path": path, "t": t, "lines": [r[0] for r in rows], "header_row": tab.header_row,
            "time_column": time_col, "actuator_column": found["delta_r"][0] if has_act else actuator_columns()[0],
            "states": block(STATE_NAMES, len(rows)),
            "commands": block([f"{c}_cmd" for c in CONTROL_NAMES], len(rows) - 1),
            "actuators": block(CONTROL_NAMES, len(rows) - 1) if has_act else None}


def _check_alike(files: list[dict[str, Any]]) -> dict[str, Any]:
    """Every trajectory covers the same times and gives the actuators or not as the others: the reference file
    (the first of the most common length) is returned; the odd one out is named."""
    lengths = [len(f["t"]) for f in files]
    common = max(lengths, key=lambda n: (lengths.count(n), -lengths.index(n)))
    ref = files[lengths.index(common)]
    for f in files:
        t, t0 = f["t"], ref["t"]
        if len(t) != len(t0):
            row = f["lines"][len(t0)] if len(t) > len(t0) else f["lines"][-1] + 1
            raise _fail(f["path"], f"{len(t)} data rows, {ref['path'].name} and the others have {len(t0)} (every "
                        "trajectory covers the same times: a ragged length)", column=f["time_column"], row=row)
        tol = 1e-9 * (t0[1] - t0[0])
        for k, (a, b) in enumerate(zip(t, t0)):
            if abs(a - b) > tol:
                raise _fail(f["path"], f"time {a!r} differs from {b!r} at the same row of {ref['path'].name}",
                            column=f["time_column"], row=f["lines"][k])
    first = files[0]
    for f in files:
        if (f["actuators"] is None) != (first["actuators"] is None):
            raise _fail(f["path"], f"the actuator columns come in every file or in none ({first['path'].name} "
                        f"{'lacks' if first['actuators'] is None else 'has'} them)", column=f["actuator_column"],
                        row=f["header_row"])
    return ref


def read_csv_dataset(folder: str | os.PathLike) -> ManeuverSet:
    """The dataset in ``folder`` (see the module docstring for the format) as a float64 ManeuverSet, every file
    checked: a :class:`CsvDatasetError` names the first bad file, column and row. Nothing is written."""
    folder = Path(folder)
    if not folder.is_dir():
        raise _fail(folder, "no such folder (a CSV dataset is a folder: fuzzy.csv, vectors.csv, maneuvers.csv, "
                    f"{_TRAJECTORIES}/)")
    names, fuzzy = _read_fuzzy(folder)
    vector_ids, params, roles, nominal = _read_vectors(folder, names, fuzzy)
    maneuvers, kinds, closed = _read_maneuvers(folder)
    traj_dir = folder / _TRAJECTORIES
    if not traj_dir.is_dir():
        raise _fail(traj_dir, "missing folder (one file <maneuver>__<vector>.csv per trajectory)")
    for path in sorted(traj_dir.iterdir()):
        if path.suffix.lower() != ".csv":
            continue  # a README or a plot beside the trajectories
        m_name, sep, v_name = path.stem.partition(_SEP)
        if not sep:
            raise _fail(path, "file name is not <maneuver>__<vector>.csv")
        if m_name not in maneuvers:
            raise _fail(path, f"unknown maneuver {m_name!r} (file name; not in column 'maneuver' of maneuvers.csv)")
        if v_name not in vector_ids:
            raise _fail(path, f"unknown vector {v_name!r} (file name; not in column 'vector' of vectors.csv)")
        if path.suffix != ".csv":
            raise _fail(path, "file name must end in .csv (lower case)")
    status = _read_status(folder, maneuvers, vector_ids)
    vehicle, table, info = _read_sidecar(folder, maneuvers, kinds)

    files = [_read_trajectory(traj_dir / f"{m_name}{_SEP}{v_name}.csv") for m_name in maneuvers
             for v_name in vector_ids]
    ref = _check_alike(files)
    M, W = len(maneuvers), len(vector_ids)
    states = torch.stack([f["states"] for f in files]).reshape(M, W, *files[0]["states"].shape)
    commands = torch.stack([f["commands"] for f in files]).reshape(M, W, *files[0]["commands"].shape)
    with_act = files[0]["actuators"] is not None
    actuators = torch.stack([f["actuators"] for f in files]).reshape(commands.shape) if with_act else \
        torch.full(commands.shape, math.nan, dtype=torch.float64)
    info = {**info, "csv": {"folder": str(folder), "vectors": list(vector_ids), "closed_loop": closed,
                            "actuators": with_act}}
    return ManeuverSet(t=torch.tensor(ref["t"], dtype=torch.float64), states=states, actuators=actuators,
                       commands=commands, status=status, params=params, names=tuple(maneuvers), kinds=tuple(kinds),
                       fuzzy={"names": names, "lower": fuzzy[0].tolist(), "nominal": fuzzy[1].tolist(),
                              "upper": fuzzy[2].tolist()},
                       vehicle=vehicle, maneuvers=table, roles=roles, nominal_index=nominal, info=info)


# ------------------------------------------------------------------------------------------------------- writing
def _closed_loop(ms: ManeuverSet) -> list[bool | None]:
    given = ms.info.get("csv", {}).get("closed_loop") if isinstance(ms.info.get("csv"), dict) else None
    if given is not None and len(given) == ms.n_maneuvers:
        return list(given)
    from neurofuzzy.dynamics.library import KINDS

    return [KINDS[k].law is not None if k in KINDS else None for k in ms.kinds]


def _vector_ids(ms: ManeuverSet, vector_ids: Sequence[str] | None) -> list[str]:
    if vector_ids is None:
        csv_info = ms.info.get("csv")
        given = csv_info.get("vectors") if isinstance(csv_info, dict) else None
        vector_ids = given if given is not None and len(given) == ms.n_vectors else \
            [f"v{w}" for w in range(ms.n_vectors)]
    ids = list(vector_ids)
    if len(ids) != ms.n_vectors:
        raise ValueError(f"vector_ids must give one id per parameter vector ({ms.n_vectors}), got {len(ids)}")
    return ids


def _check_writable(ms: ManeuverSet, ids: list[str]) -> None:
    for what, values in (("maneuver name", ms.names), ("vector id", ids)):
        for v in values:
            if not isinstance(v, str) or not _ID.fullmatch(v):
                raise ValueError(f"{what} {v!r} cannot name a CSV file (letters, digits and '#.+=-' joined by "
                                 "single '_')")
        if len(set(values)) != len(values):
            raise ValueError(f"the {what}s must be unique, got {list(values)}")
    for name in ("t", "states", "commands", "params"):
        v = getattr(ms, name)
        if not bool(torch.isfinite(v).all()):
            raise ValueError(f"ManeuverSet.{name} holds non-finite values: the CSV format holds finite numbers only")
    act = ms.actuators
    if not (bool(torch.isfinite(act).all()) or bool(torch.isnan(act).all())):
        raise ValueError("ManeuverSet.actuators must be finite (or all NaN: not given)")
    names = list(ms.fuzzy["names"])
    if len(names) != ms.params.shape[1]:
        raise ValueError(f"ManeuverSet.fuzzy names {names} for {ms.params.shape[1]} parameter columns")
    for role in ms.roles:
        if not isinstance(role, str) or not _ID.fullmatch(role):
            raise ValueError(f"role {role!r} cannot be written (a word: nominal, vertex, grid, random...)")
    nominal = [w for w, r in enumerate(ms.roles) if r == "nominal"]
    if nominal != ([] if ms.nominal_index is None else [ms.nominal_index]):
        raise ValueError(f"the vectors of role 'nominal' {nominal} must be the nominal_index {ms.nominal_index}: "
                         "the reader takes the nominal vector from its role")
    lo, nom, hi = (torch.tensor([float(x) for x in ms.fuzzy[k]], dtype=torch.float64)
                   for k in ("lower", "nominal", "upper"))
    if not bool(((lo <= nom) & (nom <= hi)).all()):
        raise ValueError(f"ManeuverSet.fuzzy must hold lower <= nominal <= upper, got {ms.fuzzy}")
    tol = _REL * (1.0 + torch.maximum(lo.abs(), hi.abs()))
    outside = (ms.params < lo - tol) | (ms.params > hi + tol)
    if bool(outside.any()):
        w, i = (int(k) for k in outside.nonzero()[0])
        raise ValueError(f"parameter vector {w}: {names[i]} = {float(ms.params[w, i])!r} is outside its support "
                         f"[{float(lo[i])!r}, {float(hi[i])!r}]")


def _fmt(x: float) -> str:
    return repr(float(x))  # the shortest text that reads back to the same float64


def _write(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    with open(path, "x", newline="", encoding="utf-8") as f:  # "x": never replace a file
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def write_csv_dataset(ms: ManeuverSet, folder: str | os.PathLike, *,
                      vector_ids: Sequence[str] | None = None) -> Path:
    """Write ``ms`` in the CSV format (see the module docstring) into ``folder``, created if needed; an existing
    non-empty folder (or a file there) raises ``ValueError`` and is left as it is. ``vector_ids`` name the vectors
    (default: those of a set read from CSV, else ``v0``, ``v1``...). Returns the folder."""
    folder = Path(folder)
    if folder.exists():
        if not folder.is_dir():
            raise ValueError(f"{folder}: exists and is not a folder; the CSV dataset needs a new or empty folder")
        if any(folder.iterdir()):
            raise ValueError(f"{folder}: the folder is not empty; write the CSV dataset into a new or empty folder "
                             "(nothing was changed)")
    ids = _vector_ids(ms, vector_ids)
    _check_writable(ms, ids)
    csv_info = {k: v for k, v in ms.info.items() if k != "csv"}
    try:
        sidecar = json.dumps({"format": CSV_FORMAT_TAG, "format_version": CSV_FORMAT_VERSION,
                              "vehicle": ms.vehicle or {}, "maneuvers": ms.maneuvers or {}, "info": csv_info},
                             indent=1)
    except TypeError as e:
        raise ValueError(f"the ManeuverSet's vehicle, maneuvers or info cannot be written as JSON ({e})") from None

    names = list(ms.fuzzy["names"])
    folder.mkdir(parents=True, exist_ok=True)
    (folder / _TRAJECTORIES).mkdir()
    _write(folder / "fuzzy.csv", ("parameter", "lower", "nominal", "upper"),
           [(n, _fmt(lo), _fmt(nom), _fmt(hi)) for n, lo, nom, hi in
            zip(names, ms.fuzzy["lower"], ms.fuzzy["nominal"], ms.fuzzy["upper"])])
    _write(folder / "vectors.csv", ("vector", "role", *names),
           [(v, role, *map(_fmt, p)) for v, role, p in zip(ids, ms.roles, ms.params.tolist())])
    closed = _closed_loop(ms)
    _write(folder / "maneuvers.csv", ("maneuver", "kind", "closed_loop"),
           [(m, k, "" if c is None else str(bool(c)).lower()) for m, k, c in zip(ms.names, ms.kinds, closed)])
    failed = [(ms.names[m], ids[w], int(ms.status[m, w])) for m in range(ms.n_maneuvers)
              for w in range(ms.n_vectors) if int(ms.status[m, w]) != 0]
    if failed:
        _write(folder / "status.csv", ("maneuver", "vector", "status"), failed)
    with open(folder / "neurofuzzy.json", "x", encoding="utf-8") as f:
        f.write(sidecar + "\n")

    with_act = bool(torch.isfinite(ms.actuators).all())
    header = (TIME_COLUMN, *state_columns(), *command_columns(), *(actuator_columns() if with_act else ()))
    t = [_fmt(x) for x in ms.t.tolist()]
    for m, m_name in enumerate(ms.names):
        for w, v_name in enumerate(ids):
            x = ms.states[m, w].tolist()
            held = torch.cat([ms.commands[m, w], ms.commands[m, w, -1:]])  # the last row repeats the last interval
            if with_act:
                held = torch.cat([held, torch.cat([ms.actuators[m, w], ms.actuators[m, w, -1:]])], 1)
            _write(folder / _TRAJECTORIES / f"{m_name}{_SEP}{v_name}.csv", header,
                   ([tk, *map(_fmt, xk), *map(_fmt, ck)] for tk, xk, ck in zip(t, x, held.tolist())))
    return folder
