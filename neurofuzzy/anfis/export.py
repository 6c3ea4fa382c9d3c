"""Export of ANFIS models: TorchScript (``.ts``) and ``torch.export`` programs (``.pt2``), both loadable without
neurofuzzy, written through the project's one writer pair (:func:`neurofuzzy.export.save_torchscript`,
:func:`neurofuzzy.export.save_program`) and read with its one loader (:func:`neurofuzzy.export.load_predictor`).

- :func:`export_torchscript` scripts the model (``torch.jit.script``: ``forward``, ``firing_strengths``,
  ``regressors`` …). The file carries the model's description (:func:`describe`: format, input/output counts and
  names, rule count, dtype, config, anything in ``metadata``) as ``extra/metadata.json`` and as attributes of the
  module: ``input_names``, ``output_names`` (lists of str) and ``metadata_json`` (the description as JSON text), so
  ``m = torch.jit.load(path); m.input_names, m(x)`` works in any process with torch.
- :func:`export_program` traces ``forward`` with ``torch.export`` (dynamic batch dimension) and saves the
  ``ExportedProgram`` with the same description; ``load_predictor(path)`` returns ``(program.module(), metadata)``.

torch 2.13 marks ``torch.jit.script/save/load`` deprecated (DeprecationWarning); we still ship TorchScript (it runs
from C++ and old runtimes), and :func:`neurofuzzy.utils.jit.quiet_jit` silences that warning where we call it.

Shape:
    the exported callables map ``(batch, inputs)`` of the model's dtype to ``(batch, outputs)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import torch

from neurofuzzy.utils.jit import quiet_jit

__all__ = ["script_model", "describe", "export_torchscript", "export_program", "ANFIS_FORMAT"]

#: the ``format`` key of an exported ANFIS model's metadata
ANFIS_FORMAT = "neurofuzzy.anfis"


def _names(given: Optional[Sequence[str]], n: int, prefix: str, what: str) -> List[str]:
    names = [f"{prefix}{i + 1}" for i in range(n)] if given is None else [str(s) for s in given]
    if len(names) != n:
        raise ValueError(f"{what} must name each of the model's {n} {what.split('_')[0]}s, got {len(names)}: {names}")
    return names


def describe(model, *, input_names: Optional[Sequence[str]] = None, output_names: Optional[Sequence[str]] = None,
             metadata: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """The JSON description an exported ANFIS file carries (names default to x1…, y1…; ``metadata`` is merged in
    last and may not set the names twice)."""
    extra = dict(metadata or {})
    for key, given in (("input_names", input_names), ("output_names", output_names)):
        if key in extra and given is not None:
            raise ValueError(f"{key} given both as an argument and in metadata; give it once")
    d: Dict[str, Any] = {"format": ANFIS_FORMAT, "version": 1, "n_inputs": model.n_inputs,
                         "n_outputs": model.n_outputs, "n_rules": model.n_rules,
                         "dtype": str(model.consequent.dtype).replace("torch.", ""),
                         "input_names": _names(extra.pop("input_names", input_names), model.n_inputs, "x",
                                               "input_names"),
                         "output_names": _names(extra.pop("output_names", output_names), model.n_outputs, "y",
                                                "output_names")}
    if hasattr(model, "config"):
        d["config"] = model.config().to_dict()
    d.update(extra)
    return d


def script_model(model, *, requires_grad: bool = False) -> torch.jit.ScriptModule:
    """``torch.jit.script`` of an eval-mode copy of ``model`` (parameters frozen unless ``requires_grad``),
    without the deprecation warning."""
    from neurofuzzy.export.files import frozen_copy

    with quiet_jit():
        return torch.jit.script(frozen_copy(model, requires_grad=requires_grad))


def export_torchscript(model, path, *, input_names: Optional[Sequence[str]] = None,
                       output_names: Optional[Sequence[str]] = None, metadata: Optional[Dict[str, Any]] = None,
                       requires_grad: bool = False) -> Path:
    """Script ``model`` and write it to ``path`` atomically with its description (:func:`describe`) as metadata and
    as the module's ``input_names``/``output_names``/``metadata_json`` attributes; returns the path."""
    from neurofuzzy.export.files import frozen_copy, save_torchscript

    meta = describe(model, input_names=input_names, output_names=output_names, metadata=metadata)
    copy_ = frozen_copy(model, requires_grad=requires_grad)
    copy_.input_names = list(meta["input_names"])  # attributes of the scripted module (List[str])
    copy_.output_names = list(meta["output_names"])
    return save_torchscript(copy_, path, metadata=meta, requires_grad=requires_grad)


def export_program(model, path, example: Optional[torch.Tensor] = None, *, input_names: Optional[Sequence[str]] = None,
                   output_names: Optional[Sequence[str]] = None, metadata: Optional[Dict[str, Any]] = None,
                   requires_grad: bool = False) -> Path:
    """``torch.export`` the ``forward`` of an eval-mode copy of the model (parameters frozen unless
    ``requires_grad``; the batch size dynamic) and save the program to ``path`` (``.pt2``) atomically with its
    description. ``example`` defaults to zeros of shape (2, inputs) in the model's dtype and device."""
    from neurofuzzy.export.files import save_program

    if example is None:
        example = torch.zeros(2, model.n_inputs, dtype=model.consequent.dtype, device=model.consequent.device)
    meta = describe(model, input_names=input_names, output_names=output_names, metadata=metadata)
    return save_program(model, path, (example,), metadata=meta, requires_grad=requires_grad)
