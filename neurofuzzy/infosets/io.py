"""Saving and loading information sets beside their dataset: ``remus.pt`` -> ``remus.infosets.pt``.

The file is a plain dict of tensors, strings and numbers (``torch.load(weights_only=True)`` reads it without
running pickled code) with a ``format`` tag and a ``version``; a foreign, truncated or newer file raises
``ValueError`` naming the path.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from neurofuzzy.infosets.ellipsoid import Ellipsoids
from neurofuzzy.infosets.infosets import InformationSets
from neurofuzzy.infosets.tube import FuzzyTube, Tube
from neurofuzzy.utils import atomic_torch_save, verify_content_hash

__all__ = ["INFOSETS_FORMAT", "INFOSETS_VERSION", "default_infosets_path", "save_infosets", "load_infosets"]

INFOSETS_FORMAT = "neurofuzzy.infosets"
INFOSETS_VERSION = 1


def default_infosets_path(dataset_path: str | os.PathLike) -> Path:
    p = Path(dataset_path)
    return p.with_name((p.stem if p.suffix == ".pt" else p.name) + ".infosets.pt")


def save_infosets(res: InformationSets, path: str | os.PathLike) -> Path:
    d = {
        "format": INFOSETS_FORMAT, "version": INFOSETS_VERSION,
        "t": res.t, "ellipsoids": res.ellipsoids.to_dict(), "j1": res.j1, "v": res.v,
        "axis": res.tube.axis.clone(), "eps_add": res.tube.eps_add, "delta": res.delta,
        "state_names": list(res.state_names), "method": res.method,
        "info": {k: v for k, v in res.info.items() if isinstance(v, (int, float, str, bool))},
    }
    if res.fuzzy is not None:
        d["fuzzy"] = {"alphas": res.fuzzy.alphas, "ellipsoids": [E.to_dict() for E in res.fuzzy.ellipsoids]}
    return atomic_torch_save(d, path)


def load_infosets(path: str | os.PathLike) -> InformationSets:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such information-sets file: {path}")
    try:
        d = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # truncated, not a torch file, or pickled objects
        raise ValueError(f"{path}: not a readable information-sets file ({type(exc).__name__}: {exc})") from None
    verify_content_hash(d, path, what="information-sets file", format_tag=INFOSETS_FORMAT,
                        advice="compute it again from its dataset (neurofuzzy infosets DATASET) or restore a copy")
    if not isinstance(d, dict) or d.get("format") != INFOSETS_FORMAT:
        raise ValueError(f"{path}: not a neurofuzzy information-sets file (format tag "
                         f"{d.get('format') if isinstance(d, dict) else None!r}, expected {INFOSETS_FORMAT!r})")
    if int(d.get("version", -1)) > INFOSETS_VERSION or int(d.get("version", -1)) < 1:
        raise ValueError(f"{path}: information-sets format version {d.get('version')} is not supported "
                         f"(this neurofuzzy reads version {INFOSETS_VERSION}); upgrade neurofuzzy or recompute")
    try:
        fz = None
        if "fuzzy" in d:
            fz = FuzzyTube(alphas=d["fuzzy"]["alphas"],
                           ellipsoids=tuple(Ellipsoids.from_dict(e) for e in d["fuzzy"]["ellipsoids"]))
        return InformationSets(t=d["t"], ellipsoids=Ellipsoids.from_dict(d["ellipsoids"]), j1=d["j1"], v=d["v"],
                               tube=Tube(d["axis"], d["eps_add"]), delta=d["delta"],
                               state_names=tuple(d["state_names"]), method=str(d["method"]), fuzzy=fz,
                               info=dict(d["info"]))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: information-sets file is missing or has a bad field ({exc})") from None
