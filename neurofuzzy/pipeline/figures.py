"""The figures of a run's report: the scale of complexity, μ_Ẽ of eq. 8 and the paper's Fig. 2 view of one test
maneuver (matplotlib, Agg). Each takes the run's ``summary.json`` document or the typed values it is built from."""

from __future__ import annotations

import math
from pathlib import Path

import torch

from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.tms.selection import REPORTING, SELECTING, SPLITS

__all__ = ["complexity_figure", "proximity_figure", "trajectories_figure", "open_loop_maneuver", "UNITS"]

#: the unit of each state, for axis labels
UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad", "u": "m/s", "v": "m/s",
         "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s"}
_MEANING = {"x": "north", "y": "east", "z": "depth", "phi": "roll", "theta": "pitch", "psi": "yaw", "u": "surge",
            "v": "sway", "w": "heave", "p": "roll rate", "q": "pitch rate", "r": "yaw rate"}


def complexity_figure(summary: dict, path: Path) -> Path:
    """Two panels. Left: the ε-level of every candidate on every split against its counted cost (flops per
    vehicle-step, log scale), ε*, each baseline's test ε-level as a horizontal line of its own style, inadequate
    candidates crossed and the selected one ringed. Right: the scale of complexity, the cost of the simplest
    candidate adequate at each ε (``summary["scale_of_complexity"]``), ε* marked."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from neurofuzzy.utils import save_png

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(14, 5.2), gridspec_kw={"width_ratios": [1.25, 1]})
    cands = sorted((r for r in summary["candidates"] if r["kind"] == "candidate"),
                   key=lambda r: r.get("cost", {}).get("flops", math.inf))
    cost = [float(r.get("cost", {}).get("flops", float("nan"))) for r in cands]
    marks = {"train": "o-", "holdout_vectors": "s-", "validation": "^-", "test": "D--"}
    for s in SPLITS:
        eps = [_finite(r["scores"].get(s, {}).get("epsilon")) for r in cands]
        role = "reports" if s == REPORTING else "selects"
        ax.plot(cost, eps, marks[s], label=f"candidates on {s} ({role})")
    eps_all = [[_finite(r["scores"].get(s, {}).get("epsilon")) for s in SPLITS] for r in cands]
    eps_sel = [[_finite(r["scores"].get(s, {}).get("epsilon")) for s in SELECTING] for r in cands]
    worst = [max((e for e in row if math.isfinite(e)), default=float("nan")) for row in eps_sel]  # what selects
    lost = [c for c, row in zip(cost, eps_all) if not all(math.isfinite(e) for e in row)]
    if lost:  # a rollout that diverged: its ε-level is inf (null in summary.json), drawn at the top edge
        ax.plot(lost, [0.97] * len(lost), "k^", ms=8, ls="none", transform=ax.get_xaxis_transform(),
                label="ε not finite on a split (a rollout diverged), at the top edge")
    bad = [(c, w) for r, c, w in zip(cands, cost, worst) if r["status"] != "adequate"]
    if bad:
        ax.plot([c for c, _ in bad], [w for _, w in bad], "kx", ms=11, mew=2, ls="none",
                label="inadequate: ε > ε* on a selecting split (✕ at its largest ε)")
    for r, c, w in zip(cands, cost, worst):
        ax.annotate(r["name"], (c, w), textcoords="offset points", xytext=(4, 6), fontsize=7)
    sel = next((r for r in cands if r["name"] == summary["selected"]), None)
    if sel is not None:
        ax.plot([cost[cands.index(sel)]], [worst[cands.index(sel)]], "o", ms=16, mfc="none", mec="k", mew=1.5,
                ls="none", label=f"selected: {sel['name']}, the cheapest adequate candidate")
    base = [r for r in summary["candidates"] if r["kind"] == "baseline"
            and r["scores"].get(REPORTING, {}).get("epsilon") is not None]
    styles = [(":", "0.3"), ("-.", "tab:brown"), ((0, (5, 2)), "tab:purple"), ((0, (1, 3)), "tab:olive"),
              ((0, (3, 1, 1, 1)), "tab:pink"), ((0, (8, 3)), "tab:cyan")]
    for k, r in enumerate(base):
        ls, colour = styles[k % len(styles)]
        ax.axhline(r["scores"][REPORTING]["epsilon"], ls=ls, lw=1.2, color=colour,
                   label=f"baseline {r['name']} on test")
    ax.axhline(summary["epsilon_star"], color="red", lw=1.2, label=f"ε* = {summary['epsilon_star']:g} (required)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    if not any(math.isfinite(e) and e > 0 for row in eps_all for e in row):  # only ε* and baselines to scale on
        ax.set_ylim(float(summary["epsilon_star"]) / 10, float(summary["epsilon_star"]) * 1e4)
    ax.set_xlabel("cost of the candidate: counted floating-point operations per vehicle-step (flops)")
    ax.set_ylabel("ε-level s (dimensionless, in D_add units)")
    ax.set_title(f"ε-level of each candidate per split against its cost (ε* = {summary['epsilon_star']:g})",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, frameon=False)
    _scale_panel(ax2, summary, {r["name"]: c for r, c in zip(cands, cost)})
    fig.tight_layout()
    return save_png(fig, path)


def _scale_panel(ax, summary: dict, cost: dict) -> None:
    """The scale of complexity: the counted cost of the simplest candidate adequate at ε, against ε (log-log)."""
    rows = summary.get("scale_of_complexity") or []
    eps = [r["epsilon"] for r in rows]
    picks = [r["selected"] for r in rows]
    y = [cost.get(p, float("nan")) if p is not None else float("nan") for p in picks]
    ax.step(eps, y, where="post", color="tab:blue", lw=1.5)
    ax.plot(eps, y, "o", color="tab:blue", ms=5, label="simplest candidate adequate at ε* = ε")
    none = [e for e, p in zip(eps, picks) if p is None]
    if none:
        ax.plot(none, [0.03] * len(none), "kx", ms=8, ls="none", transform=ax.get_xaxis_transform(),
                label="no candidate adequate at ε")
    last = None
    for e, p, c in zip(eps, picks, y):
        if p is not None and p != last:
            ax.annotate(p, (e, c), textcoords="offset points", xytext=(3, 7), fontsize=8)
        last = p
    ax.axvline(summary["epsilon_star"], color="red", lw=1.2,
               label=f"the configured ε* = {summary['epsilon_star']:g}: {summary['selected'] or 'none'}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    if not any(math.isfinite(v) for v in y):  # no candidate adequate at any ε: a log axis needs some range
        ax.set_ylim(1.0, 1e5)
        ax.text(0.5, 0.5, f"no candidate is adequate at any ε up to {max(eps, default=float('nan')):g}",
                transform=ax.transAxes, ha="center", va="center", fontsize=9)
    ax.set_xlabel("required ε-level ε (dimensionless)")
    ax.set_ylabel("cost of the model it buys (flops per vehicle-step)")
    ax.set_title("Scale of complexity: what each ε* buys", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)


def _finite(v) -> float:
    """A summary.json number (None for NaN or inf) as a float that matplotlib leaves out (NaN)."""
    return float("nan") if v is None else float(v)


def open_loop_maneuver(split) -> int:
    """The first open-loop maneuver of the split (0 if none): its commands do not depend on p, so the model's
    α-level tube driven by one command sequence is comparable with the inclusion's spread."""
    from neurofuzzy.dynamics.library import KINDS

    return next((i for i, k in enumerate(split.kinds) if KINDS[k].law is None), 0)


def proximity_figure(summary: dict, path: Path) -> Path:
    """μ_Ẽ of eq. 8: each α-cut [min r, max r] drawn at height α, the membership's two sides dotted, ε* marked;
    left at the cuts' own scale, right against ε*."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from neurofuzzy.utils import save_png

    prox, eps_star = summary["proximity"], float(summary["epsilon_star"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    ends = [v for v in prox["lower"] + prox["upper"] if v is not None and math.isfinite(v)]
    for ax, zoom in zip(axes, (True, False)):
        for k, (a, lo, hi) in enumerate(zip(prox["alphas"], prox["lower"], prox["upper"])):
            ax.plot([lo, hi], [a, a], "C0-", lw=2, label="α-cut Ẽ_α = [min r, max r] over the α-cut box of p̃"
                    if k == 0 else None)
            ax.plot([lo, hi], [a, a], "C0|", ms=8)
        ax.plot(prox["lower"], prox["alphas"], "C0:", lw=0.8, label="μ_Ẽ's sides (the cuts' ends joined)")
        ax.plot(prox["upper"], prox["alphas"], "C0:", lw=0.8)
        ax.axvline(eps_star, color="red", lw=1, label=f"ε* = {eps_star:g}")
        if zoom and ends:
            lo, hi = min(ends), max(ends)
            pad = 0.1 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-12)
            ax.set_xlim(lo - pad, hi + pad)
        elif ends:
            ax.set_xlim(0.0, 1.1 * max(max(ends), eps_star))
        ax.set_xlabel("r(p): max over time of q (dimensionless, D_add units)")
        ax.set_title("at the α-cuts' own scale" if zoom else "against ε* (from r = 0)", fontsize=9)
    axes[0].set_ylabel("membership α (dimensionless)")
    axes[0].set_ylim(-0.05, 1.05)
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle(f"Fuzzy proximity μ_Ẽ (eq. 8) on test maneuver {prox['maneuver']}: necessity "
                 f"{prox['necessity']:g}, possibility {prox['possibility']:g} of r ≤ ε*", fontsize=10)
    fig.tight_layout()
    return save_png(fig, path)


@torch.no_grad()
def trajectories_figure(cfg, split, predictor, path: Path, maneuver: int = 0) -> Path:
    """The paper's Fig. 2 view for one test maneuver (see :func:`report_markdown` for what is drawn)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from neurofuzzy.export.compiled import fast_model
    from neurofuzzy.export.predictor import alpha_tube_inputs, alpha_tube_of
    from neurofuzzy.utils import save_png

    W = split.n_vectors
    rows = slice(maneuver * W, (maneuver + 1) * W)
    d = split.data
    true, t = d.states[rows], d.t
    nom_row = maneuver * W + split.nominal_index
    dtype = predictor.fuzzy_nominal.dtype
    x0, u = d.states[nom_row:nom_row + 1, 0].to(dtype), d.controls[nom_row:nom_row + 1].to(dtype)
    alphas = torch.tensor(cfg.report.alphas, dtype=dtype)
    # predictor.alpha_tube's rollouts, flown by the model's compiled or TorchScript twin (the same function)
    flown = fast_model(predictor.model)
    pts = predictor.alpha_points(alphas)
    lo, hi = alpha_tube_of(flown.rollout(*alpha_tube_inputs(pts, x0, u)), 1, pts, alphas)
    nom = flown.rollout(x0, u, predictor.fuzzy_nominal[None])[0]
    half = (cfg.tms.epsilon_star * split.eps_add[maneuver]).sqrt()
    n_alpha = len(cfg.report.alphas)
    fig, axes = plt.subplots(len(cfg.report.states), 1, figsize=(10, 2.3 * len(cfg.report.states) + 1.2),
                             sharex=True)
    axes = list(axes) if len(cfg.report.states) > 1 else [axes]
    for ax, s in zip(axes, cfg.report.states):
        i = STATE_NAMES.index(s)
        first = ax is axes[0]
        for w in range(W):
            ax.plot(t, true[w, :, i], color="0.6", lw=0.5,
                    label=f"the vehicle at each of the {W} parameter vectors (the inclusion)" if first and w == 0
                    else None)
        for a in range(n_alpha):  # lower levels are the wider bands: lighter
            ax.fill_between(t, lo[0, a, :, i], hi[0, a, :, i], alpha=0.15 + 0.25 * a / max(1, n_alpha - 1),
                            color="C0", lw=0, label=f"model's α-level tube, α = {cfg.report.alphas[a]:g}"
                            if first else None)
        ax.plot(t, nom[:, i], color="C0", lw=1, label="model at p0" if first else None)
        ax.plot(t, nom[:, i] - half[i], "k:", lw=0.8, label="model at p0 ± √(ε*·ε_add,i): the ε* tube's half-width"
                if first else None)
        ax.plot(t, nom[:, i] + half[i], "k:", lw=0.8)
        ax.set_ylabel(f"{s}, {_MEANING[s]} ({UNITS[s]})")
    fig.suptitle(f"Test maneuver {split.maneuver_names[maneuver]}: the inclusion, the selected model's α-level tube "
                 f"and the ε* tube around it", fontsize=10)
    axes[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.02), ncol=2, frameon=False)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return save_png(fig, path)
