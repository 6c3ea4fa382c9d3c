"""Self-describing checkpoints: atomic writes, content hashes, ``weights_only=True`` loads, refusal of corrupt,
edited or foreign files.

A checkpoint is a dict of tensors and plain Python values (nanoGPT's habit: config, step and scores beside the
weights) with three header keys::

    {"format": "neurofuzzy.checkpoint", "version": 1, "kind": "<what it holds>", "fingerprint": "<run id>", ...}

It is written with :func:`neurofuzzy.utils.atomic_torch_save` (a killed process leaves the old file or the new one)
and read with ``torch.load(..., weights_only=True)``, which unpickles only tensors and primitive containers and
never executes code from the file. Anything else (a truncated or random file, a pickle of arbitrary objects, a
checkpoint of another kind or of another run) raises :class:`CheckpointError`, a ``ValueError`` that names the file.

The file also carries the SHA-256 of its content (``"content_hash"``, added by ``atomic_torch_save``), checked on
load: a checkpoint damaged or edited after it was written (one flipped byte of a weight) raises
:class:`CheckpointError` too, instead of resuming from wrong numbers. A checkpoint written before hashes were added
loads with an ``UnverifiedFileWarning`` (see :mod:`neurofuzzy.utils.integrity`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from neurofuzzy.utils import atomic_torch_save
from neurofuzzy.utils.integrity import HASH_KEY, IntegrityError, verify_content_hash

__all__ = ["CHECKPOINT_FORMAT", "CHECKPOINT_VERSION", "CheckpointError", "save_checkpoint", "load_checkpoint"]

CHECKPOINT_FORMAT = "neurofuzzy.checkpoint"
CHECKPOINT_VERSION = 1


#: the last clause of every refusal: what to do with a checkpoint that cannot be used (never "delete your input":
#: a maneuver set saved as a checkpoint may be an input the user made)
_ADVICE = ("restore it from a copy or write it again with the command that made it (a run's training checkpoint: "
           "move this one file away and --resume recomputes it)")


class CheckpointError(ValueError):
    """A checkpoint file that cannot be trusted or does not belong to this run."""


class _DamagedCheckpoint(CheckpointError, IntegrityError):
    """A checkpoint whose content does not match its stored hash (both a ``CheckpointError`` and an
    ``IntegrityError``)."""


def save_checkpoint(path: str | os.PathLike, payload: dict[str, Any], *, kind: str, fingerprint: str = "") -> Path:
    """Write ``payload`` (tensors and plain values only) with the self-describing header, atomically."""
    reserved = {"format", "version", "kind", "fingerprint", HASH_KEY} & set(payload)
    if reserved:
        raise ValueError(f"payload keys {sorted(reserved)} are reserved for the checkpoint header")
    obj = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "kind": kind, "fingerprint": fingerprint}
    obj.update(payload)
    return atomic_torch_save(obj, path)


def load_checkpoint(path: str | os.PathLike, *, kind: str | None = None,
                    fingerprint: str | None = None, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`; refuse anything else with a clear message.

    ``kind`` and ``fingerprint``, when given, must match the header: a checkpoint of another kind or run is
    *foreign* and refused, so a stale ``checkpoints/`` folder is never silently resumed.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        obj = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises several types (UnpicklingError, RuntimeError, EOFError...)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(
            f"refusing checkpoint {path}: it is corrupt or not a plain-tensor neurofuzzy checkpoint "
            f"(weights_only load failed: {first[:200]}); {_ADVICE}") from None
    try:
        verify_content_hash(obj, path, what=f"{kind} checkpoint" if kind else "checkpoint",
                            format_tag=CHECKPOINT_FORMAT, advice=_ADVICE)
    except IntegrityError as exc:
        raise _DamagedCheckpoint(str(exc)) from None
    if not isinstance(obj, dict) or obj.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"refusing checkpoint {path}: not a neurofuzzy checkpoint (no '{CHECKPOINT_FORMAT}' "
                              "header); point to a neurofuzzy checkpoint or another folder")
    if obj.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"refusing checkpoint {path}: format version {obj.get('version')!r}, "
                              f"this code reads version {CHECKPOINT_VERSION}")
    if kind is not None and obj.get("kind") != kind:
        raise CheckpointError(f"refusing checkpoint {path}: it holds {obj.get('kind')!r}, expected {kind!r}")
    if fingerprint is not None and obj.get("fingerprint") != fingerprint:
        raise CheckpointError(
            f"refusing checkpoint {path}: it was written by a different run (other config or data: fingerprint "
            f"{str(obj.get('fingerprint'))[:12]} != {fingerprint[:12]}); use a fresh checkpoint folder or delete it")
    return obj
