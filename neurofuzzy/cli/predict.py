"""``neurofuzzy predict``: roll an exported fuzzy predictor out over a maneuver given as a table of commands.

    neurofuzzy predict RUN_DIR|PREDICTOR.ts CONTROLS.csv [--x0 NAME=VALUE,...] [--p NAME=VALUE,...]
                       [--alpha A,...] --out PRED.csv

PREDICTOR.ts is the TorchScript predictor of ``neurofuzzy run`` or ``neurofuzzy export``; RUN_DIR a folder holding
one as predictor.ts. CONTROLS.csv has a header row naming ``time`` (s, strictly increasing from 0) and one column
per control of the predictor: the **commands** an autopilot or a planner issues (for REMUS ``delta_r`` and
``delta_s`` in rad, or ``delta_r_deg`` and ``delta_s_deg`` in degrees, and ``n`` in rpm), not the actuators'
positions: the actuators (saturation, lags) are inside the model. Then one row per time. A row's commands hold
until the next row's time (zero-order hold; the last row only ends the maneuver). A command beyond its actuator's
saturation (|delta| > delta_max, |n| > n_max at p) is saturated as the vehicle saturates it, and flagged: a warning
on stderr names the control, the first time and the number of model steps, and those rows are out of the
envelope. The predictor steps Δτ = its ``dt``: its command over step k is the exact mean of the held (saturated)
commands over [kΔτ, (k+1)Δτ), and the horizon is T = floor(t_last / Δτ) steps.

x0 is zero except for the states given by --x0 (the predictor's ``state_names``; for REMUS x, y, z, phi, theta,
psi, u, v, w, p, q, r: a vehicle at rest, u = 0, is most likely outside the training data). The actuator states
(actual_delta_r, actual_delta_s, actual_n) are given all three or none: without them the actuators start at the
first command, saturated (a vehicle trimmed on it). p is the nominal vector p0 except for the parameters given by
--p; a p outside the fuzzy support (where the model was identified) is computed and warned about on stderr.

Where the predictor's folder also holds ``predictor_compiled.so`` (a run whose selected model is the
physics-structured one without rules), the rollouts run on it: the same model compiled (checked here against
predictor.ts on a short rollout), a small fraction of the time.

PRED.csv: ``time``, then every state of the rollout at p, the actuator states included; with --alpha,
``<state>_lo_a<α>`` and ``<state>_hi_a<α>`` for each level (the α-level tube of the fuzzy parameter vector: it does
not depend on --p); then ``in_envelope`` (1/0) when the predictor carries its training envelope: row k checks x_k
with the command of step k, the last row x_T with the last step's command; 0 also where a command is saturated.
A warning on stderr says when and in what the maneuver leaves the envelope.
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
    m = _with_compiled(_load_predictor(args.predictor), args.predictor)
    x0, p = _start(m, args.x0, args.p)
    alphas = _alphas(args.alpha)
    t, held = _read_controls(args.controls, list(m.control_names))
    dt = float(m.dt)
    steps = _horizon(float(t[-1]), dt)
    with torch.no_grad():
        limits = m.actuator_limits(p)[0].numpy()  # (control,)
    u_steps, saturated = _saturate(t, held, limits, dt, steps)  # (time, control) each
    _warn_saturation(m, t, held, limits, saturated, dt, steps)
    _warn_support(m, p)
    u = torch.as_tensor(u_steps, dtype=x0.dtype).unsqueeze(0)  # (batch, time, control)
    with torch.no_grad():
        names, columns = _prediction(m, x0, u, p, alphas, saturated)
    _write_table(out, names, columns)
    tube = f", α-tube at {', '.join(f'{a:g}' for a in alphas)}" if alphas else ""
    if isinstance(m, _CompiledRollouts):
        tube += ", rollouts on predictor_compiled.so"
    print(f"wrote {out}: {steps} steps of Δτ = {dt:g} s to t = {float(columns[0][-1]):g} s, "
          f"{len(m.state_names)} states{tube}")
    return 0


def _start(m, x0_text: str, p_text: str):
    """x0 (batch, state), or (batch, state − actuator) when --x0 names no actuator state: zeros but for --x0;
    p (batch, param): the nominal p0 but for --p; the predictor's dtype."""
    import torch

    states, params = list(m.state_names), list(m.param_names)
    actuators = list(m.actuator_state_names)
    given = _assignments(x0_text, states, "--x0", "state")
    named = [a for a in actuators if a in given]
    if named and len(named) != len(actuators):
        raise ValueError(f"--x0: give all of the actuator states {', '.join(actuators)} or none (then the "
                         f"actuators start at the first command, saturated); got only {', '.join(named)}")
    n = len(states) if named else len(states) - len(actuators)
    x0 = torch.zeros(1, n, dtype=m.fuzzy_nominal.dtype)
    for name, v in given.items():
        x0[0, states.index(name)] = v
    p = m.fuzzy_nominal.detach().clone().reshape(1, -1)
    for name, v in _assignments(p_text, params, "--p", "parameter").items():
        p[0, params.index(name)] = v
    return x0, p


def _prediction(m, x0, u, p, alphas: Sequence[float], saturated):
    """The output table's names and 1-D columns: time, the rollout, the α-tube, in_envelope (when there is one);
    ``saturated`` (time, control) the steps whose commands were saturated."""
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
    inside = _envelope_column(m, traj, u, p, saturated, columns[0], states + list(m.control_names))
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


class _CompiledRollouts:
    """The TorchScript predictor ``m`` whose rollouts (the main one and the α-tube's) run on the compiled predictor
    the run wrote beside it (the same model: checked here on a short rollout); everything else is ``m``'s."""

    def __init__(self, m, fast) -> None:
        self.m, self.fast = m, fast

    def __getattr__(self, name: str):
        return getattr(self.m, name)

    def rollout(self, x0, u, p):
        return self.fast.rollout(x0, u, p).to(x0.dtype)

    def alpha_tube(self, x0, u, alphas):
        """As ``FuzzyPredictor.alpha_tube``: every point of each α-cut box flown, the envelopes nested."""
        from neurofuzzy.export.predictor import alpha_tube_inputs, alpha_tube_of

        pts = self.m.alpha_points(alphas)  # (alpha, points, param)
        xb, ub, p = alpha_tube_inputs(pts, x0, u)
        return alpha_tube_of(self.rollout(xb, ub, p), x0.shape[0], pts, alphas)


def _with_compiled(m, text: str):
    """``m`` with its rollouts on ``predictor_compiled.so`` when the run folder (or the predictor's folder) holds
    one for the same parameters and Δτ that reproduces ``m`` on a short rollout (1e-9 relative); else ``m``."""
    import torch

    from neurofuzzy.export.compiled import load_compiled_predictor
    from neurofuzzy.pipeline.files import RUN_FILES

    path = Path(text)
    lib = (path if path.is_dir() else path.parent) / RUN_FILES["compiled"]
    if not lib.is_file() or m.fuzzy_nominal.dtype != torch.float64:
        return m
    try:
        fast = load_compiled_predictor(lib)
    except (OSError, ValueError):
        return m
    if list(fast.param_names) != list(m.param_names) or abs(fast.dt - float(m.dt)) > 1e-12:
        return m
    x0 = torch.zeros(2, 12, dtype=torch.float64)
    x0[:, 2], x0[:, 6] = 10.0, 1.3
    u = torch.tensor([[0.1, -0.05, 1100.0]], dtype=torch.float64).expand(2, 3, 3).contiguous()
    p = m.fuzzy_nominal.reshape(1, -1).expand(2, -1).contiguous()
    with torch.no_grad():
        ref, got = m.rollout(x0, u, p), fast.rollout(x0, u, p)
    if not bool(((got - ref).abs() <= 1e-9 * (1.0 + ref.abs())).all()):
        return m
    return _CompiledRollouts(m, fast)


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
    if int(getattr(m, "format_version", 1)) < 2 or not hasattr(m, "actuator_limits"):
        raise ValueError(f"{path} is a predictor of format 1, which takes the actuators' positions, not the "
                         "commands that predict reads; run `neurofuzzy run` again for a predictor of the commands")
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
    """The unit check: an angle in a rad column above ANGLE_LIMIT_RAD is taken for degrees. (A command beyond its
    saturation is no error: the model saturates it, and predict warns.)"""
    import numpy as np

    if _is_angle(name) and not degrees and bool((np.abs(v) > ANGLE_LIMIT_RAD).any()):
        k = int(np.argmax(np.abs(v) > ANGLE_LIMIT_RAD))
        raise ValueError(f"{path}, line {lines[k]}: {name} = {v[k]:g} rad looks like degrees (|{name}| > "
                         f"{ANGLE_LIMIT_RAD:g} rad); name the column {name}_deg for degrees")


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


def _saturate(t, held, limits, dt: float, steps: int):
    """The commands as the vehicle takes them: each held row saturated (clip to ±limits), then averaged over each
    model step (and clipped again: the mean of clipped values is inside, up to rounding); with the steps where a
    held command lies beyond its saturation for any part of the step. -> (steps, control) float and bool."""
    import numpy as np

    beyond = np.abs(held) > limits  # (rows, control); the last row only ends the maneuver
    u = np.clip(_average_over_steps(t, np.clip(held, -limits, limits), dt, steps), -limits, limits)
    return u, _average_over_steps(t, beyond.astype(np.float64), dt, steps) > 0


UNITS = {"delta_r": "rad", "delta_s": "rad", "n": "rpm"}


def _warn_saturation(m, t, held, limits, saturated, dt: float, steps: int) -> None:
    """One warning line per command that lies beyond its saturation within the horizon."""
    import numpy as np

    held_rows = t[:-1] < steps * dt - STEP_TOLERANCE * dt  # (rows - 1,): rows that hold within the horizon
    for j, name in enumerate(m.control_names):
        bad = held_rows & (np.abs(held[:-1, j]) > limits[j])
        if not bad.any():
            continue
        unit = f" {UNITS[name]}" if name in UNITS else ""
        first = int(np.argmax(bad))
        worst = float(held[:-1, j][bad][np.argmax(np.abs(held[:-1, j][bad]))])
        print(f"neurofuzzy predict: warning: the command {name} lies beyond its saturation ±{limits[j]:g}{unit} "
              f"from t = {t[first]:g} s ({int(saturated[:, j].sum())} of {steps} model steps, at most {worst:g}"
              f"{unit}); the model saturates it as the vehicle does", file=sys.stderr)


def _warn_support(m, p) -> None:
    """A warning line when p lies outside the fuzzy support (computed all the same)."""
    if not hasattr(m, "support_violations"):
        return
    out = m.support_violations(p)[0].tolist()  # (param,)
    if not any(out):
        return
    lo, hi = m.fuzzy_lower.tolist(), m.fuzzy_upper.tolist()
    which = ", ".join(f"{n} = {float(p[0, i]):g} (support [{lo[i]:g}, {hi[i]:g}])"
                      for i, n in enumerate(m.param_names) if out[i])
    print(f"neurofuzzy predict: warning: p lies outside the fuzzy support the model was identified on: {which}; "
          "the prediction extrapolates", file=sys.stderr)


def _envelope_column(m, traj, u, p, saturated, time, names: Sequence[str]):
    """(time + 1,) bool of in_envelope (0 also where a command was saturated), or None when the predictor carries
    no envelope; warns on stderr."""
    import numpy as np
    import torch

    if not hasattr(m, "in_envelope") or not bool(getattr(m, "has_envelope", True)):
        print("neurofuzzy predict: note: the predictor carries no training envelope; no in_envelope column",
              file=sys.stderr)
        return None
    u_rows = torch.cat([u, u[:, -1:]], dim=1)  # (batch, time + 1, control): the last state with the last command
    sat_rows = np.concatenate([saturated, saturated[-1:]]).any(axis=1)  # (time + 1,)
    inside = m.in_envelope(traj, u_rows, 0.0, p)[0].numpy() & ~sat_rows  # (time + 1,)
    if not inside.all():
        first = int((~inside).argmax())
        out = m.envelope_violations(traj, u_rows, 0.0, p)[0].any(dim=0).numpy()  # (state + control,)
        out[len(names) - saturated.shape[1]:] |= saturated.any(axis=0)
        which = "; out of range: " + ", ".join(n for n, o in zip(names, out.tolist()) if o)
        print(f"neurofuzzy predict: warning: the maneuver leaves the training envelope at t = {time[first]:g} s "
              f"({int((~inside).sum())} of {len(inside)} time points{which})", file=sys.stderr)
    return inside


def _write_table(out: Path, names: Sequence[str], columns: Sequence) -> None:
    """1-D numpy columns as CSV with a header row, written atomically; a numpy scalar's ``str`` is the shortest
    text that reads back to it in its own dtype (1.3 for a float32 1.3, not 1.2999999523162842)."""
    from neurofuzzy.utils import atomic_write_bytes

    lines = [",".join(names)] + [",".join(str(v) for v in row) for row in zip(*columns)]
    atomic_write_bytes(out, ("\n".join(lines) + "\n").encode())
