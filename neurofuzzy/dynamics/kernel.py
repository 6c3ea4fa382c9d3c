"""The default simulation kernel: whole RK4 trajectories of eq. 3 in C, built once per machine.

At the batch sizes of this project (Q = 10^2 ... 10^5 vehicles) the tensor right-hand side of
:mod:`neurofuzzy.dynamics.rhs` is bound by the cost of launching operations (about 1000 per RK4 step, ~2 us
each), not by arithmetic. This module holds the same right-hand side as a small C function, term by term in the
order of :func:`neurofuzzy.dynamics.rhs.rhs_rows`, and a driver that integrates each vehicle over many steps
while its state stays in registers:

    for each vehicle i (a slice of the batch per thread):
        for each step k:  c = sat(cmd_k);  y <- RK4(y, c, h_k)  (the tableau of neurofuzzy.dynamics.integrators)
                          accept y if finite and |theta| < pitch limit, else freeze it and set the status
                          every record_every-th state is written out

It is compiled with the system C compiler (``cc``, or ``$CC``) on first use, about a second, into a per-machine
cache (``$NEUROFUZZY_CACHE`` or ``~/.cache/neurofuzzy``, keyed by the source, the compiler and the CPU;
:mod:`neurofuzzy.utils.cbuild`), and loaded with :mod:`ctypes`, which releases the GIL, so threads can integrate
disjoint slices of the batch. Without a compiler :func:`load_kernel` returns ``None`` and :func:`neurofuzzy.dynamics.simulate` uses the tensor path.

The arithmetic is IEEE float64 without contraction (``-ffp-contract=off``); the results equal the tensor path to
rounding (``tests/dynamics/test_kernel.py`` checks 1e-12 on random states, controls and coefficients).

Shape:
    ``y`` ``(state, batch)``, state = 15 (vehicle state and actuators); ``P`` ``(param, batch)``
    (:meth:`~neurofuzzy.dynamics.params.VehicleParams.stacked`); commands ``(time, control, 1)`` (shared) or
    ``(time, control, batch)``; records ``(batch, time, state)`` and ``(batch, time, control)``.
"""

from __future__ import annotations

import ctypes
import functools

import torch

from neurofuzzy.dynamics.forces import N_STRIPS, strip_positions
from neurofuzzy.dynamics.params import VehicleParams
from neurofuzzy.dynamics.terms import Terms
from neurofuzzy.utils.cbuild import build_library, cache_dir, run_in_blocks

__all__ = ["load_kernel", "run_kernel", "kernel_flags", "cache_dir"]

_C_BODY = r"""
#include <math.h>
#include <stdint.h>

/* lanes: LN vehicles side by side (the RK4 stage sums vectorize; the right-hand side is scalar code per lane:
   a libmvec-vectorised build of it measured slower, 2.7 vs 3.5 M vehicle-steps per CPU-second) */
#define LANES_LOOP for (int l = 0; l < LN; l++)

#define NSTRIP %(nstrip)d
#define NS 15
#define LN 8  /* vehicles integrated side by side */

/* dy = f(y) for LN vehicles; the terms in the order of neurofuzzy.dynamics.rhs.rhs_rows */
static void rhs(const double (*restrict y)[LN], const double (*restrict c)[LN], const double (*restrict p)[LN],
                int flags, const double *restrict xi, double (*restrict dy)[LN])
{
    /* switched-off terms are multiplied by 0 (x - 1 * t is x - t exactly), so the lane loop has no branches */
    const double f_cor = flags & 1 ? 1.0 : 0.0, f_dmp = flags & 2 ? 1.0 : 0.0, f_hull = flags & 4 ? 1.0 : 0.0;
    const double f_rst = flags & 8 ? 1.0 : 0.0, f_act = flags & 16 ? 1.0 : 0.0;
    LANES_LOOP {
        const double phi = y[3][l], theta = y[4][l], psi = y[5][l], u = y[6][l], v = y[7][l], w = y[8][l];
        const double pr = y[9][l], q = y[10][l], r = y[11][l], d_r = y[12][l], d_s = y[13][l], n = y[14][l];
        double X = 0, Y = 0, Z = 0, K = 0, Mm = 0, N = 0;
        const double U2 = u * u + v * v + w * w;
        const double U = sqrt(U2);
        {  /* Coriolis-centripetal: -(C_RB + C_A) nu, Munk moments zeroed */
            const double mzg = p[P_mzg][l], m = p[P_m][l];
            X = X - f_cor * (m * (q * w - r * v) + mzg * pr * r);
            Y = Y - f_cor * (m * (r * u - pr * w) + mzg * q * r - p[P_A3][l] * w * pr);
            Z = Z - f_cor * (m * (pr * v - q * u) - mzg * (pr * pr + q * q) + p[P_A2][l] * v * pr);
            K = K - f_cor * (mzg * (w * pr - u * r) + p[P_k_vw][l] * v * w + p[P_k_qr][l] * q * r);
            Mm = Mm - f_cor * (mzg * (w * q - v * r) + p[P_k_pr][l] * pr * r);
            N = N - f_cor * (p[P_k_pq][l] * pr * q);
        }
        {  /* linear damping, surge and sway times exp(-D_decay U) */
            const double decay = exp(-p[P_decay][l] * U);
            X = X - f_dmp * (p[P_d_u][l] * decay * u);
            Y = Y - f_dmp * (p[P_d_v][l] * decay * v);
            Z = Z - f_dmp * (p[P_d_w][l] * w);
            K = K - f_dmp * (p[P_d_p][l] * pr);
            Mm = Mm - f_dmp * (p[P_d_q][l] * q);
            N = N - f_dmp * (p[P_d_r][l] * r);
        }
        {  /* hull lift/drag and strip-theory cross-flow */
            const double alpha = atan2(w, u);
            const double qU = p[P_qS][l] * U2;
            const double CL = p[P_CL_alpha][l] * alpha;
            const double F_drag = qU * (p[P_CD_0][l] + p[P_k_ind][l] * CL * CL);
            const double F_lift = qU * CL;
            const double hh = sqrt(u * u + w * w);
            const double hs = hh > 0 ? hh : 1.0;  /* alpha = 0 at u = w = 0; divisions outside the selects */
            const double ca = hh > 0 ? u / hs : 1.0, sa = hh > 0 ? w / hs : 0.0;
            const double Lr = p[P_L][l] * r;
            double Ys = 0, Ns = 0;
            _Pragma("GCC unroll 32") for (int k = 0; k < NSTRIP; k++) {
                const double f = v + xi[k] * Lr;
                const double g = f * fabs(f);
                Ys += g;
                Ns += xi[k] * g;
            }
            X = X + f_hull * (sa * F_lift - ca * F_drag);
            Y = Y + f_hull * (p[P_c_Y][l] * Ys);
            Z = Z + f_hull * (-(sa * F_drag + ca * F_lift));
            N = N + f_hull * (p[P_c_Y][l] * p[P_L][l] * Ns);
        }
        const double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta);
        {  /* restoring g(eta) */
            X = X - f_rst * (p[P_WmB][l] * st);
            Y = Y + f_rst * (p[P_WmB][l] * ct * sf);
            Z = Z + f_rst * (p[P_WmB][l] * ct * cf);
            K = K - f_rst * (p[P_zgW][l] * ct * sf);
            Mm = Mm - f_rst * (p[P_zgW][l] * st);
        }
        {  /* propeller and fins */
            const double n_pos = n > 0 ? n : (n == n ? 0.0 : n);  /* max(n, 0), NaN stays NaN */
            const double X_p = p[P_a_T][l] * fabs(n) * n + p[P_b_T][l] * U * n_pos;
            const double K_p = p[P_a_K][l] * fabs(n) * n + p[P_b_K][l] * U * n_pos;
            const double Y_r = -p[P_q_r][l] * (u * u + v * v) * d_r;
            const double Z_s = -p[P_q_s][l] * (u * u + w * w) * d_s;
            const double X_f = Y_r * d_r + Z_s * d_s;
            X = X + f_act * (X_p + X_f);
            Y = Y + f_act * Y_r;
            Z = Z + f_act * Z_s;
            K = K + f_act * K_p;
            Mm = Mm - f_act * (p[P_x_s][l] * Z_s);
            N = N + f_act * (p[P_x_r][l] * Y_r);
        }
        const double cp = cos(psi), sp = sin(psi);
        const double a = v * sf + w * cf, b = v * cf - w * sf;
        const double h = u * ct + a * st, qr = q * sf + r * cf;
        dy[0][l] = cp * h - sp * b;
        dy[1][l] = sp * h + cp * b;
        dy[2][l] = a * ct - u * st;
        dy[3][l] = pr + qr * (st / ct);
        dy[4][l] = q * cf - r * sf;
        dy[5][l] = qr / ct;
        dy[6][l] = p[P_i_uu][l] * X + p[P_i_uq][l] * Mm;
        dy[7][l] = p[P_i_vv][l] * Y + p[P_i_vp][l] * K;
        dy[8][l] = p[P_i_ww][l] * Z;
        dy[9][l] = p[P_i_vp][l] * Y + p[P_i_pp][l] * K;
        dy[10][l] = p[P_i_uq][l] * X + p[P_i_qq][l] * Mm;
        dy[11][l] = p[P_i_rr][l] * N;
        dy[12][l] = (c[0][l] - d_r) * p[P_inv_T_delta][l];
        dy[13][l] = (c[1][l] - d_s) * p[P_inv_T_delta][l];
        dy[14][l] = (c[2][l] - n) * p[P_inv_T_n][l];
    }
}

static void axpy(double (*restrict out)[LN], const double (*y)[LN], double a, const double (*restrict k)[LN])
{
    for (int s = 0; s < NS; s++)
        LANES_LOOP out[s][l] = y[s][l] + a * k[s][l];
}

/* Integrate vehicles [i0, i1) over nsteps RK4 steps; see the Python docstring for the layouts. */
void nf_rk4(int64_t Q, int64_t i0, int64_t i1, int64_t nsteps, const double *hs, const double *cmd,
            int64_t cmd_batched, const double *P, const double *xi, double *Y, int8_t *status, int64_t *n_ok,
            double pitch_limit, int64_t flags, int64_t record_every, int64_t phase, int64_t R, int64_t r0,
            double *states, double *acts)
{
    double p[NP][LN], y[NS][LN], z[NS][LN], k1[NS][LN], k2[NS][LN], k3[NS][LN], k4[NS][LN], y1[NS][LN];
    double c[3][LN], lim[3][LN];
    const int64_t stride = cmd_batched ? Q : 1;
    for (int64_t b0 = i0; b0 < i1; b0 += LN) {
        const int nl = (int)(i1 - b0 < LN ? i1 - b0 : LN);
        int ok[LN];
        int64_t acc[LN], idx[LN];
        for (int l = 0; l < LN; l++) {
            idx[l] = b0 + (l < nl ? l : nl - 1);  /* idle lanes repeat the last vehicle and are not written */
            for (int j = 0; j < NP; j++) p[j][l] = P[j * Q + idx[l]];
            for (int s = 0; s < NS; s++) y[s][l] = Y[s * Q + idx[l]];
            lim[0][l] = lim[1][l] = p[P_delta_max][l];
            lim[2][l] = p[P_n_max][l];
            ok[l] = status[idx[l]] == 0;
            acc[l] = 0;
        }
        int64_t r = r0;
        for (int64_t k = 0; k < nsteps; k++) {
            int any = 0;
            for (int l = 0; l < nl; l++) any |= ok[l];
            if (any) {
                const double H = hs[k];
                const double *ck = cmd + k * 3 * stride;
                for (int j = 0; j < 3; j++)
                    for (int l = 0; l < LN; l++) {
                        const double cj = ck[j * stride + (cmd_batched ? idx[l] : 0)];
                        const double lo = cj < lim[j][l] ? cj : (cj == cj ? lim[j][l] : cj);
                        c[j][l] = lo > -lim[j][l] ? lo : (lo == lo ? -lim[j][l] : lo);
                    }
                const double a2 = H * 0.5, w1 = H * (1.0 / 6.0), w2 = H * (1.0 / 3.0);
                rhs(y, c, p, (int)flags, xi, k1);
                axpy(z, y, a2, k1);
                rhs(z, c, p, (int)flags, xi, k2);
                axpy(z, y, a2, k2);
                rhs(z, c, p, (int)flags, xi, k3);
                axpy(z, y, H, k3);
                rhs(z, c, p, (int)flags, xi, k4);
                axpy(y1, y, w1, k1);
                axpy(y1, y1, w2, k2);
                axpy(y1, y1, w2, k3);
                axpy(y1, y1, w1, k4);
                for (int l = 0; l < nl; l++) {
                    if (!ok[l]) continue;
                    int finite = 1;
                    for (int s = 0; s < NS; s++) finite &= isfinite(y1[s][l]) != 0;
                    if (finite && fabs(y1[4][l]) < pitch_limit) {
                        for (int s = 0; s < NS; s++) y[s][l] = y1[s][l];
                        acc[l]++;
                    } else {
                        status[idx[l]] = finite ? 2 : 1;  /* STATUS_PITCH_SINGULAR, STATUS_NONFINITE */
                        ok[l] = 0;
                    }
                }
            }
            if ((phase + k + 1) %% record_every == 0) {
                for (int l = 0; l < nl; l++) {
                    double *so = states + (idx[l] * R + r) * 12, *ao = acts + (idx[l] * R + r) * 3;
                    for (int s = 0; s < 12; s++) so[s] = y[s][l];
                    for (int s = 0; s < 3; s++) ao[s] = y[12 + s][l];
                }
                r++;
            }
        }
        for (int l = 0; l < nl; l++) {
            for (int s = 0; s < NS; s++) Y[s * Q + idx[l]] = y[s][l];
            n_ok[idx[l]] += acc[l];
        }
    }
}
"""

_FLAGS = ("coriolis", "damping", "hull", "restoring", "actuation")


def _source() -> str:
    defines = "".join(f"#define P_{name} {k}\n" for k, name in enumerate(VehicleParams._fields))
    return f"#define NP {len(VehicleParams._fields)}\n" + defines + _C_BODY % {"nstrip": N_STRIPS}


def _build(verbose: bool):
    """The ``nf_rk4`` ctypes function (built or found in the cache), or ``None`` if it does not build."""
    lib = build_library("nf_rk4", _source(), what="simulation kernel", verbose=verbose)
    if lib is None:
        return None
    fn = lib.nf_rk4
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    fn.argtypes = [i64, i64, i64, i64, ptr, ptr, i64, ptr, ptr, ptr, ptr, ptr, ctypes.c_double, i64, i64, i64, i64,
                   i64, ptr, ptr]
    fn.restype = None
    return fn


def _agrees(fn) -> bool:
    """One RK4 step of 11 perturbed REMUS 100 vehicles (an idle lane included) against the tensor path."""
    from neurofuzzy.dynamics.integrators import get_integrator
    from neurofuzzy.dynamics.params import pack
    from neurofuzzy.dynamics.rhs import rhs
    from neurofuzzy.dynamics.vehicle import remus100

    Q = 11
    g = torch.Generator().manual_seed(0)
    veh = remus100(z_g=0.02 * (1 + 0.2 * torch.rand(Q, generator=g, dtype=torch.float64)))
    p = pack(veh, Q)
    y = 0.3 * torch.randn(15, Q, generator=g, dtype=torch.float64)
    y[6] += 1.5
    y[14] = 900.0
    c = torch.tensor([0.1, -0.1, 1000.0], dtype=torch.float64).unsqueeze(1).expand(3, Q)
    xi = strip_positions(torch.float64)
    ref = get_integrator("rk4").advance(lambda z: rhs(z, c, p, xi, Terms()), y, 0.05)
    out, status, n_ok = y.clone(), torch.zeros(Q, dtype=torch.int8), torch.zeros(Q, dtype=torch.int64)
    states, acts = torch.empty(Q, 1, 12, dtype=torch.float64), torch.empty(Q, 1, 3, dtype=torch.float64)
    run_kernel(fn, out, c[:, :1].unsqueeze(0).contiguous(), p.stacked().contiguous(), xi.flatten().contiguous(),
               torch.tensor([0.05], dtype=torch.float64), status, n_ok, 1.5, kernel_flags(Terms()), 1, 0, states,
               acts, 0)
    return bool(torch.allclose(out, ref, rtol=1e-10, atol=1e-12)) and bool((n_ok == 1).all())


@functools.lru_cache(maxsize=1)
def load_kernel(verbose: bool = True):
    """The compiled ``nf_rk4`` (a ctypes function), built on first use on this machine and checked against the
    tensor path on one step; ``None`` when no C compiler works or the check fails (``NEUROFUZZY_NO_KERNEL=1`` also
    disables it)."""
    fn = _build(verbose)
    return fn if fn is not None and _agrees(fn) else None


def kernel_flags(terms: Terms) -> int:
    """The bit mask of switched-on terms (bit k for ``Terms`` field k: coriolis, damping, hull, restoring,
    actuation)."""
    return sum(1 << k for k, name in enumerate(_FLAGS) if getattr(terms, name))


def run_kernel(fn, y: torch.Tensor, commands: torch.Tensor, P: torch.Tensor, xi: torch.Tensor, h: torch.Tensor,
               status: torch.Tensor, n_ok: torch.Tensor, pitch_limit: float, flags: int, record_every: int,
               phase: int, states: torch.Tensor, actuators: torch.Tensor, r0: int, threads: int = 1) -> int:
    """``len(h)`` RK4 steps of every vehicle, in place on ``y`` (15, Q), ``status``, ``n_ok``; records go to rows
    ``r0, r0 + 1, ...`` of ``states`` (Q, R, 12) and ``actuators`` (Q, R, 3). ``threads`` > 1 splits the batch
    over Python threads (the C call releases the GIL). Returns the number of rows recorded."""
    Q, nsteps = y.shape[1], h.numel()
    R = states.shape[1]
    for name, x, dt in (("y", y, torch.float64), ("commands", commands, torch.float64), ("P", P, torch.float64),
                        ("h", h, torch.float64), ("status", status, torch.int8), ("n_ok", n_ok, torch.int64),
                        ("states", states, torch.float64), ("actuators", actuators, torch.float64)):
        assert x.dtype == dt and x.is_contiguous() and x.device.type == "cpu", name
    assert commands.shape[0] >= nsteps and commands.shape[1] == 3 and commands.shape[2] in (1, Q)
    batched = int(commands.shape[2] == Q and Q > 1)
    args = (h.data_ptr(), commands.data_ptr(), batched, P.data_ptr(), xi.data_ptr(), y.data_ptr(),
            status.data_ptr(), n_ok.data_ptr(), float(pitch_limit), int(flags), int(record_every), int(phase),
            int(R), int(r0), states.data_ptr(), actuators.data_ptr())
    block = max(8, Q // (16 * max(1, int(threads))) // 8 * 8)  # small blocks taken in turn (whole lanes of 8)
    run_in_blocks(lambda i0, i1: fn(Q, i0, i1, nsteps, *args), Q, min(int(threads), (Q + 7) // 8), block)
    return sum(1 for k in range(nsteps) if (phase + k + 1) % record_every == 0)
