"""Simulator speed: ``simulate`` with default arguments against a per-vehicle numpy simulator, idle or busy.

    python benchmarks/simulate.py                # Q = 729 (3^6 grid) x 3000 RK4 steps (60 s at h = 0.02 s)
    python benchmarks/simulate.py --load         # the same with one core kept busy by another process
    python benchmarks/simulate.py --quick        # 300 steps, 2 repeats (a smoke test)

Measured in one run, each the median of ``--repeats`` calls after a warm-up call:

- ``default``: ``simulate(vehicle, x0, controls, t)`` exactly as a user calls it (the C kernel, threads chosen by
  Q); ``threads=1`` and ``threads=2`` the same call with the thread count fixed;
- ``tensor``: ``compile=False``, the batched torch path (one intra-op thread, ``--tensor-steps`` steps);
- ``numpy per vehicle``: the baseline, Fossen's style of simulator (his Python Vehicle Simulator integrates one
  vehicle at a time with numpy 6x6 matrices): M, C_RB(nu) + C_A(nu), D(nu), g(eta), the forces and J(eta) written
  out in numpy for one vehicle and integrated with the same RK4 in a Python loop over steps and vehicles
  (``--numpy-vehicles`` x ``--numpy-steps``; it agrees with ``simulate`` to about 1e-12, printed).

Vehicle-steps/s = Q x steps / median wall time; "per CPU-second" divides by the process's CPU time instead (all its
threads), which shows the cost of the work itself when other jobs make the wall time wait for a core. With ``--load`` the ratio default / threads=1 shows what a second
thread costs when the other core is taken (the issue's bound: the default no more than 1.3x slower than one
thread). Other jobs share the machine: the load is printed, and a run should be repeated before a difference of
less than ~30 % is believed.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import busy_core, load_line, timed, timed_cpu  # noqa: E402

F64 = torch.float64
GRID_COEFFS = ("B", "z_g", "C_d", "T_surge", "CL_delta_s", "CL_delta_r")


def grid_vehicle(Q: int):
    """A 3^6 grid (+-10 % around REMUS 100) over six coefficients; for Q != 729, Q random points in that box."""
    from neurofuzzy.dynamics import remus100

    nominal = remus100()
    lo_hi = {n: (0.9 * nominal[n], 1.1 * nominal[n]) for n in GRID_COEFFS}
    if Q == 729:
        pts = torch.tensor(list(itertools.product((0.0, 0.5, 1.0), repeat=6)), dtype=F64)
    else:
        pts = torch.rand(Q, 6, dtype=F64, generator=torch.Generator().manual_seed(0))
    return remus100(**{n: lo + (hi - lo) * pts[:, i] for i, (n, (lo, hi)) in enumerate(lo_hi.items())})


def problem(Q: int, steps: int, h: float = 0.02):
    from neurofuzzy.dynamics import make_maneuver

    t = torch.arange(steps + 1, dtype=F64) * h
    x0 = torch.zeros(Q, 12, dtype=F64)
    x0[:, 2], x0[:, 6] = 10.0, 1.3
    return grid_vehicle(Q), x0, make_maneuver("turn_dive", t), t


# --- the baseline: one vehicle at a time, numpy matrices (Fossen's style)
# -------------------------------------------------------------------------------------------------------------
def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _m2c(M, nu):
    """C(M, nu) = [[0, -S(M11 nu1 + M12 nu2)], [-S(..), -S(M21 nu1 + M22 nu2)]] (Fossen's m2c)."""
    d1 = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    d2 = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:], C[3:, :3], C[3:, 3:] = -_skew(d1), -_skew(d1), -_skew(d2)
    return C


class NumpyVehicle:
    """Eq. 3 of one vehicle in numpy (coefficients as floats, from ``shared/reference/remus100.md``)."""

    def __init__(self, c: dict[str, float]):
        self.c = c
        m, zg = c["m"], c["z_g"]
        H = np.eye(6)
        H[:3, 3:] = _skew([0.0, 0.0, zg]).T
        self.MRB = H.T @ np.diag([m, m, m, c["I_x"], c["I_y"], c["I_z"]]) @ H
        self.MA = np.diag([m * c["k1"], m * c["k2"], m * c["k2"], c["k_roll"] * c["I_x"], c["k_prime"] * c["I_y"],
                           c["k_prime"] * c["I_z"]])
        self.Minv = np.linalg.inv(self.MRB + self.MA)
        Md = np.diag(self.MRB + self.MA)
        w_r, w_p = math.sqrt(c["W"] * zg / Md[3]), math.sqrt(c["W"] * zg / Md[4])
        self.Ddiag = np.array([Md[0] / c["T_surge"], Md[1] / c["T_sway"], Md[2] / c["T_heave"],
                               2 * c["zeta_roll"] * w_r * Md[3], 2 * c["zeta_pitch"] * w_p * Md[4], Md[5] / c["T_yaw"]])
        self.xk = -c["L"] / 2 + np.arange(21) * c["L"] / 20

    def forces(self, nu, act):
        c = self.c
        u, v, w, r = nu[0], nu[1], nu[2], nu[5]
        rho, L, D = c["rho"], c["L"], c["D"]
        U2 = u * u + v * v + w * w
        alpha = math.atan2(w, u)
        S = 0.7 * L * D
        AR = D * D / S
        CL = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2)) * alpha
        CD = c["C_d"] * math.pi * (D / 2) ** 2 / S + CL * CL / (math.pi * c["e_oswald"] * AR)
        F_drag, F_lift = 0.5 * rho * U2 * S * CD, 0.5 * rho * U2 * S * CL
        Ucf = v + self.xk * r
        cross = -0.5 * rho * D * c["C_d2D"] * np.abs(Ucf) * Ucf * (L / 20)
        d_r, d_s, n = act
        n_rps, D_p = n / 60, c["D_p"]
        V_a = c["wake_factor"] * math.sqrt(U2)
        lin = V_a / D_p * abs(n_rps) / c["J_max"] if n_rps > 0 else 0.0
        X_prop = rho * D_p**4 * (c["K_T0"] * abs(n_rps) * n_rps + (c["K_Tmax"] - c["K_T0"]) * lin)
        K_prop = rho * D_p**5 * (c["K_Q0"] * abs(n_rps) * n_rps + (c["K_Qmax"] - c["K_Q0"]) * lin)
        Y_r = -0.5 * rho * (u * u + v * v) * c["A_r"] * c["CL_delta_r"] * d_r
        Z_s = -0.5 * rho * (u * u + w * w) * c["A_s"] * c["CL_delta_s"] * d_s
        return np.array([-math.cos(alpha) * F_drag + math.sin(alpha) * F_lift + (1 - c["t_prop"]) * X_prop
                         + Y_r * d_r + Z_s * d_s, cross.sum() + Y_r,
                         -math.sin(alpha) * F_drag - math.cos(alpha) * F_lift + Z_s, c["K_prop_scale"] * K_prop,
                         -c["x_s"] * Z_s, (self.xk * cross).sum() + c["x_r"] * Y_r])

    def rhs(self, y, cmd):
        c = self.c
        eta, nu, act = y[:6], y[6:12], y[12:]
        phi, theta, psi = eta[3:6]
        CA = _m2c(self.MA, nu)
        for i, j in ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)):
            CA[i, j] = 0.0  # Munk moments
        D = np.diag(self.Ddiag * np.array([math.exp(-c["D_decay"] * np.linalg.norm(nu[:3]))] * 2 + [1.0] * 4))
        WB, zgW = c["W"] - c["B"], c["z_g"] * c["W"]
        ct, st, cf, sf = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
        g = np.array([WB * st, -WB * ct * sf, -WB * ct * cf, zgW * ct * sf, zgW * st, 0.0])
        nu_dot = self.Minv @ (self.forces(nu, act) - (_m2c(self.MRB, nu) + CA + D) @ nu - g)
        cp, sp = math.cos(psi), math.sin(psi)
        R = np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                      [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf], [-st, ct * sf, ct * cf]])
        T = np.array([[1, sf * st / ct, cf * st / ct], [0, cf, -sf], [0, sf / ct, cf / ct]])
        T_act = np.array([c["T_delta"], c["T_delta"], c["T_n"]])
        return np.concatenate([R @ nu[:3], T @ nu[3:], nu_dot, (cmd - act) / T_act])


def numpy_simulate(vehicle, x0: torch.Tensor, commands: torch.Tensor, t: torch.Tensor, rows: list[int]):
    """RK4 over t, one vehicle after another (the vehicles ``rows`` of the batched ``vehicle``).  Returns the final
    states (len(rows), 12)."""
    out = []
    h = float(t[1] - t[0])
    cmds = commands.numpy()
    for j in rows:
        c = {n: float(v[j]) if isinstance(v, torch.Tensor) else float(v) for n, v in vehicle.coefficients.items()}
        model = NumpyVehicle(c)
        lim = np.array([c["delta_max"], c["delta_max"], c["n_max"]])
        y = np.concatenate([x0[j].numpy(), np.clip(cmds[0], -lim, lim)])
        for k in range(t.numel() - 1):
            cmd = np.clip(cmds[k], -lim, lim)
            k1 = model.rhs(y, cmd)
            k2 = model.rhs(y + 0.5 * h * k1, cmd)
            k3 = model.rhs(y + 0.5 * h * k2, cmd)
            k4 = model.rhs(y + h * k3, cmd)
            y = y + h / 6 * k1 + h / 3 * k2 + h / 3 * k3 + h / 6 * k4
        out.append(y[:12])
    return np.stack(out)


# --- the measurements
# -------------------------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--q", type=int, default=729)
    ap.add_argument("--steps", type=int, default=3000, help="RK4 steps (default 3000: 60 s at h = 0.02 s)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--load", action="store_true", help="keep one core busy with another process while measuring")
    ap.add_argument("--tensor-steps", type=int, default=300, help="steps of the compile=False reference (0: skip)")
    ap.add_argument("--numpy-vehicles", type=int, default=2)
    ap.add_argument("--numpy-steps", type=int, default=300)
    ap.add_argument("--quick", action="store_true", help="300 steps, 2 repeats")
    args = ap.parse_args(argv)
    if args.quick:
        args.steps, args.repeats, args.tensor_steps, args.numpy_steps = 300, 2, 50, 100
    from neurofuzzy.dynamics import simulate
    from neurofuzzy.dynamics.kernel import load_kernel

    print(f"# before: {load_line()}; busy core: {'yes' if args.load else 'no'}; torch {torch.__version__}, "
          f"C kernel {'available' if load_kernel() is not None else 'NOT available (tensor path)'}")
    Q, N = args.q, args.steps
    vehicle, x0, controls, t = problem(Q, N)
    rate = {}
    with busy_core(args.load):
        for label, kw in (("default", {}), ("threads=1", {"threads": 1}), ("threads=2", {"threads": 2})):
            med, times, cpu = timed_cpu(lambda: simulate(vehicle, x0, controls, t, **kw), args.repeats)
            rate[label] = Q * N / med
            print(f"{label:<22} Q={Q} N={N}: median {med:7.3f} s  {rate[label] / 1e6:6.2f} M vehicle-steps/s  "
                  f"({Q * N / cpu / 1e6:.2f} M per CPU-second; runs {', '.join(f'{x:.2f}' for x in times)})",
                  flush=True)
        if args.tensor_steps:
            vt, xt, ct, tt = problem(Q, args.tensor_steps)
            med, _ = timed(lambda: simulate(vt, xt, ct, tt, compile=False, threads=1), max(1, args.repeats // 2))
            rate["tensor"] = Q * args.tensor_steps / med
            print(f"{'tensor (compile=False)':<22} Q={Q} N={args.tensor_steps}: median {med:7.3f} s  "
                  f"{rate['tensor'] / 1e6:6.3f} M vehicle-steps/s", flush=True)
        vn, xn, cn, tn = problem(Q, args.numpy_steps)
        rows = list(range(args.numpy_vehicles))
        med, _ = timed(lambda: numpy_simulate(vn, xn, cn.commands, tn, rows), 1, warmup=0)
        rate["numpy"] = len(rows) * args.numpy_steps / med
        ref = simulate(vn, xn, cn, tn).states[rows, -1].numpy()
        diff = float(np.abs(numpy_simulate(vn, xn, cn.commands, tn, rows) - ref).max())
        print(f"{'numpy per vehicle':<22} {len(rows)} vehicles x N={args.numpy_steps}: {med:7.3f} s  "
              f"{rate['numpy'] / 1e3:6.1f} k vehicle-steps/s  (max |numpy - simulate| of the final states "
              f"{diff:.1e})", flush=True)
    print(f"# after: {load_line()}")
    print(f"# default: {rate['default'] / 1e6:.2f} M vehicle-steps/s = {rate['default'] / rate['numpy']:.0f}x the numpy "
          f"per-vehicle simulator, {rate['default'] / rate.get('tensor', float('nan')):.0f}x the tensor path; "
          f"time default / threads=1 = {rate['threads=1'] / rate['default']:.2f} (the bound on a busy machine: 1.3)")
    verdict = "meets" if rate["default"] >= 1e6 else "misses"
    print(f"# target >= 1 M vehicle-steps/s at Q = 729, N = 3000 with default arguments: {verdict} it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
