"""What every stage of a run is handed: the config, the output folder, the run record and where work runs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from neurofuzzy.pipeline.config import RunConfig
from neurofuzzy.pipeline.files import RUN_FILES

__all__ = ["RunContext"]


@dataclass(frozen=True, eq=False)
class RunContext:
    """One run's context (built by :func:`neurofuzzy.pipeline.run_pipeline`).

    ``record`` (:class:`~neurofuzzy.pipeline.record.RunRecord`) exists on the main rank only; ``executor``
    (:mod:`neurofuzzy.pipeline.executor`) says which rank this is and spreads a stage's work; ``echo`` prints on the
    main rank only."""

    config: RunConfig
    out: Path
    executor: Any
    record: Any = None
    progress: bool = True
    echo: Callable[[str], None] | None = print

    def path(self, key: str) -> Path:
        """The path of one of the run's files (:data:`~neurofuzzy.pipeline.files.RUN_FILES`)."""
        return self.out / RUN_FILES[key]

    def say(self, line: str) -> None:
        if self.echo is not None and self.executor.is_main:
            self.echo(line)
