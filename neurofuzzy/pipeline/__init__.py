"""The pipeline behind ``neurofuzzy run``.

- A config with a ``[library]`` section (the built-in default) identifies the model of the controlled vehicle over
  a maneuver library: ``run_control(ControlRunConfig.from_toml(), out_dir)`` (:mod:`neurofuzzy.pipeline.control`).
- A single-maneuver config (``extends = "single_maneuver"``): ``run_pipeline(RunConfig.from_toml(path), out_dir)``.
"""

from neurofuzzy.pipeline.config import (InfosetsConfig, ReportConfig, RunConfig, default_config_path,
                                        single_maneuver_config_path)
from neurofuzzy.pipeline.control import ControlRunResult, run_control
from neurofuzzy.pipeline.control_config import ControlRunConfig
from neurofuzzy.pipeline.outputs import OUTPUT_FILES
from neurofuzzy.pipeline.run import RunResult, run_pipeline

__all__ = ["ControlRunConfig", "run_control", "ControlRunResult", "RunConfig", "InfosetsConfig", "ReportConfig",
           "default_config_path", "single_maneuver_config_path", "run_pipeline", "RunResult", "OUTPUT_FILES"]
