"""Drawing the tube: states against time with the ellipsoid bounds, and 2-D projections (PNG, matplotlib Agg).

The bound of E_tau on state axis i is its projection center_i -/+ sqrt(D_ii) (exact: the shadow of an ellipsoid on an
axis). A 2-D projection of E on axes (i, j) is the ellipse with the 2x2 block of D, drawn at a few times.

Shape:
    states: (batch, time, state); ellipsoids (time, ...)
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch

__all__ = ["plot_tube", "DEFAULT_PANELS"]

#: states drawn against time: position, depth, angles
DEFAULT_PANELS = ("x", "y", "z", "phi", "theta", "psi")

#: axis label of each of the vehicle's states (NED position, Euler angles, body velocities); other names as given
_LABELS = {"x": "x, north (m)", "y": "y, east (m)", "z": "z, depth (m, down)", "phi": "phi, roll (rad)",
           "theta": "theta, pitch (rad)", "psi": "psi, yaw (rad)", "u": "u, surge (m/s)", "v": "v, sway (m/s)",
           "w": "w, heave (m/s)", "p": "p, roll rate (rad/s)", "q": "q, pitch rate (rad/s)",
           "r": "r, yaw rate (rad/s)"}


def _label(name: str) -> str:
    return _LABELS.get(name, name)


def _ellipse(center, block, k=128):
    w, V = torch.linalg.eigh(block)
    a = torch.linspace(0, 2 * math.pi, k, dtype=torch.float64)
    circ = torch.stack([a.cos(), a.sin()])  # (2, k)
    return center.unsqueeze(-1) + V @ (w.clamp_min(0).sqrt().unsqueeze(-1) * circ)


def plot_tube(out: str | os.PathLike, t, states, ellipsoids, *, state_names, axis=None, eps_add=None,
              panels=DEFAULT_PANELS, pairs=(("x", "y"), ("x", "z")), n_snapshots: int = 5, max_lines: int = 60,
              title: str = "") -> Path:
    """Write a PNG: one panel per state in ``panels`` (trajectories, the ellipsoid bounds, the tube if given) and
    one per pair in ``pairs`` (2-D projections of the ellipsoids at ``n_snapshots`` times, with the points)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(state_names)
    panels = [p for p in panels if p in names]
    pairs = [p for p in pairs if p[0] in names and p[1] in names]
    t = torch.as_tensor(t, dtype=torch.float64)
    states = torch.as_tensor(states, dtype=torch.float64)
    lo, hi = ellipsoids.bounds()
    ncols = 3
    nrows = math.ceil(len(panels) / ncols) + math.ceil(len(pairs) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5 * ncols, 3.2 * nrows), squeeze=False)
    flat = list(axes.flat)
    step = max(1, states.shape[0] // max_lines)
    n_drawn = len(range(0, states.shape[0], step))
    for ax, name in zip(flat, panels):
        i = names.index(name)
        lines = ax.plot(t, states[::step, :, i].T, color="0.6", lw=0.5, alpha=0.6)
        lines[0].set_label(f"trajectories ({n_drawn} of {states.shape[0]} drawn)")
        ax.fill_between(t, lo[:, i], hi[:, i], color="tab:blue", alpha=0.25,
                        label="ellipsoid E_t's shadow: center ± √D_ii")
        if axis is not None and eps_add is not None:
            half = float(torch.as_tensor(eps_add)[i]) ** 0.5
            ax.plot(t, axis[:, i] - half, "r--", lw=0.8, label="tube (eq. 7): x* ± √ε_add,i")
            ax.plot(t, axis[:, i] + half, "r--", lw=0.8)
        if axis is not None:
            ax.plot(t, axis[:, i], "k", lw=1.0, label="central axis x* (nominal)")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(_label(name))
    if panels:
        flat[0].legend(fontsize=7, loc="best")
    start = math.ceil(len(panels) / ncols) * ncols
    snaps = torch.linspace(0, len(t) - 1, n_snapshots).round().long().tolist()
    cmap = plt.get_cmap("viridis")
    for ax, (a, b) in zip(flat[start:], pairs):
        i, j = names.index(a), names.index(b)
        lines = ax.plot(states[::step, :, i].T, states[::step, :, j].T, color="0.75", lw=0.4)
        lines[0].set_label("trajectories")
        for k, s in enumerate(snaps):
            col = cmap(k / max(1, len(snaps) - 1))
            blk = ellipsoids.shape[s][[i, j]][:, [i, j]]
            e = _ellipse(ellipsoids.center[s][[i, j]], blk)
            ax.plot(e[0], e[1], color=col, lw=1.2, label=f"t = {float(t[s]):.3g} s: E_t's projection, states (dots)")
            ax.scatter(states[:, s, i], states[:, s, j], s=2, color=col)
        ax.set_xlabel(_label(a))
        ax.set_ylabel(_label(b))
        ax.legend(fontsize=6, loc="best")
    used = start + len(pairs)
    for ax in flat[len(panels):start] + flat[used:]:
        ax.axis("off")
    if title:
        import textwrap

        fig.suptitle(textwrap.fill(title, 55 * ncols), fontsize=10)
    fig.tight_layout()
    from neurofuzzy.utils import save_png

    return save_png(fig, out)
