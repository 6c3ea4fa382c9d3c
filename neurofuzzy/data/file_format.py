"""The dataset file: a ``torch.save`` zip holding only tensors and plain values, read with ``weights_only=True``.

Layout (``format_version`` 1)::

    {"format": "neurofuzzy.interval_dataset",      # the tag that says what the file is
     "format_version": 1,
     "metadata": "<JSON text>",                    # names, vehicle, config, parameter set (less values), info
     "tensors": {"t", "states", "commands", "actuators", "status", "params_values"}}

Metadata travels as JSON text so that the file is self-describing and needs no pickled Python objects. The file is
written to a temporary file in the same folder and renamed over the target (atomic). Reading never executes pickled
code; a missing, truncated, foreign or newer-version file raises a one-line ``ValueError`` (or
``FileNotFoundError``) that says which.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.data.dataset import DATASET_FORMAT_VERSION, IntervalDataset
from neurofuzzy.fuzzy import ParameterSet
from neurofuzzy.utils import atomic_torch_save, verify_content_hash

__all__ = ["FORMAT_TAG", "save_dataset", "load_dataset", "dataset_payload"]

FORMAT_TAG = "neurofuzzy.interval_dataset"
_TENSORS = ("t", "states", "commands", "actuators", "status", "params_values")
_ZIP_MAGIC = b"PK\x03\x04"
_DAMAGED_ADVICE = "restore it from a copy or simulate it again (neurofuzzy simulate, or the run that wrote it)"


def dataset_payload(ds: IntervalDataset) -> dict[str, Any]:
    """What the file stores: the format tag and version, JSON metadata and a dict of tensors."""
    from neurofuzzy import __version__

    params = ds.params.to_dict()
    del params["values"]  # stored as a tensor
    meta = {
        "state_names": list(ds.state_names),
        "control_names": list(ds.control_names),
        "status_names": list(ds.status_names),
        "vehicle": ds.vehicle,
        "config": ds.config,
        "params": params,
        "info": ds.info,
        "written_by": f"neurofuzzy {__version__}, torch {torch.__version__}",
    }
    tensors = {"t": ds.t, "states": ds.states, "commands": ds.commands, "actuators": ds.actuators,
               "status": ds.status, "params_values": ds.params.values}
    return {"format": FORMAT_TAG, "format_version": DATASET_FORMAT_VERSION,
            "metadata": json.dumps(meta, allow_nan=False),
            "tensors": {k: v.detach().cpu().contiguous() for k, v in tensors.items()}}


def save_dataset(ds: IntervalDataset, path: str | os.PathLike) -> Path:
    """Write ``ds`` to ``path`` atomically; returns the path."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a directory; give a file name for the dataset")
    return atomic_torch_save(dataset_payload(ds), path)


def _read_payload(path: Path) -> dict:
    with open(path, "rb") as fh:
        head = fh.read(4)
    if head != _ZIP_MAGIC:
        raise ValueError(f"{path}: not a neurofuzzy interval dataset (not a torch zip file)")
    try:
        is_zip = zipfile.is_zipfile(path)
    except (zipfile.BadZipFile, OSError, ValueError):  # a damaged end-of-archive record can make it raise
        is_zip = False
    if not is_zip:
        raise ValueError(f"{path}: truncated or corrupt neurofuzzy dataset file (the zip directory is missing); "
                         f"write it again")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, UnpicklingError, KeyError... for foreign content
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{path}: not a neurofuzzy interval dataset (cannot be read as plain tensors: "
                         f"{first[:200]})") from None
    verify_content_hash(obj, path, what="dataset", format_tag=FORMAT_TAG, advice=_DAMAGED_ADVICE)
    if not isinstance(obj, dict) or obj.get("format") != FORMAT_TAG:
        what = f"keys {sorted(map(str, obj))[:6]}" if isinstance(obj, dict) else type(obj).__name__
        raise ValueError(f"{path}: not a neurofuzzy interval dataset (a torch file holding {what}, "
                         f"without the tag {FORMAT_TAG!r})")
    return obj


def _check_version(obj: dict, path: Path) -> int:
    version = obj.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"{path}: corrupt neurofuzzy dataset (format_version {version!r} is not a positive integer)")
    if version > DATASET_FORMAT_VERSION:
        raise ValueError(f"{path}: written by a newer neurofuzzy (dataset format version {version}; this version "
                         f"reads up to {DATASET_FORMAT_VERSION}); upgrade neurofuzzy to read it")
    return version


def _unpack(obj: dict, path: Path) -> IntervalDataset:
    tensors, meta_text = obj.get("tensors"), obj.get("metadata")
    if not isinstance(tensors, dict) or not isinstance(meta_text, str):
        raise ValueError(f"{path}: corrupt neurofuzzy dataset (missing 'tensors' or 'metadata')")
    missing = [k for k in _TENSORS if not isinstance(tensors.get(k), torch.Tensor)]
    if missing:
        raise ValueError(f"{path}: corrupt neurofuzzy dataset (missing tensors {missing})")
    meta = json.loads(meta_text)
    params = ParameterSet.from_dict({**meta["params"], "values": tensors["params_values"]})
    return IntervalDataset(
        t=tensors["t"], states=tensors["states"], commands=tensors["commands"], actuators=tensors["actuators"],
        status=tensors["status"], params=params, vehicle=meta["vehicle"], config=meta["config"],
        state_names=tuple(meta["state_names"]), control_names=tuple(meta["control_names"]),
        status_names=tuple(meta["status_names"]), format_version=obj["format_version"], info=meta.get("info", {}),
    )


def load_dataset(path: str | os.PathLike) -> IntervalDataset:
    """Read a dataset written by :meth:`IntervalDataset.save` (no pickled code is executed)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such dataset file: {path}")
    obj = _read_payload(path)
    _check_version(obj, path)
    try:
        return _unpack(obj, path)
    except (ValueError, TypeError, KeyError, json.JSONDecodeError) as exc:
        if str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}: corrupt neurofuzzy dataset ({type(exc).__name__}: {exc})") from None
