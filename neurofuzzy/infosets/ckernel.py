"""The default minimum-volume ellipsoid solver: the active-set Khachiyan iterations of :mod:`.mvee` in C.

The tensor solver of :func:`neurofuzzy.infosets.mvee` runs all clouds of a chunk side by side, and its cost is
the launch of a few dozen small operations per iteration (a median of about 100 pairwise steps per cloud), so it is
bound by per-operation overhead, which doubles when another process holds a core. This module runs the same
algorithm one cloud at a time in C, where a step is a few thousand flops on data in the cache:

    for each cloud (a slice of the chunk per thread):
        Kumar-Yildirim start (the same random directions as the tensor path) + the 4(n+1) farthest points
        repeat (at most ``max_rounds``):
            pairwise steps (weight from the supported point of least kappa to the point of largest kappa, exact line
            search, rank-2 update of M^-1 and of every kappa); every ``newton_every``-th step a Newton step on the
            support's face; M^-1 recomputed from scratch every 64 steps
            until the gap max(max kappa/d - 1, 1 - min_{u>0} kappa/d) <= tol or the iteration budget is spent
            score every point with M^-1 recomputed from scratch; done if none is above 1 + tol,
            else add the ``grow`` highest-scoring points outside the active set and go on

The input is a chunk's whitened, padded clouds Y (T, N, n) (the lift q = (y, 1) is implicit); the output is the
weights W (T, N) on the simplex, the iterations and the achieved gap per cloud, and a status (0: solved; 1: a
moment matrix was not positive definite or a number went non-finite), so the caller re-solves the rare failed
clouds on the tensor path. Built on first use with the system C compiler (:mod:`neurofuzzy.utils.cbuild`);
``None`` from :func:`load_mvee_kernel` (no compiler, ``NEUROFUZZY_NO_KERNEL=1``, or a failed check against the
tensor path) leaves the tensor path in use.

Shape:
    Y: (time, points, state)  dirs: (state, state)  ->  W: (time, points), iterations, gap, status: (time,)
"""

from __future__ import annotations

import ctypes
import functools

import torch

from neurofuzzy.utils.cbuild import build_library, run_in_blocks

__all__ = ["load_mvee_kernel", "run_mvee_kernel", "MAX_STATE"]

#: largest state dimension the kernel is built for (its small matrices live on the stack); above it the tensor path
MAX_STATE = 63

_SOURCE = r"""
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define MAXD 64
#define REFRESH 64

/* Cholesky a = L L^T (lower, row-major, in place); 0 when positive definite */
static int cholesky(double *restrict a, int n)
{
    for (int j = 0; j < n; j++) {
        double s = a[j * n + j];
        for (int k = 0; k < j; k++) s -= a[j * n + k] * a[j * n + k];
        if (!(s > 0.0)) return 1;
        const double l = sqrt(s);
        a[j * n + j] = l;
        for (int i = j + 1; i < n; i++) {
            double t = a[i * n + j];
            for (int k = 0; k < j; k++) t -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = t / l;
        }
    }
    return 0;
}

/* inv = (L L^T)^-1 from the Cholesky factor L (d x d); t is d*d scratch */
static void cholesky_inverse(const double *restrict L, int d, double *restrict inv, double *restrict t)
{
    for (int i = 0; i < d * d; i++) t[i] = 0.0;  /* t = L^-1, lower */
    for (int j = 0; j < d; j++) {
        t[j * d + j] = 1.0 / L[j * d + j];
        for (int i = j + 1; i < d; i++) {
            double s = 0.0;
            for (int k = j; k < i; k++) s += L[i * d + k] * t[k * d + j];
            t[i * d + j] = -s / L[i * d + i];
        }
    }
    for (int r = 0; r < d; r++)
        for (int c = 0; c <= r; c++) {
            double s = 0.0;
            for (int k = r; k < d; k++) s += t[k * d + r] * t[k * d + c];
            inv[r * d + c] = s;
            inv[c * d + r] = s;
        }
}

typedef struct {
    int N, n, d, cap, K;
    const double *Y;          /* this cloud's points (N, n) */
    double *Pt;               /* d x cap: active point a in column a, lifted (last row 1) */
    double *u, *kap, *pj, *pk, *score, *H, *A, *y, *ds;
    int *act, *sup;
    char *inset;
    double Minv[MAXD * MAXD], M[MAXD * MAXD], T[MAXD * MAXD];
} Work;

static void add_point(Work *w, int q, double weight)
{
    if (w->inset[q]) {  /* already active: its weight accumulates */
        for (int a = 0; a < w->K; a++)
            if (w->act[a] == q) { w->u[a] += weight; return; }
    }
    const int a = w->K++;
    w->act[a] = q;
    w->inset[q] = 1;
    w->u[a] = weight;
    for (int c = 0; c < w->n; c++) w->Pt[c * w->cap + a] = w->Y[(int64_t)q * w->n + c];
    w->Pt[w->n * w->cap + a] = 1.0;
}

/* M = sum_a u_a q_a q_a^T over the support (+ c * sum_a v_a q_a q_a^T when v is given) */
static void moments(const Work *w, const double *restrict u, double *restrict M)
{
    const int d = w->d, cap = w->cap;
    for (int i = 0; i < d * d; i++) M[i] = 0.0;
    for (int a = 0; a < w->K; a++) {
        if (u[a] == 0.0) continue;
        for (int r = 0; r < d; r++) {
            const double ur = u[a] * w->Pt[r * cap + a];
            for (int c = 0; c <= r; c++) M[r * d + c] += ur * w->Pt[c * cap + a];
        }
    }
    for (int r = 0; r < d; r++)
        for (int c = 0; c < r; c++) M[c * d + r] = M[r * d + c];
}

/* M^-1 and every kappa from scratch; 1 when M is not positive definite */
static int refresh(Work *w)
{
    const int d = w->d, cap = w->cap, K = w->K;
    moments(w, w->u, w->M);
    if (cholesky(w->M, d)) return 1;
    cholesky_inverse(w->M, d, w->Minv, w->T);
    double *restrict kap = w->kap, *restrict h = w->pj;
    for (int a = 0; a < K; a++) kap[a] = 0.0;
    for (int r = 0; r < d; r++) {
        for (int a = 0; a < K; a++) h[a] = 0.0;
        for (int c = 0; c < d; c++) {
            const double m = w->Minv[r * d + c];
            const double *restrict pc = w->Pt + c * cap;
            for (int a = 0; a < K; a++) h[a] += m * pc[a];
        }
        const double *restrict pr = w->Pt + r * cap;
        for (int a = 0; a < K; a++) kap[a] += pr[a] * h[a];
    }
    return 0;
}

/* weight t from k (least kappa on the support) to j (largest kappa): exact line search, rank-2 update */
static void pairwise(Work *w, int j, int k, double kmax, double kmin)
{
    const int d = w->d, cap = w->cap, K = w->K;
    double gj[MAXD], gk[MAXD];
    for (int r = 0; r < d; r++) {
        double sj = 0.0, sk = 0.0;
        for (int c = 0; c < d; c++) {
            sj += w->Minv[r * d + c] * w->Pt[c * cap + j];
            sk += w->Minv[r * d + c] * w->Pt[c * cap + k];
        }
        gj[r] = sj;
        gk[r] = sk;
    }
    double kjk = 0.0;
    for (int r = 0; r < d; r++) kjk += gj[r] * w->Pt[r * cap + k];
    double den = 2.0 * (kmax * kmin - kjk * kjk);
    if (den < 1e-300) den = 1e-300;
    double t = (kmax - kmin) / den;
    const double uk = w->u[k];
    const int drop = t >= uk;
    if (t > uk) t = uk;
    const double det = (1.0 + t * kmax) * (1.0 - t * kmin) + (t * kjk) * (t * kjk);
    const double z11 = t * (1.0 - t * kmin) / det, z12 = t * t * kjk / det, z22 = -t * (1.0 + t * kmax) / det;
    for (int r = 0; r < d; r++)
        for (int c = 0; c < d; c++)
            w->Minv[r * d + c] -= z11 * gj[r] * gj[c] + z12 * (gj[r] * gk[c] + gk[r] * gj[c]) + z22 * gk[r] * gk[c];
    double *restrict pj = w->pj, *restrict pk = w->pk, *restrict kap = w->kap;
    for (int a = 0; a < K; a++) { pj[a] = 0.0; pk[a] = 0.0; }
    for (int r = 0; r < d; r++) {
        const double *restrict pr = w->Pt + r * cap;
        const double a1 = gj[r], a2 = gk[r];
        for (int a = 0; a < K; a++) { pj[a] += pr[a] * a1; pk[a] += pr[a] * a2; }
    }
    for (int a = 0; a < K; a++) kap[a] -= z11 * pj[a] * pj[a] + 2.0 * z12 * pj[a] * pk[a] + z22 * pk[a] * pk[a];
    w->u[j] += t;
    w->u[k] -= t;
    if (drop) w->u[k] = 0.0;
}

static double logdet_of(double *restrict M, int d)
{
    if (cholesky(M, d)) return -INFINITY;
    double s = 0.0;
    for (int i = 0; i < d; i++) s += log(M[i * d + i]);
    return 2.0 * s;
}

/* Newton step for max log det M(u) on the face of the support: (G o G) y = 1, u + delta = 2u - y / 1^T y, the
   best of the steps {0, 1, 1/2, 1/4} (each clipped to the face) by log det; M^-1 is left stale */
static void newton(Work *w)
{
    const int d = w->d, cap = w->cap, K = w->K;
    int s = 0;
    for (int a = 0; a < K; a++)
        if (w->u[a] > 0.0) w->sup[s++] = a;
    double *restrict H = w->H, *restrict A = w->A;
    for (int b = 0; b < s; b++)  /* H[b] = M^-1 q_sup[b] */
        for (int r = 0; r < d; r++) {
            double acc = 0.0;
            for (int c = 0; c < d; c++) acc += w->Minv[r * d + c] * w->Pt[c * cap + w->sup[b]];
            H[b * d + r] = acc;
        }
    double dmax = 0.0;
    for (int a = 0; a < s; a++)
        for (int b = 0; b <= a; b++) {
            double g = 0.0;
            for (int r = 0; r < d; r++) g += w->Pt[r * cap + w->sup[a]] * H[b * d + r];
            A[a * s + b] = g * g;
            A[b * s + a] = g * g;
        }
    for (int a = 0; a < s; a++) if (A[a * s + a] > dmax) dmax = A[a * s + a];
    for (int a = 0; a < s; a++) A[a * s + a] += 1e-13 * dmax;
    if (cholesky(A, s)) return;
    double *restrict y = w->y, *restrict ds = w->ds;
    for (int a = 0; a < s; a++) {  /* forward: L z = 1 */
        double t = 1.0;
        for (int k = 0; k < a; k++) t -= A[a * s + k] * y[k];
        y[a] = t / A[a * s + a];
    }
    for (int a = s - 1; a >= 0; a--) {  /* back: L^T y = z */
        double t = y[a];
        for (int k = a + 1; k < s; k++) t -= A[k * s + a] * y[k];
        y[a] = t / A[a * s + a];
    }
    double sy = 0.0;
    for (int a = 0; a < s; a++) sy += y[a];
    double amax = INFINITY;
    for (int a = 0; a < s; a++) {
        ds[a] = w->u[w->sup[a]] - y[a] / sy;
        if (!isfinite(ds[a])) return;
        if (ds[a] < 0.0) {
            const double lim = w->u[w->sup[a]] / -ds[a];
            if (lim < amax) amax = lim;
        }
    }
    double dM[MAXD * MAXD];
    moments(w, w->u, w->M);
    for (int i = 0; i < d * d; i++) dM[i] = 0.0;
    for (int b = 0; b < s; b++) {
        const int a = w->sup[b];
        for (int r = 0; r < d; r++) {
            const double ur = ds[b] * w->Pt[r * cap + a];
            for (int c = 0; c < d; c++) dM[r * d + c] += ur * w->Pt[c * cap + a];
        }
    }
    for (int i = 0; i < d * d; i++) w->T[i] = w->M[i];
    double best = 0.0, best_ld = logdet_of(w->T, d);
    const double steps[3] = {1.0, 0.5, 0.25};
    for (int i = 0; i < 3; i++) {
        const double al = steps[i] < amax ? steps[i] : amax;
        for (int e = 0; e < d * d; e++) w->T[e] = w->M[e] + al * dM[e];
        const double ld = logdet_of(w->T, d);
        if (ld > best_ld) { best_ld = ld; best = al; }
    }
    for (int b = 0; b < s; b++) {
        double v = w->u[w->sup[b]] + best * ds[b];
        w->u[w->sup[b]] = v > 0.0 ? v : 0.0;
    }
    double mx = 0.0, sum = 0.0;
    for (int a = 0; a < K; a++) if (w->u[a] > mx) mx = w->u[a];
    for (int a = 0; a < K; a++) {
        if (w->u[a] <= 1e-15 * mx) w->u[a] = 0.0;
        sum += w->u[a];
    }
    for (int a = 0; a < K; a++) w->u[a] /= sum;
}

/* steps on the active set until gap <= tol or the budget is spent; 1 on a numerical failure */
static int inner(Work *w, double tol, int64_t max_iter, int64_t newton_every, int64_t *iters)
{
    const double d = (double)w->d;
    for (;;) {
        if (refresh(w)) return 1;
        for (int r = 0; r < REFRESH; r++) {
            int j = 0, k = -1;
            double kmax = -INFINITY, kmin = INFINITY;
            for (int a = 0; a < w->K; a++) {
                const double v = w->kap[a];
                if (v > kmax) { kmax = v; j = a; }
                if (w->u[a] > 0.0 && v < kmin) { kmin = v; k = a; }
            }
            const double gap = fmax(kmax / d - 1.0, 1.0 - kmin / d);
            if (k < 0 || !isfinite(gap)) return 1;
            if (gap <= tol || *iters >= max_iter) return 0;
            if (newton_every > 0 && r % newton_every == newton_every - 1) {
                newton(w);
                if (refresh(w)) return 1;
            } else {
                pairwise(w, j, k, kmax, kmin);
            }
            (*iters)++;
        }
    }
}

/* the Kumar-Yildirim points (weight 1/(2n) each) and the `extra` farthest points (weight 0) */
static void start(Work *w, const double *restrict dirs, int64_t extra)
{
    const int n = w->n, N = w->N;
    const double *Y = w->Y;
    double basis[MAXD * MAXD], b[MAXD], diff[MAXD];
    double amax = 0.0;
    for (int64_t i = 0; i < (int64_t)N * n; i++) if (fabs(Y[i]) > amax) amax = fabs(Y[i]);
    const double tiny = 1e-12 * amax;
    for (int i = 0; i < n; i++) {
        for (int c = 0; c < n; c++) b[c] = dirs[i * n + c];
        for (int k = 0; k < i; k++) {
            double p = 0.0;
            for (int c = 0; c < n; c++) p += basis[k * n + c] * dirs[i * n + c];
            for (int c = 0; c < n; c++) b[c] -= p * basis[k * n + c];
        }
        double nb = 0.0;
        for (int c = 0; c < n; c++) nb += b[c] * b[c];
        nb = sqrt(nb);
        if (nb < 1e-300) nb = 1e-300;
        for (int c = 0; c < n; c++) b[c] /= nb;
        int hi = 0, lo = 0;
        double phi = -INFINITY, plo = INFINITY;
        for (int q = 0; q < N; q++) {
            double p = 0.0;
            for (int c = 0; c < n; c++) p += b[c] * Y[(int64_t)q * n + c];
            if (p > phi) { phi = p; hi = q; }
            if (p < plo) { plo = p; lo = q; }
        }
        add_point(w, hi, 0.5 / n);
        add_point(w, lo, 0.5 / n);
        for (int c = 0; c < n; c++) diff[c] = Y[(int64_t)hi * n + c] - Y[(int64_t)lo * n + c];
        for (int k = 0; k < i; k++) {
            double p = 0.0;
            for (int c = 0; c < n; c++) p += basis[k * n + c] * diff[c];
            for (int c = 0; c < n; c++) diff[c] -= p * basis[k * n + c];
        }
        double nd = 0.0;
        for (int c = 0; c < n; c++) nd += diff[c] * diff[c];
        nd = sqrt(nd);
        for (int c = 0; c < n; c++) basis[i * n + c] = nd > tiny ? diff[c] / nd : b[c];
    }
    for (int q = 0; q < N; q++) {
        double r2 = 0.0;
        for (int c = 0; c < n; c++) r2 += Y[(int64_t)q * n + c] * Y[(int64_t)q * n + c];
        w->score[q] = r2;
    }
    for (int64_t e = 0; e < extra && w->K < N; e++) {
        int best = -1;
        for (int q = 0; q < N; q++)
            if (!w->inset[q] && (best < 0 || w->score[q] > w->score[best])) best = q;
        add_point(w, best, 0.0);
    }
}

void nf_mvee(int64_t T, int64_t N, int64_t n, const double *Y, const double *dirs, int64_t extra, double tol,
             int64_t max_iter, int64_t newton_every, int64_t grow, int64_t max_rounds, int64_t t0, int64_t t1,
             double *W, int64_t *iters, double *gap, int8_t *status)
{
    const int d = (int)n + 1;
    Work w;
    w.N = (int)N; w.n = (int)n; w.d = d; w.cap = (int)N;
    w.Pt = malloc(sizeof(double) * d * N);
    w.u = malloc(sizeof(double) * N); w.kap = malloc(sizeof(double) * N); w.pj = malloc(sizeof(double) * N);
    w.pk = malloc(sizeof(double) * N); w.score = malloc(sizeof(double) * N); w.y = malloc(sizeof(double) * N);
    w.ds = malloc(sizeof(double) * N); w.H = malloc(sizeof(double) * N * d);
    w.act = malloc(sizeof(int) * N); w.sup = malloc(sizeof(int) * N); w.inset = malloc(N);
    int64_t a_cap = 0;
    w.A = NULL;
    if (!w.Pt || !w.u || !w.kap || !w.pj || !w.pk || !w.score || !w.y || !w.ds || !w.H || !w.act || !w.sup
        || !w.inset) {
        for (int64_t t = t0; t < t1; t++) status[t] = 1;
        goto out;
    }
    for (int64_t t = t0; t < t1; t++) {
        w.Y = Y + t * N * n;
        w.K = 0;
        memset(w.inset, 0, N);
        start(&w, dirs, extra);
        int64_t it = 0;
        int st = 0;
        double g = INFINITY;
        for (int64_t round = 0; round < max_rounds; round++) {
            if ((int64_t)w.K * w.K > a_cap) {  /* room for the Newton matrix of any support */
                free(w.A);
                a_cap = (int64_t)w.K * w.K;
                w.A = malloc(sizeof(double) * a_cap);
                if (!w.A) { a_cap = 0; st = 1; break; }
            }
            if (inner(&w, tol, max_iter, newton_every, &it) || refresh(&w)) { st = 1; break; }
            double smax = -INFINITY, smin = INFINITY;
            for (int q = 0; q < w.N; q++) {
                const double *yq = w.Y + (int64_t)q * n;
                double s = w.Minv[(d - 1) * d + (d - 1)];
                for (int r = 0; r < d - 1; r++) {
                    double acc = 2.0 * w.Minv[r * d + (d - 1)];
                    for (int c = 0; c < d - 1; c++) acc += w.Minv[r * d + c] * yq[c];
                    s += yq[r] * acc;
                }
                w.score[q] = s / d;
                if (w.score[q] > smax) smax = w.score[q];
            }
            for (int a = 0; a < w.K; a++)
                if (w.u[a] > 0.0 && w.score[w.act[a]] < smin) smin = w.score[w.act[a]];
            g = fmax(smax - 1.0, 1.0 - smin);
            if (!isfinite(g)) { st = 1; break; }
            if (!(smax > 1.0 + tol) || it >= max_iter || w.K >= w.N) break;
            for (int64_t e = 0; e < grow && w.K < w.N; e++) {
                int best = -1;
                for (int q = 0; q < w.N; q++)
                    if (!w.inset[q] && (best < 0 || w.score[q] > w.score[best])) best = q;
                add_point(&w, best, 0.0);
            }
        }
        status[t] = (int8_t)st;
        iters[t] = it;
        gap[t] = g;
        double *Wt = W + t * N;
        for (int q = 0; q < w.N; q++) Wt[q] = 0.0;
        if (!st)
            for (int a = 0; a < w.K; a++) Wt[w.act[a]] += w.u[a];
    }
out:
    free(w.Pt); free(w.u); free(w.kap); free(w.pj); free(w.pk); free(w.score); free(w.y); free(w.ds); free(w.H);
    free(w.act); free(w.sup); free(w.inset); free(w.A);
}
"""


@functools.lru_cache(maxsize=1)
def load_mvee_kernel(verbose: bool = True):
    """The compiled ``nf_mvee`` (a ctypes function), built on first use on this machine; ``None`` when no C compiler
    works (``NEUROFUZZY_NO_KERNEL=1`` also disables it)."""
    lib = build_library("nf_mvee", _SOURCE, what="ellipsoid kernel", verbose=verbose)
    if lib is None:
        return None
    fn = lib.nf_mvee
    i64, ptr, dbl = ctypes.c_int64, ctypes.c_void_p, ctypes.c_double
    fn.argtypes = [i64, i64, i64, ptr, ptr, i64, dbl, i64, i64, i64, i64, i64, i64, ptr, ptr, ptr, ptr]
    fn.restype = None
    return fn


def run_mvee_kernel(fn, Y: torch.Tensor, dirs: torch.Tensor, *, extra: int, tol: float, max_iter: int,
                    newton_every: int, grow: int, max_rounds: int = 50, threads: int = 1):
    """Solve every whitened cloud of Y (T, N, n) float64: returns W (T, N), iterations (T,), gap (T,) and status
    (T,) int8 (0 solved, 1 failed: re-solve it on the tensor path). ``threads`` > 1 spreads the clouds over Python
    threads (the C call releases the GIL)."""
    T, N, n = Y.shape
    if not 1 <= n <= MAX_STATE:
        raise ValueError(f"the ellipsoid kernel handles 1..{MAX_STATE} states; got {n}")
    Y = Y.to(torch.float64).contiguous()
    dirs = dirs.to(torch.float64).contiguous()
    assert dirs.shape == (n, n)
    W = torch.zeros(T, N, dtype=torch.float64)
    iters = torch.zeros(T, dtype=torch.int64)
    gap = torch.zeros(T, dtype=torch.float64)
    status = torch.zeros(T, dtype=torch.int8)
    args = (Y.data_ptr(), dirs.data_ptr(), int(extra), float(tol), int(max_iter), int(newton_every), int(grow),
            int(max_rounds))
    outs = (W.data_ptr(), iters.data_ptr(), gap.data_ptr(), status.data_ptr())
    block = max(1, T // (16 * max(1, int(threads))))
    run_in_blocks(lambda i0, i1: fn(T, N, n, *args, i0, i1, *outs), T, threads, block)
    return W, iters, gap, status
