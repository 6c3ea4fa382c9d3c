"""Writing and reading the exported predictor files.

- TorchScript (``.ts``): ``torch.jit.script`` of the whole :class:`FuzzyPredictor`; ``rollout``, ``step``,
  ``alpha_tube``, ``alpha_cut`` and the metadata attributes survive. Loads with ``torch.jit.load`` in plain torch
  and with ``torch::jit::load`` in libtorch C++.
- ``torch.export`` (``.pt2``): an ExportedProgram dynamic in the batch size, either the rollout traced for a fixed
  horizon (``method="rollout"``: the loop is unrolled, ``torch.export`` cannot keep a loop over a dynamic length)
  or one model step (``method="step"``: the caller loops, any horizon; what a physics-structured model ships, whose
  unrolled rollout would be hundreds of thousands of nodes). The metadata JSON (``export_method``,
  ``export_horizon``) travels in the archive as ``extra_files["metadata.json"]``. Loads with ``torch.export.load``.

torch 2.13 marks ``torch.jit.*`` deprecated; we ship TorchScript because users asked for it and silence that one
warning where we call it on purpose.
"""

from __future__ import annotations

import copy
import io
import json
import os
from pathlib import Path
from typing import Tuple

import torch

from neurofuzzy.utils import atomic_write_bytes
from neurofuzzy.utils.jit import quiet_jit

__all__ = ["save_torchscript", "save_program", "load_torchscript", "load_program", "StepProgram"]


def _scriptable(module: torch.nn.Module) -> torch.nn.Module:
    """An eval-mode copy, parameters frozen, in which every submodule that defines ``prepare_script()`` has run it (a
    model whose right-hand side is Python, e.g. :class:`neurofuzzy.tms.physics_model.PhysicsFuzzyModel`, swaps it
    for a trace)."""
    module = copy.deepcopy(module).eval().requires_grad_(False)  # a predictor's outputs carry no autograd graph
    for sub in module.modules():
        hook = getattr(sub, "prepare_script", None)
        if callable(hook):
            hook()
    return module


class StepProgram(torch.nn.Module):
    """``forward(x, u, p) = predictor.step(x, u, p)``: one model step, what ``save_program(method="step")`` exports."""

    def __init__(self, predictor: torch.nn.Module) -> None:
        super().__init__()
        self.predictor = predictor

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.predictor.step(x, u, p)


def save_torchscript(predictor: torch.nn.Module, path: str | os.PathLike) -> Path:
    """Script ``predictor`` and save it atomically to ``path``; returns the path."""
    buf = io.BytesIO()
    with quiet_jit():
        torch.jit.save(torch.jit.script(_scriptable(predictor)), buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_torchscript(path: str | os.PathLike) -> torch.jit.ScriptModule:
    """``torch.jit.load`` with the deprecation warning silenced and a clear error for a foreign file."""
    with quiet_jit():
        try:
            return torch.jit.load(str(path))
        except RuntimeError as exc:
            raise ValueError(f"{path}: not a TorchScript file ({str(exc).splitlines()[0]})") from None


def save_program(predictor: torch.nn.Module, path: str | os.PathLike, *, horizon: int = 1,
                 example_batch: int = 2, method: str = "rollout") -> Path:
    """Export ``predictor.rollout`` for ``horizon`` steps (``method="rollout"``, the loop unrolled) or one
    ``predictor.step`` (``method="step"``: a small program for any horizon, the caller loops), dynamic in the batch
    size, with ``torch.export`` to ``path``."""
    if method not in ("rollout", "step"):
        raise ValueError(f"method must be 'rollout' or 'step', got {method!r}")
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1 model steps, got {horizon}")
    dtype = predictor.fuzzy_nominal.dtype
    n_x, n_u, n_p = len(predictor.state_names), len(predictor.control_names), predictor.p_dim
    b = example_batch
    x = torch.zeros(b, n_x, dtype=dtype)
    if "u" in predictor.state_names:  # a resting vehicle is a poor example for data-dependent code paths
        x[:, predictor.state_names.index("u")] = 1.0
    u = torch.zeros(b, n_u, dtype=dtype) if method == "step" else torch.zeros(b, horizon, n_u, dtype=dtype)
    example = (x, u, predictor.fuzzy_nominal.expand(b, n_p).clone())
    batch = torch.export.Dim("batch", min=1)
    module = StepProgram(predictor.eval()) if method == "step" else predictor.eval()
    program = torch.export.export(module, example, dynamic_shapes=({0: batch}, {0: batch}, {0: batch}))
    meta = json.loads(predictor.metadata_json)
    meta["export_method"] = method
    meta["export_horizon"] = int(horizon) if method == "rollout" else None
    buf = io.BytesIO()
    torch.export.save(program, buf, extra_files={"metadata.json": json.dumps(meta, sort_keys=True)})
    return atomic_write_bytes(path, buf.getvalue())


def load_program(path: str | os.PathLike) -> Tuple[torch.export.ExportedProgram, dict]:
    """Load a ``.pt2`` predictor: (the ExportedProgram, its metadata dict)."""
    extra = {"metadata.json": ""}
    try:
        program = torch.export.load(str(path), extra_files=extra)
    except Exception as exc:  # torch raises several types for a foreign or truncated archive
        raise ValueError(f"{path}: not a torch.export program ({type(exc).__name__})") from None
    return program, json.loads(extra["metadata.json"] or "{}")
