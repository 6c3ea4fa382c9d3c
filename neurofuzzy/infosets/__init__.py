"""Ellipsoidal information sets and tubes (eqs. 4-7), batched over all time steps.

    from neurofuzzy.infosets import mvee
    E = mvee(points)          # points (T, Q, n) float64; E.center (T, n), E.shape (T, n, n)
                              # E = {x : (x - center)^T shape^-1 (x - center) <= 1}

Files: ``ellipsoid`` (the result type, containment), ``mvee`` (minimum volume: Khachiyan / Todd-Yildirim with
active set and Newton face steps), ``mintrace`` (minimum trace, eq. 5, in v-normalised coordinates), ``reference``
(cvxpy/Clarabel), ``padding`` (degenerate clouds), ``criteria`` (J1, eq. 6), ``tube`` (eq. 7, fuzzy tube),
``methods`` (registry), ``infosets``/``io`` (from a dataset, save/load), ``plot``.
"""

from neurofuzzy.infosets.criteria import default_v, j1
from neurofuzzy.infosets.ellipsoid import Ellipsoids, containment_scale, mahalanobis
from neurofuzzy.infosets.infosets import InformationSets, compute_infosets, compute_infosets_from_arrays
from neurofuzzy.infosets.io import default_infosets_path, load_infosets, save_infosets
from neurofuzzy.infosets.methods import ELLIPSOID_METHODS, get_ellipsoid_method, register_ellipsoid_method
from neurofuzzy.infosets.mintrace import min_trace_ellipsoid
from neurofuzzy.infosets.mvee import mvee
from neurofuzzy.infosets.padding import padding_delta
from neurofuzzy.infosets.reference import min_trace_cvxpy, mvee_cvxpy
from neurofuzzy.infosets.tube import FuzzyTube, Tube, fuzzy_tube

__all__ = [
    "mvee", "min_trace_ellipsoid", "mvee_cvxpy", "min_trace_cvxpy", "Ellipsoids", "mahalanobis", "containment_scale",
    "j1", "Tube", "FuzzyTube", "fuzzy_tube", "ELLIPSOID_METHODS", "register_ellipsoid_method", "InformationSets",
    "compute_infosets", "save_infosets", "load_infosets",
]
