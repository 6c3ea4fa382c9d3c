"""The default run's predictor on maneuvers it never saw: an independent check of its ε-levels against the nominal ODE.

    python benchmarks/unseen_maneuvers.py [RUN_DIR] [--seed S] [--threads 1] [--json FILE]

RUN_DIR is the output folder of a finished ``neurofuzzy run`` (its ``predictor.ts`` is read); without it the built-in
default run is made first, into a temporary folder.

Requirement checked (inside the envelope rudder ±10°, stern planes ±5°, 800–1200 rpm, from z = 10 m, u = 1.3 m/s, at
the nominal, the 16 corners of the fuzzy support and 16 uniform random draws from it):

- hard: on every maneuver the predictor's worst ε-level ≤ 0.5 × the nominal-parameter ODE's;
- hard: the median over maneuvers of that ratio ≤ 0.25;
- target (soft): the ratio ≤ 0.1 on every maneuver.

Tube metric, per maneuver: D_add,i = max((1.5 d_i)², 1e-4), d_i the inclusion's largest deviation (over the 33
vectors and all times) from its nominal trajectory in state i; ε-level = max over vectors and times of
(x̂ − x)ᵀ D_add⁻¹ (x̂ − x). The "nominal ODE" prediction is the true vehicle at p0 (the same for every p).

The maneuvers are built here with plain torch (not with ``neurofuzzy.dynamics.library``, which made the training
data), each randomised from ``--seed``; switching times are continuous draws (not on the model's 0.1 s grid, only
on the simulator's 0.02 s grid); the closed-loop ones are PD laws written here. All of them (× 33 parameter vectors)
are integrated in one batched ``simulate`` call (RK4, h = 0.02 s, float64). The predictor is driven by the
**commands only** (no simulator state but x(0) enters it; its actuators start at the first command, as the
vehicle's): an open-loop maneuver gives it its command signal averaged over each model step (what a user computes
from the signal), a closed-loop one is flown with its PD law closed around the predictor (``step``, the law reading
the predicted states every model step). The PD laws are digital autopilots sampling every ``m.dt`` s and holding
their command in between, in the simulator as around the predictor. The rollout is compared with the truth sampled
every ``m.dt`` s.

Exit code 1 when a hard criterion fails (or the run made no predictor), 0 otherwise.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import torch

from neurofuzzy.dynamics import STATE_NAMES, remus100, simulate

F64 = torch.float64
H = 0.02  # s, simulator step
T_END = 60.0  # s
Z0, U0 = 10.0, 1.3  # m, m/s
RUDDER = math.radians(10.0)
STERN = math.radians(5.0)
RPM_LO, RPM_HI = 800.0, 1200.0
SPREAD, FLOOR = 1.5, 1e-4
N_RANDOM = 16
HARD_RATIO, HARD_MEDIAN, TARGET_RATIO = 0.5, 0.25, 0.1


# --------------------------------------------------------------------------------------------- command helpers
def steps(tau: torch.Tensor, times: list[float], levels: list[float]) -> torch.Tensor:
    """Piecewise constant: levels[0] before times[0], levels[i + 1] from times[i] on.  (time,) -> (time,)."""
    idx = torch.searchsorted(torch.tensor(times, dtype=F64), tau, right=True)
    return torch.tensor(levels, dtype=F64)[idx]


def square(tau: torch.Tensor, start: float, half_period: float, amp: float, sign: float) -> torch.Tensor:
    """0 before ``start``, then ±amp switching every ``half_period`` (first side ``sign``)."""
    k = torch.floor((tau - start) / half_period)
    val = sign * amp * (1.0 - 2.0 * torch.remainder(k, 2.0))
    return torch.where(tau >= start, val, torch.zeros_like(tau))


def ramp(tau: torch.Tensor, start: float, duration: float, v0: float, v1: float) -> torch.Tensor:
    return v0 + (v1 - v0) * ((tau - start) / duration).clamp(0.0, 1.0)


def dwell_times(g: torch.Generator, lo: float, hi: float, start: float = 0.0) -> list[float]:
    """Switching times with dwell U(lo, hi) s from ``start`` up to the end."""
    out, t = [], start
    while True:
        t += U(g, lo, hi)
        if t >= T_END:
            return out
        out.append(t)


def U(g: torch.Generator, lo: float, hi: float) -> float:
    return lo + (hi - lo) * float(torch.rand((), generator=g, dtype=F64))


def sign(g: torch.Generator) -> float:
    return 1.0 if float(torch.rand((), generator=g)) < 0.5 else -1.0


def stack(dr: torch.Tensor, ds: torch.Tensor, n: torch.Tensor) -> torch.Tensor:
    """(time,) × 3 → (time, 3), each broadcast to the grid."""
    return torch.stack(torch.broadcast_tensors(dr, ds, n), -1).to(F64)


def wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


# ----------------------------------------------------------------------------------------------------- maneuvers
@dataclass
class Maneuver:
    name: str
    params: dict
    schedule: torch.Tensor | None = None  # (time, 3) commands on the grid (open loop)
    law: Callable | None = None  # law(t, x (q, 12), actuators (q, 3)) -> (q, 3) (closed loop)


def _fmt(d: dict) -> dict:
    return {k: (round(v, 3) if isinstance(v, float) else [round(a, 3) for a in v] if isinstance(v, list) else v)
            for k, v in d.items()}


def zigzag_fast(g, tau):
    p = {"amp_deg": U(g, 7.0, 10.0), "half_period_s": U(g, 3.0, 6.0), "start_s": U(g, 0.5, 4.0), "sign": sign(g),
         "rpm": U(g, RPM_LO, RPM_HI)}
    dr = square(tau, p["start_s"], p["half_period_s"], math.radians(p["amp_deg"]), p["sign"])
    return Maneuver("zigzag_fast", p, stack(dr, torch.tensor(0.0), torch.tensor(p["rpm"])))


def sines_rudder_stern(g, tau):
    p = {"rudder_deg": U(g, 5.0, 10.0), "f_rudder_hz": U(g, 0.03, 0.15), "phase_rudder": U(g, 0, 2 * math.pi),
         "stern_deg": U(g, 2.0, 5.0), "f_stern_hz": U(g, 0.02, 0.12), "phase_stern": U(g, 0, 2 * math.pi),
         "rpm": U(g, RPM_LO, RPM_HI)}
    dr = math.radians(p["rudder_deg"]) * torch.sin(2 * math.pi * p["f_rudder_hz"] * tau + p["phase_rudder"])
    ds = math.radians(p["stern_deg"]) * torch.sin(2 * math.pi * p["f_stern_hz"] * tau + p["phase_stern"])
    return Maneuver("sines_rudder_stern", p, stack(dr, ds, torch.tensor(p["rpm"])))


def turning_circle_ramp(g, tau):
    p = {"rudder_deg": sign(g) * U(g, 6.0, 10.0), "t_rudder_s": U(g, 1.0, 8.0), "t_ramp_s": U(g, 3.0, 15.0),
         "ramp_s": U(g, 15.0, 35.0)}
    dr = torch.where(tau >= p["t_rudder_s"], math.radians(p["rudder_deg"]), 0.0)
    n = ramp(tau, p["t_ramp_s"], p["ramp_s"], RPM_LO, RPM_HI)
    return Maneuver("turning_circle_ramp", p, stack(dr, torch.tensor(0.0), n))


def random_steps(g, tau):
    p = {}
    cols = []
    for name, lo, hi, dwell in (("rudder", -RUDDER, RUDDER, (1.0, 6.0)), ("stern", -STERN, STERN, (1.5, 8.0)),
                                ("rpm", RPM_LO, RPM_HI, (3.0, 12.0))):
        times = dwell_times(g, *dwell)
        levels = [U(g, lo, hi) for _ in range(len(times) + 1)]
        p[f"{name}_times_s"] = times
        p[f"{name}_levels"] = [math.degrees(v) for v in levels] if name != "rpm" else levels
        cols.append(steps(tau, times, levels))
    return Maneuver("random_steps", p, stack(*cols))


def dive_climb(g, tau):
    """Stern-plane steps of alternating sign plus a small sine; rudder 0."""
    t0 = U(g, 1.0, 4.0)
    times = [t0] + dwell_times(g, 6.0, 12.0, start=t0)
    first = sign(g)
    levels = [0.0] + [first * (-1.0) ** i * U(g, 3.0, 5.0) for i in range(len(times))]
    p = {"stern_times_s": times, "stern_levels_deg": levels, "sine_deg": U(g, 0.0, 1.0),
         "sine_hz": U(g, 0.1, 0.3), "rpm": U(g, RPM_LO, RPM_HI)}
    ds = torch.deg2rad(steps(tau, times, levels) + p["sine_deg"] * torch.sin(2 * math.pi * p["sine_hz"] * tau))
    ds = ds.clamp(-STERN, STERN)
    return Maneuver("dive_climb", p, stack(torch.tensor(0.0), ds, torch.tensor(p["rpm"])))


def turn_dive(g, tau):
    """Slow rudder square wave (half period 18-28 s, ±3-7°) with a stern sine (period 6-12 s) and an rpm step —
    other timings and amplitudes than the library's turn_dive (half period 5-15 s, stern steps)."""
    p = {"rudder_deg": U(g, 3.0, 7.0), "half_period_s": U(g, 18.0, 28.0), "t_rudder_s": U(g, 8.0, 14.0),
         "sign": sign(g), "stern_deg": U(g, 2.0, 5.0), "stern_period_s": U(g, 6.0, 12.0),
         "t_stern_s": U(g, 2.0, 6.0), "rpm0": U(g, RPM_LO, RPM_HI), "rpm1": U(g, RPM_LO, RPM_HI),
         "t_rpm_s": U(g, 25.0, 40.0)}
    dr = square(tau, p["t_rudder_s"], p["half_period_s"], math.radians(p["rudder_deg"]), p["sign"])
    ds = torch.where(tau >= p["t_stern_s"], math.radians(p["stern_deg"])
                     * torch.sin(2 * math.pi * (tau - p["t_stern_s"]) / p["stern_period_s"]), 0.0)
    n = steps(tau, [p["t_rpm_s"]], [p["rpm0"], p["rpm1"]])
    return Maneuver("turn_dive_slow", p, stack(dr, ds, n))


def rudder_chirp(g, tau):
    """Rudder chirp 0.02 → 0.3-0.5 Hz, ±6-10°, stern trim, constant rpm."""
    p = {"rudder_deg": U(g, 6.0, 10.0), "f0_hz": 0.02, "f1_hz": U(g, 0.3, 0.5), "stern_trim_deg": U(g, -2.0, 2.0),
         "rpm": U(g, RPM_LO, RPM_HI)}
    phase = 2 * math.pi * (p["f0_hz"] * tau + 0.5 * (p["f1_hz"] - p["f0_hz"]) * tau ** 2 / T_END)
    dr = math.radians(p["rudder_deg"]) * torch.sin(phase)
    return Maneuver("rudder_chirp", p, stack(dr, torch.tensor(math.radians(p["stern_trim_deg"])),
                                             torch.tensor(p["rpm"])))


class PDAutopilot:
    """Heading and depth PD loops written here (other gains than neurofuzzy's DepthHeadingAutopilot), commands
    clipped to the envelope: theta_d = clip(-K_z (z_d - z), ±15°); delta_s = clip(-K_th (theta_d - theta) +
    D_th q, ±5°); delta_r = clip(K_psi wrap(psi_d - psi) - D_psi r, ±10°); n from an rpm schedule."""

    def __init__(self, psi_times, psi_levels, z_times, z_levels, rpm_times, rpm_levels,
                 K_psi=1.2, D_psi=2.5, K_z=0.15, K_th=1.5, D_th=1.5):
        self.psi, self.z, self.rpm = (psi_times, psi_levels), (z_times, z_levels), (rpm_times, rpm_levels)
        self.K_psi, self.D_psi, self.K_z, self.K_th, self.D_th = K_psi, D_psi, K_z, K_th, D_th

    @staticmethod
    def _at(ref, t: float) -> float:
        value = ref[1][0]
        for ti, vi in zip(ref[0], ref[1][1:]):
            if t >= ti:
                value = vi
        return value

    def __call__(self, t: float, x: torch.Tensor, actuators: torch.Tensor) -> torch.Tensor:
        z, theta, psi, q, r = x[:, 2], x[:, 4], x[:, 5], x[:, 10], x[:, 11]
        z_d, psi_d, n = self._at(self.z, t), self._at(self.psi, t), self._at(self.rpm, t)
        theta_d = (-self.K_z * (z_d - z)).clamp(-math.radians(15.0), math.radians(15.0))
        ds = (-self.K_th * (theta_d - theta) + self.D_th * q).clamp(-STERN, STERN)
        dr = (self.K_psi * wrap(psi_d - psi) - self.D_psi * r).clamp(-RUDDER, RUDDER)
        return torch.stack([dr, ds, torch.full_like(z, n)], -1)


def pd_heading_change(g, tau):
    t1, t2 = U(g, 2.0, 10.0), U(g, 30.0, 40.0)
    psi1 = sign(g) * U(g, 30.0, 90.0)
    psi2 = psi1 - math.copysign(U(g, 40.0, 120.0), psi1)
    p = {"heading_times_s": [t1, t2], "heading_deg": [0.0, psi1, psi2], "rpm": U(g, RPM_LO, RPM_HI)}
    law = PDAutopilot([t1, t2], [0.0, math.radians(psi1), math.radians(psi2)], [], [Z0], [], [p["rpm"]])
    return Maneuver("pd_heading_change", p, law=law)


def pd_depth_heading(g, tau):
    tz1, tz2 = U(g, 1.0, 10.0), U(g, 28.0, 38.0)
    z1 = Z0 + sign(g) * U(g, 2.0, 4.0)
    tp = U(g, 15.0, 25.0)
    psi1 = sign(g) * U(g, 20.0, 60.0)
    t_rpm = U(g, 10.0, 45.0)
    p = {"depth_times_s": [tz1, tz2], "depth_m": [Z0, z1, Z0], "heading_time_s": tp, "heading_deg": psi1,
         "rpm_time_s": t_rpm, "rpm": [U(g, RPM_LO, RPM_HI), U(g, RPM_LO, RPM_HI)]}
    law = PDAutopilot([tp], [0.0, math.radians(psi1)], [tz1, tz2], [Z0, z1, Z0], [t_rpm], p["rpm"])
    return Maneuver("pd_depth_heading", p, law=law)


BUILDERS = (zigzag_fast, sines_rudder_stern, turning_circle_ramp, random_steps, dive_climb, turn_dive,
            rudder_chirp, pd_heading_change, pd_depth_heading)


def build_maneuvers(seed: int, tau: torch.Tensor) -> list[Maneuver]:
    out = []
    for i, build in enumerate(BUILDERS):
        g = torch.Generator().manual_seed(1_000_003 * seed + 7919 * i + 17)
        out.append(build(g, tau))
    return out


class BatchLaw:
    """One control law for all rows: open-loop rows read their schedule at the step index of t, closed-loop rows
    call their PD law every ``every`` simulator steps and hold its command in between (a digital autopilot).
    sched (Q, time, 3); closed: [(slice of rows, law)]."""

    def __init__(self, sched: torch.Tensor, closed: list[tuple[slice, Callable]], every: int):
        self.sched, self.closed, self.N, self.every = sched, closed, sched.shape[1] - 1, every
        self.held: dict[int, torch.Tensor] = {}

    def __call__(self, t: float, x: torch.Tensor, actuators: torch.Tensor) -> torch.Tensor:
        k = min(max(int(round(t / H)), 0), self.N)
        out = self.sched[:, k].clone()
        for i, (rows, law) in enumerate(self.closed):
            if k % self.every == 0 or i not in self.held:
                self.held[i] = law(H * (k - k % self.every), x[rows], actuators[rows])
            out[rows] = self.held[i]
        return out


@torch.no_grad()
def fly_closed(m, law: Callable, x0: torch.Tensor, p: torch.Tensor, n: int, dt: float) -> torch.Tensor:
    """The law closed around the predictor for n model steps, from x0 (rows, 12): -> states (rows, n + 1, state),
    the commands it gave (rows, n, 3)."""
    u = law(0.0, x0, torch.zeros_like(x0[:, :3]))
    x = m.initial_state(x0, u, p)
    xs, us = [x], []
    for k in range(n):
        if k:
            u = law(k * dt, x[:, :12], x[:, 12:15])
        x = m.step(x, u, p)
        xs.append(x)
        us.append(u)
    return torch.stack(xs, 1), torch.stack(us, 1)


# --------------------------------------------------------------------------------------------- parameter vectors
def parameter_vectors(lower, nominal, upper, seed: int, i: int) -> tuple[torch.Tensor, list[str]]:
    """The nominal, the 2^n_p corners and N_RANDOM uniform draws of the support (per maneuver): (33, n_p)."""
    n = lower.numel()
    corners = torch.tensor(list(itertools.product((0.0, 1.0), repeat=n)), dtype=F64)
    g = torch.Generator().manual_seed(7_777 * seed + 131 * i + 1)
    rnd = torch.rand(N_RANDOM, n, generator=g, dtype=F64)
    box = lambda s: lower + s * (upper - lower)  # noqa: E731
    vecs = torch.cat([nominal[None], box(corners), box(rnd)], 0)
    labels = ["nominal"] + ["corner " + "".join("+" if c else "-" for c in row) for row in corners.tolist()] + \
        [f"random #{j + 1}" for j in range(N_RANDOM)]
    return vecs, labels


def specs(m) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The predictor's fuzzy specs as float64, its float32 rounding undone (7 significant digits)."""
    return tuple(torch.tensor([float(f"{float(v):.7g}") for v in getattr(m, f"fuzzy_{k}")], dtype=F64)
                 for k in ("lower", "nominal", "upper"))


# -------------------------------------------------------------------------------------------------------- check
def quad(err: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """(vector, time, state) errors → (vector, time) (x̂ − x)ᵀ D⁻¹ (x̂ − x); NaN counts as inf."""
    return torch.nan_to_num((err.square() / D).sum(-1), nan=math.inf)


def worst(q: torch.Tensor, err: torch.Tensor, D: torch.Tensor, roles: list[str], t: torch.Tensor) -> dict:
    flat = int(q.reshape(-1).argmax())
    w, k = divmod(flat, q.shape[1])
    terms = err[w, k].square() / D
    i = int(terms.argmax())
    return {"level": float(q.max()), "vector": w, "role": roles[w], "t": float(t[k]), "state": STATE_NAMES[i],
            "state_share": float(terms[i] / terms.sum()) if float(terms.sum()) > 0 else 0.0}


def run_check(m, seed: int) -> dict:
    timing = {}
    start = time.perf_counter()
    tau = torch.linspace(0.0, T_END, int(round(T_END / H)) + 1, dtype=F64)
    dt = float(m.dt)
    k = int(round(dt / H))
    if abs(k * H - dt) > 1e-9:
        raise SystemExit(f"predictor dt {dt} s is not a multiple of the simulator step {H} s")
    maneuvers = build_maneuvers(seed, tau)
    lower, nominal, upper = specs(m)
    names = list(m.param_names)
    vec_list, roles = zip(*(parameter_vectors(lower, nominal, upper, seed, i) for i in range(len(maneuvers))))
    roles = roles[0]
    W, M = len(roles), len(maneuvers)
    P = torch.cat(vec_list, 0)  # (M W, n_p), maneuver-major
    sched = torch.zeros(M * W, tau.numel(), 3, dtype=F64)
    closed = []
    for j, man in enumerate(maneuvers):
        rows = slice(j * W, (j + 1) * W)
        if man.law is None:
            sched[rows] = man.schedule
        else:
            closed.append((rows, man.law))
    x0 = torch.zeros(M * W, 12, dtype=F64)
    x0[:, 2], x0[:, 6] = Z0, U0
    vehicle = remus100(**{nm: P[:, i].clone() for i, nm in enumerate(names)})
    law = BatchLaw(sched, closed, k) if closed else sched
    traj = simulate(vehicle, x0, law, tau, method="rk4", dtype=F64)
    timing["simulate_s"] = round(time.perf_counter() - start, 2)

    # the model grid: states every dt; the commands (as given, held at each simulator step) averaged over each
    # model step; the simulator's actuators only for the table's ranges
    n = (tau.numel() - 1) // k
    states = traj.states[:, : n * k + 1: k]  # (MW, n+1, 12)
    cmd = traj.commands[:, : n * k].reshape(M * W, n, k, 3).mean(2)  # (MW, n, 3)
    act = traj.actuators[:, : n * k + 1]
    t_model = tau[: n * k + 1: k]

    start = time.perf_counter()
    mdtype = m.fuzzy_nominal.dtype
    with torch.no_grad():
        pred = m.rollout(states[:, 0].to(mdtype), cmd.to(mdtype), P.to(mdtype))  # (MW, n+1, 15)
        u_model = cmd.to(mdtype).clone()  # the commands the predictor was given
        for j, man in enumerate(maneuvers):  # closed loop: the PD law flies the predictor itself
            if man.law is not None:
                rows = slice(j * W, (j + 1) * W)
                pred[rows], u_model[rows] = fly_closed(m, man.law, states[rows, 0].to(mdtype), P[rows].to(mdtype),
                                                       n, dt)
        inside = m.in_envelope(pred[:, :-1], u_model)  # (MW, n) bool
        try:  # which state or control leaves the envelope (a predictor without this method: not reported)
            viol = m.envelope_violations(pred[:, :-1], u_model)  # (MW, n, variables)
        except (AttributeError, RuntimeError):
            viol = torch.zeros(M * W, n, len(m.state_names) + 3, dtype=torch.bool)
        pred = pred[..., :12].to(F64)
    timing["predictor_s"] = round(time.perf_counter() - start, 2)
    var_names = list(m.state_names) + ["delta_r", "delta_s", "n"]

    rows = []
    for j, man in enumerate(maneuvers):
        sl = slice(j * W, (j + 1) * W)
        S, Phat = states[sl], pred[sl]
        ok = traj.ok[sl]
        d = (S - S[0:1]).abs().amax(dim=(0, 1))  # (12,)
        D = (SPREAD * d).square().clamp_min(FLOOR)
        err_p, err_n = Phat - S, S[0:1] - S
        wp = worst(quad(err_p, D), err_p, D, roles, t_model)
        wn = worst(quad(err_n, D), err_n, D, roles, t_model)
        pos_p = (Phat[:, -1, :3] - S[:, -1, :3]).norm(dim=-1).mean()
        pos_n = (S[0:1, -1, :3] - S[:, -1, :3]).norm(dim=-1).mean()
        v = viol[sl].to(F64).mean(dim=(0, 1))  # share of steps each variable is outside
        top = int(v.argmax())
        rows.append({
            "maneuver": man.name, "params": _fmt(man.params), "sim_ok": int(ok.sum()), "vectors": W,
            "eps_predictor": wp["level"], "eps_nominal": wn["level"],
            "ratio": wp["level"] / wn["level"] if wn["level"] > 0 else math.inf,
            "worst_predictor": wp, "worst_nominal": wn,
            "pos60_predictor_m": float(pos_p), "pos60_nominal_m": float(pos_n),
            "in_envelope": float(inside[sl].to(F64).mean()),
            "most_outside": None if float(v[top]) == 0 else {"variable": var_names[top], "share": float(v[top])},
            "d": d.tolist(),
            "max_abs_error_predictor": err_p.abs().amax(dim=(0, 1)).tolist(),
            "actuator_range": {"delta_r_deg": [math.degrees(float(act[sl, :, 0].min())),
                                               math.degrees(float(act[sl, :, 0].max()))],
                               "delta_s_deg": [math.degrees(float(act[sl, :, 1].min())),
                                               math.degrees(float(act[sl, :, 1].max()))],
                               "rpm": [float(act[sl, :, 2].min()), float(act[sl, :, 2].max())]},
        })
    return {"rows": rows, "timing": timing, "dt": dt, "vectors": W, "param_names": names,
            "specs": {"lower": lower.tolist(), "nominal": nominal.tolist(), "upper": upper.tolist()}}


# ------------------------------------------------------------------------------------------------------ report
def print_report(res: dict) -> bool:
    rows = res["rows"]
    hdr = (f"{'maneuver':<20} | {'ε predictor':>11} | {'ε nominal ODE':>13} | {'ratio':>7} | "
           f"{'|Δpos| 60 s pred / nom (m)':>26} | {'in env.':>7} | worst predictor point")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        w = r["worst_predictor"]
        where = f"{w['state']} ({100 * w['state_share']:.0f} %), {w['role']}, t={w['t']:.1f} s"
        print(f"{r['maneuver']:<20} | {r['eps_predictor']:>11.4g} | {r['eps_nominal']:>13.4g} | "
              f"{r['ratio']:>7.4f} | {r['pos60_predictor_m']:>11.4f} / {r['pos60_nominal_m']:<12.4f} | "
              f"{100 * r['in_envelope']:>6.1f}% | {where}")
    for r in rows:
        notes = []
        if r["sim_ok"] != r["vectors"]:
            notes.append(f"{r['vectors'] - r['sim_ok']} of {r['vectors']} simulations failed")
        if r["most_outside"] is not None:
            notes.append(f"most often outside the predictor's envelope: {r['most_outside']['variable']} "
                         f"({100 * r['most_outside']['share']:.1f} % of steps×vectors)")
        if notes:
            print(f"  note {r['maneuver']}: " + "; ".join(notes))
    print(f"(worst predictor point: the state with the largest share of (x̂ − x)ᵀ D_add⁻¹ (x̂ − x) there, the vector "
          f"(corner signs in the order {res['param_names']}: − lower, + upper) and the time)")
    ratios = [r["ratio"] for r in rows]
    med = statistics.median(ratios)
    worst_r = max(rows, key=lambda r: r["ratio"])
    ok_each = all(x <= HARD_RATIO for x in ratios)
    ok_med = med <= HARD_MEDIAN
    ok_target = all(x <= TARGET_RATIO for x in ratios)
    all_ok = all(r["sim_ok"] == r["vectors"] for r in rows)
    print()
    print(f"[{'PASS' if ok_each else 'FAIL'}] hard: ratio ≤ {HARD_RATIO} on every maneuver "
          f"(worst {worst_r['ratio']:.4f}, {worst_r['maneuver']})")
    print(f"[{'PASS' if ok_med else 'FAIL'}] hard: median ratio over {len(rows)} maneuvers ≤ {HARD_MEDIAN} "
          f"(median {med:.4f})")
    print(f"[{'PASS' if ok_target else 'MISS'}] target: ratio ≤ {TARGET_RATIO} on every maneuver "
          f"({sum(x <= TARGET_RATIO for x in ratios)} of {len(rows)})")
    if not all_ok:
        print("[WARN] some simulations failed (their frozen states are still compared)")
    res["verdict"] = {"ratio_every": ok_each, "median": ok_med, "target": ok_target, "median_ratio": med,
                      "worst_ratio": worst_r["ratio"]}
    return ok_each and ok_med


def default_run(threads: int, tmp: str) -> tuple[Path, float]:
    from neurofuzzy.pipeline import RunConfig, run_pipeline

    cfg = RunConfig.from_toml(None)
    cfg = replace(cfg, tms=replace(cfg.tms, threads=threads))
    print(f"no RUN_DIR: running the built-in default into {tmp} ...", flush=True)
    start = time.perf_counter()
    run_pipeline(cfg, tmp, progress=False, echo=None)
    return Path(tmp), time.perf_counter() - start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", nargs="?", default=None, help="a finished run's folder (default: run the default)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the maneuvers and the random parameter draws")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    ap.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="nf-unseen-") as tmp:
        run_s = None
        if args.run_dir is None:
            run_dir, run_s = default_run(args.threads, tmp)
        else:
            run_dir = Path(args.run_dir)
        path = run_dir / "predictor.ts"
        if not path.is_file():
            print(f"{path}: no predictor (the run selected no model?)", file=sys.stderr)
            return 1
        m = torch.jit.load(str(path))
        m.eval()
        t_check = time.perf_counter()
        res = run_check(m, args.seed)
        check_s = time.perf_counter() - t_check
        meta = json.loads(m.metadata_json)
    print(f"predictor {path} (rules {meta.get('rules')}, dt {res['dt']} s, {meta.get('dtype')}); "
          f"{len(res['rows'])} maneuvers × {res['vectors']} vectors (nominal, 16 corners, 16 random) of "
          f"{res['param_names']}; seed {args.seed}; {torch.get_num_threads()} thread(s)")
    print(f"support: lower {res['specs']['lower']}, nominal {res['specs']['nominal']}, upper {res['specs']['upper']}")
    print()
    passed = print_report(res)
    total = time.perf_counter() - t_all
    res["timing"].update(check_s=round(check_s, 2), total_s=round(total, 2),
                         default_run_s=None if run_s is None else round(run_s, 2))
    print(f"runtime: check {check_s:.1f} s (simulate {res['timing']['simulate_s']} s, predictor "
          f"{res['timing']['predictor_s']} s)" + ("" if run_s is None else f", default run {run_s:.1f} s")
          + f", total {total:.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0 if passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
