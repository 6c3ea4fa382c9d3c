"""Recompute the claims of a maneuver-library run (``neurofuzzy run``, a config with [library]) from its files.

    python experiments/check_run.py out/run          # prints a table; exit 0 when every claim reproduces, else 1

Independent of the code that made the claims: this script reads the split files (``train.pt``, ...), the models in
``checkpoints/`` and the shipped ``predictor.ts``, and recomputes with its own few lines (it does not import
``neurofuzzy.tms.scores``, ``selection`` or ``model_space``, and checks that nothing it imports did):

1. each split on the model grid: states every Δτ, the stored commands averaged over each Δτ (the models' only
   input: no simulator actuator state enters a model);
2. each maneuver's D_add by the config's [tube] rule, ε_add,i = max((k·d_i)², floor) with
   d_i = max over the maneuver's ok vectors and model-grid times of |x_i − x_i,nominal| (or tolerances_i²),
   against ``summary.json``'s ``splits.<name>.eps_add`` (the held-out vectors fly the training maneuvers and use
   the training split's D_add: the whole inclusion, vertices included);
3. each candidate's (and baseline's) ε-level on each split, s = max over ok rows and times of
   (x̂ − x)ᵀ D_add⁻¹ (x̂ − x), x̂ flown from the true x(0) by the commands and the row's p (an open-loop maneuver
   replays its commands through ``rollout``; a closed-loop one is flown by its own control law, rebuilt from the
   split's maneuver table, reading the model's state at every model step and fed to ``step``: this script's own
   loop), with its value per maneuver, on the vertices and on the random draws, against ``summary.json``'s
   ``candidates``;
4. each candidate's counted flops per vehicle-step (``neurofuzzy.tms.cost.count_flops`` on the rebuilt model)
   against its ``cost``; the selection rule (the first candidate in (flops, rules, parameters) order with ε ≤ ε*
   on train, holdout_vectors and validation) against ``summary.json``'s ``selected`` and each candidate's
   ``adequate``; the scale of complexity (for each ε of ``scale_of_complexity``, the first candidate in that order
   whose recomputed ε-levels on the selecting splits are ≤ ε);
5. the test ε-level of ``predictor.ts`` (``torch.jit.load``, the shipped artifact, flown the same way through its
   own ``initial_state``/``step``/``rollout``) against the selected candidate's and the predictor's own
   ``epsilon_level``;
6. eq. 8: each α-cut of the fuzzy proximity against the searched points stored in ``summary.json``, and the points
   that define the cuts simulated afresh and rolled out by ``predictor.ts``;
7. the information sets (eqs. 4-6) of ``information_sets.json``: on each test maneuver, every ~1 s (τ = 0 left out),
   the inclusion's states and the selected model's predictions (failed rows replaced by the nominal row) in tube
   half-widths x_i / √ε_add,i, each cloud enclosed by its minimum-trace ellipsoid (eq. 5, v = 1, 2n virtual points
   mean ± 10⁻³ e_i): per maneuver min/median/max over time of J1(model) / J1(inclusion), of the largest semi-axes'
   ratio and of the inclusion's J1, the containment level c = max over x ∈ E_τ of (x − x̂_nom)ᵀ D_add⁻¹ (x − x̂_nom)
   around the model's and the true nominal (its own dual search here: c = min over ν ≥ λ_max of
   |b|² + ν + Σ λ_i b_i² / (ν − λ_i), b the centre offset in the shape's eigenbasis), its time and the verdict
   c ≤ scale, and the padded share. The ellipsoids come from the library's ``min_trace_ellipsoid`` with the run's
   settings (tol 1e-4) in the run's batch order, and each one is certified here: every real point inside it, and
   its J1 within 2e-3 of the minimum trace J1* of its padded cloud, bracketed by weak duality from below (for any
   weights w on the points, (tr S_w^½)² ≤ J1 of every ellipsoid holding them, S_w the w-weighted covariance; w
   fitted by non-negative least squares to S_w ∝ D², which the optimum satisfies) and from above by the J1 of the
   ellipsoid scaled to hold the virtual points too (the solver's tolerance lets a virtual support point lie up to
   ~1e-3 outside). 2e-3 is finer than the 3 significant digits the report prints.

Tolerance: a recomputed value agrees when |a − b| ≤ rtol·max(|a|, |b|) + ATOL, rtol = 1e-6 for a float64 run and
1e-5 for a float32 one (``tms.dtype``; ``--rtol`` overrides). On the machine that made the run the numbers agree
bit for bit (the same float64 D_add, the same rollouts in one batch, float32 runs included); the tolerance is for
recomputing elsewhere: another BLAS, thread count or batch composition reorders sums, and ε (a squared,
D_add-scaled difference of large states, e.g. x ≈ 100 m against an error of centimetres) amplifies that. Rolling
the tiny test run's float32 model out one row at a time instead of in one batch moves its ε by 1.5e-6 relative
(hence 1e-5); the same in float64 moves it by ~1e-14 (1e-6 is ample). Another CPU's kernels
(``ATEN_CPU_CAPABILITY``) move a float32 run by more: the default run made in float32 on an AVX-512 machine and
recomputed under ``default`` / ``avx2`` differed by up to 1.8e-3 / 5.6e-5 relative (a worst deviation of 4 mm,
600 float32 steps of a position near 100 m), 11 / 2 of its 203 claims outside 1e-5; which is why runs are float64
by default (the same claims agree to 1e-6 under every kernel setting). A tampered or stale claim is off by far
more. The models roll out in the run's dtype and are judged against the stored float64 truth, as the run judges
them; ATOL = 1e-12 only lets exact zeros compare.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import torch

SPLITS = ("train", "holdout_vectors", "validation", "test")
SELECTING = SPLITS[:3]
STATES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
RTOL = {"float64": 1e-6, "float32": 1e-5}  # by the run's tms.dtype (see the module docstring)
ATOL = 1e-12
FORBIDDEN = ("neurofuzzy.tms.scores", "neurofuzzy.tms.selection", "neurofuzzy.tms.model_space")


# ------------------------------------------------------------------------------------------- data and D_add
def model_grid(ms, dt: float) -> dict:
    """The maneuver set on the model grid: states every Δτ, the commands averaged over each Δτ.

    -> {states (maneuver, vector, time, state), controls (maneuver, vector, time - 1, control), t (time,)}"""
    h = float(ms.t[1] - ms.t[0])
    k = round(dt / h)
    if abs(k * h - dt) > 1e-9 * dt:
        raise SystemExit(f"tms.dt {dt} is not a multiple of the stored step {h}")
    n = (ms.t.shape[0] - 1) // k
    states = ms.states[:, :, 0: n * k + 1: k]  # (maneuver, vector, n + 1, state)
    blocks = ms.commands[:, :, : n * k].unflatten(2, (n, k))  # (maneuver, vector, n, k, control)
    return {"states": states, "controls": blocks.mean(3), "t": ms.t[0: n * k + 1: k].to(torch.float64),
            "maneuvers": ms.maneuvers}


def tube_eps_add(states: torch.Tensor, ok: torch.Tensor, nominal: int, tube: dict) -> torch.Tensor:
    """D_add's diagonal per maneuver by the [tube] rule: states (maneuver, vector, time, state) -> (maneuver, state)."""
    M = states.shape[0]
    if tube.get("tolerances") is not None:
        tol = torch.tensor([float(tube["tolerances"][s]) for s in STATES], dtype=torch.float64)
        return (tol ** 2).repeat(M, 1)
    out = torch.empty(M, states.shape[-1], dtype=torch.float64)
    for m in range(M):
        rows = states[m, ok[m]]  # (ok vectors, time, state)
        d = (rows - states[m, nominal]).abs().amax(dim=(0, 1))  # (state,)
        out[m] = torch.clamp((float(tube["spread_factor"]) * d) ** 2, min=float(tube["floor"]))
    return out


def epsilon_levels(pred: torch.Tensor, true: torch.Tensor, eps_add: torch.Tensor, ok: torch.Tensor,
                   roles: tuple) -> dict:
    """ε-level of predictions pred (maneuver, vector, time, state) of true, its worst per maneuver and per role, the
    largest |x̂ − x| of each state (physical units) and the number of ok rows."""
    err = pred.double() - true.double()
    q = (err ** 2 / eps_add[:, None, None, :]).sum(-1)  # (maneuver, vector, time)
    q = torch.where(torch.isnan(q), torch.full_like(q, math.inf), q)
    per_row = torch.where(ok, q.amax(-1), torch.zeros_like(q[..., 0]))  # (maneuver, vector)
    by_role = {}
    for role in ("vertex", "random"):
        cols = [w for w, r in enumerate(roles) if r == role]
        by_role[role] = float(per_row[:, cols].max()) if cols else None
    worst = torch.where(ok[:, :, None, None], err.abs(), torch.zeros_like(err)).amax(dim=(0, 1, 2))  # (state,)
    return {"epsilon": float(per_row.max()), "per_maneuver": per_row.amax(1).tolist(),
            "vertices": by_role["vertex"], "random": by_role["random"], "worst_deviation": worst.tolist(),
            "rows": int(ok.sum())}


# ------------------------------------------------------------------------------------------------- models
def load_models(run: Path, summary: dict, fingerprint: str) -> dict:
    """name -> model (``initial_state``, ``step``, ``rollout``) for every candidate and baseline whose model this
    script can rebuild: each from its checkpoint by its class (``neurofuzzy.tms.model_classes``), the secant
    baseline as a physics candidate's structure with g = 0."""
    from neurofuzzy.tms.model_classes import model_from_payload
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, PhysicsModelConfig
    from neurofuzzy.train import load_checkpoint

    models, physics = {}, None  # physics: a physics candidate's payload (the secant baseline is its structure, g = 0)
    for c in summary["candidates"]:
        path = run / "checkpoints" / f"{c.get('checkpoint') or ''}.pt"
        if not c.get("checkpoint") or not path.is_file():
            continue
        payload = load_checkpoint(path, fingerprint=fingerprint)["model"]  # weights_only loading
        if payload is None:
            continue
        models[c["name"]] = model_from_payload(payload).eval()
        if c.get("model_class") == "PhysicsFuzzyModel":
            physics = payload
    secant = next((c for c in summary["candidates"] if c["name"] == "secant physics"), None)
    if secant is not None and physics is not None:
        config = PhysicsModelConfig.from_dict({**physics["model_config"], "n_rules": 1})
        models["secant physics"] = PhysicsFuzzyModel(config, dtype=physics["state_dict"]["anfis.consequent"].dtype
                                                     ).eval()
    return models


@torch.no_grad()
def predict(model, grid: dict, params: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """Fly every (maneuver, vector) row from the commands, all rows in one batch: with no closed-loop maneuver one
    ``rollout``; else step by step, the open-loop rows on their recorded commands and the closed-loop maneuvers'
    rows on their laws (rebuilt from the maneuver table) reading the model's state, fed to ``step`` (the run flies
    the same batch, so on its machine the numbers agree bit for bit): -> (maneuver, vector, time, 12)."""
    from neurofuzzy.dynamics.library import ManeuverBatch

    M, W, T1, n_x = grid["states"].shape
    x0 = grid["states"][:, :, 0].reshape(M * W, n_x).to(dtype)
    u = grid["controls"].reshape(M * W, T1 - 1, -1).to(dtype)
    p = params.repeat(M, 1).to(dtype)  # rows maneuver-major
    if not grid["maneuvers"]:  # data from outside without a maneuver table: every row on its recorded commands
        return model.rollout(x0, u, p)[..., :12].reshape(M, W, T1, n_x)
    batch = ManeuverBatch.from_dict(grid["maneuvers"])
    closed = [m for m, c in enumerate(batch.closed_loop) if c]
    if not closed:
        return model.rollout(x0, u, p)[..., :12].reshape(M, W, T1, n_x)
    rows = (torch.tensor(closed)[:, None] * W + torch.arange(W)).reshape(-1)
    law = batch.subset(closed).law(W)
    c = u[:, 0].clone()
    c[rows] = law(float(grid["t"][0]), x0[rows], torch.zeros_like(x0[rows, :3]))  # actuators start there
    x = model.initial_state(x0, c, p)
    xs = [x[:, :12]]
    for k in range(T1 - 1):
        if k:
            c = u[:, k].clone()
            c[rows] = law(float(grid["t"][k]), x[rows, :12], x[rows, 12:15])
        x = model.step(x, c, p)
        xs.append(x[:, :12])
    out = torch.stack(xs, 1)
    return out.reshape(M, W, T1, n_x)


# ------------------------------------------------------------------------------------------------ checking
def _finite_or_none(v):
    """JSON has no infinity: summary.json writes a non-finite ε (a diverged rollout) as null."""
    return None if v is None or not math.isfinite(v) else float(v)


class Checker:
    def __init__(self, rtol: float) -> None:
        self.rtol, self.rows, self.bad, self.worst = rtol, [], 0, 0.0

    def close(self, a, b, rtol: float | None = None) -> bool:
        rtol = self.rtol if rtol is None else rtol
        if isinstance(a, list) or isinstance(b, list):
            return (isinstance(a, list) and isinstance(b, list) and len(a) == len(b)
                    and all(self.close(x, y, rtol) for x, y in zip(a, b)))
        a, b = _finite_or_none(a), _finite_or_none(b)
        if a is None or b is None:
            return a is None and b is None
        if abs(a - b) > ATOL:
            self.worst = max(self.worst, abs(a - b) / max(abs(a), abs(b)))
        return abs(a - b) <= rtol * max(abs(a), abs(b)) + ATOL

    def check(self, what: str, recomputed, claimed, rtol: float | None = None) -> None:
        ok = self.close(recomputed, claimed, rtol)
        self.bad += not ok
        def show(v) -> str:
            if isinstance(v, list):
                finite = [_finite_or_none(x) for x in v]
                return (f"{max(finite):.6g} (max of {len(v)})" if None not in finite
                        else f"non-finite (of {len(v)})")
            return "–" if _finite_or_none(v) is None else f"{v:.10g}"

        self.rows.append(f"{'ok ' if ok else 'BAD'}  {what:<44s} recomputed {show(recomputed):<26s} "
                         f"claimed {show(claimed)}")

    def at_most(self, what: str, value: float, limit: float) -> None:
        """A bound rather than a claim: ``value`` (computed here) must not exceed ``limit``."""
        ok = value <= limit
        self.bad += not ok
        self.rows.append(f"{'ok ' if ok else 'BAD'}  {what:<44s} computed   {value:<26.6g} at most {limit:g}")

    def same(self, what: str, recomputed, claimed) -> None:
        ok = recomputed == claimed
        self.bad += not ok
        self.rows.append(f"{'ok ' if ok else 'BAD'}  {what:<44s} recomputed {recomputed!s:<26s} claimed {claimed}")


@torch.no_grad()
def check_proximity(chk: Checker, m, test_ms, test_eps_add: torch.Tensor, prox: dict, dt: float) -> None:
    """Eq. 8: each α-cut [lower, upper] is the min and max of r over the searched points inside that α-cut box, and
    the points that define the cuts, simulated afresh and flown by ``predictor.ts`` from the commands (a closed-loop
    maneuver with its law around it), have the r stored."""
    from neurofuzzy.data.maneuver_set import simulate_maneuver_set
    from neurofuzzy.dynamics import Vehicle
    from neurofuzzy.dynamics.library import ManeuverBatch

    fz = test_ms.fuzzy
    lo, nom, hi = (torch.tensor(fz[k], dtype=torch.float64) for k in ("lower", "nominal", "upper"))
    P = torch.tensor(prox["points"], dtype=torch.float64)
    r = torch.tensor([math.inf if v is None else v for v in prox["distances"]], dtype=torch.float64)
    ends = []
    for i, a in enumerate(prox["alphas"]):
        box_lo, box_hi = lo + a * (nom - lo), hi - a * (hi - nom)
        tol = 1e-12 * (1 + torch.maximum(box_lo.abs(), box_hi.abs()))
        inside = ((P >= box_lo - tol) & (P <= box_hi + tol)).all(1)
        ri = torch.where(inside, r, torch.full_like(r, math.nan))
        chk.check(f"eq. 8: α = {a:g} cut lower (min over its box)", float(ri.nan_to_num(math.inf).min()),
                  prox["lower"][i])
        chk.check(f"eq. 8: α = {a:g} cut upper (max over its box)", float(ri.nan_to_num(-math.inf).max()),
                  prox["upper"][i])
        ends += [int(ri.nan_to_num(math.inf).argmin()), int(ri.nan_to_num(-math.inf).argmax())]
    idx = sorted(set(ends))
    mi = int(prox["maneuver_index"])
    dtype = m.fuzzy_nominal.dtype
    # the run rolled these points out in the eager model inside larger batches; here predictor.ts rolls out only
    # them: in float32 that moves r (a small difference of large states) by up to 3.3e-5 relative on the default
    # run (measured), hence 1e-4 for float32 runs; float64 runs keep the run's rtol
    rtol = max(chk.rtol, 1e-4) if dtype == torch.float32 else chk.rtol
    if prox.get("source") == "given vectors":  # a [data] run: the cut-defining points are test vectors, flown
        # from their recorded rows (no simulator)
        grid = model_grid(test_ms, dt)
        one = {"states": grid["states"][mi:mi + 1, idx], "controls": grid["controls"][mi:mi + 1, idx], "t": grid["t"],
               "maneuvers": ManeuverBatch.from_dict(test_ms.maneuvers).subset([mi]).to_dict()
               if test_ms.maneuvers else {}}
        chk.check("eq. 8: the points are the test split's given vectors", P.reshape(-1).tolist(),
                  test_ms.params.reshape(-1).tolist())
        pred = predict(m, one, P[idx], dtype)[0]
        q = ((pred.to(torch.float64) - one["states"][0]) ** 2 / test_eps_add[mi]).sum(-1).amax(1)
        chk.check(f"eq. 8: r of the {len(idx)} cut-defining given vectors, flown from their rows", q.tolist(),
                  r[idx].tolist(), rtol)
        return
    batch = ManeuverBatch.from_dict(test_ms.maneuvers).subset([mi])
    sim = simulate_maneuver_set(Vehicle.from_dict(test_ms.vehicle), _Fuzzy(fz), P[idx], batch,
                                roles=("check",) * len(idx), nominal_index=None,
                                store_every=float(test_ms.t[1] - test_ms.t[0]), method=test_ms.info["method"],
                                law_period=test_ms.info.get("law_period"))
    grid = model_grid(sim, dt)
    pred = predict(m, grid, P[idx], dtype)[0]
    q = ((pred.to(torch.float64) - grid["states"][0]) ** 2 / test_eps_add[mi]).sum(-1).amax(1)
    chk.check(f"eq. 8: r of the {len(idx)} cut-defining points, re-simulated", q.tolist(), r[idx].tolist(), rtol)


def _over_time(r: torch.Tensor) -> list:
    """[min, median, max] of one maneuver's values over time (all inf when one is not finite)."""
    if not bool(torch.isfinite(r).all()):
        return [math.inf] * 3
    return [float(r.min()), float(torch.quantile(r, 0.5)), float(r.max())]


def _ball_max(a: torch.Tensor, D: torch.Tensor) -> torch.Tensor:
    """max over x in {x : (x − c)ᵀ D⁻¹ (x − c) ≤ 1} of |x − c + a|² for offsets a (batch, n), shapes D
    (batch, n, n): with D = U Λ Uᵀ and b = Uᵀ a, the dual min over ν > λ_max of |b|² + ν + Σ λ_i b_i² / (ν − λ_i)
    (convex in ν), by a ternary search on [λ_max, λ_max + √(Σ λ_i b_i²)] (the minimiser lies there)."""
    lam, U = torch.linalg.eigh(D)
    lam = lam.clamp_min(0.0)
    b2 = (U.mT @ a.unsqueeze(-1)).squeeze(-1) ** 2
    top = lam[:, -1]

    def value(nu):
        gap = (nu[:, None] - lam).clamp_min(1e-300)
        return b2.sum(-1) + nu + torch.where(lam * b2 > 0, lam * b2 / gap, torch.zeros_like(gap)).sum(-1)

    lo, hi = top.clone(), top + (lam * b2).sum(-1).sqrt() + 1e-12
    for _ in range(200):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        left = value(m1) < value(m2)
        hi, lo = torch.where(left, m2, hi), torch.where(left, lo, m1)
    return value(0.5 * (lo + hi))


def check_infosets(chk: Checker, claimed, grid: dict, pred: torch.Tensor, ms, eps_add: torch.Tensor,
                   ok: torch.Tensor, dt: float) -> None:
    """7. the information-set claims (see the module docstring) recomputed from the test split and the selected
    model's predictions."""
    from neurofuzzy.infosets import min_trace_ellipsoid

    if claimed is None:
        chk.same("information sets: written for the selected model", None, "a result")
        return
    true = grid["states"]  # (maneuver, vector, time, state)
    M, W, T1, n = true.shape
    nom = int(ms.nominal_index)
    every = max(1, int(round(1.0 / dt)))
    idx = torch.arange(every, T1, every)
    K = idx.numel()

    def clouds(x):  # -> (maneuver, time, vector, state) in tube half-widths
        x = torch.where(ok[:, :, None, None], x.double(), x[:, nom: nom + 1].double().expand_as(x))[:, :, idx]
        return (x / eps_add.sqrt()[:, None, None, :]).permute(0, 2, 1, 3)

    X, P = clouds(true), clouds(pred)
    finite = torch.isfinite(P).all(dim=(1, 2, 3))
    P = torch.where(finite[:, None, None, None], P, X)
    ones = torch.ones(n, dtype=torch.float64)
    E = min_trace_ellipsoid(torch.cat([X, P]).reshape(2 * M * K, W, n), ones, tol=1e-4, delta=1e-3 * ones,
                            chunk_size=256)
    D = E.shape
    j1 = D.diagonal(dim1=-2, dim2=-1).sum(-1).reshape(2, M, K)
    axis = torch.linalg.eigvalsh(D)[:, -1].clamp_min(0.0).sqrt().reshape(2, M, K)
    inf = torch.tensor(math.inf, dtype=torch.float64)
    center = E.center[: M * K].reshape(M, K, n)
    offsets = torch.cat([center - P[:, :, nom], center - X[:, :, nom]]).reshape(2 * M * K, n)
    c = _ball_max(offsets, D[: M * K].repeat(2, 1, 1)).reshape(2, M, K)
    c_model = torch.where(finite[:, None], c[0], inf)
    t = grid["t"][idx]
    same_grid = list(ms.names) == list(claimed["maneuver_names"]) and t.tolist() == claimed["times"]
    grid_of = f"{M} × {K}"
    chk.same("information sets: maneuvers and checked times", grid_of if same_grid else (list(ms.names), t.tolist()),
             grid_of if same_grid else (claimed["maneuver_names"], claimed["times"]))
    # what derives from the ellipsoids is an iterative solver's (tol 1e-4), each J1 certified within 2e-3 of its
    # optimum below: another CPU's kernels may stop it at another iterate within that gap (measured: 1.2e-5 relative
    # under ATEN_CPU_CAPABILITY=default on the default run, bit for bit on the machine that made it), so these rows
    # agree to twice the certified gap (a ratio of two J1s), not to the rollouts' rtol
    rtol_e = max(chk.rtol, 4e-3)
    for key, r in (("j1_ratio", torch.where(finite[:, None], j1[1] / j1[0], inf)),
                   ("semi_axis_ratio", torch.where(finite[:, None], axis[1] / axis[0], inf)),
                   ("inclusion_j1", j1[0])):
        chk.check(f"information sets: {key} (min, median, max × {M})",
                  [v for m in range(M) for v in _over_time(r[m])],
                  [claimed[key][m][s] for m in range(M) for s in ("min", "median", "max")], rtol_e)
    worst = c_model.amax(1)
    chk.check(f"information sets: containment level (× {M})", worst.tolist(), claimed["containment"], rtol_e)
    chk.check(f"information sets: true nominal's level (× {M})", c[1].amax(1).tolist(),
              claimed["inclusion_containment"], rtol_e)
    chk.same("information sets: time of each containment level", t[c_model.argmax(1)].tolist(),
             claimed["containment_time"])
    chk.same(f"information sets: contained (c ≤ {claimed['scale']:g})",
             [bool(v <= claimed["scale"]) for v in worst], claimed["contained"])
    chk.same("information sets: finite predictions", finite.tolist(), claimed["finite"])
    chk.check("information sets: padded share", float(E.padded.double().mean()), claimed["padded"])
    inside, error, unchecked = _certify(torch.cat([X, P]).reshape(2 * M * K, W, n), E.center, D, limit=2e-3)
    chk.at_most(f"information sets: every point inside ({2 * M * K} ellipsoids)", inside, 1 + 1e-9)
    _at_most_or_unchecked(chk, "information sets: |J1 / J1* − 1|, dual bracket", error, 2e-3, unchecked,
                          2 * M * K)


def _certify(clouds: torch.Tensor, centers: torch.Tensor, shapes: torch.Tensor,
             limit: float = 2e-3) -> tuple[float, float, dict]:
    """For each cloud and its ellipsoid (c, D): the largest (x − c)ᵀ D⁻¹ (x − c) over its real points, and the
    bracket of J1 = tr D against the minimum trace J1* of the cloud padded with mean ± 10⁻³ e_i: lower ≤ J1* ≤ upper
    (see the module docstring), so |J1 / J1* − 1| ≤ max(J1 / lower − 1, 1 − J1 / upper); the worst of each over the
    certified ellipsoids, and {reason: count} of those without a certificate: no usable weights, or weights from a
    solver stopped at its iteration limit whose (still valid, but loose) bracket exceeds ``limit``.

    The weights sit on the points with (x − c)ᵀ D⁻¹ (x − c) > ½ only: the optimum's support lies on the boundary
    (complementary slackness; the solver's 1e-4 leaves it within ~1e-3 of it), and a point at the centre would
    let the fit S_w = λ D² hold with λ = 0 and no bound (a single-point cloud's ellipsoid is centred on it)."""
    import numpy as np

    n = clouds.shape[-1]
    iu = np.triu_indices(n)
    worst_r, worst, unchecked = 0.0, 0.0, {}
    for cloud, c, D in zip(clouds.numpy(), centers.numpy(), shapes.numpy()):
        pts = np.concatenate([cloud, cloud.mean(0) + np.concatenate([np.eye(n), -np.eye(n)]) * 1e-3])
        y = pts - c
        r = np.einsum("qi,qi->q", y, np.linalg.solve(D, y.T).T)
        worst_r = max(worst_r, float(r[: len(cloud)].max()))
        j1 = float(np.trace(D))
        upper = max(float(r.max()), 1.0) * j1  # this ellipsoid scaled to hold every padded point
        on = r > 0.5  # the points that may carry weight
        A = np.concatenate([np.stack([y[on, i] * y[on, j] for i, j in zip(*iu)]), y[on].T, np.ones((1, on.sum()))])
        A = np.concatenate([A, np.concatenate([-(D @ D)[iu], np.zeros(n + 1)])[:, None]], 1)
        w, stopped = _nonnegative_weights(A, np.concatenate([np.zeros(len(iu[0]) + n), [1.0]]))
        lower = _dual_lower_bound(pts[on], w[:-1]) if w is not None else None
        gap = None if lower is None else max(j1 / lower - 1.0, 1.0 - j1 / upper)
        if gap is None or (stopped and not gap <= limit):
            reason = stopped or "no positive weights"
            unchecked[reason] = unchecked.get(reason, 0) + 1
            continue
        worst = max(worst, gap)
    return worst_r, worst, unchecked


def _nonnegative_weights(A, b) -> tuple:
    """(w ≥ 0 with A w ≈ b, why): scipy's nnls given ample iterations (an active set adds or drops one column per
    iteration; scipy's default cap of 3 × columns can run out), else lsq_linear's active set (bvls, on A with
    rows and columns scaled to unit size, as its tolerances need) with bounds (0, ∞), which returns at its cap
    instead of raising. ``why`` is empty when a solver converged, else says why w may be short of the optimum; w is
    None when neither gave weights."""
    import numpy as np
    from scipy.optimize import lsq_linear, nnls

    cap = 50 * A.shape[1]
    try:
        return nnls(A, b, maxiter=cap)[0], ""
    except RuntimeError as exc:  # scipy: "Maximum number of iterations reached."
        why = f"nnls: {exc}".rstrip(".")
    size = np.abs(A).max(1)
    rows = 1.0 / np.where(size > 0, size, 1.0)
    cols = 1.0 / np.linalg.norm(A * rows[:, None], axis=0)
    try:
        res = lsq_linear(A * rows[:, None] * cols, b * rows, bounds=(0.0, np.inf), method="bvls", tol=1e-12,
                         max_iter=cap)
    except (ValueError, np.linalg.LinAlgError) as exc:  # e.g. its first lstsq's SVD did not converge
        return None, f"{why}; lsq_linear: {exc}".rstrip(".")
    w = res.x * cols if np.isfinite(res.x).all() else None
    return w, "" if res.status > 0 and w is not None else f"{why}; lsq_linear: {res.message}".rstrip(".")


def _dual_lower_bound(pts, w) -> float | None:
    """(tr S_w^½)² for the w-weighted covariance S_w of the points: a lower bound on J1* for any weights w ≥ 0
    (weak duality; see the module docstring); None when w has no positive sum or S_w's eigenvalues do not
    converge."""
    import numpy as np

    total = float(w.sum())
    if not total > 0.0:
        return None
    w = w / total
    cw = w @ pts
    S = (pts - cw).T @ ((pts - cw) * w[:, None])
    try:
        lower = float(np.sqrt(np.clip(np.linalg.eigvalsh(S), 0.0, None)).sum() ** 2)
    except np.linalg.LinAlgError:
        return None
    return lower if lower > 0.0 else None


def _at_most_or_unchecked(chk: Checker, what: str, value: float, limit: float, unchecked: dict, total: int) -> None:
    """``chk.at_most`` when every ellipsoid was certified, else one row that says which were not and why (not a
    mismatch: a bound the solvers could not make says nothing against the claim)."""
    if not unchecked:
        chk.at_most(what, value, limit)
        return
    why = "; ".join(f"{k} × {reason}" for reason, k in unchecked.items())
    rest = total - sum(unchecked.values())
    chk.rows.append(f"--   {what:<44s} unchecked  {sum(unchecked.values())} of {total} ellipsoids ({why}); "
                    f"the other {rest}: {value:.6g}, at most {limit:g}")


class _Fuzzy:
    """The fuzzy specs of a maneuver set as the attributes ``simulate_maneuver_set`` reads."""

    def __init__(self, fz: dict) -> None:
        self.names, self.lower, self.nominal, self.upper = fz["names"], fz["lower"], fz["nominal"], fz["upper"]


def main(argv=None) -> int:
    """Exit 0: every claim reproduces; 1: some claim does not; 2: the folder is not a readable run."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="the run folder (summary.json, run.json, train.pt, ...)")
    ap.add_argument("--rtol", type=float, default=None, help="relative tolerance (default 1e-6 for a float64 run, "
                                                              "1e-5 for a float32 one)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    try:
        chk = check(args.run, args.rtol)
    except (OSError, ValueError, KeyError) as exc:  # a missing, foreign or stale file: one line, no traceback
        print(f"check_run: error: {args.run}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    print("\n".join(chk.rows))
    unchecked = sum(row.startswith("--") for row in chk.rows)  # a bound no solver could make: not a mismatch
    print(f"{len(chk.rows) - chk.bad - unchecked} of {len(chk.rows)} claims reproduce (largest relative difference "
          f"{chk.worst:.2g})" + (f"; {unchecked} unchecked" if unchecked else "")
          + (f"; {chk.bad} MISMATCH" if chk.bad else ""))
    return 1 if chk.bad else 0


def check(run: Path, rtol: float | None) -> Checker:
    """Every claim of the run in ``run`` recomputed (see the module docstring); the checker holds the table."""
    from neurofuzzy.data.maneuver_set import load_maneuver_set

    summary = json.loads((run / "summary.json").read_text())
    record = json.loads((run / "run.json").read_text())
    dt, tube, eps_star = float(summary["dt"]), summary["tube"], float(summary["epsilon_star"])
    dtype = getattr(torch, record["config"]["tms"].get("dtype", "float32"))
    chk = Checker(RTOL[str(dtype).replace("torch.", "")] if rtol is None else rtol)
    models = load_models(run, summary, record["fingerprint"])
    eps = {name: {} for name in models}
    eps["nominal ODE"] = {}
    train_eps_add = None
    for split in SPLITS:
        ms = load_maneuver_set(run / f"{split}.pt")
        grid = model_grid(ms, dt)
        ok, nom = ms.status == 0, int(ms.nominal_index)
        # the held-out vectors fly the training maneuvers: their tube is the training inclusion's (S_p, vertices in)
        eps_add = train_eps_add if split == "holdout_vectors" else tube_eps_add(grid["states"], ok, nom, tube)
        if split == "train":
            train_eps_add = eps_add
        chk.check(f"{split}: D_add ({ms.n_maneuvers} maneuvers × 12)", eps_add.flatten().tolist(),
                  torch.tensor(summary["splits"][split]["eps_add"], dtype=torch.float64).flatten().tolist())
        true = grid["states"]  # float64, whatever the models' dtype
        for name, model in models.items():
            eps[name][split] = epsilon_levels(predict(model, grid, ms.params, dtype), true, eps_add, ok, ms.roles)
        nominal = grid["states"][:, nom: nom + 1].expand_as(true)
        eps["nominal ODE"][split] = epsilon_levels(nominal, true, eps_add, ok, ms.roles)
        if split == "test":
            test_grid, test_ms, test_eps_add, test_ok = grid, ms, eps_add, ok
    for c in summary["candidates"]:
        for split in SPLITS if c["name"] in eps else ():
            for key in ("epsilon", "per_maneuver", "vertices", "random", "worst_deviation", "rows"):
                chk.check(f"{c['name']}: {split} {key}", eps[c["name"]][split][key], c["scores"][split][key])
    from neurofuzzy.tms.cost import count_flops

    train_params = load_maneuver_set(run / "train.pt").params  # S_p: its vertices are the support's ends
    lower, upper = train_params.amin(0).tolist(), train_params.amax(0).tolist()
    for c in summary["candidates"]:
        if c["name"] in models and (c.get("cost") or {}).get("flops") is not None:
            chk.same(f"{c['name']}: counted flops per vehicle-step", count_flops(models[c["name"]], lower, upper),
                     c["cost"]["flops"])
    cands = sorted((c for c in summary["candidates"] if c["kind"] == "candidate"),
                   key=lambda c: ((c.get("cost") or {}).get("flops", math.inf), c["rules"], c["parameters"]))

    def level(c) -> float:  # the largest ε-level over the selecting splits (inf when one is not finite)
        v = [eps[c["name"]][s]["epsilon"] for s in SELECTING]
        return max(v) if all(math.isfinite(x) for x in v) else math.inf

    for c in cands:
        adequate = all(eps[c["name"]][s]["epsilon"] <= eps_star for s in SELECTING)
        chk.same(f"{c['name']}: adequate (ε ≤ ε* = {eps_star:g})", adequate, c["adequate"])
    selected = next((c["name"] for c in cands if all(eps[c["name"]][s]["epsilon"] <= eps_star
                                                     for s in SELECTING)), None)
    chk.same("selected (first adequate, cheapest first)", selected, summary["selected"])
    for row in summary.get("scale_of_complexity") or []:
        pick = next((c["name"] for c in cands if level(c) <= row["epsilon"]), None)
        chk.same(f"scale of complexity at ε = {row['epsilon']:g}", pick, row["selected"])
    ts = run / "predictor.ts"
    if selected is None:
        chk.same("no predictor.ts without a selected model", ts.exists(), False)
    else:
        with torch.no_grad():
            m = torch.jit.load(str(ts))
        ts_dtype = m.fuzzy_nominal.dtype
        got = epsilon_levels(predict(m, test_grid, test_ms.params, ts_dtype), test_grid["states"],
                             test_eps_add, test_ok, test_ms.roles)["epsilon"]
        claimed = next(c for c in summary["candidates"] if c["name"] == selected)["scores"]["test"]["epsilon"]
        chk.check("predictor.ts: test ε-level = selected's", got, claimed)
        chk.check("predictor.ts: its epsilon_level attribute", float(m.epsilon_level), claimed)
        chk.check("summary final.epsilon_level", summary["final"]["epsilon_level"], claimed)
        if (summary.get("proximity") or {}).get("points"):
            check_proximity(chk, m, test_ms, test_eps_add, summary["proximity"], dt)
        with torch.no_grad():
            test_pred = predict(models[selected], test_grid, test_ms.params, dtype)
        check_infosets(chk, json.loads((run / "information_sets.json").read_text()), test_grid, test_pred, test_ms,
                       test_eps_add, test_ok, dt)
    leaked = [name for name in FORBIDDEN if name in sys.modules]
    chk.same("imports: no scores/selection/model_space", leaked, [])
    print(f"check_run {run} (rtol {chk.rtol:g}, atol {ATOL:g}, rollouts in {str(dtype).replace('torch.', '')})")
    return chk


if __name__ == "__main__":
    sys.exit(main())
