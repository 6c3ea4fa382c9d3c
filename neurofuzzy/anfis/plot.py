"""Membership functions plotted to PNG (matplotlib, Agg backend): one panel per premise input, every MF on it,
labelled as :func:`~neurofuzzy.anfis.rules_to_text` names them (A1, A2 … for input 1, B1 … for input 2); pass
``before=`` (e.g. a copy of the model taken before training) to draw those dashed beside the current ones.

The curves are computed on the model's own inputs. A model whose premise input k is a normalised value
z_k = (v_k − offset_k) / scale_k of a physical quantity v_k (a z-score, say) is drawn against v_k when
``scaling=[(offset_k, scale_k), ...]`` is given: the x axis then reads v = offset + scale · z, in ``units``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Optional, Sequence, Tuple

import torch

from neurofuzzy.utils import save_png
from neurofuzzy.utils.validate import one_each

__all__ = ["plot_memberships"]


def _curves(model, k: int, grid: torch.Tensor):
    """MF values on premise position k: list of (label, μ(grid)); grid (points,) in the model's input units."""
    from neurofuzzy.anfis.text import _grid_label, _letters

    cfg = model.config()
    with torch.no_grad():
        if cfg.partition == "grid":
            entries = [e for e in range(model.mf_input.numel()) if int(model.mf_input[e]) == k]
            xs = grid.reshape(-1, 1).expand(-1, model.mf_input.numel()).to(model.consequent.dtype)
            mu = model.mf.membership(xs)  # (points, K)
            return [(_grid_label(model, k, i), mu[:, e]) for i, e in enumerate(entries)]
        xs = grid.reshape(-1, 1, 1).expand(-1, model.n_rules, model.n_premise).to(model.consequent.dtype)
        mu = model.mf.membership(xs)  # (points, rules, P)
        letter = _letters(model.premise_inputs[k])
        return [(f"{letter}{r + 1}", mu[:, r, k]) for r in range(model.n_rules)]


def plot_memberships(model, path, *, ranges: Optional[Sequence[Tuple[float, float]]] = None, data=None,
                     before=None, input_names: Optional[Sequence[str]] = None,
                     units: Optional[Sequence[str]] = None,
                     scaling: Optional[Sequence[Tuple[float, float]]] = None, title: str = "",
                     points: int = 400) -> Path:
    """Write the MF plot of ``model`` to ``path`` (PNG).

    The x-range of premise input k is ``ranges[k]``, else the range of ``data[:, input]``, else [−1, 1]; both in
    the model's input units. ``input_names`` (one per model input) and ``units`` (one per model input, "" for a
    dimensionless one) label the axes; ``scaling`` (one (offset, scale) pair per premise input, see the module
    docstring) draws premise input k against offset_k + scale_k · z_k instead. ``before`` is drawn dashed."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    prem = model.premise_inputs
    if not prem:
        raise ValueError("the model has no premise inputs to plot")
    n = model.n_inputs
    names = one_each(input_names, n, "input_names", per="model input", default=[f"x{i + 1}" for i in range(n)])
    units = one_each(units, n, "units", per="model input")
    scaling = one_each(scaling, len(prem), "scaling", per="premise input")
    ranges = one_each(ranges, len(prem), "ranges", per="premise input")
    fig, axes = plt.subplots(len(prem), 1, figsize=(7.5, 2.1 * len(prem) + 0.9), squeeze=False)
    for k, j in enumerate(prem):
        if ranges is not None:
            lo, hi = ranges[k]
        elif data is not None:
            col = torch.as_tensor(data)[:, j]
            lo, hi = float(col.min()), float(col.max())
        else:
            lo, hi = -1.0, 1.0
        pad = 0.05 * (hi - lo if hi > lo else 1.0)
        grid = torch.linspace(lo - pad, hi + pad, points, dtype=torch.float64)
        offset, scale = (0.0, 1.0) if scaling is None else (float(scaling[k][0]), float(scaling[k][1]))
        shown = (offset + scale * grid).numpy()  # what the axis reads
        ax = axes[k][0]
        for label, mu in _curves(model, k, grid):
            ax.plot(shown, mu.double().numpy(), label=label)
        handles, labels = ax.get_legend_handles_labels()
        if before is not None:
            for (_, mu), colour in zip(_curves(before, k, grid), [ln.get_color() for ln in ax.get_lines()]):
                ax.plot(shown, mu.double().numpy(), linestyle="--", color=colour, alpha=0.6)
            handles.append(Line2D([], [], color="0.4", linestyle="--"))
            labels.append("dashed: before training")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("membership μ (0 to 1)", fontsize=9)
        unit = "" if units is None else units[j]
        if scaling is not None:
            unit_text = f" ({unit}; the model reads ({names[j]} − {offset:.4g}) / {scale:.4g})" if unit else \
                f" (the model reads ({names[j]} − {offset:.4g}) / {scale:.4g})"
        else:
            unit_text = f" ({unit})" if unit else (" (dimensionless)" if units is not None else
                                                   " (in the units of the data)")
        ax.set_xlabel(f"{names[j]}{unit_text}", fontsize=9)
        ax.legend(handles, labels, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7, frameon=False,
                  ncol=1 if len(labels) <= 10 else 2, title=f"MFs of {names[j]}", title_fontsize=7)
    if title:
        fig.suptitle(textwrap.fill(title, 80), fontsize=10)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)
