"""``neurofuzzy predict``: roll an exported fuzzy predictor out over a maneuver given as a table of controls.

    neurofuzzy predict RUN_DIR|PREDICTOR.ts CONTROLS.csv [--x0 NAME=VALUE,...] [--p NAME=VALUE,...]
                       [--alpha A,...] --out PRED.csv

PREDICTOR.ts is the TorchScript predictor of ``neurofuzzy run`` or ``neurofuzzy export``; RUN_DIR a folder holding
one as predictor.ts. CONTROLS.csv has a header row naming ``time`` (s, strictly increasing from 0) and one column
per control of the predictor (for REMUS ``delta_r`` and ``delta_s`` in rad, or ``delta_r_deg`` and ``delta_s_deg``
in degrees, and ``n`` in rpm), then one row per time. A row's controls hold until the next row's time (zero-order
hold; the last row only ends the maneuver). The predictor steps Δτ = its ``dt``: its control over step k is the
exact mean of the held controls over [kΔτ, (k+1)Δτ), and the horizon is T = floor(t_last / Δτ) steps.

x0 is zero except for the states given by --x0 (the predictor's ``state_names``; for REMUS x, y, z, phi, theta,
psi, u, v, w, p, q, r: a vehicle at rest, u = 0, is most likely outside the training data); p is the nominal
vector p0 except for the parameters given by --p.

PRED.csv: ``time``, then every state of the rollout at p; with --alpha, ``<state>_lo_a<α>`` and ``<state>_hi_a<α>``
for each level (the α-level tube of the fuzzy parameter vector: it does not depend on --p); then ``in_envelope``
(1/0) when the predictor carries its training envelope: row k checks x_k with the control of step k, the last row
x_T with the last step's control. A warning on stderr says when and in what the maneuver leaves the envelope.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

__all__ = ["register", "run"]

ANGLE_LIMIT_RAD = 0.6  # |δ| above this in a rad column is taken for degrees (the fins saturate at 15° = 0.26 rad)
STEP_TOLERANCE = 1e-9  # t_last / Δτ within this of an integer counts as that many whole steps


def register(subparsers) -> None:
    p = subparsers.add_parser("predict", help="roll an exported fuzzy predictor out over a table of controls",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("predictor", metavar="RUN_DIR|PREDICTOR.ts", help="predictor.ts, or a run folder holding it")
    p.add_argument("controls", metavar="CONTROLS.csv", help="time, then one column per control (header row)")
    p.add_argument("--x0", default="", metavar="NAME=VALUE,...", help="initial states (others 0), e.g. z=10,u=1.3")
    p.add_argument("--p", default="", metavar="NAME=VALUE,...", help="parameter values (others nominal)")
    p.add_argument("--alpha", default="", metavar="A,...", help="α levels of the tube to add, e.g. 0,0.5,1")
    p.add_argument("--out", required=True, metavar="PRED.csv", help="output table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.out, example="pred.csv")

    import torch

    out = _out_path(args.out)
    m = _load_predictor(args.predictor)
    x0, p = _start(m, args.x0, args.p)
    alphas = _alphas(args.alpha)
    t, held = _read_controls(args.controls, list(m.control_names))
    dt = float(m.dt)
    steps = _horizon(float(t[-1]), dt)
    u = torch.as_tensor(_average_over_steps(t, held, dt, steps), dtype=x0.dtype).unsqueeze(0)  # (batch, time, control)
    with torch.no_grad():
        names, columns = _prediction(m, x0, u, p, alphas)
    _write_table(out, names, columns)
    tube = f", α-tube at {', '.join(f'{a:g}' for a in alphas)}" if alphas else ""
    print(f"wrote {out}: {steps} steps of Δτ = {dt:g} s to t = {float(columns[0][-1]):g} s, "
          f"{len(m.state_names)} states{tube}")
    return 0


def _start(m, x0_text: str, p_text: str):
    """x0 (batch, state): zeros but for --x0; p (batch, param): the nominal p0 but for --p; the predictor's dtype."""
    import torch

    states, params = list(m.state_names), list(m.param_names)
    x0 = torch.zeros(1, len(states), dtype=m.fuzzy_nominal.dtype)
    for name, v in _assignments(x0_text, states, "--x0", "state").items():
        x0[0, states.index(name)] = v
    p = m.fuzzy_nominal.detach().clone().reshape(1, -1)
    for name, v in _assignments(p_text, params, "--p", "parameter").items():
        p[0, params.index(name)] = v
    return x0, p


def _prediction(m, x0, u, p, alphas: Sequence[float]):
    """The output table's names and 1-D columns: time, the rollout, the α-tube, in_envelope (when there is one)."""
    import numpy as np
    import torch

    states = list(m.state_names)
    traj = m.rollout(x0, u, p)  # (batch, time + 1, state)
    names = ["time", *states]
    columns = [np.round(float(m.dt) * np.arange(u.shape[1] + 1), 12)]  # (time + 1,)
    columns += list(traj[0].numpy().T)  # in the predictor's dtype: written with its shortest digits
    if alphas:
        lo, hi = m.alpha_tube(x0, u, torch.tensor(alphas, dtype=x0.dtype))  # (batch, alpha, time + 1, state)
        for i, a in enumerate(alphas):
            for j, s in enumerate(states):
                names += [f"{s}_lo_a{a:g}", f"{s}_hi_a{a:g}"]
                columns += [lo[0, i, :, j].numpy(), hi[0, i, :, j].numpy()]
    inside = _envelope_column(m, traj, u, columns[0], states + list(m.control_names))
    if inside is not None:
        names.append("in_envelope")
        columns.append(inside.astype(np.int64))
    return names, columns


def _out_path(text: str) -> Path:
    """--out, checked before any work: not a folder, in an existing writable folder."""
    out = Path(text)
    parent = out.parent if str(out.parent) else Path(".")
    if out.is_dir():
        raise ValueError(f"--out {out} is a folder; give a file name, e.g. {out / 'pred.csv'}")
    if not parent.is_dir():
        raise ValueError(f"--out {out}: {parent} is not an existing folder")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--out {out}: folder {parent} is not writable")
    return out


def _load_predictor(text: str):
    """A fuzzy predictor from predictor.ts or from a run folder holding one (content hash checked)."""
    from neurofuzzy.export import load_predictor

    path = Path(text)
    if path.is_dir():
        if not (path / "predictor.ts").is_file():
            raise ValueError(f"{path} is a folder without predictor.ts; give a run folder or the predictor file")
        path = path / "predictor.ts"
    elif not path.exists():
        raise ValueError(f"{path} does not exist; give predictor.ts or the run folder holding it")
    elif path.suffix.lower() != ".ts":
        raise ValueError(f"{path}: predict needs the TorchScript predictor (.ts, with rollout and alpha_tube); "
                         "give predictor.ts or the run folder holding it")
    m, _ = load_predictor(path)
    missing = [a for a in ("rollout", "alpha_tube", "state_names", "control_names", "param_names", "dt",
                           "fuzzy_nominal") if not hasattr(m, a)]
    if missing:
        raise ValueError(f"{path} is TorchScript but not a neurofuzzy fuzzy predictor (no {', '.join(missing)}); "
                         "give the predictor.ts of 'neurofuzzy run' or 'neurofuzzy export'")
    return m


def _assignments(text: str, names: Sequence[str], option: str, noun: str) -> Dict[str, float]:
    """``NAME=VALUE,...`` -> {name: value}; each name one of ``names``, given once, with a finite value."""
    out: Dict[str, float] = {}
    for item in (s.strip() for s in text.split(",") if s.strip()):
        name, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not name:
            raise ValueError(f"{option}: {item!r} is not NAME=VALUE (e.g. {option} {(names or ['NAME'])[0]}=1.0)")
        if name not in names:
            raise ValueError(f"{option}: unknown {noun} {name!r}; the predictor's {noun}s are "
                             f"{', '.join(names) or '(none)'}")
        if name in out:
            raise ValueError(f"{option}: {name!r} given twice")
        out[name] = _number(value, f"{option} {name}")
    return out


def _alphas(text: str) -> List[float]:
    """--alpha ``0,0.5,1`` -> distinct levels in [0, 1] (empty: no tube)."""
    levels = [_number(s.strip(), "--alpha") for s in text.split(",") if s.strip()]
    bad = [a for a in levels if not 0.0 <= a <= 1.0]
    if bad:
        raise ValueError(f"--alpha levels must lie in [0, 1], got {bad[0]:g}")
    if len({f"{a:g}" for a in levels}) != len(levels):
        raise ValueError(f"--alpha levels must be distinct, got {text}")
    return levels


def _number(text: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{where}: {text!r} is not a finite number")
    return v


def _read_controls(path: str, controls: Sequence[str]):
    """CONTROLS.csv -> time (rows,) and controls (rows, control) in ``controls`` order, angles in rad, checked."""
    import numpy as np

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{path}: {'a folder' if p.is_dir() else 'no such file'}; give the controls table (.csv)")
    try:
        with open(p, newline="", encoding="utf-8-sig") as fh:  # -sig: a spreadsheet's byte-order mark is no name
            rows = [(i, [c.strip() for c in r]) for i, r in enumerate(csv.reader(fh), start=1)
                    if any(c.strip() for c in r)]  # (line, cells), blank lines left out
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not UTF-8 text; give the controls table as .csv") from None
    expected = "expected columns: time, " + ", ".join(f"{c} (or {c}_deg)" if _is_angle(c) else c for c in controls)
    if not rows:
        raise ValueError(f"{path} is empty; {expected}")
    index = _column_index(path, rows[0][1], controls, expected)
    data = np.empty((len(rows) - 1, len(rows[0][1])))  # (rows, columns)
    for k, (line, cells) in enumerate(rows[1:]):
        if len(cells) != len(rows[0][1]):
            raise ValueError(f"{path}, line {line}: {len(cells)} values for {len(rows[0][1])} columns")
        for j, cell in enumerate(cells):
            data[k, j] = _number(cell, f"{path}, line {line}, column {rows[0][1][j]!r}")
    lines = [line for line, _ in rows[1:]]
    t = data[:, index["time"][0]]
    _check_time(path, t, lines)
    u = np.stack([data[:, index[c][0]] * (math.pi / 180.0 if index[c][1] else 1.0) for c in controls], axis=1)
    for c in controls:
        _check_control(path, c, data[:, index[c][0]], index[c][1], lines)
    return t, u


def _is_angle(name: str) -> bool:
    return name.startswith("delta")


def _column_index(path: str, header: List[str], controls: Sequence[str], expected: str
                  ) -> Dict[str, Tuple[int, bool]]:
    """{"time" or control: (column, in degrees)} from the header, or a one-line error naming the bad columns."""
    if header and all(_is_float(h) for h in header):
        raise ValueError(f"{path} has no header row; {expected}")
    allowed = {"time": ("time", False)}
    for c in controls:
        allowed[c] = (c, False)
        if _is_angle(c):
            allowed[f"{c}_deg"] = (c, True)
    dup = sorted({h for h in header if header.count(h) > 1})
    unknown = [h for h in header if h not in allowed]
    if dup or unknown:
        what = f"duplicate column(s) {', '.join(dup)}" if dup else f"unknown column(s) {', '.join(unknown)}"
        raise ValueError(f"{path}: {what}; {expected}")
    index: Dict[str, Tuple[int, bool]] = {}
    for j, h in enumerate(header):
        key, deg = allowed[h]
        if key in index:
            raise ValueError(f"{path}: both {key} and {key}_deg given; give one of them")
        index[key] = (j, deg)
    missing = [k for k in ["time", *controls] if k not in index]
    if missing:
        raise ValueError(f"{path}: missing column(s) {', '.join(missing)}; {expected}")
    return index


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_time(path: str, t, lines: Sequence[int]) -> None:
    if len(t) < 2:
        raise ValueError(f"{path}: need at least 2 rows (the maneuver from time 0 to its end), got {len(t)}")
    if t[0] != 0.0:
        raise ValueError(f"{path}: time must start at 0, got {t[0]:g} (line {lines[0]})")
    for k in range(1, len(t)):
        if not t[k] > t[k - 1]:
            raise ValueError(f"{path}: time must be strictly increasing; line {lines[k]} has {t[k]:g} after "
                             f"{t[k - 1]:g}")


def _check_control(path: str, name: str, v, degrees: bool, lines: Sequence[int]) -> None:
    """Unit checks: an angle in a rad column above ANGLE_LIMIT_RAD, a propeller speed beyond its saturation."""
    import numpy as np

    from neurofuzzy.dynamics.coefficients import REMUS100_DEFAULTS

    if _is_angle(name) and not degrees and bool((np.abs(v) > ANGLE_LIMIT_RAD).any()):
        k = int(np.argmax(np.abs(v) > ANGLE_LIMIT_RAD))
        raise ValueError(f"{path}, line {lines[k]}: {name} = {v[k]:g} rad looks like degrees (|{name}| > "
                         f"{ANGLE_LIMIT_RAD:g} rad); name the column {name}_deg for degrees")
    n_max = REMUS100_DEFAULTS["n_max"]
    if name == "n" and bool((np.abs(v) > n_max).any()):
        k = int(np.argmax(np.abs(v) > n_max))
        raise ValueError(f"{path}, line {lines[k]}: n = {v[k]:g} rpm is outside [-{n_max:g}, {n_max:g}] rpm "
                         "(the propeller's saturation)")


def _horizon(t_last: float, dt: float) -> int:
    steps = math.floor(t_last / dt + STEP_TOLERANCE)
    if steps < 1:
        raise ValueError(f"the maneuver lasts {t_last:g} s, shorter than one model step of {dt:g} s")
    return steps


def _average_over_steps(t, u, dt: float, steps: int):
    """Exact means of the zero-order-held controls over each model step [kΔτ, (k+1)Δτ), k < ``steps``.

    u (rows, control) holds from t[i] until t[i+1]; its integral U(τ) = ∫_0^τ u is piecewise linear, so the mean
    over a step is (U((k+1)Δτ) − U(kΔτ)) / Δτ. -> (steps, control).
    """
    import numpy as np

    held = np.diff(t)[:, None] * u[:-1]  # (rows - 1, control): the integral over each hold
    at_rows = np.concatenate([np.zeros((1, u.shape[1])), np.cumsum(held, axis=0)])  # (rows, control): U(t_i)
    edges = dt * np.arange(steps + 1)  # (steps + 1,)
    i = np.clip(np.searchsorted(t, edges, side="right") - 1, 0, len(t) - 2)  # the hold each edge lies in
    integral = at_rows[i] + u[i] * (edges - t[i])[:, None]  # (steps + 1, control): U at the step edges
    return np.diff(integral, axis=0) / dt


def _envelope_column(m, traj, u, time, names: Sequence[str]):
    """(time + 1,) bool of in_envelope, or None when the predictor carries no envelope; warns on stderr."""
    import torch

    if not hasattr(m, "in_envelope") or not bool(getattr(m, "has_envelope", True)):
        print("neurofuzzy predict: note: the predictor carries no training envelope; no in_envelope column",
              file=sys.stderr)
        return None
    u_rows = torch.cat([u, u[:, -1:]], dim=1)  # (batch, time + 1, control): the last state with the last control
    inside = m.in_envelope(traj, u_rows)[0].numpy()  # (time + 1,)
    if not inside.all():
        first = int((~inside).argmax())
        which = ""
        if hasattr(m, "envelope_violations"):
            out = m.envelope_violations(traj, u_rows)[0].any(dim=0).tolist()  # (state + control,)
            which = "; out of range: " + ", ".join(n for n, o in zip(names, out) if o)
        print(f"neurofuzzy predict: warning: the maneuver leaves the training envelope at t = {time[first]:g} s "
              f"({int((~inside).sum())} of {len(inside)} time points{which})", file=sys.stderr)
    return inside


def _write_table(out: Path, names: Sequence[str], columns: Sequence) -> None:
    """1-D numpy columns as CSV with a header row, written atomically; a numpy scalar's ``str`` is the shortest
    text that reads back to it in its own dtype (1.3 for a float32 1.3, not 1.2999999523162842)."""
    from neurofuzzy.utils import atomic_write_bytes

    lines = [",".join(names)] + [",".join(str(v) for v in row) for row in zip(*columns)]
    atomic_write_bytes(out, ("\n".join(lines) + "\n").encode())
