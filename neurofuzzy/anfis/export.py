"""Export: TorchScript (``.ts``) and ``torch.export`` programs (``.pt2``), both loadable without neurofuzzy.

- :func:`export_torchscript` scripts the model (``torch.jit.script``: ``forward``, ``firing_strengths``,
  ``regressors`` …) and saves it with a JSON description (``neurofuzzy.json`` in the archive's extra files: the
  config, input/output counts, names, anything in ``metadata``); :func:`load_torchscript` reads both back.
  Any process with torch can run it: ``torch.jit.load(path)(x)``.
- :func:`export_program` traces ``forward`` with ``torch.export`` (dynamic batch dimension) and saves the
  ``ExportedProgram``; ``torch.export.load(path).module()(x)`` runs it.

torch 2.13 marks ``torch.jit.script/save/load`` deprecated (DeprecationWarning); we still ship TorchScript (it runs
from C++ and old runtimes), and silence that warning where we call it on purpose.

Shape:
    the exported callables map ``(batch, inputs)`` of the model's dtype to ``(batch, outputs)``.
"""

from __future__ import annotations

import copy
import io
import json
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import torch

from neurofuzzy.utils.jit import quiet_jit

from neurofuzzy.utils import atomic_write_bytes

__all__ = ["script_model", "export_torchscript", "load_torchscript", "export_program", "load_program",
           "METADATA_FILE"]

#: name of the JSON description inside a TorchScript archive
METADATA_FILE = "neurofuzzy.json"


def _frozen(model, requires_grad: bool):
    """A copy in eval mode whose parameters do not require grad (a predictor's outputs then carry no graph)."""
    copy_ = copy.deepcopy(model).eval()
    return copy_ if requires_grad else copy_.requires_grad_(False)


def script_model(model, *, requires_grad: bool = False) -> torch.jit.ScriptModule:
    """``torch.jit.script`` of an eval-mode copy of ``model`` (parameters frozen unless ``requires_grad``),
    without the deprecation warning."""
    with quiet_jit():
        return torch.jit.script(_frozen(model, requires_grad))


def _describe(model, metadata: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    d: Dict[str, Any] = {"format": "neurofuzzy.anfis", "version": 1, "n_inputs": model.n_inputs,
                         "n_outputs": model.n_outputs, "n_rules": model.n_rules,
                         "dtype": str(model.consequent.dtype).replace("torch.", "")}
    if hasattr(model, "config"):
        d["config"] = model.config().to_dict()
    d.update(metadata or {})
    return d


def export_torchscript(model, path, *, metadata: Optional[Dict[str, Any]] = None,
                       requires_grad: bool = False) -> Path:
    """Script ``model`` (see :func:`script_model`) and write it to ``path`` atomically, with a JSON description;
    returns the path."""
    scripted = script_model(model, requires_grad=requires_grad)
    buf = io.BytesIO()
    with quiet_jit():
        torch.jit.save(scripted, buf, _extra_files={METADATA_FILE: json.dumps(_describe(model, metadata))})
    return atomic_write_bytes(path, buf.getvalue())


def load_torchscript(path, map_location=None) -> Tuple[torch.jit.ScriptModule, Dict[str, Any]]:
    """``(module, description)``; a file that is not a TorchScript archive raises ``ValueError``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such model file: {path}")
    extra = {METADATA_FILE: ""}
    try:
        with quiet_jit():
            module = torch.jit.load(str(path), map_location=map_location, _extra_files=extra)
    except (RuntimeError, ValueError) as exc:
        raise ValueError(f"{path}: not a TorchScript model ({str(exc).splitlines()[0] if str(exc) else exc!r})") from None
    meta = json.loads(extra[METADATA_FILE]) if extra[METADATA_FILE] else {}
    return module, meta


def export_program(model, path, example: Optional[torch.Tensor] = None, *, dynamic_batch: bool = True,
                   requires_grad: bool = False) -> Path:
    """``torch.export`` the ``forward`` of an eval-mode copy of the model (parameters frozen unless
    ``requires_grad``) and save the program to ``path`` (``.pt2``) atomically. ``example`` defaults to zeros of
    shape (2, inputs) in the model's dtype and device."""
    model = _frozen(model, requires_grad)
    if example is None:
        example = torch.zeros(2, model.n_inputs, dtype=model.consequent.dtype, device=model.consequent.device)
    shapes = ({0: torch.export.Dim("batch")},) if dynamic_batch else None
    program = torch.export.export(model, (example,), dynamic_shapes=shapes)
    buf = io.BytesIO()
    torch.export.save(program, buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_program(path):
    """The saved ``ExportedProgram``; call ``.module()`` for a callable."""
    return torch.export.load(str(path))
