"""The run record ``run.json`` in an output folder: which config made it and which stages are done.

``--resume`` continues only a folder whose record has the same config fingerprint; a stage listed as done is
loaded from its files instead of being run again. The record is rewritten atomically after every stage.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from neurofuzzy.utils import atomic_write_bytes

__all__ = ["RunRecord", "RECORD_NAME"]

RECORD_NAME = "run.json"
RECORD_FORMAT = "neurofuzzy-run"


class RunRecord:
    def __init__(self, out_dir: str | os.PathLike, fingerprint: str, config: dict, *, resume: bool) -> None:
        self.path = Path(out_dir) / RECORD_NAME
        self.fingerprint = fingerprint
        self.stages: dict[str, Any] = {}
        if self.path.exists() and resume:
            try:
                old = json.loads(self.path.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ValueError(f"{self.path}: the run record is damaged ({type(exc).__name__}: {exc}), so this "
                                 f"folder cannot be resumed; run again into another --out") from None
            if not isinstance(old, dict) or old.get("format") != RECORD_FORMAT \
                    or not isinstance(old.get("stages", {}), dict):
                raise ValueError(f"{self.path}: not a neurofuzzy run record (or a damaged one), so this folder "
                                 f"cannot be resumed; run again into another --out")
            if old.get("fingerprint") != fingerprint:
                raise ValueError(f"{self.path.parent}: was made by a different config (fingerprint "
                                 f"{old.get('fingerprint')} != {fingerprint}), so --resume cannot continue it with this one; run this config into another --out")
            self.stages = dict(old.get("stages", {}))
        elif self.path.exists() and not resume:
            old_files = [p.name for p in self.path.parent.iterdir()]
            if old_files:
                raise ValueError(f"{self.path.parent}: holds an earlier run; pass --resume to continue it, "
                                 f"or choose an empty --out")
        self.config = config
        self.times: dict[str, float] = {}
        self._pending: dict[str, dict] = {}
        self._write()

    def done(self, stage: str) -> bool:
        return stage in self.stages

    def note(self, stage: str, **info: Any) -> None:
        """Facts about ``stage`` to record with it when it is marked done."""
        self._pending.setdefault(stage, {}).update(info)

    def mark(self, stage: str, **info: Any) -> None:
        """``stage`` is done (its files are written)."""
        self.stages[stage] = {**self._pending.pop(stage, {}), **info}
        self._write()

    def mark_times(self, seconds: dict[str, float]) -> None:
        """The wall time of each stage in the last (or resumed) session."""
        self.times = dict(seconds)
        self._write()

    def _write(self) -> None:
        blob = {"format": RECORD_FORMAT, "fingerprint": self.fingerprint, "stages": self.stages,
                "seconds": self.times, "config": self.config}
        atomic_write_bytes(self.path, json.dumps(blob, indent=1, default=str).encode())
