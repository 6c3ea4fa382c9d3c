"""A second vehicle that neurofuzzy does not model, written by a "foreign simulator" in neurofuzzy's CSV format.

    truth = write_second_vehicle(Path("out/second"), seed=0)   # root/train, holdout_vectors, validation, test
    python tests/data/second_vehicle.py OUTDIR [--seed N]

Independent on purpose: numpy and the standard library only (no neurofuzzy, no torch), its own plant, its own
integrator and its own CSV writer following the documented format (neurofuzzy/data/csv_format.py's docstring:
fuzzy.csv, vectors.csv, maneuvers.csv, trajectories/<maneuver>__<vector>.csv with unit-suffixed columns).

The plant: a 2.2 m, 75 kg torpedo-shaped AUV (not REMUS 100: 1.6 m, 30 kg), cruising at about 2 m/s. State
η = (x, y, z, φ, θ, ψ) (earth frame, z down; zyx Euler angles), ν = (u, v, w, p, q, r) (body frame),
η̇ = J(η) ν. Neutrally buoyant (W = B = m g), the centre of gravity z_g below the centre of buoyancy. With
q_f = ½ ρ S_fin C_L u|u| (fin dynamic pressure × area × lift slope), F_y = q_f δ_r, F_z = −q_f δ_s at x_fin < 0:

    (m + a_u) u̇ = k_T n|n| − ½ ρ A C_d u|u|                                 surge: thrust ∝ n|n|, quadratic drag
    (m + a_v) v̇ = −Y_v u v − Y_vv v|v| + (Y_r − m) u r + F_y                 sway
    (I_z + a_r) ṙ = N_v u v − N_r u r − N_rr r|r| + x_fin F_y                yaw
    (m + a_w) ẇ = −Y_v u w − Y_vv w|w| + (m − Y_r) u q + F_z                 heave (axisymmetric: sway's terms)
    (I_y + a_q) q̇ = −N_v u w − N_r u q − N_rr q|q| − z_g W sin θ − x_fin F_z   pitch, restoring ∝ z_g sin θ
    (I_x + a_p) ṗ = −K_p p − K_pp p|p| − z_g W sin φ cos θ + z_g m u r + k_Q n|n|   roll, lightly damped

Actuators: first-order lags of the saturated commands, δ̇ = (sat(δ_cmd, ±delta_max) − δ) / T_delta for the rudder
and the stern plane, ṅ = (sat(n_cmd, ±n_max) − n) / T_n for the propeller (rpm). Every command is held over one
record interval of 0.1 s (a closed-loop law samples the state there); RK4 at h = 0.02 s integrates the 12 states,
the 3 actuators and their 3 integrals (whose differences give each interval's actuator mean, the format's
actuator columns). Three fuzzy parameters, triangular ⟨lower, nominal, upper⟩: C_d, z_g, C_L.

The splits (as neurofuzzy's run makes them): train = 6 maneuvers of 6 kinds (the zigzag and the depth-heading
autopilot closed loop) × a 3 × 2 × 2 grid over the supports and the nominal (13 vectors); holdout_vectors = the training
maneuvers × the nominal and 4 uniform draws; validation and test = 3 other maneuvers each × the nominal, the 8
vertices and one draw (10 vectors). 40 s each, recorded every 0.1 s; all 168 trajectories are flown in one
batched simulation (about a second; writing the 20 MB of CSV takes about as long).

:func:`write_second_vehicle` returns the known truth as a plain dict of floats, lists and numpy arrays:
``vehicle`` (its coefficients, the length ``L``), ``actuators`` (T_delta, T_n, delta_max, n_max), ``fuzzy``
(name -> (lower, nominal, upper), in column order), ``record_step``, ``step``, ``duration``, ``seed`` and
``splits``: per split its ``folder``, ``t`` (time,), ``vectors`` (ids), ``roles``, ``nominal_index``, ``params``
(vector, param), ``maneuvers`` (name, kind, closed_loop, x0 of each), ``states`` (maneuver, vector, time, 12),
``commands`` and ``actuators`` (maneuver, vector, time - 1, 3), exactly as written; and the figures a run on the
data can be checked against: ``spread`` (maneuver -> state -> the largest |x_w(t) − x_nominal(t)| over the vectors
and times: the inclusion's spread) and ``steady_turns`` (turning-circle maneuver -> per vector the steady turn at
its final rudder and rpm, solved from the equations above with ν̇ = 0: u, v, w, φ, θ, the heading rate ψ̇, r and
the radius of the horizontal circle).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import sys
from pathlib import Path

import numpy as np

STATES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
UNITS = ("m", "m", "m", "rad", "rad", "rad", "mps", "mps", "mps", "radps", "radps", "radps")
CONTROLS = ("delta_r", "delta_s", "n")
CONTROL_UNITS = ("rad", "rad", "rpm")
RHO, G = 1025.0, 9.81
VEHICLE = {"name": "second_auv", "L": 2.2, "D": 0.24, "m": 75.0, "a_u": 4.0, "a_v": 65.0, "a_w": 65.0,
           "I_x": 0.6, "a_p": 0.2, "I_y": 30.0, "a_q": 14.0, "I_z": 30.0, "a_r": 14.0, "S_fin": 0.012,
           "x_fin": -0.99, "k_T": 1.25e-5, "k_Q": 1.0e-7, "Y_v": 60.0, "Y_vv": 300.0, "Y_r": 20.0, "N_v": 20.0,
           "N_r": 40.0, "N_rr": 150.0, "K_p": 0.6, "K_pp": 2.0}
ACTUATORS = {"T_delta": 0.2, "T_n": 0.8, "delta_max": 0.35, "n_max": 1600.0}
FUZZY = {"C_d": (0.25, 0.3, 0.38), "z_g": (0.02, 0.025, 0.032), "C_L": (2.6, 3.0, 3.3)}
RECORD_STEP, SUBSTEPS, DURATION = 0.1, 5, 40.0  # recorded every 0.1 s, RK4 at h = 0.02 s, 40 s maneuvers
SPLITS = ("train", "holdout_vectors", "validation", "test")
DEG = math.pi / 180.0


# ----------------------------------------------------------------------------------------------------- the plant
def rhs(X: np.ndarray, cmd: np.ndarray, p: dict) -> np.ndarray:
    """dX/dt of X = [η (6), ν (6), actuators (3), their integrals (3)], (rows, 18); ``cmd`` (rows, 3) saturated;
    ``p`` the fuzzy parameters, each (rows,)."""
    V, A = VEHICLE, ACTUATORS
    _, _, _, phi, th, psi, u, v, w, pr, q, r = X[:, :12].T
    rudder, stern, n = X[:, 12:15].T  # the actuators' positions
    m, W = V["m"], V["m"] * G
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    area = math.pi * V["D"] ** 2 / 4.0
    q_fin = 0.5 * RHO * V["S_fin"] * p["C_L"] * u * np.abs(u)
    fy, fz = q_fin * rudder, -q_fin * stern
    zgW = p["z_g"] * W
    du = (V["k_T"] * n * np.abs(n) - 0.5 * RHO * area * p["C_d"] * u * np.abs(u)) / (m + V["a_u"])
    dv = (-V["Y_v"] * u * v - V["Y_vv"] * v * np.abs(v) + (V["Y_r"] - m) * u * r + fy) / (m + V["a_v"])
    dw = (-V["Y_v"] * u * w - V["Y_vv"] * w * np.abs(w) + (m - V["Y_r"]) * u * q + fz) / (m + V["a_w"])
    dp = (-V["K_p"] * pr - V["K_pp"] * pr * np.abs(pr) - zgW * sf * ct + p["z_g"] * m * u * r
          + V["k_Q"] * n * np.abs(n)) / (V["I_x"] + V["a_p"])
    dq = (-V["N_v"] * u * w - V["N_r"] * u * q - V["N_rr"] * q * np.abs(q) - zgW * st
          - V["x_fin"] * fz) / (V["I_y"] + V["a_q"])
    dr = (V["N_v"] * u * v - V["N_r"] * u * r - V["N_rr"] * r * np.abs(r) + V["x_fin"] * fy) / (V["I_z"] + V["a_r"])
    dx = cp * ct * u + (cp * st * sf - sp * cf) * v + (cp * st * cf + sp * sf) * w
    dy = sp * ct * u + (sp * st * sf + cp * cf) * v + (sp * st * cf - cp * sf) * w
    dz = -st * u + ct * sf * v + ct * cf * w
    dphi = pr + (q * sf + r * cf) * st / ct
    dth = q * cf - r * sf
    dpsi = (q * sf + r * cf) / ct
    lag = (cmd - X[:, 12:15]) / np.array([A["T_delta"], A["T_delta"], A["T_n"]])
    return np.column_stack([dx, dy, dz, dphi, dth, dpsi, du, dv, dw, dp, dq, dr, lag, X[:, 12:15]])


def saturate(cmd: np.ndarray) -> np.ndarray:
    dm, nm = ACTUATORS["delta_max"], ACTUATORS["n_max"]
    return np.clip(cmd, [-dm, -dm, -nm], [dm, dm, nm])


def simulate(p: dict, x0: np.ndarray, law, records: int, act0: np.ndarray | None = None) -> dict:
    """Fly rows of ``p`` from ``x0`` (rows, 12) for ``records`` intervals of 0.1 s; ``law(t, x) -> (rows, 3)``
    commands, held over each interval. The actuators start at ``act0`` (rows, 3), default the first saturated
    command. Returns t (time,), states (rows, time, 12), commands (rows, time - 1, 3) as commanded (before
    saturation) and actuators (rows, time - 1, 3), each interval's mean."""
    rows, h = x0.shape[0], RECORD_STEP / SUBSTEPS
    t = np.round(np.arange(records + 1) * RECORD_STEP, 9)
    cmd0 = np.asarray(law(0.0, x0), dtype=float)
    X = np.zeros((rows, 18))
    X[:, :12], X[:, 12:15] = x0, saturate(cmd0) if act0 is None else act0
    states, cmds, means = np.empty((rows, records + 1, 12)), np.empty((rows, records, 3)), np.empty((rows, records, 3))
    states[:, 0] = x0
    for k in range(records):
        c = cmd0 if k == 0 else np.asarray(law(t[k], X[:, :12]), dtype=float)
        cmds[:, k], sat = c, saturate(c)
        X[:, 15:] = 0.0  # the actuators' integrals over this interval
        for _ in range(SUBSTEPS):
            k1 = rhs(X, sat, p)
            k2 = rhs(X + 0.5 * h * k1, sat, p)
            k3 = rhs(X + 0.5 * h * k2, sat, p)
            k4 = rhs(X + h * k3, sat, p)
            X = X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        states[:, k + 1], means[:, k] = X[:, :12], X[:, 15:] / RECORD_STEP
    return {"t": t, "states": states, "commands": cmds, "actuators": means}


def steady_speed(n: float, C_d) -> np.ndarray:
    """u where thrust = drag: k_T n² = ½ ρ A C_d u² (n > 0)."""
    area = math.pi * VEHICLE["D"] ** 2 / 4.0
    return n * np.sqrt(VEHICLE["k_T"] / (0.5 * RHO * area * np.asarray(C_d, dtype=float)))


def steady_turn(p: dict, delta_r: float, n: float) -> dict:
    """The steady turn at a constant rudder and rpm (stern plane 0), per row of ``p``: ν̇ = 0 with φ, θ constant
    and ψ̇ = Ω, so p = −Ω sin θ, q = Ω sin φ cos θ, r = Ω cos φ cos θ; solved by Newton on (u, v, w, φ, θ, Ω)."""
    rows = len(np.atleast_1d(p["C_d"]))
    act = saturate(np.array([[delta_r, 0.0, n]]))[0]
    out = []
    for i in range(rows):
        pi = {k: np.atleast_1d(np.asarray(v, dtype=float))[i:i + 1] for k, v in p.items()}

        def residual(z):
            u, v, w, phi, th, om = z
            X = np.zeros((1, 18))
            X[0, 3:12] = [phi, th, 0.0, u, v, w, -om * math.sin(th), om * math.sin(phi) * math.cos(th),
                          om * math.cos(phi) * math.cos(th)]
            X[0, 12:15] = act
            return rhs(X, act[None], pi)[0, 6:12]

        z = np.array([float(steady_speed(act[2], pi["C_d"])[0]), 0.0, 0.0, 0.0, 0.0, -0.1 * np.sign(act[0])])
        for _ in range(50):
            f = residual(z)
            J = np.column_stack([(residual(z + e) - f) / 1e-7 for e in np.eye(6) * 1e-7])
            dz = np.linalg.solve(J, -f)
            z = z + dz
            if np.max(np.abs(dz)) < 1e-13:
                break
        if np.max(np.abs(residual(z))) > 1e-10:
            raise RuntimeError(f"no steady turn found for {pi} at delta_r = {delta_r}, n = {n}")
        u, v, w, phi, th, om = (float(x) for x in z)
        r = om * math.cos(phi) * math.cos(th)
        # horizontal speed / heading rate: the radius of the circle the vehicle's track draws
        vx = u * math.cos(th) + (v * math.sin(phi) + w * math.cos(phi)) * math.sin(th)
        vy = v * math.cos(phi) - w * math.sin(phi)
        out.append({"u": u, "v": v, "w": w, "phi": phi, "theta": th, "psi_rate": om, "r": r,
                    "radius": math.hypot(vx, vy) / abs(om)})
    return {k: [o[k] for o in out] for k in out[0]}


# -------------------------------------------------------------------------------------------------- maneuvers
def _steps(times, values):
    """Piecewise constant: values[i] from times[i] on (values[0] before times[0])."""
    def f(t):
        i = int(np.searchsorted(np.asarray(times), t + 1e-9, side="right")) - 1
        return values[max(i, 0)]
    return f


def _open(dr=lambda t: 0.0, ds=lambda t: 0.0, n=lambda t: 1200.0):
    """An open-loop schedule (commands a function of time only): a law factory."""
    def factory():
        return lambda t, x: np.broadcast_to(np.array([dr(t), ds(t), n(t)], dtype=float), (x.shape[0], 3))
    return factory


def _zigzag(angle_deg: float, rpm: float):
    """The Z-test (closed loop): rudder ±angle, reversed when the heading passes ∓angle from its start."""
    def factory():
        sign, psi0 = None, None

        def law(t, x):
            nonlocal sign, psi0
            if sign is None:
                sign, psi0 = np.ones(x.shape[0]), x[:, 5].copy()
            dpsi = x[:, 5] - psi0  # a positive rudder turns to port (ψ decreasing)
            sign = np.where(dpsi <= -angle_deg * DEG, -1.0, np.where(dpsi >= angle_deg * DEG, 1.0, sign))
            return np.column_stack([sign * angle_deg * DEG, np.zeros_like(sign), np.full_like(sign, rpm)])
        return law
    return factory


def _autopilot(depths, headings, rpm: float):
    """Depth and heading (closed loop): θ_ref from the depth error, δ_s from θ and q; δ_r from ψ and r.
    ``depths``/``headings``: (times, values) of the piecewise-constant references."""
    z_ref, psi_ref = _steps(*depths), _steps(*headings)

    def factory():
        def law(t, x):
            theta_ref = np.clip(-0.15 * (z_ref(t) - x[:, 2]), -0.3, 0.3)  # nose down to go deeper
            ds = 1.5 * (x[:, 4] - theta_ref) + 0.8 * x[:, 10]
            dr = -1.2 * (psi_ref(t) - x[:, 5]) + 0.6 * x[:, 11]
            return np.column_stack([dr, ds, np.full_like(dr, rpm)])
        return law
    factory.references = {"z_ref_m": z_ref, "psi_ref_rad": psi_ref}  # written beside the states, not read
    return factory


def _multisine(rng: np.random.Generator):
    """Three sines on each fin (random phases), the rpm around 1200."""
    ph = rng.uniform(0.0, 2.0 * math.pi, size=(3, 3))
    w = np.array([0.15, 0.4, 0.9])
    return _open(dr=lambda t: 0.1 * float(np.sum(np.sin(w * t + ph[0]))),
                 ds=lambda t: 0.04 * float(np.sum(np.sin(w * t + ph[1]))),
                 n=lambda t: 1200.0 + 150.0 * math.sin(0.2 * t + ph[2, 0]))


def _prbs(rng: np.random.Generator, duration: float):
    """Rudder ±10° and stern plane ±4° switching at random on a 2 s clock."""
    times = np.arange(0.0, duration, 2.0)
    sr, ss = rng.choice([-1.0, 1.0], times.size), rng.choice([-1.0, 1.0], times.size)
    return _open(dr=_steps(times, list(10 * DEG * sr)), ds=_steps(times, list(4 * DEG * ss)), n=lambda t: 1100.0)


def maneuvers(seed: int) -> dict:
    """split -> [(name, kind, closed_loop, law factory, x0 (12,))]; train and holdout_vectors share theirs."""
    rng = np.random.default_rng(seed)

    def x0(u=1.5, z=10.0, psi=0.0):
        return np.array([0.0, 0.0, z, 0.0, 0.0, psi, u, 0.0, 0.0, 0.0, 0.0, 0.0])

    train = [("zigzag_20", "zigzag", True, _zigzag(20.0, 1200.0), x0(1.6)),
             ("turn_port", "turning_circle", False, _open(dr=_steps([0, 2], [0.0, 15 * DEG]), n=lambda t: 1300.0),
              x0(1.5)),
             ("stern_steps", "stern_steps", False,
              _open(ds=_steps([0, 5, 15, 25], [0.0, 5 * DEG, -5 * DEG, 0.0]), n=lambda t: 1200.0), x0(1.6, 15.0)),
             ("rpm_steps", "rpm_steps", False, _open(n=_steps([0, 10, 25], [800.0, 1500.0, 1000.0])), x0(1.2)),
             ("prbs", "prbs", False, _prbs(rng, DURATION), x0(1.5, 12.0, 0.3)),
             ("depth_heading", "depth_heading", True, _autopilot(([0, 5], [10.0, 16.0]), ([0, 5], [0.0, 0.6]),
                                                                1250.0), x0(1.6))]
    validation = [("rudder_steps", "rudder_steps", False,
                   _open(dr=_steps([0, 3, 15, 27], [0.0, -10 * DEG, 10 * DEG, 0.0]), n=lambda t: 1400.0), x0(1.8)),
                  ("multisine", "multisine", False, _multisine(rng), x0(1.5, 12.0)),
                  ("depth_change", "depth_heading", True, _autopilot(([0, 15], [6.0, 14.0]), ([0], [0.0]), 1300.0),
                   x0(1.7, 10.0))]
    test = [("turn_starboard", "turning_circle", False,  # -25° commanded: held at delta_max = 0.35 rad (20°)
             _open(dr=_steps([0, 3], [0.0, -25 * DEG]), n=lambda t: 1500.0), x0(1.8)),
            ("zigzag_10", "zigzag", True, _zigzag(10.0, 1500.0), x0(1.9)),
            ("speed_dive", "combined", False, _open(ds=_steps([0, 5, 20], [0.0, 6 * DEG, -3 * DEG]),
                                                    n=_steps([0, 10], [1500.0, 900.0])), x0(1.9, 8.0))]
    return {"train": train, "holdout_vectors": train, "validation": validation, "test": test}


# ---------------------------------------------------------------------------------------------------- vectors
def vectors(seed: int) -> dict:
    """split -> (ids, roles, values (vector, param)) in FUZZY's order, the nominal first: train a 3 x 2 x 2 grid
    over the supports, holdout_vectors 4 uniform draws, validation and test the 8 vertices and one draw each."""
    rng = np.random.default_rng(seed + 1000)
    lo, nom, hi = (np.array([f[i] for f in FUZZY.values()]) for i in range(3))

    def draws(k, prefix):
        values = lo + rng.uniform(size=(k, lo.size)) * (hi - lo)
        return [f"{prefix}{i}" for i in range(k)], ["random"] * k, list(values)

    corners = [np.array(c) for c in itertools.product(*zip(lo, hi))]
    grid = [np.array(g) for g in itertools.product((lo[0], 0.5 * (lo[0] + hi[0]), hi[0]), *zip(lo[1:], hi[1:]))]
    roles = ["vertex" if any(np.array_equal(g, c) for c in corners) else "grid" for g in grid]
    out = {"train": ([f"g{i}" for i in range(len(grid))], roles, grid), "holdout_vectors": draws(4, "h")}
    for split in ("validation", "test"):
        ids, roles, values = draws(1, "r")
        out[split] = ([f"c{i}" for i in range(len(corners))] + ids, ["vertex"] * len(corners) + roles,
                      corners + values)
    return {s: (["nom"] + ids, ["nominal"] + roles, np.array([nom] + values))
            for s, (ids, roles, values) in out.items()}


# -------------------------------------------------------------------------------------------------- the splits
def fly(blocks: list, duration: float) -> list:
    """Every maneuver of each block (plan, values) flown by every row of its values, all blocks in one batched
    simulation (rows block- then maneuver-major); per block the simulate() arrays as (maneuver, vector, ...)."""
    p, x0, laws, shapes = {name: [] for name in FUZZY}, [], [], []
    for plan, values in blocks:
        M, W = len(plan), values.shape[0]
        for i, name in enumerate(FUZZY):
            p[name].append(np.tile(values[:, i], M))
        x0.append(np.repeat(np.array([m[4] for m in plan]), W, axis=0))
        laws += [(W, factory()) for _, _, _, factory, _ in plan]
        shapes.append((M, W))
    p = {k: np.concatenate(v) for k, v in p.items()}
    edges = np.cumsum([0] + [W for W, _ in laws])

    def law(t, x):
        return np.concatenate([f(t, x[a:b]) for (_, f), a, b in zip(laws, edges[:-1], edges[1:])])

    sim = simulate(p, np.concatenate(x0), law, int(round(duration / RECORD_STEP)))
    out, a = [], 0
    for M, W in shapes:
        out.append({"t": sim["t"], **{k: sim[k][a:a + M * W].reshape(M, W, *sim[k].shape[1:])
                                      for k in ("states", "commands", "actuators")}})
        a += M * W
    return out


def spread(states: np.ndarray, names: list, nominal: int) -> dict:
    """maneuver -> state -> max over vectors and times of |x_w(t) − x_nominal(t)|."""
    d = np.abs(states - states[:, nominal:nominal + 1]).max(axis=(1, 2))  # (maneuver, state)
    return {m: dict(zip(STATES, map(float, d[i]))) for i, m in enumerate(names)}


# ---------------------------------------------------------------------------------------------- the CSV writer
def _f(x) -> str:
    return repr(float(x))  # the shortest text that reads back to the same float64


def _write_csv(path: Path, header, rows) -> None:
    with open(path, "x", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def write_split(folder: Path, split: dict) -> None:
    """One CSV dataset folder (fuzzy.csv, vectors.csv, maneuvers.csv, trajectories/<maneuver>__<vector>.csv).
    A logger's habits the format allows: commands before states, the last row's commands and actuators left
    empty, the autopilots' references as extra columns (not read)."""
    folder.mkdir(parents=True)
    (folder / "trajectories").mkdir()
    _write_csv(folder / "fuzzy.csv", ("parameter", "lower", "nominal", "upper"),
               [(k, *map(_f, v)) for k, v in FUZZY.items()])
    _write_csv(folder / "vectors.csv", ("vector", "role", *FUZZY),
               [(v, r, *map(_f, p)) for v, r, p in zip(split["vectors"], split["roles"], split["params"])])
    _write_csv(folder / "maneuvers.csv", ("maneuver", "kind", "closed_loop"),
               [(m["name"], m["kind"], "true" if m["closed_loop"] else "false") for m in split["maneuvers"]])
    cmd_cols = [f"{c}_cmd_{u}" for c, u in zip(CONTROLS, CONTROL_UNITS)]
    act_cols = [f"{c}_{u}" for c, u in zip(CONTROLS, CONTROL_UNITS)]
    header = ["time_s", *cmd_cols, *(f"{s}_{u}" for s, u in zip(STATES, UNITS)), *act_cols]
    t = [_f(x) for x in split["t"]]
    empty = ["", "", ""]
    for i, m in enumerate(split["maneuvers"]):
        refs = m.get("references", {})
        extra = [[_f(ref(float(x))) for ref in refs.values()] for x in split["t"]]
        for j, v in enumerate(split["vectors"]):
            x, c, a = (split[k][i, j].tolist() for k in ("states", "commands", "actuators"))
            c, a = c + [None], a + [None]  # the last row's commands and actuators: left empty
            rows = [[tk, *(map(repr, ck) if ck else empty), *map(repr, xk), *(map(repr, ak) if ak else empty), *ek]
                    for tk, ck, xk, ak, ek in zip(t, c, x, a, extra)]
            _write_csv(folder / "trajectories" / f"{m['name']}__{v}.csv", header + list(refs), rows)


def write_second_vehicle(root: Path, seed: int = 0) -> dict:
    """Simulate the four splits and write them under ``root`` (root/train ... must not exist); the truth (see the
    module docstring)."""
    root = Path(root)
    plans, vecs = maneuvers(seed), vectors(seed)
    truth = {"vehicle": dict(VEHICLE), "actuators": dict(ACTUATORS), "fuzzy": dict(FUZZY),
             "record_step": RECORD_STEP, "step": RECORD_STEP / SUBSTEPS, "seed": seed, "duration": DURATION,
             "splits": {}}
    flown = dict(zip(SPLITS, fly([(plans[name], vecs[name][2]) for name in SPLITS], DURATION)))
    for name in SPLITS:
        plan, (ids, roles, values) = plans[name], vecs[name]
        table = [{"name": m[0], "kind": m[1], "closed_loop": m[2], "x0": m[4].tolist()} for m in plan]
        split = {"folder": str(root / name), "vectors": ids, "roles": roles, "nominal_index": 0, "params": values,
                 "maneuvers": table, **flown[name]}
        split["spread"] = spread(split["states"], [m[0] for m in plan], 0)
        final = split["commands"][:, 0, -1]  # (maneuver, control): the last command of each maneuver
        split["steady_turns"] = {m["name"]: steady_turn(dict(zip(FUZZY, values.T)), float(c[0]), float(c[2]))
                                 for m, c in zip(table, final) if m["kind"] == "turning_circle"}
        refs = [getattr(m[3], "references", {}) for m in plan]  # the autopilots' setpoints: extra columns
        write_split(root / name, {**split, "maneuvers": [{**m, "references": r} for m, r in zip(table, refs)]})
        truth["splits"][name] = split
    return truth


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Write the second vehicle's CSV datasets (train, holdout_vectors, "
                                             "validation, test) under OUTDIR.")
    ap.add_argument("outdir")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    root = Path(args.outdir)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        print(f"second_vehicle.py: error: {root} exists and is not an empty folder", file=sys.stderr)
        return 2
    truth = write_second_vehicle(root, args.seed)
    for name, s in truth["splits"].items():
        print(f"{name}: {len(s['maneuvers'])} maneuvers × {len(s['vectors'])} vectors, {len(s['t']) - 1} steps "
              f"of {RECORD_STEP:g} s -> {s['folder']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
