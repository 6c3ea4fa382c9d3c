"""Target model space (TMS): tube-constrained dynamic fuzzy models and the complexity principle (eqs. 2, 7, 8).

The model of the controlled vehicle (the maneuver-library run): :class:`PhysicsFuzzyModel` (nominal physics, the
fuzzy parameters' secants, TSK gains), identified by :func:`fit_physics_model`, trained under eq. 7's
:func:`tube_excess`, beside :func:`fit_arx` / :func:`fit_mlp` baselines; it is judged by the modules
:mod:`neurofuzzy.tms.scores` and :mod:`neurofuzzy.tms.selection` (kept out of this namespace, so that
``experiments/check_run.py`` can recompute their claims without importing them) and its information sets compared
by :mod:`neurofuzzy.tms.infoset_agreement`. The single-maneuver pipeline:

``run_scheduler(train_data, holdout_data, tube, config)`` trains candidates of increasing complexity and selects
the simplest whose held-out ε-level is ≤ ε*; ``write_report`` writes its table and figure. Each candidate's one-step
map is a :class:`neurofuzzy.anfis.ANFIS` (``model.anfis``). ``ExperimentConfig`` / ``build_problem`` /
``run_experiment`` read an experiment TOML (simulation, held-out draw, tube, TMS) and run it end to end.
"""

from neurofuzzy.tms.config import DEFAULT_RULES, TMSConfig
from neurofuzzy.tms.data import TrajectoryData, TubeSpec, from_interval_dataset, triangular_membership
from neurofuzzy.tms.epsilon import (EpsilonLevel, coverage, epsilon_level, scenario_epsilon, scenario_sample_size,
                                    scenario_statement)
from neurofuzzy.tms.identify import initialise, one_step_samples
from neurofuzzy.tms.losses import fit_loss, quadratic_form, tube_loss, tube_penalty, violation_share
from neurofuzzy.tms.model import DynamicModelConfig, FuzzyDynamicModel
from neurofuzzy.tms.proximity import DEFAULT_ALPHAS, FuzzyProximity, fuzzy_proximity
from neurofuzzy.tms.report import table_markdown, write_report
from neurofuzzy.tms.resample import model_times, resample, resample_controls, resample_states, resample_tube
from neurofuzzy.tms.scheduler import SchedulerResult, run_scheduler
from neurofuzzy.tms.space import Candidate, ModelSpace
from neurofuzzy.tms.trainer import Problem, evaluate, load_result, nominal_tube_level, prepare, train_candidate
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, PhysicsModelConfig
from neurofuzzy.tms.physics_fit import fit_physics_model
from neurofuzzy.tms.tube_penalty import tube_excess
from neurofuzzy.tms.baselines import fit_arx, fit_mlp
from neurofuzzy.tms.experiment import (ExperimentConfig, HoldoutConfig, TubeConfig, build_problem, run_experiment,
                                       tube_from_config)

__all__ = [
    "PhysicsFuzzyModel", "PhysicsModelConfig", "fit_physics_model", "tube_excess", "fit_arx", "fit_mlp",
    "Candidate", "DEFAULT_ALPHAS", "ExperimentConfig", "HoldoutConfig", "TubeConfig", "build_problem",
    "nominal_tube_level", "run_experiment", "tube_from_config", "DEFAULT_RULES", "DynamicModelConfig", "EpsilonLevel", "FuzzyDynamicModel",
    "FuzzyProximity", "ModelSpace", "Problem", "SchedulerResult", "TMSConfig", "TrajectoryData", "TubeSpec",
    "coverage", "epsilon_level", "evaluate", "fit_loss", "from_interval_dataset", "fuzzy_proximity", "initialise",
    "load_result", "model_times", "one_step_samples", "prepare", "quadratic_form", "resample", "resample_controls",
    "resample_states", "resample_tube", "run_scheduler", "scenario_epsilon", "scenario_sample_size",
    "scenario_statement", "table_markdown", "train_candidate", "triangular_membership", "tube_loss",
    "tube_penalty", "violation_share", "write_report",
]
