"""Export of the selected model of the controlled vehicle: TorchScript and ``torch.export`` files with the envelope.

The envelope is the range of the training data: every state and actuator value the identification data visited
(min and max over the ok training trajectories). x, y, z and ψ are left unbounded (±inf): the model is invariant in
them by construction (they enter only through the kinematics), so a vehicle elsewhere or heading elsewhere is not
outside what it knows.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from neurofuzzy.dynamics import CONTROL_NAMES, STATE_NAMES
from neurofuzzy.pipeline.outputs import say

__all__ = ["export_selected", "eager_predictor", "training_envelope", "INVARIANTSTATE_NAMES"]

INVARIANTSTATE_NAMES = ("x", "y", "z", "psi")


def training_envelope(split) -> dict[str, list[float]]:
    """State and control ranges of the ok training trajectories (``FuzzyPredictor``'s ``envelope`` argument)."""
    ok = split.ok
    x, u = split.data.states[ok], split.data.controls[ok]
    lo, hi = x.amin(dim=(0, 1)), x.amax(dim=(0, 1))
    for s in INVARIANTSTATE_NAMES:
        i = STATE_NAMES.index(s)
        lo[i], hi[i] = -float("inf"), float("inf")
    return {"state_lo": lo.tolist(), "state_hi": hi.tolist(), "control_lo": u.amin(dim=(0, 1)).tolist(),
            "control_hi": u.amax(dim=(0, 1)).tolist()}


def make_predictor(model, result, cfg, train_set, split) -> Any:
    from neurofuzzy.export import FuzzyPredictor

    fz = train_set.fuzzy
    scores = {k: v.epsilon for k, v in result.scores.items()}
    return FuzzyPredictor(
        model, fuzzy_lower=fz["lower"], fuzzy_nominal=fz["nominal"], fuzzy_upper=fz["upper"],
        state_names=STATE_NAMES, control_names=CONTROL_NAMES, param_names=fz["names"], dt=cfg.tms.dt,
        epsilon_level=scores.get("test", float("nan")), epsilon_star=cfg.tms.epsilon_star, rules=result.rules,
        envelope=training_envelope(split),
        extra_metadata={"vehicle": train_set.vehicle.get("name", ""),
                        "controls": "actual actuator values [delta_r (rad), delta_s (rad), n (rpm)], averaged over "
                                    "each model step",
                        "model": "physics-structured fuzzy model (neurofuzzy.tms.physics_model): RK4 of the nominal "
                                 "physics with the fuzzy parameters' secants and TSK gains",
                        "epsilon_levels": scores, "epsilon_level_split": "test",
                        "envelope_config": cfg.envelope.to_dict(),
                        "invariant_states": list(INVARIANTSTATE_NAMES)})


def eager_predictor(cfg, train_set, split, space) -> Any:
    """The selected model's (eager) predictor without writing anything (a resumed run's report), or None."""
    if space.selected is None:
        return None
    return make_predictor(space.selected_model, space.selected, cfg, train_set, split).eval()


_BUILT_IN = {"format", "format_version", "state_names", "control_names", "param_names", "p_dim", "dt",
             "epsilon_level", "epsilon_star", "rules", "dtype", "fuzzy", "envelope"}


def predictor_from_selected(ckpt: dict) -> Any:
    """The predictor of a maneuver-library run's ``selected.pt`` (its model, metadata and envelope as exported)."""
    from neurofuzzy.export import FuzzyPredictor
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel

    model = PhysicsFuzzyModel.from_payload(ckpt)
    meta = ckpt["predictor_metadata"]
    fz, names = meta["fuzzy"], meta["param_names"]
    return FuzzyPredictor(model, fuzzy_lower=[fz[n][0] for n in names], fuzzy_nominal=[fz[n][1] for n in names],
                          fuzzy_upper=[fz[n][2] for n in names], state_names=meta["state_names"],
                          control_names=meta["control_names"], param_names=names, dt=meta["dt"],
                          epsilon_level=meta["epsilon_level"], epsilon_star=meta["epsilon_star"],
                          rules=meta["rules"], envelope=ckpt["envelope"],
                          extra_metadata={k: v for k, v in meta.items() if k not in _BUILT_IN}).eval()


def export_selected(cfg, train_set, split, space, out: Path, echo) -> Any:
    """Write ``predictor.ts``, ``predictor.pt2`` and ``selected.pt``; returns the (eager) predictor, or None."""
    from neurofuzzy.export import save_program, save_torchscript
    from neurofuzzy.pipeline.control import CONTROL_FILES
    from neurofuzzy.train import save_checkpoint

    result, model = space.selected, space.selected_model
    if result is None:
        say(echo, "  no candidate is adequate: nothing to export")
        return None
    predictor = make_predictor(model, result, cfg, train_set, split).eval()
    save_torchscript(predictor, out / CONTROL_FILES["torchscript"])
    save_program(predictor, out / CONTROL_FILES["export"], method="step")
    save_checkpoint(out / CONTROL_FILES["selected"],
                    {**model.checkpoint_payload(), "result": result.to_json(),
                     "predictor_metadata": json.loads(predictor.metadata_json),
                     "envelope": training_envelope(split)}, kind="selected-model", fingerprint=cfg.fingerprint())
    say(echo, f"  wrote {CONTROL_FILES['torchscript']} and {CONTROL_FILES['export']} (one step of {cfg.tms.dt:g} s) "
              f"for {result.name}")
    return predictor
