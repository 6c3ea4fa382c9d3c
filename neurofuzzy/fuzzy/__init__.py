"""Fuzzy parameters: triangular LR numbers ⟨p', p0, p''⟩, named fuzzy vectors, α-cuts, and parameter sets S_p.

    tfn = TriangularFuzzyNumber(lower, nominal, upper)
    fv = FuzzyVector({"B": tfn, ...})            # or FuzzyVector.from_relative({"B": 304.4}, spread=0.02)
    ps = parameter_set(fv, method="grid", points=3)  # Q = Π M_i vectors, the nominal at ps.nominal_index
    remus100(**ps.overrides())                   # Q vehicles in one batch
"""

from neurofuzzy.fuzzy.extension import extend
from neurofuzzy.fuzzy.membership import triangular_membership
from neurofuzzy.fuzzy.number import TriangularFuzzyNumber, check_alpha
from neurofuzzy.fuzzy.parameter_set import ParameterSet, parameter_set
from neurofuzzy.fuzzy.samplers import SAMPLERS, grid_axis, register_sampler
from neurofuzzy.fuzzy.vector import FuzzyVector

__all__ = [
    "TriangularFuzzyNumber",
    "FuzzyVector",
    "ParameterSet",
    "parameter_set",
    "SAMPLERS",
    "register_sampler",
    "extend",
    "triangular_membership",
]
