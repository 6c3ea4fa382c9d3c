"""Stage 6, ``report``: ``summary.json``, ``tms_table.md``, ``report.md`` and the figures.

Every number printed comes from the typed results of the earlier stages: the
:class:`~neurofuzzy.tms.selection.CandidateResult` rows (stored in ``summary.json`` under ``candidates``, one
schema, read back by :func:`candidates_of`), the :class:`~neurofuzzy.pipeline.proximity.ProximityResult` and the
:class:`~neurofuzzy.tms.infoset_agreement.InfosetAgreement`; ``experiments/check_run.py`` recomputes them from the
run's own files.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Any

import torch

from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.export import ExportedPredictor
from neurofuzzy.pipeline.files import RUN_FILES, read_json, write_json
from neurofuzzy.pipeline.proximity import ProximityResult
from neurofuzzy.pipeline.simulate import Datasets
from neurofuzzy.tms.infoset_agreement import InfosetAgreement
from neurofuzzy.tms.model_space import ModelSpaceResult
from neurofuzzy.tms.selection import REPORTING, SELECTING, SPLITS, CandidateResult, scale_of_complexity

__all__ = ["Report", "run", "load", "build_summary", "candidates_of", "table_markdown", "final_line", "SELECTION_RULE",
           "SUMMARY_FORMAT", "GLOSSARY", "glossary_markdown"]

SUMMARY_FORMAT = "neurofuzzy-run-summary"


@dataclass(frozen=True, eq=False)
class Report:
    """The stage's output: the ``summary.json`` document as written (its candidates read back by
    :func:`candidates_of`) and the files written, relative to the run folder."""

    document: dict
    files: tuple[str, ...]

    @property
    def candidates(self) -> list[CandidateResult]:
        return candidates_of(self.document)

SELECTION_RULE = ("Candidates are ordered by complexity: the floating-point operations of one vehicle-step, "
                  "counted from the aten operations of the model's step (the same on every run and machine), then "
                  "rules, then parameters; the measured time per vehicle-step is reported beside, never used to "
                  "order. A candidate is adequate when its "
                  "ε-level is ≤ ε* on the training set (the training maneuvers × all of S_p, every vertex "
                  "included), on held-out parameter vectors (the training maneuvers × draws from the support) and on "
                  "the validation maneuvers (drawn from the envelope with another seed, × the nominal, every vertex "
                  "of the support and random draws). The first (cheapest) adequate candidate is selected. Its "
                  "ε-level on the test maneuvers (a third seed, never used to fit or select) is the figure reported "
                  "for it. The scale of complexity lists, for ε from 0.05 to 1000, the candidate this rule selects "
                  "at ε* = ε.")

EPSILON_TEXT = ("ε-level s = max over maneuvers, parameter vectors and times of (x̂ − x)ᵀ D_add⁻¹ (x̂ − x): x the "
                "simulated vehicle, x̂ the model flown from the same x(0) by the same commands and the same p (an "
                "open-loop maneuver replays its commands, a closed-loop one is flown by its own control law reading "
                "the model's predicted state); every true state lies in the tube E(x̂, s·D_add) around the prediction. D_add = "
                "diag(max((k·d_i)², floor)) per maneuver, d_i the inclusion's largest deviation from its nominal "
                "trajectory in state i (or the [tube] tolerances).")

#: the glossary of report.md and of the README (``tests/test_readme.py`` checks that the README carries every entry
#: word for word): (term, definition), the units those of the vehicle's states (m, rad, m/s, rad/s)
GLOSSARY: tuple[tuple[str, str], ...] = (
    ("ε-level s", "dimensionless. For one model on one split, s = max over maneuvers m, parameter vectors w and "
     "model times τ of q = (x̂ − x)ᵀ D_add⁻¹ (x̂ − x), x the simulated vehicle (failed trajectories left out) and x̂ "
     "the model flown from the same x(0) by the same commands and the same p (its actuators inside it; a closed-loop "
     "maneuver flown by its own control law reading the model's state). Every true state lies in "
     "the tube E(x̂, s·D_add) around the prediction; on state i alone the error is at most √(s·ε_add,i) in that "
     "state's unit (m, rad, m/s, rad/s). s = 1: the worst state is on the surface of the D_add ellipsoid."),
    ("why ε train can be above ε held-out", "the training split holds every vertex of the support (each "
     "coefficient at p' or p'' at once: the vehicles farthest from the nominal), and s is a maximum. The held-out "
     "vectors are random draws from inside the support flown on the same maneuvers and judged in the same D_add, "
     "so they are rarely as extreme; the validation and test maneuvers are other maneuvers, each judged in the tube "
     "of its own inclusion (its own D_add). A held-out ε-level below the training one is therefore expected, not a "
     "sign that something leaked."),
    ("ε*", "the required ε-level (`tms.epsilon_star`, dimensionless): a candidate is adequate only if s ≤ ε* on "
     "every selecting split, i.e. every true state lies in E(x̂, ε*·D_add); on state i that allows an error of "
     "√(ε*·ε_add,i) in the state's unit."),
    ("D_add and the tube", "D_add = diag(ε_add), one per maneuver, ε_add,i in the square of state i's unit (m², "
     "rad², (m/s)², (rad/s)²). By default ε_add,i = max((k·d_i)², floor) with k = `tube.spread_factor`, "
     "floor = `tube.floor` (the same number in every state's squared unit) and d_i the inclusion's largest "
     "deviation |x_i^w(τ) − x_i^nom(τ)| from its nominal trajectory over the maneuver's vectors and times; with "
     "`[tube] tolerances` (the admissible error per state, in its unit) ε_add,i = tolerance_i². The tube of level "
     "s around the prediction is E(x̂(τ), s·D_add) = {x : (x − x̂(τ))ᵀ D_add⁻¹ (x − x̂(τ)) ≤ s} (eq. 7): a "
     "12-D ellipsoid whose half-width on state i is √(s·ε_add,i). The held-out vectors are judged in the "
     "training maneuvers' D_add."),
    ("splits", "`train`: the training maneuvers × all of S_p (the grid or sample, the nominal and every vertex of "
     "the support), the only data the models are fitted on; `holdout_vectors`: the same maneuvers × the nominal "
     "and random draws from the support that are not in S_p; `validation`: maneuvers drawn from the envelope with "
     "another seed × the nominal, the 2^n_p vertices and random draws; `test`: maneuvers drawn with a third seed × "
     "the same vectors, never used to fit or to select. train, holdout_vectors and validation select; test reports."),
    ("status", "`adequate`: a candidate whose ε-level is ≤ ε* on train, holdout_vectors and validation; "
     "`inadequate`: a candidate above ε* on at least one of them (a rollout that diverged counts as above); "
     "`baseline`: a reference model that is scored on every split but never selected (the nominal ODE: the "
     "vehicle's trajectory at p0 whatever p is, simulated, or in a [data] run recorded; secant physics: the physics candidates' structure without rules; ARX; "
     "MLP). The selected model is the first adequate candidate in the order of counted flops per vehicle-step, "
     "then rules, then parameters; its test ε-level is the figure reported for it."),
    ("verdict", "the selected model against the nominal ODE on the test maneuvers: useful when its test ε-level "
     "is below the nominal ODE's and, on every test maneuver, its ε-level ÷ the nominal ODE's (the worst ratio is "
     "printed) is < 1. Otherwise `NOT USEFUL`: on some test maneuver ignoring the uncertainty (simulating p0) "
     "predicts the vehicles as well as the fuzzy model does. With no adequate candidate there is no verdict "
     "(\"no candidate is adequate\") and nothing is exported."),
    ("eq. 8's α-cuts", "on the test maneuver where the selected model is worst, r(p) = max over time of q for "
     "the vector p (dimensionless, as s). The fuzzy vector p̃ has membership μ(p) = min_i μ_i(p_i); its α-cut is the "
     "box [p'_α, p''_α], p'_α = p' + α(p0 − p'), p''_α = p'' − α(p'' − p0) (α = 0: the support; α = 1: p0 "
     "alone). By Zadeh's extension principle the fuzzy proximity Ẽ = r(p̃) has the α-cuts Ẽ_α = [min r, max r] "
     "over that box, found by a grid of the box (its vertices included) and a compass search."),
    ("necessity and possibility", "the degrees of the statement \"r ≤ ε*\" read off μ_Ẽ on the α grid, "
     "conservatively: necessity N = 1 − sup{α : max Ẽ_α > ε*} (1: every p of the support is within ε*; 0: not "
     "even p0 is), possibility Π = sup{α : min Ẽ_α ≤ ε*} (1: at least p0 is within ε*). "
     "Π ≥ N."),
    ("J1 and containment of the information sets", "on each test maneuver, every few seconds, the minimum-trace "
     "ellipsoid E_τ (eq. 5) of the inclusion's states and of the model's predictions for the same vectors, in "
     "coordinates x_i/√ε_add,i (tube half-widths), so that J1 = Σ_i D_ii (eq. 6, v = 1) is dimensionless. The "
     "J1 ratio model ÷ inclusion is 1 when the model's information set has the vehicle's size and < 1 when it "
     "shrinks the spread. The containment level c = max over x ∈ E_τ of (x − x̂(τ; p0))ᵀ D_add⁻¹ (x − x̂(τ; p0)) "
     "says E_τ ⊂ E(x̂(τ; p0), c·D_add); it is given around the model's nominal prediction and around the true "
     "nominal trajectory. Every cloud is given 24 virtual points m ± δ_i e_i around its mean, δ_i = 1e-3 of the "
     "tube half-width √ε_add,i, so that a flat cloud (fewer vectors than dimensions, or all starting at one "
     "x(0)) still has a finite ellipsoid; the padded share is the fraction of clouds whose ellipsoid one of them "
     "touched (1 for clouds of fewer than 13 vectors)."),
    ("envelope and in_envelope", "`[envelope]` is where the identification maneuvers are drawn from: rudder "
     "|δ_r| ≤ `rudder_deg` and stern plane |δ_s| ≤ `stern_deg` (degrees), propeller n in `rpm` (rpm), initial "
     "depth z0 in `depth` (m) and surge speed u0 in `speed` (m/s). The exported predictor carries the range "
     "[lo, hi] of every state (its actuator positions included) and command that the ok training trajectories "
     "visited (x, y, z and ψ unbounded: the model is invariant in them); `in_envelope(x, u, margin)` is true at a "
     "time step when every state and command lies in [lo − margin·(hi − lo), hi + margin·(hi − lo)] and no command "
     "is beyond its actuator's saturation, and `neurofuzzy predict` writes it as a column and warns where a "
     "maneuver leaves it."),
)


def glossary_markdown(summary: dict | None = None) -> str:
    """The glossary as markdown bullets; with a run's ``summary``, the tube of that run in the vehicle's units."""
    lines = [f"- **{term}**: {text}" for term, text in GLOSSARY]
    if summary is not None:
        lines += ["", _units_table(summary)]
    return "\n".join(lines) + "\n"


def _units_table(summary: dict) -> str:
    """Per state: its unit, the half-width √ε_add of D_add and √(ε*·ε_add) on the test maneuvers, and the
    selected model's worst |x̂ − x| there, in the state's unit."""
    from neurofuzzy.pipeline.figures import UNITS

    eps_add = torch.tensor(summary["splits"][REPORTING]["eps_add"], dtype=torch.float64)  # (maneuver, state)
    half = eps_add.sqrt()
    star = (summary["epsilon_star"] * eps_add).sqrt()
    sel = next((r for r in summary["candidates"] if r["name"] == summary["selected"]), None)
    worst = None if sel is None else sel["scores"][REPORTING]["worst_deviation"]
    rows = ["In this run, on the test maneuvers (ranges over the maneuvers):", "",
            "| state | unit | √ε_add (half-width of D_add) | √(ε*·ε_add) (allowed error at ε*) | worst \\|x̂ − x\\| "
            "of the selected model |", "|---|---|---|---|---|"]
    for i, s in enumerate(summary["state_names"]):
        rng = [f"{_fmt(float(v[:, i].min()))}–{_fmt(float(v[:, i].max()))}" for v in (half, star)]
        rows.append(f"| {s} | {UNITS.get(s, '')} | {rng[0]} | {rng[1]} | "
                    f"{'–' if worst is None else _fmt(worst[i])} |")
    return "\n".join(rows)


def _split_info(name: str, ms, split) -> dict:
    return {"file": RUN_FILES[name], "maneuvers": list(ms.names), "kinds": sorted(set(ms.kinds)),
            "vectors": ms.n_vectors, "roles": {r: ms.roles.count(r) for r in sorted(set(ms.roles))},
            "failed": int((~ms.ok).sum()), "steps": int(split.data.n_steps), "dt": float(split.data.t[1] - split.data.t[0]),
            "eps_add": split.eps_add.tolist()}


def verdict(space) -> dict:
    """Is the selected model more useful than ignoring the uncertainty? Compared on the test maneuvers."""
    sel = space.selected
    nom = next((r for r in space.results if r.name == "nominal ODE"), None)
    if sel is None or nom is None:
        return {"useful": None, "text": "no candidate is adequate"}
    worst = max(a / b if b > 0 else math.inf for a, b in zip(sel.scores[REPORTING].per_maneuver,
                                                              nom.scores[REPORTING].per_maneuver))
    useful = sel.epsilon(REPORTING) < nom.epsilon(REPORTING) and worst < 1.0
    text = (f"on every test maneuver the selected model's ε-level is at most {worst:.3g} × the nominal ODE's"
            if useful else f"NOT USEFUL: on some test maneuver the selected model's ε-level is {worst:.3g} × the "
                           f"nominal ODE's (≥ 1: ignoring the uncertainty does as well)")
    return {"useful": useful, "worst_ratio_to_nominal": worst, "text": text}


def _plain(obj: Any) -> Any:
    """A JSON-able copy (tensors to lists, NaN and inf to None)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, torch.Tensor):
        return _plain(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _source(cfg: Any, data: Datasets) -> dict:
    """Where the trajectories came from, and for a [data] run what it could not do without a simulator."""
    if cfg.data is None:
        return {"kind": "simulation", "text": "simulated by neurofuzzy's vehicle model over the maneuver library"}
    replayed = [name for name in SPLITS if not data[name].maneuvers
                and any((data[name].info.get("csv") or {}).get("closed_loop") or [])]
    return {"kind": "data", "folders": {name: str(cfg.data.folder(name)) for name in SPLITS},
            "digests": dict(cfg.data.digests), "description": cfg.data.description,
            "without_a_simulator": [
                "no physics-structured candidates and no secant baseline (they evaluate neurofuzzy's vehicle model)",
                "eq. 8 over the test split's given parameter vectors only (no search inside the α-cut boxes)",
                "the nominal ODE baseline is the recorded trajectory of the nominal vector"]
            + ([f"the closed-loop maneuvers of {', '.join(replayed)} are replayed on their recorded commands (the "
                f"data has no maneuver table to fly their laws around the model)"] if replayed else []),
            "text": "read from CSV dataset folders ([data]); neurofuzzy's simulator is not used"}


def build_summary(ctx: RunContext, data: Datasets, space: ModelSpaceResult, proximity: ProximityResult | None,
                  infosets: InfosetAgreement | None, exported: ExportedPredictor | None) -> dict:
    """The ``summary.json`` document of a run (every candidate as :meth:`CandidateResult.to_json`)."""
    cfg, sel = ctx.config, space.selected
    return _plain({
        "format": SUMMARY_FORMAT, "epsilon_star": float(cfg.tms.epsilon_star),
        "selection_rule": SELECTION_RULE, "epsilon_definition": EPSILON_TEXT,
        "selecting_splits": list(SELECTING), "reporting_split": REPORTING,
        "candidates": [r.to_json() for r in space.results],
        "selected": None if sel is None else sel.name,
        "scale_of_complexity": scale_of_complexity(space.results),
        "final": None if sel is None else {"split": REPORTING, "epsilon_level": sel.epsilon(REPORTING),
                                            "vertices": sel.scores[REPORTING].vertices,
                                            "random": sel.scores[REPORTING].random},
        "verdict": verdict(space),
        "proximity": None if proximity is None else proximity.to_json(),
        "information_sets": None if infosets is None else infosets.to_json(),
        "splits": {name: _split_info(name, data[name], data.splits[name]) for name in SPLITS},
        "source": _source(cfg, data),
        "envelope": None if cfg.envelope is None else cfg.envelope.to_dict(), "tube": cfg.tube.to_dict(),
        "dt": float(cfg.tms.dt),
        "state_names": list(STATE_NAMES), "param_names": list(data.train.fuzzy["names"]),
        "predictor": None if exported is None else _predictor_files(exported),
    })


def _predictor_files(exported: ExportedPredictor) -> dict:
    """The predictor's files and which one to load for speed: the compiled predictor where the run wrote one (a
    physics-structured model without rules), else the TorchScript module."""
    compiled = RUN_FILES["compiled"] in exported.files
    return {"torchscript": RUN_FILES["torchscript"], "export": RUN_FILES["export"],
            "compiled": RUN_FILES["compiled"] if compiled else None,
            "compiled_loader": RUN_FILES["compiled_loader"] if compiled else None,
            "fastest": RUN_FILES["compiled"] if compiled else RUN_FILES["torchscript"]}


def candidates_of(summary: dict) -> list[CandidateResult]:
    """The scale of complexity of a ``summary.json`` document, read back through the one schema."""
    if summary.get("format") != SUMMARY_FORMAT:
        raise ValueError(f"not a neurofuzzy run summary (format {summary.get('format')!r}, expected "
                         f"{SUMMARY_FORMAT!r})")
    return [CandidateResult.from_json(r) for r in summary["candidates"]]


def _fmt(v: Any) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3g}"


def table_markdown(summary: dict) -> str:
    head = ("| model | class | rules | parameters | flops / vehicle-step | μs / vehicle-step, B = 1 | B = 256 | "
            "ε train (S_p) | ε held-out vectors | ε validation | ε test | ε test, median over maneuvers | "
            "ε test, vertices | status |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    rows = []
    for r in summary["candidates"]:
        sc, cost = r["scores"], r.get("cost") or {}
        eps = [_fmt(sc.get(s, {}).get("epsilon")) for s in SPLITS]
        per = [math.inf if v is None else v for v in sc.get(REPORTING, {}).get("per_maneuver", [])]
        median = _fmt(statistics.median(per)) if per else "–"
        vert = _fmt(sc.get(REPORTING, {}).get("vertices"))
        name = f"**{r['name']}**" if r["name"] == summary["selected"] else r["name"]
        flops = "–" if cost.get("flops") is None else f"{cost['flops']:,.0f}"
        rows.append(f"| {name} | {r.get('model_class') or '–'} | {'–' if r['rules'] is None else r['rules']} | "
                    f"{r['parameters']} | {flops} | {_fmt(cost.get('us_b1'))} | {_fmt(cost.get('us_b256'))} | "
                    f"{' | '.join(eps)} | {median} | {vert} | {r['status']} |")
    return head + "\n".join(rows) + "\n"


def scale_markdown(summary: dict) -> str:
    """The scale of complexity as a table: ε, the candidate selected at ε* = ε, its cost."""
    cost = {r["name"]: (r.get("cost") or {}).get("flops") for r in summary["candidates"]}
    lines = ["| ε | simplest adequate candidate | its flops / vehicle-step |", "|---|---|---|"]
    for row in summary.get("scale_of_complexity") or []:
        pick = row["selected"]
        lines.append(f"| {row['epsilon']:g} | {pick or '(none)'} | "
                     f"{'–' if pick is None or cost.get(pick) is None else f'{cost[pick]:,.0f}'} |")
    return "\n".join(lines) + "\n"


def report_markdown(summary: dict) -> str:
    sel = summary["selected"]
    lines = ["# neurofuzzy run: the model of the controlled vehicle", "",
             f"ε* = {summary['epsilon_star']:g}. Selected: **{sel or 'none'}**"
             + ("" if sel is None else f", test ε-level {_fmt(summary['final']['epsilon_level'])} "
                                       f"(vertices {_fmt(summary['final']['vertices'])})") + ".", "",
             f"Verdict: {summary['verdict']['text']}.", "",
             "Every term (ε-level, ε*, D_add, the splits, the statuses, the verdict, α-cuts, necessity and "
             "possibility, J1, containment, the envelope) is defined in the [Glossary](#glossary) at the end, with "
             "this run's tube in the vehicle's units.", "", "## Selection rule", "", summary["selection_rule"], "",
             "## ε-level", "", summary["epsilon_definition"], "", "## Scale of complexity", "",
             table_markdown(summary), "",
             "flops: counted per vehicle-step (the complexity order); μs: measured per vehicle-step of an eager "
             "50-step rollout on one thread at B vehicles (this machine, this run: reported, not used to order). "
             "The nominal ODE predicts p0's trajectory (simulated, or in a [data] run recorded) whatever p is; the secant physics (when listed) is the "
             "physics candidates' structure without rules. Each candidate's `message` in summary.json says how it "
             "was identified and refined.", "",
             f"The simplest candidate adequate at each ε (the paper's {{a : s(a/a⁰) ≤ ε}}); at the configured "
             f"ε* = {summary['epsilon_star']:g}: **{sel or 'none'}**.", "", scale_markdown(summary), "",
             "## Data", ""]
    source = summary.get("source") or {}
    if source.get("kind") == "data":
        lines += [f"Trajectories {source['text']}: " + "; ".join(f"`{k}` {v}" for k, v in source["folders"].items())
                  + ". Without a simulator: " + "; ".join(source["without_a_simulator"]) + ".", ""]
    for name, info in summary["splits"].items():
        lines.append(f"- `{name}`: {len(info['maneuvers'])} maneuvers ({', '.join(info['kinds'])}) × "
                     f"{info['vectors']} parameter vectors {info['roles']}, {info['steps']} steps of {info['dt']:g} s"
                     + (f", {info['failed']} failed" if info["failed"] else ""))
    prox = summary.get("proximity")
    if prox:
        lines += ["", "## Fuzzy proximity (eq. 8)", "",
                  f"On test maneuver `{prox['maneuver']}` (the selected model's worst), r(p) = max over time of the "
                  f"tube level of the true state around the prediction for the same p; its α-cuts are the ranges "
                  f"of r over each α-cut box of p̃ "
                  + (f"({prox['evaluations']} simulated vehicles: a grid of each box, its vertices included, then a "
                     f"compass search for the min and the max)." if prox.get("source", "search") == "search" else
                     f"(over the {prox['evaluations']} given test vectors inside each box: sampled, not searched, so a "
                     f"cut's max may be larger between them)."), "",
                  "| α | min r | max r |", "|---|---|---|"]
        lines += [f"| {a:g} | {_fmt(lo)} | {_fmt(hi)} |" for a, lo, hi in
                  zip(prox["alphas"], prox["lower"], prox["upper"])]
        lines += ["", f"Necessity that r ≤ ε*: {prox['necessity']:g}; possibility: {prox['possibility']:g} (1 for both: "
                      f"within ε* on the whole support). Largest r found at the support's vertices: "
                      f"{_fmt(prox['vertex_max'])}.", "", "![μ_Ẽ](proximity.png)"]
    info = summary.get("information_sets")
    if info:
        j1 = [r["median"] for r in info["j1_ratio"]]
        lo_j1, hi_j1 = min(r["min"] for r in info["j1_ratio"]), max(r["max"] for r in info["j1_ratio"])
        c_m, c_t = info["containment"], info["inclusion_containment"]
        lines += ["", "## Information sets (eqs. 4-6)", "",
                  f"On every test maneuver, every {info['times'][1] - info['times'][0]:g} s, the minimum-trace "
                  "ellipsoid (eq. 5) of the "
                  "inclusion's states and of the model's predictions for the same vectors, in units of the "
                  "maneuver's D_add:", "",
                  f"- J1 (eq. 6) of the model's information set ÷ the inclusion's: median over maneuvers "
                  f"{_fmt(sorted(j1)[len(j1) // 2])}, range over all times {_fmt(lo_j1)}–{_fmt(hi_j1)} (1: the same "
                  f"size; a model that shrinks the spread of the vehicle shows < 1);",
                  f"- the inclusion's E_τ measured against the tube around the model's nominal prediction: level "
                  f"{_fmt(min(c_m))}–{_fmt(max(c_m))} (E_τ ⊂ E(x̂(τ; p0), c·D_add)); against the true nominal "
                  f"trajectory {_fmt(min(c_t))}–{_fmt(max(c_t))}. Levels above ε* = {summary['epsilon_star']:g} "
                  "are the inclusion's own spread: the tube around p0's trajectory cannot hold it at that scale, "
                  "which is why eq. 7 is applied around the prediction for each p.",
                  f"- share of clouds whose ellipsoid the padding points touched: {_fmt(info['padded'])} (a few "
                  "vectors span a flat cloud in 12-D; points at 1e-3 of a tube half-width around its centre keep "
                  "the ellipsoid finite, and a ratio test with a known answer shows they do not bias J1)."]
    lines += ["", "![ε-level against complexity](tms_complexity.png)", "",
              "In the complexity figure (left) each split is one line over the candidates' counted cost (flops per "
              "vehicle-step, log scale), each baseline's test ε-level a horizontal line, ε* the red line; a ✕ marks "
              "an inadequate candidate, a ring the selected one. Right: the scale of complexity, the cost of the "
              "simplest candidate adequate at each ε, the configured ε* the red line.", "",
              "![A test maneuver: the inclusion and the model](fuzzy_trajectories.png)", "",
              "In the trajectory figure the grey lines are the simulated vehicle at the nominal, the vertices and the "
              "random draws of p (the inclusion); the shaded bands are the selected model's α-level tube (its "
              "rollouts at the centre and corners of each α-cut box of p̃); the dotted lines bound the tube "
              "E(x̂(τ; p0), ε*·D_add) around the model's nominal prediction. The maneuver drawn is open loop (its "
              "commands do not depend on p; under a closed-loop law each vehicle has its own command history, "
              "which the scoring flies row by row with the law around the model). A band may leave the dotted tube: "
              "the tube is a joint 12-D ellipsoid scaled by ε*, drawn here per state, and eq. 7 asks each true "
              "trajectory to lie in the tube around the model's prediction *for its own p*, not around p0's.", "",
              "## Glossary", "", glossary_markdown(summary)]
    return "\n".join(lines)


def run(ctx: RunContext, data: Datasets, space: ModelSpaceResult, proximity: ProximityResult | None,
        infosets: InfosetAgreement | None, exported: ExportedPredictor | None) -> Report:
    """Write the figures, ``tms_table.md``, ``report.md`` and ``summary.json``."""
    from neurofuzzy.pipeline.figures import (complexity_figure, open_loop_maneuver, proximity_figure,
                                             trajectories_figure)
    from neurofuzzy.utils import atomic_write_bytes

    summary = build_summary(ctx, data, space, proximity, infosets, exported)
    complexity_figure(summary, ctx.path("fig_complexity"))
    if summary.get("proximity"):
        proximity_figure(summary, ctx.path("fig_proximity"))
    if exported is not None:
        test = data.splits[REPORTING]
        trajectories_figure(ctx.config, test, exported.predictor, ctx.path("fig_trajectories"),
                            maneuver=open_loop_maneuver(test))
    atomic_write_bytes(ctx.path("table"), table_markdown(summary).encode())
    atomic_write_bytes(ctx.path("report"), report_markdown(summary).encode())
    write_json(ctx.path("summary"), summary)
    return _report(summary)


def _report(summary: dict) -> Report:
    keys = ["summary", "report", "table", "fig_complexity"]
    keys += ["fig_proximity"] if summary.get("proximity") else []
    keys += ["fig_trajectories"] if summary.get("predictor") else []
    return Report(document=summary, files=tuple(RUN_FILES[k] for k in keys))


def load(ctx: RunContext, data: Datasets, space: ModelSpaceResult, proximity: ProximityResult | None,
         infosets: InfosetAgreement | None, exported: ExportedPredictor | None) -> Report:
    """A resumed run whose report is written: the summary document from ``summary.json``."""
    summary = read_json(ctx.path("summary"), "the run's summary")
    candidates_of(summary)  # the one schema, checked
    return _report(summary)


def final_line(summary: dict) -> str:
    if summary["selected"] is None:
        return "no candidate is adequate (see report.md)"
    f = summary["final"]
    return (f"selected {summary['selected']}: test ε-level {_fmt(f['epsilon_level'])} (ε* = "
            f"{summary['epsilon_star']:g}); {summary['verdict']['text']}")
