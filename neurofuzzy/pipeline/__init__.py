"""The pipeline behind ``neurofuzzy run``: the model of the controlled vehicle over a maneuver library.

    from neurofuzzy.pipeline import RunConfig, run_pipeline
    result = run_pipeline(RunConfig.from_toml(), "out/run")      # the built-in default; or from_toml("my.toml")

One list of stages (:data:`~neurofuzzy.pipeline.orchestrator.STAGES`: simulate → tms → proximity → infosets →
export → report), each a module of this package with ``run``/``load``, run by one orchestrator in one process or
on the ranks of ``torchrun -m neurofuzzy run``.
"""

from neurofuzzy.pipeline.config import RunConfig, default_config_path
from neurofuzzy.pipeline.files import RUN_FILES
from neurofuzzy.pipeline.orchestrator import STAGES, RunResult, run_pipeline

__all__ = ["RunConfig", "run_pipeline", "RunResult", "STAGES", "RUN_FILES", "default_config_path"]
