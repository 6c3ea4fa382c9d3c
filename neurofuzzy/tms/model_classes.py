"""The model classes of the controlled vehicle: one interface, one registry.

Every class offers the interface of :class:`~neurofuzzy.tms.flight.CommandModel` (``n_states`` = 15,
``initial_state(x0, u0, p)``, ``step(x, u, p)``, ``rollout(x0, u, p)``) and

- ``num_parameters()``: its learned values;
- ``checkpoint_payload()`` (plain values and tensors, ``weights_only`` loading) with the key ``model_class`` (its
  registered name), and the classmethod ``from_payload(payload)``;
- TorchScript-ready methods (the export wraps it in :class:`~neurofuzzy.export.FuzzyPredictor`).

Its cost per vehicle-step is counted by :func:`neurofuzzy.tms.cost.count_flops` on its ``step``, the same way for
every class, so that the complexity order never depends on how a class describes itself. A newcomer adds a class
in one module of ``tms/`` and one :func:`register_model_class` line.

- ``TakagiSugenoModel`` (:mod:`~neurofuzzy.tms.takagi_sugeno`): eq. 2 literally, local affine consequents;
- ``PhysicsFuzzyModel`` (:mod:`~neurofuzzy.tms.physics_model`): the nominal physics with the fuzzy parameters'
  secants and TSK gains (the top of the scale of complexity);
- ``ARXModel``, ``MLPModel`` (:mod:`~neurofuzzy.tms.baseline_models`): the baselines.
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["MODEL_CLASSES", "register_model_class", "model_from_payload", "model_class_name"]

#: registered name -> a zero-argument function returning the class (imported when first needed)
MODEL_CLASSES: dict[str, Callable[[], type]] = {}


def register_model_class(name: str, load: Callable[[], type]) -> None:
    """Register ``load`` (returns the class) under ``name``, the ``model_class`` of its payloads."""
    if name in MODEL_CLASSES:
        raise ValueError(f"model class {name!r} is already registered")
    MODEL_CLASSES[name] = load


def _physics() -> type:
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel

    return PhysicsFuzzyModel


def _takagi_sugeno() -> type:
    from neurofuzzy.tms.takagi_sugeno import TakagiSugenoModel

    return TakagiSugenoModel


def _arx() -> type:
    from neurofuzzy.tms.baseline_models import ARXModel

    return ARXModel


def _mlp() -> type:
    from neurofuzzy.tms.baseline_models import MLPModel

    return MLPModel


register_model_class("PhysicsFuzzyModel", _physics)
register_model_class("TakagiSugenoModel", _takagi_sugeno)
register_model_class("ARXModel", _arx)
register_model_class("MLPModel", _mlp)


def model_class_name(payload: dict) -> str:
    """The registered class of a checkpoint payload (an earlier physics payload says ``model_kind: physics``)."""
    name = payload.get("model_class")
    if name is None and payload.get("model_kind") == "physics":
        name = "PhysicsFuzzyModel"
    if name not in MODEL_CLASSES:
        raise ValueError(f"unknown model class {name!r} in the checkpoint; valid: {sorted(MODEL_CLASSES)}")
    return name


def model_from_payload(payload: dict) -> Any:
    """The model a checkpoint payload holds, rebuilt by its own class's ``from_payload``."""
    return MODEL_CLASSES[model_class_name(payload)]().from_payload(payload)
