"""A compiled predictor of the physics-structured model: its rollout as generated C, loadable without neurofuzzy.

The TorchScript export of a :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel` runs ~300 torch operations per
right-hand side; at the batch sizes a predictor is called with (1 ... 10^3 vehicles) that overhead, not the
arithmetic, sets its cost. :func:`compile_physics_predictor` writes the same model as a C shared library for the
case **without active rules** (the gains g = 0: a model never fitted, or one whose rules were dropped), where one
model step is ``substeps`` classical RK4 steps of length h = Δτ / substeps of

    η̇ = J(η) ν,   ν̇ = M̃(p)⁻¹ F̃,   F̃ = F(x, a; p0) + Σ_i ΔF_i(δ_i),
    ΔF_i(δ_i) = T_i[j] + w (T_i[j+1] − T_i[j]),   T_i[m] = c_im (F(x, a; P_index(i, m)) − F(x, a; p0)),
    pos = (clip(δ_i, −1, 1) + 1) K,   j = min(⌊pos⌋, 2K − 1),   w = pos − j,

with δ, the knot table (index, coefficients c), M̃(p) (piecewise linear in the same knots: two 2×2 blocks and two
reciprocals) and the force points P from :class:`~neurofuzzy.tms.physics.SecantPhysics`, and the actuator positions
a of RK4's stages exactly along their lags (a(0), a(h/2), a(h) of a(s) = s_c + (a(0) − s_c) e^{−s/T},
:class:`~neurofuzzy.tms.actuators.ActuatorLags`; T and the limits read from p where they are fuzzy parameters).

F is the simulator's own C right-hand side (:mod:`neurofuzzy.dynamics.kernel`'s ``rhs``, sliced out of its source,
not copied) with M⁻¹ = I, so its dy[6..11] are [X, Y, Z, K, M, N] and dy[0..5] the kinematic rates. It is compiled
one vehicle at a time (``LN = 1``) and inlined once per force point with that point's parameters as constants of
the source, so the compiler shares between the points everything that does not depend on the parameter (the
trigonometry, atan2, the square roots, the cross-flow strips): a point costs the few terms its parameter enters,
and per row only the knots of its δ's segment are evaluated. Nothing is reassociated (``-ffp-contract=off``, no
fast-math): every force is the same sum as in the simulator, the differences ΔF are taken as in the torch model,
and the rollout equals :meth:`PhysicsFuzzyModel.rollout` in float64 to rounding (``tests/export/test_compiled.py``).

The files written for ``path`` (e.g. ``predictor.so``): the library; ``predictor.c``, its source (rebuild it with
``cc -O3 -ffp-contract=off -fno-math-errno -fno-trapping-math -fPIC -shared -o predictor.so predictor.c -lm`` on
another operating system or architecture: the library is built with portable flags, no ``-march=native``, so it
runs on any CPU of this one's architecture); ``predictor_loader.py``, :class:`CompiledPredictor` as a
standalone module (ctypes + torch only; also accepts numpy arrays). The library describes itself:
``nf_metadata()`` returns a JSON object (parameter names and supports, dt, substeps, the state names, the ABI).

C ABI (every array row-major and contiguous float64; ``x_cols`` 12 or 15 — a 12-column state is a vehicle trimmed
on the first command, its actuators at sat(u[:, 0]); rows are independent, so a caller parallelises by handing
threads disjoint row ranges, i.e. offset pointers)::

    int nf_rollout(int64_t batch, int64_t steps, int64_t x_cols, const double *x0 /* batch × x_cols */,
                   const double *u /* batch × steps × 3 */, const double *p /* batch × n_p */,
                   double *out /* batch × (steps + 1) × 15 */);
    int nf_step(int64_t batch, int64_t x_cols, const double *x /* batch × x_cols */, const double *u /* batch × 3 */,
                const double *p /* batch × n_p */, double *out /* batch × 15 */);
    const char *nf_metadata(void);   /* JSON */
    int64_t nf_n_params(void);

They return 0, or -1 for a bad size (batch < 0, steps < 1, x_cols not 12 or 15) or a null pointer.

Shape:
    rollout: x0 (batch, 12 or 15), u (batch, time, control = 3), p (batch, param) -> (batch, time + 1, 15)
    step:    x (batch, 12 or 15), u (batch, 3), p (batch, param) -> (batch, 15)
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import json
import os
from pathlib import Path
from typing import Any, Optional

import torch

__all__ = ["compile_physics_predictor", "load_compiled_predictor", "CompiledPredictor", "ABI_VERSION", "compiled_twin",
           "CompiledTwin", "fast_model"]

#: the version of the C ABI above (``nf_metadata()["abi"]``)
ABI_VERSION = 1


class CompiledPredictor:
    """A compiled physics predictor (``.so`` of :func:`compile_physics_predictor`) loaded with ctypes: ``rollout``
    and ``step`` as the model's, on torch tensors or numpy arrays (float64 tensors come back). Needs only ctypes,
    json and torch. ``threads`` > 1 splits the batch into blocks of rows taken in turn by that many threads (the C
    call releases the GIL); ``None`` (the default) takes one thread per 16 rows up to the usable cores (at most 8),
    which measured fastest at 33 and 256 rows here, a core kept busy by another process included; ``threads=1``
    where the caller parallelises itself."""

    def __init__(self, path: Any, threads: Optional[int] = None) -> None:
        self.path = str(path)
        self.threads = None if threads is None else max(1, int(threads))
        lib = ctypes.CDLL(os.path.abspath(self.path))
        lib.nf_metadata.restype = ctypes.c_char_p
        lib.nf_metadata.argtypes = []
        self.metadata = json.loads(lib.nf_metadata().decode("utf-8"))
        if self.metadata.get("abi") != 1:
            raise ValueError(f"{self.path}: compiled predictor ABI {self.metadata.get('abi')!r}, this loader reads 1")
        i64, ptr = ctypes.c_int64, ctypes.c_void_p
        lib.nf_rollout.argtypes = [i64, i64, i64, ptr, ptr, ptr, ptr]
        lib.nf_step.argtypes = [i64, i64, ptr, ptr, ptr, ptr]
        lib.nf_rollout.restype = lib.nf_step.restype = ctypes.c_int
        self._lib = lib
        self.n_params = int(self.metadata["n_params"])
        self.param_names = list(self.metadata["param_names"])
        self.dt = float(self.metadata["dt"])

    def __repr__(self) -> str:
        return f"CompiledPredictor({self.path!r}, params={self.param_names}, dt={self.dt}, threads={self.threads})"

    @staticmethod
    def _f64(a: Any) -> torch.Tensor:
        return torch.as_tensor(a).to(device="cpu", dtype=torch.float64).contiguous()

    def _checked(self, x: Any, u: Any, p: Any, u_dims: int) -> tuple:
        x, u, p = self._f64(x), self._f64(u), self._f64(p)
        if x.dim() != 2 or x.shape[1] not in (12, 15):
            raise ValueError(f"the state must have shape (batch, 12) or (batch, 15), got {tuple(x.shape)}")
        b = x.shape[0]
        if u.dim() != u_dims or u.shape[0] != b or u.shape[-1] != 3 or (u_dims == 3 and u.shape[1] < 1):
            want = "(batch, time, 3) with time >= 1" if u_dims == 3 else "(batch, 3)"
            raise ValueError(f"u must have shape {want} and batch {b}, got {tuple(u.shape)}")
        if tuple(p.shape) != (b, self.n_params):
            raise ValueError(f"p must have shape (batch, param) = {(b, self.n_params)} ({self.param_names}), got "
                             f"{tuple(p.shape)}")
        return x, u, p

    def _blocks(self, b: int, call: Any) -> None:
        """``call(i0, i1)`` over row blocks; raises on a nonzero C return code."""
        n = self.threads
        if n is None:
            cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
            n = min(cores, 8, -(-b // 16))
        n = min(n, max(1, b // 8))
        if n == 1:
            spans = [(0, b)]
        else:
            size = max(8, -(-b // (4 * n)))
            spans = [(i, min(b, i + size)) for i in range(0, b, size)]
        if n == 1 or len(spans) == 1:
            codes = [call(i0, i1) for i0, i1 in spans]
        else:
            with concurrent.futures.ThreadPoolExecutor(n) as pool:
                codes = list(pool.map(lambda s: call(*s), spans))
        if any(codes):
            raise RuntimeError(f"{self.path}: the compiled predictor returned {codes[0] or max(codes)}")

    def rollout(self, x0: Any, u: Any, p: Any) -> torch.Tensor:
        """x0 (batch, 12 or 15), commands u (batch, time, 3), p (batch, param) -> (batch, time + 1, 15)."""
        x0, u, p = self._checked(x0, u, p, 3)
        b, t, c = x0.shape[0], u.shape[1], x0.shape[1]
        out = torch.empty(b, t + 1, 15, dtype=torch.float64)
        ptrs, size = (x0.data_ptr(), u.data_ptr(), p.data_ptr(), out.data_ptr()), (c, 3 * t, self.n_params, 15 * (t + 1))
        self._blocks(b, lambda i0, i1: self._lib.nf_rollout(
            i1 - i0, t, c, *(q + 8 * i0 * s for q, s in zip(ptrs, size))))
        return out

    def step(self, x: Any, u: Any, p: Any) -> torch.Tensor:
        """One model step: x (batch, 12 or 15), the command u (batch, 3) held over it, p (batch, param) ->
        (batch, 15)."""
        x, u, p = self._checked(x, u, p, 2)
        b, c = x.shape[0], x.shape[1]
        out = torch.empty(b, 15, dtype=torch.float64)
        ptrs, size = (x.data_ptr(), u.data_ptr(), p.data_ptr(), out.data_ptr()), (c, 3, self.n_params, 15)
        self._blocks(b, lambda i0, i1: self._lib.nf_step(i1 - i0, c, *(q + 8 * i0 * s for q, s in zip(ptrs, size))))
        return out


def load_compiled_predictor(path: Any, threads: Optional[int] = None) -> CompiledPredictor:
    """The compiled predictor at ``path`` (a ``.so`` of :func:`compile_physics_predictor`). Needs only ctypes and
    torch; the ``*_loader.py`` written beside the library is this loader as a standalone module."""
    return CompiledPredictor(path, threads=threads)


# --- writing ----------------------------------------------------------------------------------------------------

_LOADER_HEAD = '''"""Loader of a compiled neurofuzzy physics predictor (ctypes + torch only; written by
neurofuzzy.export.compiled.compile_physics_predictor).

    from {stem}_loader import load_compiled_predictor
    pred = load_compiled_predictor("{name}")
    traj = pred.rollout(x0, u, p)    # x0 (batch, 12 or 15), commands u (batch, time, 3), p (batch, param)
"""

import concurrent.futures
import ctypes
import json
import os
from typing import Any, Optional

import torch

__all__ = ["CompiledPredictor", "load_compiled_predictor"]

'''

_RHS_OPEN = "static void rhs("
#: the compiled-in call of the kernel's rhs: every term on (its ``flags`` bit mask)
_ALL_TERMS = 31


def _kernel_rhs() -> tuple[str, str]:
    """(the kernel source's prologue — includes, the ``P_`` field defines — with ``LN = 1``, its ``rhs`` function
    forced inline), sliced out of :mod:`neurofuzzy.dynamics.kernel`'s source."""
    import re

    from neurofuzzy.dynamics import kernel

    src = kernel._source()
    start = src.find(_RHS_OPEN)
    end = src.find("\n}\n", start)
    head, n_ln = re.subn(r"#define LN \d+", "#define LN 1", src[:start])
    if start < 0 or end < 0 or n_ln != 1 or "#define P_i_uu" not in head:
        raise RuntimeError("neurofuzzy.dynamics.kernel's C source no longer has the layout this module slices (a "
                           "prologue with '#define LN', then 'static void rhs(...) { ... }'): update "
                           "neurofuzzy.export.compiled._kernel_rhs")
    body = "static inline __attribute__((always_inline)) void rhs(" + src[start + len(_RHS_OPEN):end + 3]
    return head, body


def _rules_active(model: Any) -> bool:
    """Whether the model's rules change its output: not when they were dropped (``rules_active`` false) or when every
    consequent is zero (g = 0, a model never fitted)."""
    if not bool(getattr(model, "rules_active", True)):
        return False
    return any(bool((q.detach() != 0).any()) for name, q in model.anfis.named_parameters() if "consequent" in name)


def _num(v: float) -> str:
    """A C double literal that reads back as exactly ``v``."""
    v = float(v)
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError(f"the compiled predictor needs finite constants, got {v}")
    return repr(v)


def _array(values: Any) -> str:
    return ", ".join(_num(v) for v in values)


def _c_source(model: Any) -> tuple[str, dict]:
    """The C source of the compiled predictor of ``model`` (float64) and its metadata."""
    from neurofuzzy.dynamics.params import VehicleParams
    from neurofuzzy.tms.actuators import ACTUATOR_COEFFICIENTS, MODEL_STATE_NAMES
    from neurofuzzy.tms.physics import _INVERSE_FIELDS, _IDENTITY

    cfg, ph, act = model.config, model.physics, model.actuators
    n, K = int(ph.n_params), int(ph.knots)
    m = 2 * K + 1
    P = ph.force_params.detach().double()  # (fields, points)
    fields = VehicleParams._fields
    for f in _INVERSE_FIELDS:
        if not bool((P[fields.index(f)] == _IDENTITY[f]).all()):
            raise ValueError(f"unsupported physics model: its force points have the mass-matrix inverse field {f} "
                             f"not at the identity ({_IDENTITY[f]}), so the right-hand side would not return forces")
    xi = ph.force_fn.xi.detach().double().flatten()
    head, rhs = _kernel_rhs()
    if f"#define NSTRIP {xi.numel()}\n" not in head:
        raise ValueError(f"unsupported physics model: {xi.numel()} cross-flow strips, the kernel's rhs has another "
                         "number")
    index, coeff = ph.knot_index.tolist(), ph.knot_coeff.detach().double()
    table = ph.mass_table.detach().double()  # (8, param, 2K + 1)
    pick = act.pick.tolist()
    base = act.base.detach().double().tolist()
    coef = {c: (f"p[{pick[j]}]" if pick[j] < n else _num(base[j])) for j, c in enumerate(ACTUATOR_COEFFICIENTS)}
    h = model.dt / model.substeps
    out = [f"/* compiled predictor of a neurofuzzy PhysicsFuzzyModel (no active rules), generated by "
           f"neurofuzzy.export.compiled; ABI {ABI_VERSION}: see that module's docstring */\n", head, rhs, "\n"]
    out.append(f"#define NPAR {n}\n#define KNOTS {K}\n#define NKNOT {m}\n#define SUBSTEPS {model.substeps}\n")
    out.append(f"static const double XI[NSTRIP] = {{{_array(xi)}}};\n")
    out.append("/* the force points: p0 first, then the knots (SecantPhysics.force_params) */\n")
    out.append(f"static const double PT[{P.shape[1]}][NP][1] = {{\n"
               + ",\n".join("    {" + ", ".join("{" + _num(v) + "}" for v in P[:, k]) + "}"
                            for k in range(P.shape[1])) + "\n};\n")
    out.append(f"static const double P_NOM[NPAR] = {{{_array(ph.p_nominal)}}};\n"
               f"static const double P_UP[NPAR] = {{{_array(ph.p_up)}}};\n"
               f"static const double P_DOWN[NPAR] = {{{_array(ph.p_down)}}};\n"
               f"static const double KCOEFF[NPAR][NKNOT] = {{{', '.join('{' + _array(r) + '}' for r in coeff)}}};\n"
               f"static const double MASS_NOM[8] = {{{_array(ph.mass_nominal)}}};\n"
               "static const double MASS_TABLE[8][NPAR][NKNOT] = {"
               + ", ".join("{" + ", ".join("{" + _array(r) + "}" for r in table[q]) + "}" for q in range(8))
               + "};\n")
    out.append(f"static const double H = {_num(h)}, H_HALF = {_num(0.5 * h)}, H_SIXTH = {_num(h / 6.0)};\n")
    out.append(_ROW_SETUP % {"T_delta": coef["T_delta"], "T_n": coef["T_n"], "delta_max": coef["delta_max"],
                             "n_max": coef["n_max"]})
    out.append(_derivative(index, coeff, ph.linear, K))
    meta = {"abi": ABI_VERSION, "kind": "compiled PhysicsFuzzyModel (no active rules)",
            "param_names": list(cfg.param_names), "n_params": n, "lower": list(cfg.lower),
            "nominal": list(cfg.nominal), "upper": list(cfg.upper), "dt": float(model.dt),
            "substeps": int(model.substeps), "knots": K, "linear_in_forces": [bool(v) for v in ph.linear],
            "state_names": list(MODEL_STATE_NAMES), "control_names": ["delta_r", "delta_s", "n"],
            "n_states": 15, "functions": ["nf_rollout", "nf_step", "nf_metadata", "nf_n_params"]}
    text = json.dumps(meta, sort_keys=True)
    out.append(_DRIVER % {"meta": '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'})
    return "".join(out), meta


#: per row: the knot segment and weight of each δ_i, M̃(p) and its block determinants, the actuators' constants
_ROW_SETUP = r"""
typedef struct { int seg[NPAR]; double w[NPAR]; double m[8], d1, d2; double lim[3], half[3], full[3]; } nf_row;

static double clampd(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }  /* NaN stays */

/* SecantPhysics._knot_weights, .mass; ActuatorLags.limits, .decay */
static void row_setup(const double *restrict p, nf_row *restrict r)
{
    for (int i = 0; i < NPAR; i++) {
        const double d = p[i] - P_NOM[i];
        const double dl = d >= 0 ? d / P_UP[i] : d / P_DOWN[i];
        const double pos = (clampd(dl, -1.0, 1.0) + 1.0) * KNOTS;
        const double j = clampd(floor(pos), 0.0, 2.0 * KNOTS - 1.0);
        r->w[i] = pos - j;
        r->seg[i] = j == j ? (int)j : 0;  /* a NaN p: segment 0, weight NaN */
    }
    for (int q = 0; q < 8; q++) {
        double s = 0.0;
        for (int i = 0; i < NPAR; i++) {
            const double left = MASS_TABLE[q][i][r->seg[i]], right = MASS_TABLE[q][i][r->seg[i] + 1];
            s = s + (left + r->w[i] * (right - left));
        }
        r->m[q] = MASS_NOM[q] + s;
    }
    r->d1 = r->m[0] * r->m[2] - r->m[1] * r->m[1];
    r->d2 = r->m[3] * r->m[5] - r->m[4] * r->m[4];
    const double T[3] = {%(T_delta)s, %(T_delta)s, %(T_n)s};
    r->lim[0] = r->lim[1] = %(delta_max)s;
    r->lim[2] = %(n_max)s;
    for (int j = 0; j < 3; j++) {
        r->half[j] = exp(-H_HALF / T[j]);
        r->full[j] = exp(-H / T[j]);
    }
}
"""


def _point_terms(i: int, knots: list[tuple[int, float]], var: str) -> list[str]:
    """C lines: the knot values ``var[0..1][k]`` = c (F_point − F0) of one segment's two knots, each distinct point
    evaluated once."""
    lines, seen = [], set()
    for idx, _ in knots:
        if idx and idx not in seen:
            seen.add(idx)
            lines.append(f"double F{idx}[NS][1]; rhs(yc, cc, PT[{idx}], {_ALL_TERMS}, XI, F{idx});")
    for s, (idx, cf) in enumerate(knots):
        f = f"F{idx}" if idx else "F0"
        lines.append(f"for (int k = 0; k < 6; k++) {var}[{s}][k] = ({f}[6 + k][0] - F0[6 + k][0]) * {_num(cf)};")
    return lines


def _derivative(index: list, coeff: torch.Tensor, linear: list, K: int) -> str:
    """The C ``derivative`` (PhysicsFuzzyModel.derivative with g = 0) for this model's knot table."""
    body = []
    for i, lin in enumerate(linear):
        body.append(f"    {{  /* parameter {i}: {'linear in the forces, one point' if lin else 'knots'} */")
        body.append("        double T[2][6];")
        if lin:
            pts = sorted({int(v) for v in index[i] if v})
            q = pts[0] if pts else 0
            body.append(f"        double F{q}[NS][1]; rhs(yc, cc, PT[{q}], {_ALL_TERMS}, XI, F{q});" if q else "")
            body.append(f"        const double cl = KCOEFF[{i}][r->seg[{i}]], cr = KCOEFF[{i}][r->seg[{i}] + 1];")
            body.append(f"        for (int k = 0; k < 6; k++) {{ T[0][k] = (F{q}[6 + k][0] - F0[6 + k][0]) * cl; "
                        f"T[1][k] = (F{q}[6 + k][0] - F0[6 + k][0]) * cr; }}")
        else:
            body.append(f"        switch (r->seg[{i}]) {{")
            for j in range(2 * K):
                knots = [(int(index[i][j]), float(coeff[i, j])), (int(index[i][j + 1]), float(coeff[i, j + 1]))]
                body.append(f"        {'default' if j == 0 else f'case {j}'}: {{")
                body.extend("            " + ln for ln in _point_terms(i, knots, "T"))
                body.append("            break; }")
            body.append("        }")
        body.append(f"        const double w = r->w[{i}];")
        op = "S[k] = dev" if i == 0 else "S[k] = S[k] + dev"
        body.append(f"        for (int k = 0; k < 6; k++) {{ const double dev = T[0][k] + w * (T[1][k] - T[0][k]); "
                    f"{op}; }}")
        body.append("    }")
    return _DERIVATIVE % {"params": "\n".join(ln for ln in body if ln)}


_DERIVATIVE = r"""
/* dv/dt of the vehicle (12): the kinematic rates of p0's rhs, the accelerations M~(p)^-1 (F0 + sum_i dF_i) */
static inline __attribute__((always_inline)) void derivative(const double *restrict v, const double *restrict a,
                                                             const nf_row *restrict r, double *restrict kout)
{
    double y[NS][1], c[3][1], F0[NS][1], S[6];
    for (int s = 0; s < 12; s++) y[s][0] = v[s];
    for (int j = 0; j < 3; j++) y[12 + j][0] = c[j][0] = a[j];
    const double (*yc)[1] = (const double (*)[1])y, (*cc)[1] = (const double (*)[1])c;
    rhs(yc, cc, PT[0], 31, XI, F0);
%(params)s
    const double X = F0[6][0] + S[0], Y = F0[7][0] + S[1], Z = F0[8][0] + S[2];
    const double K = F0[9][0] + S[3], Mo = F0[10][0] + S[4], N = F0[11][0] + S[5];
    const double *m = r->m;  /* M11, M15, M55, M22, M24, M44, M33, M66 */
    for (int s = 0; s < 6; s++) kout[s] = F0[s][0];
    kout[6] = (m[2] * X - m[1] * Mo) / r->d1;
    kout[7] = (m[5] * Y - m[4] * K) / r->d2;
    kout[8] = Z / m[6];
    kout[9] = (m[3] * K - m[4] * Y) / r->d2;
    kout[10] = (m[0] * Mo - m[1] * X) / r->d1;
    kout[11] = N / m[7];
}
"""

_DRIVER = r"""
static double sat(double c, double lim)  /* max(min(c, lim), -lim), NaN propagated as torch does */
{
    const double lo = c < lim ? c : (c == c ? lim : c);
    return lo > -lim ? lo : (lo == lo ? -lim : lo);
}

/* PhysicsFuzzyModel.step: SUBSTEPS RK4 steps, the command held, the actuators exactly along their lags */
static void model_step(double *restrict x, const double *restrict u, const nf_row *restrict r)
{
    double s[3], v[12], a[3], am[3], ae[3], vt[12], k1[12], k2[12], k3[12], k4[12];
    for (int j = 0; j < 3; j++) s[j] = sat(u[j], r->lim[j]);
    for (int q = 0; q < 12; q++) v[q] = x[q];
    for (int j = 0; j < 3; j++) a[j] = x[12 + j];
    for (int it = 0; it < SUBSTEPS; it++) {
        for (int j = 0; j < 3; j++) {
            am[j] = s[j] + (a[j] - s[j]) * r->half[j];
            ae[j] = s[j] + (a[j] - s[j]) * r->full[j];
        }
        derivative(v, a, r, k1);
        for (int q = 0; q < 12; q++) vt[q] = v[q] + H_HALF * k1[q];
        derivative(vt, am, r, k2);
        for (int q = 0; q < 12; q++) vt[q] = v[q] + H_HALF * k2[q];
        derivative(vt, am, r, k3);
        for (int q = 0; q < 12; q++) vt[q] = v[q] + H * k3[q];
        derivative(vt, ae, r, k4);
        for (int q = 0; q < 12; q++) v[q] = v[q] + H_SIXTH * (((k1[q] + 2.0 * k2[q]) + 2.0 * k3[q]) + k4[q]);
        for (int j = 0; j < 3; j++) a[j] = ae[j];
    }
    for (int q = 0; q < 12; q++) x[q] = v[q];
    for (int j = 0; j < 3; j++) x[12 + j] = a[j];
}

/* ActuatorLags.complete: a 12-column state gets its actuators at sat(u0) */
static void initial_state(const double *restrict x0, int64_t cols, const double *restrict u0,
                          const nf_row *restrict r, double *restrict x)
{
    for (int q = 0; q < cols; q++) x[q] = x0[q];
    if (cols == 12)
        for (int j = 0; j < 3; j++) x[12 + j] = sat(u0[j], r->lim[j]);
}

int nf_rollout(int64_t batch, int64_t steps, int64_t x_cols, const double *x0, const double *u, const double *p,
               double *out)
{
    if (batch < 0 || steps < 1 || (x_cols != 12 && x_cols != 15)) return -1;
    if (batch && (!x0 || !u || !p || !out)) return -1;
    for (int64_t b = 0; b < batch; b++) {
        nf_row r;
        double x[NS];
        const double *ub = u + b * steps * 3;
        double *ob = out + b * (steps + 1) * NS;
        row_setup(p + b * NPAR, &r);
        initial_state(x0 + b * x_cols, x_cols, ub, &r, x);
        for (int q = 0; q < NS; q++) ob[q] = x[q];
        for (int64_t k = 0; k < steps; k++) {
            model_step(x, ub + 3 * k, &r);
            for (int q = 0; q < NS; q++) ob[(k + 1) * NS + q] = x[q];
        }
    }
    return 0;
}

int nf_step(int64_t batch, int64_t x_cols, const double *x, const double *u, const double *p, double *out)
{
    if (batch < 0 || (x_cols != 12 && x_cols != 15)) return -1;
    if (batch && (!x || !u || !p || !out)) return -1;
    for (int64_t b = 0; b < batch; b++) {
        nf_row r;
        row_setup(p + b * NPAR, &r);
        initial_state(x + b * x_cols, x_cols, u + 3 * b, &r, out + b * NS);
        model_step(out + b * NS, u + 3 * b, &r);
    }
    return 0;
}

static const char NF_METADATA[] = %(meta)s;

const char *nf_metadata(void) { return NF_METADATA; }

int64_t nf_n_params(void) { return NPAR; }
"""


def _check_model(model: Any) -> Any:
    """The float64 model to compile (``model`` itself, or rebuilt from its config in float64), or ValueError."""
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel

    if not isinstance(model, PhysicsFuzzyModel):
        raise ValueError(f"compile_physics_predictor compiles a neurofuzzy.tms.physics_model.PhysicsFuzzyModel, got "
                         f"{type(model).__name__}")
    if _rules_active(model):
        raise ValueError("compile_physics_predictor compiles a physics model without active rules (gains g = 0: "
                         "zero consequents, or rules_active false); this model's rules change its forces, so its "
                         "TorchScript export (predictor.ts) is the predictor to use")
    if model.physics.mass_nominal.dtype != torch.float64:
        model = PhysicsFuzzyModel(model.config)  # g = 0: the secant physics alone, its tables in float64
    return model


def _self_check(model: Any, pred: CompiledPredictor) -> None:
    """Two steps and a short rollout of 11 random vehicles against the torch model (1e-9 relative)."""
    g = torch.Generator().manual_seed(0)
    b, n = 11, model.n_params
    x = torch.randn(b, 15, generator=g, dtype=torch.float64) * 0.2
    x[:, 6] += 1.5
    x[:, 14] = 1000.0
    u = torch.tensor([0.1, -0.2, 1200.0], dtype=torch.float64).expand(b, 4, 3).contiguous()
    ph = model.physics
    p = ph.p_nominal + (2 * torch.rand(b, n, generator=g, dtype=torch.float64) - 1) * ph.p_up
    with torch.no_grad():
        ref = model.rollout(x, u, p)
    got = pred.rollout(x, u, p)
    err = float(((got - ref).abs() / (ref.abs() + 1e-6)).max())
    if not err <= 1e-9:
        raise RuntimeError(f"the compiled predictor disagrees with the torch model (max relative error {err:.3g}); "
                           "please report this with the model's config")


def _build(source: str, verbose: bool) -> Any:
    """The library of ``source`` from the per-machine cache (built on first use), or None without a compiler;
    portable flags (no ``-march=native``): the library is a file a user takes to other machines of the
    architecture."""
    from neurofuzzy.utils.cbuild import C_FLAGS, build_library

    flags = tuple(f for f in C_FLAGS if not f.startswith("-march"))
    return build_library("nf_physics_predictor", source, what="compiled physics predictor", verbose=verbose,
                         flags=flags)


def compile_physics_predictor(model: Any, path: Any, *, required: bool = False, verbose: bool = True
                              ) -> Optional[Path]:
    """Write the compiled predictor of ``model`` (a :class:`~neurofuzzy.tms.physics_model.PhysicsFuzzyModel`
    without active rules) to ``path`` (a ``.so``), its C source beside it (``.c``) and a standalone loader
    (``<stem>_loader.py``); returns ``path``, checked against the torch model on a few random vehicles.

    The library is built through :func:`neurofuzzy.utils.cbuild.build_library` (the system C compiler, a
    per-machine cache, copied to ``path`` atomically). Without a compiler (or with ``NEUROFUZZY_NO_KERNEL=1``) it
    returns ``None`` — or raises RuntimeError when ``required``. ValueError for a model with active rules or a
    config this compiler does not cover."""
    from neurofuzzy.utils import atomic_write_bytes

    model = _check_model(model)
    path = Path(path)
    source, _ = _c_source(model)
    lib = _build(source, verbose)
    if lib is None:
        if required:
            raise RuntimeError("no working C compiler (set $CC, or install cc/gcc/clang), or NEUROFUZZY_NO_KERNEL is "
                               "set: the compiled predictor was not built")
        return None
    built = Path(lib._name)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, built.read_bytes())
    atomic_write_bytes(path.with_suffix(".c"), source.encode())
    loader = path.with_name(f"{path.stem}_loader.py")
    atomic_write_bytes(loader, _loader_source(path).encode())
    _self_check(model, CompiledPredictor(path))
    return path


class CompiledTwin:
    """A physics model without rules with its compiled predictor in place of its torch ``step`` and ``rollout``
    (the same function to rounding: :func:`compile_physics_predictor`'s self-check holds it to 1e-9, the tests to
    1e-10), for the scoring of its flights: the :class:`~neurofuzzy.tms.flight.CommandModel` interface, float64."""

    def __init__(self, model: Any, compiled: CompiledPredictor) -> None:
        self.model, self.compiled = model, compiled
        self.n_states, self.actuators = model.n_states, model.actuators

    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.model.initial_state(x0.double(), u0.double(), p.double())

    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.compiled.step(x, u, p)

    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.compiled.rollout(x0, u, p)


def compiled_twin(model: Any) -> Optional[CompiledTwin]:
    """``model`` (a float64 physics model without rules) flown by its compiled predictor, built into the per-machine
    cache (no file written elsewhere) and checked against it; None for another model or dtype, or without a C
    compiler (the caller flies the torch model)."""
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel

    if not isinstance(model, PhysicsFuzzyModel) or _rules_active(model) \
            or model.physics.mass_nominal.dtype != torch.float64:
        return None
    source, _ = _c_source(model)
    lib = _build(source, False)
    if lib is None:
        return None
    pred = CompiledPredictor(lib._name)
    _self_check(model, pred)
    return CompiledTwin(model, pred)


def fast_model(model: Any) -> Any:
    """What flies a model's many rows: its :func:`compiled_twin` when there is one (a float64 physics model
    without rules, a C compiler here), else for a Takagi–Sugeno, ARX or MLP model in eval mode its TorchScript
    form (:func:`scripted_twin`), else the model itself. A twin is a snapshot: fly it before the model changes."""
    return compiled_twin(model) or scripted_twin(model) or model


def scripted_twin(model: Any) -> Optional[torch.jit.ScriptModule]:
    """``torch.jit.script`` of a frozen copy of ``model`` (eval mode, no gradients) when it is a Takagi–Sugeno,
    ARX or MLP model in eval mode, else None. TorchScript runs their many small operations with less overhead than
    Python (a Takagi–Sugeno rollout ~1.7× faster here, a closed loop's step 1.1-1.5×) and the same kernels in the
    same order: the same bits (tests/export/test_compiled.py). The twin is a snapshot of the weights."""
    from neurofuzzy.export.files import frozen_copy
    from neurofuzzy.tms.baseline_models import ARXModel, MLPModel
    from neurofuzzy.tms.takagi_sugeno import TakagiSugenoModel
    from neurofuzzy.utils.jit import quiet_jit

    if not isinstance(model, (TakagiSugenoModel, ARXModel, MLPModel)) or model.training:
        return None
    with quiet_jit():
        return torch.jit.script(frozen_copy(model))


def _loader_source(path: Path) -> str:
    """:class:`CompiledPredictor` and :func:`load_compiled_predictor` as a standalone module (their source, sliced
    out of this module)."""
    import inspect

    return (_LOADER_HEAD.format(stem=path.stem, name=path.name) + inspect.getsource(CompiledPredictor) + "\n\n"
            + inspect.getsource(load_compiled_predictor))
