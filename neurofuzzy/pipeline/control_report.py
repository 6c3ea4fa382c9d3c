"""``summary.json``, ``report.md`` and the figures of a maneuver-library run.

Everything printed comes from the :class:`~neurofuzzy.tms.selection.CandidateResult` rows stored in
``summary.json`` (``candidates``), which a script can recompute from the run's files: the split files
(``train.pt``, ...) and the models in ``checkpoints/``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.pipeline.figures import _UNITS
from neurofuzzy.pipeline.stages import _plain
from neurofuzzy.tms.selection import REPORTING, SELECTING, SPLITS

__all__ = ["build_summary", "write_report", "final_line", "SELECTION_RULE"]

SELECTION_RULE = ("Candidates are ordered by complexity (rules, then parameters). A candidate is adequate when its "
                  "ε-level is ≤ ε* on the training set (the training maneuvers × all of S_p, every vertex "
                  "included), on held-out parameter vectors (the training maneuvers × draws from the support) and on "
                  "the validation maneuvers (drawn from the envelope with another seed, × the nominal, every vertex "
                  "of the support and random draws). The first adequate candidate is selected. Its ε-level on the "
                  "test maneuvers (a third seed, never used to fit or select) is the figure reported for it.")

EPSILON_TEXT = ("ε-level s = max over maneuvers, parameter vectors and times of (x̂ − x)ᵀ D_add⁻¹ (x̂ − x): x the "
                "simulated vehicle, x̂ the model rolled out from the same x(0) under the same actuator values and the "
                "same p; every true state lies in the tube E(x̂, s·D_add) around the prediction. D_add = "
                "diag(max((k·d_i)², floor)) per maneuver, d_i the inclusion's largest deviation from its nominal "
                "trajectory in state i (or the [tube] tolerances).")

def _split_info(name: str, ms, split) -> dict:
    return {"file": f"{name}.pt", "maneuvers": list(ms.names), "kinds": sorted(set(ms.kinds)),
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


def build_summary(cfg, sets: dict, splits: dict, space, exported, seconds: dict) -> dict:
    from neurofuzzy.pipeline.control import CONTROL_FILES

    sel = space.selected
    return _plain({
        "format": "neurofuzzy-control-run", "epsilon_star": float(cfg.tms.epsilon_star),
        "selection_rule": SELECTION_RULE, "epsilon_definition": EPSILON_TEXT,
        "selecting_splits": list(SELECTING), "reporting_split": REPORTING,
        "candidates": [r.to_json() for r in space.results],
        "selected": None if sel is None else sel.name,
        "final": None if sel is None else {"split": REPORTING, "epsilon_level": sel.epsilon(REPORTING),
                                            "vertices": sel.scores[REPORTING].vertices,
                                            "random": sel.scores[REPORTING].random},
        "verdict": verdict(space),
        "proximity": getattr(space, "proximity", None),
        "information_sets": getattr(space, "infosets", None),
        "splits": {name: _split_info(name, sets[name], splits[name]) for name in SPLITS},
        "envelope": cfg.envelope.to_dict(), "tube": cfg.tube.to_dict(), "dt": float(cfg.tms.dt),
        "state_names": list(STATE_NAMES), "param_names": list(sets["train"].fuzzy["names"]),
        "predictor": None if exported is None else {"torchscript": CONTROL_FILES["torchscript"],
                                                    "export": CONTROL_FILES["export"]},
        "seconds": dict(seconds),
    })


def _fmt(v: Any) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3g}"


def table_markdown(summary: dict) -> str:
    head = ("| model | rules | parameters | ε train (S_p) | ε held-out vectors | ε validation | ε test | ε test, "
            "vertices | status |\n|---|---|---|---|---|---|---|---|---|\n")
    rows = []
    for r in summary["candidates"]:
        sc = r["scores"]
        eps = [_fmt(sc.get(s, {}).get("epsilon")) for s in SPLITS]
        vert = _fmt(sc.get(REPORTING, {}).get("vertices"))
        name = f"**{r['name']}**" if r["name"] == summary["selected"] else r["name"]
        rows.append(f"| {name} | {'–' if r['rules'] is None else r['rules']} | {r['parameters']} | "
                    f"{' | '.join(eps)} | {vert} | {r['status']} |")
    return head + "\n".join(rows) + "\n"


def report_markdown(summary: dict) -> str:
    sel = summary["selected"]
    lines = ["# neurofuzzy run: the model of the controlled vehicle", "",
             f"ε* = {summary['epsilon_star']:g}. Selected: **{sel or 'none'}**"
             + ("" if sel is None else f", test ε-level {_fmt(summary['final']['epsilon_level'])} "
                                       f"(vertices {_fmt(summary['final']['vertices'])})") + ".", "",
             f"Verdict: {summary['verdict']['text']}.", "", "## Selection rule", "", summary["selection_rule"], "",
             "## ε-level", "", summary["epsilon_definition"], "", "## Scale of complexity", "",
             table_markdown(summary), "",
             "The nominal ODE predicts p0's trajectory whatever p is; the secant physics is the candidates' structure "
             "without rules. Each candidate's `message` in summary.json says how much of the force residual its "
             "rules remove.", "", "## Data", ""]
    for name, info in summary["splits"].items():
        lines.append(f"- `{name}`: {len(info['maneuvers'])} maneuvers ({', '.join(info['kinds'])}) × "
                     f"{info['vectors']} parameter vectors {info['roles']}, {info['steps']} steps of {info['dt']:g} s"
                     + (f", {info['failed']} failed" if info["failed"] else ""))
    prox = summary.get("proximity")
    if prox:
        lines += ["", "## Fuzzy proximity (eq. 8)", "",
                  f"On test maneuver `{prox['maneuver']}` (the selected model's worst), r(p) = max over time of the "
                  f"tube level of the true state around the prediction for the same p; its α-cuts are the ranges "
                  f"of r over each α-cut box of p̃ ({prox['evaluations']} simulated vehicles: a grid of each box, its "
                  f"vertices included, then a compass search for the min and the max).", "",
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
              "![A test maneuver: the inclusion and the model](fuzzy_trajectories.png)", "",
              "In the trajectory figure the grey lines are the simulated vehicle at the nominal, the vertices and the "
              "random draws of p (the inclusion); the shaded bands are the selected model's α-level tube (its "
              "rollouts at the centre and corners of each α-cut box of p̃); the dotted lines bound the tube "
              "E(x̂(τ; p0), ε*·D_add) around the model's nominal prediction. The maneuver drawn is open loop (its "
              "actuators do not depend on p; under a closed-loop law each vehicle has its own actuator history, "
              "which the scoring uses row by row). A band may leave the dotted tube: "
              "the tube is a joint 12-D ellipsoid scaled by ε*, drawn here per state, and eq. 7 asks each true "
              "trajectory to lie in the tube around the model's prediction *for its own p*, not around p0's.", ""]
    return "\n".join(lines)


def complexity_figure(summary: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from neurofuzzy.utils import save_png

    fig, ax = plt.subplots(figsize=(8, 4.5))
    cands = [r for r in summary["candidates"] if r["kind"] == "candidate"]
    marks = {"train": "o-", "holdout_vectors": "s-", "validation": "^-", "test": "D-"}
    for s in SPLITS:
        ax.plot([r["rules"] for r in cands], [r["scores"][s]["epsilon"] for r in cands], marks[s],
                label=f"candidates, {s}")
    for r in summary["candidates"]:
        if r["kind"] == "baseline" and r["scores"].get(REPORTING, {}).get("epsilon") is not None:
            ax.axhline(r["scores"][REPORTING]["epsilon"], ls=":", lw=1, color="grey")
            ax.text(max(1, min(c["rules"] for c in cands)), r["scores"][REPORTING]["epsilon"],
                    f" {r['name']} (test)", fontsize=7, va="bottom", color="dimgrey")
    ax.axhline(summary["epsilon_star"], color="red", lw=1.2, label="ε*")
    ax.set_yscale("log")
    ax.set_xlabel("rules C")
    ax.set_ylabel("ε-level (dimensionless, log scale)")
    ax.set_title("Scale of complexity: ε-level of each candidate on each split; baselines dotted (test split)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


def open_loop_maneuver(split) -> int:
    """The first open-loop maneuver of the split (0 if none): its actuators do not depend on p, so the model's
    α-level tube driven by one actuator sequence is comparable with the inclusion's spread."""
    from neurofuzzy.dynamics.library import KINDS

    return next((i for i, k in enumerate(split.kinds) if KINDS[k].law is None), 0)


def proximity_figure(summary: dict, path: Path) -> Path:
    """μ_Ẽ of eq. 8: each α-cut [min r, max r] drawn at height α, ε* marked."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from neurofuzzy.utils import save_png

    prox = summary["proximity"]
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for a, lo, hi in zip(prox["alphas"], prox["lower"], prox["upper"]):
        ax.plot([lo, hi], [a, a], "C0-", lw=2)
        ax.plot([lo, hi], [a, a], "C0|", ms=8)
    ax.plot(prox["lower"], prox["alphas"], "C0:", lw=0.8)
    ax.plot(prox["upper"], prox["alphas"], "C0:", lw=0.8)
    ax.axvline(summary["epsilon_star"], color="red", lw=1, label="ε*")
    ax.set_xlabel("proximity r (tube level, dimensionless)")
    ax.set_ylabel("membership α")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"Fuzzy proximity μ_Ẽ (eq. 8) on {prox['maneuver']}: N = {prox['necessity']:g}, "
                 f"Π = {prox['possibility']:g}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)


@torch.no_grad()
def trajectories_figure(cfg, split, predictor, path: Path, maneuver: int = 0) -> Path:
    """The paper's Fig. 2 view for one test maneuver (see :func:`report_markdown` for what is drawn)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from neurofuzzy.utils import save_png

    W = split.n_vectors
    rows = slice(maneuver * W, (maneuver + 1) * W)
    d = split.data
    true, t = d.states[rows], d.t
    nom_row = maneuver * W + split.nominal_index
    dtype = predictor.fuzzy_nominal.dtype
    x0, u = d.states[nom_row:nom_row + 1, 0].to(dtype), d.controls[nom_row:nom_row + 1].to(dtype)
    alphas = torch.tensor(cfg.report.alphas, dtype=dtype)
    lo, hi = predictor.alpha_tube(x0, u, alphas)
    nom = predictor.rollout(x0, u, predictor.fuzzy_nominal[None])[0]
    half = (cfg.tms.epsilon_star * split.eps_add[maneuver]).sqrt()
    fig, axes = plt.subplots(len(cfg.report.states), 1, figsize=(9, 2.3 * len(cfg.report.states)), sharex=True)
    axes = list(axes) if len(cfg.report.states) > 1 else [axes]
    for ax, s in zip(axes, cfg.report.states):
        i = STATE_NAMES.index(s)
        for w in range(W):
            ax.plot(t, true[w, :, i], color="0.6", lw=0.5)
        for a in range(len(cfg.report.alphas)):
            ax.fill_between(t, lo[0, a, :, i], hi[0, a, :, i], alpha=0.25, color="C0",
                            label=f"model α = {cfg.report.alphas[a]:g}" if ax is axes[0] else None)
        ax.plot(t, nom[:, i], color="C0", lw=1)
        ax.plot(t, nom[:, i] - half[i], "k:", lw=0.8)
        ax.plot(t, nom[:, i] + half[i], "k:", lw=0.8)
        ax.set_ylabel(f"{s} ({_UNITS[s]})")
    axes[0].set_title(f"Test maneuver {split.maneuver_names[maneuver]}: inclusion (grey), model α-level tube "
                      f"(blue), tube ±√(ε* D_add) around the model at p0 (dotted)", fontsize=8)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return save_png(fig, path)


def write_report(cfg, sets: dict, splits: dict, space, exported, out: Path, seconds: dict) -> dict:
    from neurofuzzy.pipeline.control import CONTROL_FILES
    from neurofuzzy.utils import atomic_write_bytes

    summary = build_summary(cfg, sets, splits, space, exported, seconds)
    complexity_figure(summary, out / CONTROL_FILES["fig_complexity"])
    if summary.get("proximity"):
        proximity_figure(summary, out / "proximity.png")
    if exported is not None:
        trajectories_figure(cfg, splits[REPORTING], exported, out / CONTROL_FILES["fig_trajectories"],
                            maneuver=open_loop_maneuver(splits[REPORTING]))
    atomic_write_bytes(out / CONTROL_FILES["table"], table_markdown(summary).encode())
    atomic_write_bytes(out / CONTROL_FILES["report"], report_markdown(summary).encode())
    atomic_write_bytes(out / CONTROL_FILES["summary"], json.dumps(summary, indent=2).encode())
    return summary


def final_line(summary: dict) -> str:
    if summary["selected"] is None:
        return "no candidate is adequate (see report.md)"
    f = summary["final"]
    return (f"selected {summary['selected']}: test ε-level {_fmt(f['epsilon_level'])} (ε* = "
            f"{summary['epsilon_star']:g}); {summary['verdict']['text']}")
