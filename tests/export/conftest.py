"""One exported predictor of the controlled vehicle for the whole session: a physics-structured fuzzy model (the
default run's kind: commands in, actuators inside, 15 states out) with zero consequents, i.e. the secant physics.
Tracing it for TorchScript and exporting its step take ~5-20 s and loading the ``.pt2`` ~3-10 s on a shared
machine, so the files are written and loaded once here and every test that needs a command model reuses them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import torch

#: the default run's fuzzy vector and the fin saturation δ_max ±10 % (a fuzzy actuator coefficient: the limits
#: then come from p)
DELTA_MAX = math.radians(15.0)
NAMES = ("z_g", "C_d", "CL_delta_s", "CL_delta_r", "delta_max")
NOMINAL = (0.02, 0.42, 0.7, 0.5, DELTA_MAX)
LOWER = (0.016, 0.42 * 0.85, 0.7 * 0.9, 0.5 * 0.9, 0.9 * DELTA_MAX)
UPPER = (0.024, 0.42 * 1.15, 0.7 * 1.1, 0.5 * 1.1, 1.1 * DELTA_MAX)
N_MAX = 1525.0
DT = 0.1
#: wide state ranges (the propeller to ±n_max), fin commands to ±0.3 rad (beyond δ_max: only the saturation flags
#: a fin command) and 0-1525 rpm
ENVELOPE = {"state_lo": [-1e3] * 14 + [-N_MAX], "state_hi": [1e3] * 14 + [N_MAX], "control_lo": [-0.3, -0.3, 0.0],
            "control_hi": [0.3, 0.3, N_MAX]}


@dataclass(frozen=True)
class CommandFiles:
    """The eager predictor, its two files and what loading them gives."""

    pred: Any  # FuzzyPredictor
    ts: Path
    pt2: Path
    scripted: Any  # the loaded .ts
    step: Any  # the loaded .pt2 (one model step)
    meta: dict


def command_predictor(envelope=ENVELOPE):
    from neurofuzzy.dynamics import CONTROL_NAMES, remus100
    from neurofuzzy.export import FuzzyPredictor
    from neurofuzzy.tms.actuators import MODEL_STATE_NAMES
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config

    model = PhysicsFuzzyModel(model_config(remus100().to_dict(), NAMES, LOWER, NOMINAL, UPPER, dt=DT))
    return FuzzyPredictor(model, fuzzy_lower=LOWER, fuzzy_nominal=NOMINAL, fuzzy_upper=UPPER,
                          state_names=MODEL_STATE_NAMES, control_names=CONTROL_NAMES, param_names=NAMES, dt=DT,
                          epsilon_level=0.01, epsilon_star=0.25, rules=1, envelope=envelope,
                          extra_metadata={"vehicle": "REMUS 100"}).eval()


@pytest.fixture(scope="session")
def command_files(tmp_path_factory) -> CommandFiles:
    from neurofuzzy.export import load_predictor, save_predictor

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        root = tmp_path_factory.mktemp("command")
        pred = command_predictor()
        ts, pt2 = save_predictor(pred, root / "predictor.ts", root / "predictor.pt2")
        scripted, meta = load_predictor(ts)
        step, _ = load_predictor(pt2)
    finally:
        torch.set_num_threads(before)
    return CommandFiles(pred=pred, ts=ts, pt2=pt2, scripted=scripted, step=step, meta=meta)


def cruise(batch: int = 2, steps: int = 5) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """x0 (batch, 12) at 10 m depth and 1.3 m/s, commands (batch, steps, 3) of 1000 rpm and a small rudder, p0."""
    x0 = torch.zeros(batch, 12, dtype=torch.float64)
    x0[:, 2], x0[:, 6] = 10.0, 1.3
    u = torch.zeros(batch, steps, 3, dtype=torch.float64)
    u[..., 2] = 1000.0
    u[:, 2:, 0] = 0.1
    p = torch.tensor([NOMINAL] * batch, dtype=torch.float64)
    return x0, u, p
