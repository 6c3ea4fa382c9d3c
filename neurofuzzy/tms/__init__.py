"""Target model space (TMS): models of the controlled vehicle of increasing complexity, scored under the tube of
eq. 7, the complexity principle and the fuzzy proximity of eq. 8.

- :class:`PhysicsFuzzyModel` (nominal physics, the fuzzy parameters' secants, TSK gains), identified by
  :func:`fit_physics_model` and trained under eq. 7's :func:`tube_excess` where the tube binds
  (:func:`polish_physics_model`); :func:`fit_arx` / :func:`fit_mlp` are the baselines beside it;
- :func:`proximity_by_extension`: eq. 8;
- the judging, kept out of this namespace so that ``experiments/check_run.py`` can recompute its claims without
  importing it: :mod:`neurofuzzy.tms.scores` (``Split``, ``Splits``, ``SplitScore``: a judging set and a model's
  ε-level on it), :mod:`neurofuzzy.tms.selection` (``CandidateResult``, one row of the scale of complexity, one
  schema wherever it appears; ``select``, the complexity principle), :mod:`neurofuzzy.tms.model_space`
  (``run_model_space``: every candidate and baseline fitted and scored) and :mod:`neurofuzzy.tms.infoset_agreement`
  (the model's information sets, eqs. 4-6, against the inclusion's);
- :class:`FuzzyDynamicModel`: a plain ANFIS one-step map x(τ+1) = f(x, u, p) (:func:`initialise` by clustering and
  least squares) for data without a known physics.
"""

from neurofuzzy.tms.baselines import fit_arx, fit_mlp
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.identify import initialise
from neurofuzzy.tms.model import DynamicModelConfig, FuzzyDynamicModel
from neurofuzzy.tms.physics_fit import fit_physics_model
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, PhysicsModelConfig
from neurofuzzy.tms.proximity import FuzzyProximity, proximity_by_extension
from neurofuzzy.tms.tube_penalty import polish_physics_model, tube_excess

__all__ = [
    "PhysicsFuzzyModel", "PhysicsModelConfig", "fit_physics_model", "polish_physics_model", "tube_excess",
    "fit_arx", "fit_mlp", "TrajectoryData", "proximity_by_extension", "FuzzyProximity", "FuzzyDynamicModel",
    "DynamicModelConfig", "initialise",
]
