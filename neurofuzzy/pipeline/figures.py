"""The figures of a run's report: the scale of complexity, μ_Ẽ of eq. 8 and the paper's Fig. 2 view of one test
maneuver (matplotlib, Agg). Each takes the run's ``summary.json`` document or the typed values it is built from."""

from __future__ import annotations

from pathlib import Path

import torch

from neurofuzzy.dynamics import STATE_NAMES
from neurofuzzy.tms.selection import REPORTING, SPLITS

__all__ = ["complexity_figure", "proximity_figure", "trajectories_figure", "open_loop_maneuver", "UNITS"]

#: the unit of each state, for axis labels
UNITS = {"x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad", "u": "m/s", "v": "m/s",
         "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s"}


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
        ax.set_ylabel(f"{s} ({UNITS[s]})")
    axes[0].set_title(f"Test maneuver {split.maneuver_names[maneuver]}: inclusion (grey), model α-level tube "
                      f"(blue), tube ±√(ε* D_add) around the model at p0 (dotted)", fontsize=8)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return save_png(fig, path)
