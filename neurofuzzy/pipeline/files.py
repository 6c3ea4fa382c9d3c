"""What a run leaves in its folder (paths relative to it), and how the stages talk to the console."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

__all__ = ["RUN_FILES", "OPTIONAL_RUN_FILES", "say", "read_json", "write_json"]

#: every file and folder a finished run leaves (the stages that write them in brackets)
RUN_FILES = {
    "record": "run.json",  # [all] the config, its fingerprint and the stages done
    "train": "train.pt", "holdout_vectors": "holdout_vectors.pt", "validation": "validation.pt",
    "test": "test.pt",  # [simulate] the maneuver sets of the four splits
    "checkpoints": "checkpoints", "tensorboard": "tensorboard",  # [tms] every candidate's and baseline's result
    "proximity": "proximity.json",  # [proximity] eq. 8 for the selected model
    "infosets": "information_sets.json",  # [infosets] its information sets against the inclusion's
    "torchscript": "predictor.ts", "export": "predictor.pt2", "selected": "selected.pt",  # [export]
    # [export] the compiled predictor of a selected physics-structured model without rules (where a C compiler is)
    "compiled": "predictor_compiled.so", "compiled_source": "predictor_compiled.c",
    "compiled_loader": "predictor_compiled_loader.py",
    "summary": "summary.json", "report": "report.md", "table": "tms_table.md",  # [report]
    "fig_complexity": "tms_complexity.png", "fig_trajectories": "fuzzy_trajectories.png",
    "fig_proximity": "proximity.png",
}

#: the RUN_FILES a finished run leaves only for some models (the compiled predictor)
OPTIONAL_RUN_FILES = ("compiled", "compiled_source", "compiled_loader")


def say(echo: Callable[[str], None] | None, msg: str) -> None:
    """Print ``msg`` through ``echo`` (None: stay quiet)."""
    if echo is not None:
        echo(msg)


def write_json(path: Path, body: Any) -> Path:
    """``body`` as indented JSON, atomically (NaN and inf written as JSON's NaN / Infinity tokens)."""
    from neurofuzzy.utils import atomic_write_bytes

    return atomic_write_bytes(path, json.dumps(body, indent=1, allow_nan=True).encode())


def read_json(path: Path, what: str) -> Any:
    """The JSON document at ``path``; a missing or damaged file raises ValueError naming it and ``what`` it is."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: missing ({what}); the run record says its stage is done: the folder was "
                         f"changed after the run, so start a new run in another --out") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: unreadable ({what}: {exc}); the folder was changed after the run, so start a "
                         f"new run in another --out") from None
