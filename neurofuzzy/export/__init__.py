"""Exported predictors: one writer pair and one loader for every producer, both file kinds.

    predictor = FuzzyPredictor(model, fuzzy_lower=..., state_names=..., ...)   # or FuzzyPredictor.from_metadata
    predictor.rollout(x0, u, p)     # u: the commands; x0: 12 vehicle states or all 15 (the actuators included)
    save_torchscript(predictor, "predictor.ts")             # torch.jit.load works without neurofuzzy
    save_program(predictor, "predictor.pt2", method="step")  # torch.export program of one model step
    save_predictor(predictor, "predictor.ts", "predictor.pt2")   # the two above, both files or neither
    module, metadata = load_predictor("predictor.ts")       # .ts or .pt2: content hash checked, nothing unpickled
    metadata = read_metadata("predictor.pt2")                # the metadata alone, the program not loaded

ANFIS models are written through the same pair (:func:`neurofuzzy.anfis.export_torchscript` adds their
description) and read with the same :func:`load_predictor`. :mod:`neurofuzzy.export.safe_load` needs only torch:
copy it to load a ``.pt2`` safely where neurofuzzy is not installed.
"""

from neurofuzzy.export.files import load_predictor, save_predictor, save_program, save_torchscript
from neurofuzzy.export.safe_load import read_metadata
from neurofuzzy.export.predictor import FuzzyPredictor, box_points

__all__ = ["FuzzyPredictor", "save_torchscript", "save_program", "save_predictor", "load_predictor", "read_metadata"]
