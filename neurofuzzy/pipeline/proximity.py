"""Stage 3, ``proximity``: eq. 8 for the selected model, the fuzzy proximity of its outputs to the inclusion's by the
extension principle (written to ``proximity.json``).

On one test maneuver (the one where the selected model's ε-level is worst), the distance of a parameter vector p is

    r(p) = max_τ (x̂(τ; p) − x(τ; p))ᵀ D_add⁻¹ (x̂(τ; p) − x(τ; p)),

x the vehicle simulated at p (the physics, as for the data) and x̂ the model flown from the same x(0) by the same
commands (a closed-loop maneuver by its own law around the model); D_add is the maneuver's. Ẽ = r(p̃) is computed by
:func:`neurofuzzy.tms.proximity.proximity_by_extension`: every α-cut box is searched (its grid of
``tms.proximity_points`` per parameter — 2: the vertices; 3: also the centre and the edge and face midpoints — then
``tms.proximity_refine`` rounds of a compass search for the sup and the inf), each search stage one batched
simulation. Every searched p is kept with its r, so that the cuts can be recomputed (``experiments/check_run.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.files import read_json, write_json
from neurofuzzy.pipeline.simulate import Datasets, at_vertex
from neurofuzzy.tms.model_space import ModelSpaceResult
from neurofuzzy.tms.proximity import FuzzyProximity, proximity_by_extension

__all__ = ["ProximityResult", "run", "load"]

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)
TEXT = ("α-cuts [min, max] of r(p) over each α-cut box of p̃ (eq. 8), on the test maneuver where the selected model "
        "is worst; necessity / possibility of r ≤ ε*")
TEXT_GIVEN = ("α-cuts [min, max] of r(p) over the test split's given parameter vectors inside each α-cut box of p̃ "
              "(eq. 8 from the data: no simulator to search the boxes, so each cut is sampled, not searched, and its "
              "max may be larger between the vectors), on the test maneuver where the selected model is worst; "
              "necessity / possibility of r ≤ ε*")


@dataclass(frozen=True)
class ProximityResult:
    """Eq. 8 for one model on one maneuver: μ_Ẽ by its α-cuts, and every searched parameter vector with its r."""

    maneuver: str
    maneuver_index: int
    proximity: FuzzyProximity
    evaluations: int
    vertex_max: float | None  # the largest r found at the support's vertices
    points: tuple[tuple[float, ...], ...]
    distances: tuple[float, ...]
    # "search": every α-cut box searched by simulating the vehicle; "given vectors": a [data] run's test vectors
    source: str = "search"

    def to_json(self) -> dict:
        text = TEXT if self.source == "search" else TEXT_GIVEN
        return {"maneuver": self.maneuver, "maneuver_index": self.maneuver_index, **self.proximity.to_dict(),
                "evaluations": self.evaluations, "vertex_max": self.vertex_max,
                "points": [list(p) for p in self.points], "distances": list(self.distances), "text": text,
                "source": self.source}

    @classmethod
    def from_json(cls, d: dict) -> "ProximityResult":
        return cls(maneuver=d["maneuver"], maneuver_index=int(d["maneuver_index"]),
                   proximity=FuzzyProximity.from_dict(d), evaluations=int(d["evaluations"]),
                   vertex_max=d["vertex_max"], points=tuple(tuple(p) for p in d["points"]),
                   distances=tuple(d["distances"]), source=d.get("source", "search"))


def _write(ctx: RunContext, result: ProximityResult | None) -> None:
    if ctx.executor.is_main:
        write_json(ctx.path("proximity"), None if result is None else result.to_json())


def run(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> ProximityResult | None:
    """Eq. 8 for the selected model (None when nothing is selected)."""
    from neurofuzzy.data.maneuver_set import simulate_maneuver_set
    from neurofuzzy.data.simulate import build_fuzzy, build_vehicle
    from neurofuzzy.dynamics.library import ManeuverBatch
    from neurofuzzy.tms.data import TrajectoryData
    from neurofuzzy.export.compiled import fast_model
    from neurofuzzy.tms.flight import fly_data

    cfg, sel, model = ctx.config, space.selected, space.selected_model
    if sel is None:
        _write(ctx, None)
        return None
    test_split = data.splits.test
    m = int(torch.tensor(sel.scores["test"].per_maneuver).argmax())
    if cfg.data is not None:  # trajectories from outside: no simulator to search the boxes with
        result = _on_given_vectors(cfg, data, model, m)
        _write(ctx, result)
        return result
    batch = ManeuverBatch.from_dict(data.test.maneuvers).subset([m])
    vehicle = build_vehicle(cfg.simulation.vehicle)
    fuzzy = build_fuzzy(cfg.simulation, vehicle)
    eps_add = test_split.eps_add[m]
    dtype = model.z_mean.dtype
    flown = fast_model(model)  # its compiled or TorchScript twin where it has one (the same function)
    calls = []

    @torch.no_grad()
    def distance(P: torch.Tensor) -> torch.Tensor:
        ms = simulate_maneuver_set(vehicle, fuzzy, P, batch, roles=("search",) * P.shape[0], nominal_index=None,
                                   store_every=cfg.library.store_every, method=cfg.simulation.simulation.method,
                                   dtype=getattr(torch, cfg.simulation.simulation.dtype), chunk=1,
                                   law_period=cfg.tms.dt)
        t, true, cmd = ms.on_model_grid(cfg.tms.dt)
        true, cmd = true[0], cmd[0]  # one maneuver: (vector, time + 1, 12), (vector, time, 3) commands
        data = TrajectoryData(t=t, states=true, controls=cmd, params=P.to(torch.float64))
        # from the commands; a closed-loop maneuver with its law around the model
        pred = fly_data(flown, data, ms.maneuvers, P.shape[0], dtype=dtype)[..., :12].to(torch.float64)
        r = ((pred - true.to(torch.float64)).square() / eps_add).sum(-1).amax(1)
        r = torch.where(ms.ok[0], r, torch.full_like(r, math.inf))  # a vehicle that failed: no proximity
        calls.append((P.clone(), r.clone()))
        return r

    prox = proximity_by_extension(distance, fuzzy, float(cfg.tms.epsilon_star), ALPHAS,
                                  points=cfg.tms.proximity_points, refine=cfg.tms.proximity_refine)
    P_all, r_all = torch.cat([c[0] for c in calls]), torch.cat([c[1] for c in calls])
    vertex = at_vertex(P_all, fuzzy)
    result = ProximityResult(maneuver=test_split.maneuver_names[m], maneuver_index=m, proximity=prox,
                             evaluations=int(P_all.shape[0]),
                             vertex_max=float(r_all[vertex].max()) if bool(vertex.any()) else None,
                             points=tuple(tuple(p) for p in P_all.tolist()), distances=tuple(r_all.tolist()))
    _write(ctx, result)
    return result


@torch.no_grad()
def _on_given_vectors(cfg, data: Datasets, model, m: int) -> ProximityResult:
    """Eq. 8 of a [data] run: r(p) at the test split's given vectors only (the model flown on maneuver ``m``'s
    rows as the scoring flies them), each α-cut's [min, max] over the given vectors inside its box (the nominal is
    in every cut). A sample of each cut, not a search of it: the sup between the vectors may be larger."""
    from neurofuzzy.export.compiled import fast_model
    from neurofuzzy.tms.flight import fly_data
    from neurofuzzy.tms.proximity import FuzzyProximity, degrees

    split, ms = data.splits.test, data.test
    W = split.n_vectors
    rows = torch.arange(m * W, (m + 1) * W)
    d = split.data.subset(rows)
    table = ms.maneuvers if ms.maneuvers else None
    if table:
        from neurofuzzy.dynamics.library import ManeuverBatch

        table = ManeuverBatch.from_dict(table).subset([m]).to_dict()
    dtype = next(t for t in model.state_dict().values() if t.is_floating_point()).dtype
    pred = fly_data(fast_model(model), d, table, W, dtype=dtype)[..., :12].to(torch.float64)
    r = ((pred - d.states.to(torch.float64)).square() / split.eps_add[m]).sum(-1).amax(1)
    r = torch.where(split.ok[rows], r, torch.full_like(r, math.inf))
    lo, nom, hi = (torch.tensor(ms.fuzzy[k], dtype=torch.float64) for k in ("lower", "nominal", "upper"))
    P = ms.params.to(torch.float64)
    lower, upper = [], []
    for a in ALPHAS:
        a_lo, a_hi = lo + a * (nom - lo), hi - a * (hi - nom)
        tol = 1e-12 * (1 + P.abs())
        inside = ((P >= a_lo - tol) & (P <= a_hi + tol)).all(1)
        lower.append(float(r[inside].min()))
        upper.append(float(r[inside].max()))
    eps_star = float(cfg.tms.epsilon_star)
    necessity, possibility = degrees(ALPHAS, lower, upper, eps_star)
    vertex = at_vertex(P, _support(ms.fuzzy))
    return ProximityResult(maneuver=split.maneuver_names[m], maneuver_index=m,
                           proximity=FuzzyProximity(ALPHAS, tuple(lower), tuple(upper), necessity, possibility),
                           evaluations=int(W), vertex_max=float(r[vertex].max()) if bool(vertex.any()) else None,
                           points=tuple(tuple(p) for p in P.tolist()), distances=tuple(r.tolist()),
                           source="given vectors")


def _support(fuzzy: dict):
    """A ManeuverSet's fuzzy table as the (lower, upper) holder :func:`at_vertex` reads."""
    from types import SimpleNamespace

    return SimpleNamespace(lower=fuzzy["lower"], upper=fuzzy["upper"])


def load(ctx: RunContext, data: Datasets, space: ModelSpaceResult) -> ProximityResult | None:
    body = read_json(ctx.path("proximity"), "the proximity stage's result")
    return None if body is None else ProximityResult.from_json(body)
