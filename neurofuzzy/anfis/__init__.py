"""neurofuzzy.anfis: Takagi–Sugeno / ANFIS fuzzy inference systems in plain torch (a general library; it knows no
vehicle).

Membership-function banks (log domain, constrained parameters), t-norms, grid and clustered rule bases, the
:class:`ANFIS` module (TorchScript- and ``torch.export``-ready), least-squares consequents, Jang's hybrid, Adam and
variable-projection training, rules as text, MF plots, export, MATLAB-style tabular data, MATLAB ``.fis`` files
with an ``evalfis``-style :func:`evaluate`, and a scikit-learn-style :class:`ANFISRegressor`.
"""

# The public surface is __all__; a few helpers that other sub-packages and the tests use (get_membership,
# solve_least_squares, ...) are importable from here too, but belong to their modules.
from neurofuzzy.anfis.clustering import RULE_INITIALISERS, get_rule_initialiser, register_rule_initialiser
from neurofuzzy.anfis.config import ANFISConfig
from neurofuzzy.anfis.estimator import ANFISRegressor
from neurofuzzy.anfis.export import export_program, export_torchscript, script_model
from neurofuzzy.anfis.fis import FIS, evaluate, read_fis, write_fis
from neurofuzzy.anfis.hybrid import fit_consequents, solve_least_squares
from neurofuzzy.anfis.membership import MEMBERSHIP_FUNCTIONS, MembershipFunction, get_membership, register_membership
from neurofuzzy.anfis.metrics import ape, ndei, rmse
from neurofuzzy.anfis.model import ANFIS
from neurofuzzy.anfis.plot import plot_memberships
from neurofuzzy.anfis.rulebase import check_grid
from neurofuzzy.anfis.tabular import read_table
from neurofuzzy.anfis.text import membership_table, rules_to_text
from neurofuzzy.anfis.tnorms import TNORMS, TNorm, register_tnorm
from neurofuzzy.anfis.train import StepSizeRule, TrainResult, train_gradient, train_hybrid, train_varpro

__all__ = [
    "ANFIS", "ANFISConfig", "ANFISRegressor",
    "FIS", "read_fis", "write_fis", "evaluate",
    "MEMBERSHIP_FUNCTIONS", "MembershipFunction", "register_membership",
    "TNORMS", "TNorm", "register_tnorm",
    "RULE_INITIALISERS", "register_rule_initialiser",
    "fit_consequents", "train_hybrid", "train_gradient", "train_varpro", "TrainResult",
    "rmse", "ndei", "rules_to_text", "plot_memberships",
    "export_torchscript", "export_program",
]
