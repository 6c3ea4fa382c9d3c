"""neurofuzzy.anfis: Takagi–Sugeno / ANFIS fuzzy inference systems in plain torch (a general library; it knows no
vehicle).

Membership-function banks (log domain, constrained parameters), t-norms, grid and clustered rule bases, the
:class:`ANFIS` module (TorchScript- and ``torch.export``-ready), least-squares consequents, Jang's hybrid, Adam and
variable-projection training, rules as text, MF plots, export, MATLAB-style tabular data, MATLAB ``.fis`` files
with an ``evalfis``-style :func:`evaluate`, and a scikit-learn-style :class:`ANFISRegressor`.
"""

from neurofuzzy.anfis.clustering import RULE_INITIALISERS, fcm, get_rule_initialiser, kmeans, register_rule_initialiser, subtractive
from neurofuzzy.anfis.config import ANFISConfig
from neurofuzzy.anfis.estimator import ANFISRegressor
from neurofuzzy.anfis.export import describe, export_program, export_torchscript, script_model
from neurofuzzy.anfis.fis import FIS, evaluate, read_fis, write_fis
from neurofuzzy.anfis.hybrid import fit_consequents, solve_least_squares
from neurofuzzy.anfis.membership import MEMBERSHIP_FUNCTIONS, MembershipFunction, get_membership, register_membership
from neurofuzzy.anfis.metrics import ape, ndei, rmse
from neurofuzzy.anfis.model import ANFIS
from neurofuzzy.anfis.plot import plot_memberships
from neurofuzzy.anfis.rulebase import DEFAULT_MAX_RULES, check_grid, grid_rule_count
from neurofuzzy.anfis.tabular import Table, read_table
from neurofuzzy.anfis.text import membership_table, rules_to_text
from neurofuzzy.anfis.tnorms import TNORMS, TNorm, get_tnorm, register_tnorm
from neurofuzzy.anfis.train import StepSizeRule, TrainResult, train_gradient, train_hybrid, train_varpro

__all__ = [
    "ANFIS", "ANFISConfig",
    "MEMBERSHIP_FUNCTIONS", "MembershipFunction", "register_membership", "get_membership",
    "TNORMS", "TNorm", "register_tnorm", "get_tnorm",
    "RULE_INITIALISERS", "register_rule_initialiser", "get_rule_initialiser", "kmeans", "fcm", "subtractive",
    "DEFAULT_MAX_RULES", "check_grid", "grid_rule_count",
    "fit_consequents", "solve_least_squares",
    "train_hybrid", "train_gradient", "train_varpro", "StepSizeRule", "TrainResult",
    "rmse", "ndei", "ape",
    "rules_to_text", "membership_table", "plot_memberships",
    "export_torchscript", "export_program", "describe", "script_model",
    "Table", "read_table",
    "FIS", "read_fis", "write_fis", "evaluate", "ANFISRegressor",
]
