"""Writing and reading exported files: one pair of writers and one loader for every producer.

- :func:`save_torchscript` (``.ts``): ``torch.jit.script`` of an eval-mode, parameter-frozen copy of any scriptable
  module (a :class:`~neurofuzzy.export.FuzzyPredictor`, an :class:`~neurofuzzy.anfis.ANFIS` model); a submodule
  with ``prepare_script()`` runs it first (a physics-structured model swaps its Python right-hand side for a
  trace). Loads with ``torch.jit.load`` in plain torch and ``torch::jit::load`` in libtorch C++.
- :func:`save_program` (``.pt2``): ``torch.export`` of the module, dynamic in the batch size. For a predictor,
  either the rollout for a fixed horizon (``method="rollout"``: the loop unrolled; ``torch.export`` cannot keep a
  loop over a dynamic length) or one model step (``method="step"``: the caller loops, any horizon; what a
  physics-structured model ships, whose unrolled rollout would be hundreds of thousands of nodes).
- :func:`load_predictor`: ``(module, metadata)`` for both kinds and both producers, the content hash checked and a
  ``.pt2`` checked for anything torch would unpickle or execute (:mod:`neurofuzzy.export.safe_load`).

Every file carries ``extra/metadata.json`` (the module's metadata: a predictor's :meth:`FuzzyPredictor.metadata`,
an ANFIS model's description, plus ``export_method``/``export_horizon`` for a ``.pt2``) and ``extra/`` +
:data:`~neurofuzzy.export.safe_load.HASH_FILE`, the SHA-256 of every other entry. A module without a
``metadata_json`` attribute gets one in its ``.ts``, so ``torch.jit.load(path).metadata_json`` always describes
the file. Files are written atomically (temporary file, then rename).

This module imports only torch and :mod:`neurofuzzy.utils`, so that every stage (the ANFIS library included) can
write through it.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import zipfile
from pathlib import Path
from typing import Any, Dict, Iterator, Optional, Sequence, Tuple

import torch

from neurofuzzy.export.safe_load import HASH_FILE, METADATA_FILE, content_hash, load, read_entries
from neurofuzzy.utils import atomic_write_bytes
from neurofuzzy.utils.jit import quiet_jit

__all__ = ["save_torchscript", "save_program", "save_predictor", "load_predictor", "torchscript_bytes", "program_bytes",
           "frozen_copy", "hashed_archive", "StepProgram", "FILE_KEYS"]

#: metadata keys that describe a file rather than the model (added by :func:`save_program`)
FILE_KEYS = ("export_method", "export_horizon")


def frozen_copy(module: torch.nn.Module, *, requires_grad: bool = False, for_script: bool = True
                ) -> torch.nn.Module:
    """An eval-mode deep copy, parameters frozen unless ``requires_grad`` (a predictor's outputs then carry no
    autograd graph); ``for_script``: every submodule that defines ``prepare_script()`` has run it (a trace at one
    batch size, which ``torch.export`` must not see: it would fix the batch size)."""
    module = copy.deepcopy(module).eval()
    if not requires_grad:
        module.requires_grad_(False)
    _compact_tensors(module)
    for sub in module.modules() if for_script else ():
        hook = getattr(sub, "prepare_script", None)
        if callable(hook):
            hook()
    return module


def _compact_tensors(module: torch.nn.Module) -> None:
    """Give every parameter and buffer its own contiguous storage: a strided view of a larger tensor would be
    saved with its whole base (and torch.export's packager warns about it)."""
    for sub in module.modules():
        for store in (sub._parameters, sub._buffers):
            for name, t in store.items():
                if t is None or (t.is_contiguous() and t.untyped_storage().nbytes() == t.numel() * t.element_size()):
                    continue
                own = t.detach().clone(memory_format=torch.contiguous_format)
                store[name] = torch.nn.Parameter(own, t.requires_grad) if isinstance(t, torch.nn.Parameter) else own


@contextlib.contextmanager
def _no_stack_traces() -> Iterator[None]:
    """torch.export without a Python stack trace per graph node (symbolising them took ~40% of the export of a
    model step here; the program and its numbers are the same)."""
    before = torch.fx.config.do_not_emit_stack_traces
    torch.fx.config.do_not_emit_stack_traces = True
    try:
        yield
    finally:
        torch.fx.config.do_not_emit_stack_traces = before


def hashed_archive(data: bytes) -> bytes:
    """The zip archive ``data`` (one written by torch) with the content-hash entry appended (existing entries and
    their alignment untouched)."""
    _, root, entries = read_entries("<archive>", data)
    buf = io.BytesIO(data)
    with zipfile.ZipFile(buf, "a", compression=zipfile.ZIP_STORED) as z:
        z.writestr(f"{root}/extra/{HASH_FILE}", content_hash(entries))
    return buf.getvalue()


def _metadata_of(module: torch.nn.Module, metadata: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    """``metadata``, else the module's own (``metadata()``, or its ``metadata_json`` text), else {}."""
    if metadata is not None:
        return dict(metadata)
    own = getattr(module, "metadata", None)
    if callable(own):
        return dict(own())
    text = getattr(module, "metadata_json", None)
    return json.loads(text) if isinstance(text, str) else {}


def save_torchscript(module: torch.nn.Module, path: str | os.PathLike, *,
                     metadata: Optional[Dict[str, Any]] = None, requires_grad: bool = False) -> Path:
    """Script a frozen copy of ``module`` (:func:`frozen_copy`) and write it atomically to ``path`` with its
    metadata (``metadata``, else the module's own) and content hash; returns the path."""
    return atomic_write_bytes(path, torchscript_bytes(module, metadata=metadata, requires_grad=requires_grad))


def torchscript_bytes(module: torch.nn.Module, *, metadata: Optional[Dict[str, Any]] = None,
                      requires_grad: bool = False) -> bytes:
    """What :func:`save_torchscript` writes."""
    meta = _metadata_of(module, metadata)
    copy_ = frozen_copy(module, requires_grad=requires_grad)
    if not isinstance(getattr(copy_, "metadata_json", None), str):
        copy_.metadata_json = json.dumps(meta, sort_keys=True)  # an attribute of the scripted module
    buf = io.BytesIO()
    with quiet_jit():
        torch.jit.save(torch.jit.script(copy_), buf, _extra_files={METADATA_FILE: json.dumps(meta, sort_keys=True)})
    return hashed_archive(buf.getvalue())


class StepProgram(torch.nn.Module):
    """``forward(x, u, p) = predictor.step(x, u, p)``: one model step, what ``save_program(method="step")`` exports."""

    def __init__(self, predictor: torch.nn.Module) -> None:
        super().__init__()
        self.predictor = predictor

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.predictor.step(x, u, p)


def save_program(module: torch.nn.Module, path: str | os.PathLike, args: Optional[Sequence[torch.Tensor]] = None,
                 *, method: str = "rollout", horizon: Optional[int] = None,
                 metadata: Optional[Dict[str, Any]] = None, requires_grad: bool = False) -> Path:
    """``torch.export`` a frozen copy of ``module`` for example inputs ``args`` (batch first; the batch size is
    dynamic) and write the program atomically to ``path`` with its metadata and content hash; returns the path.

    A predictor (a module with ``program_inputs``, e.g. :class:`~neurofuzzy.export.FuzzyPredictor`) needs no
    ``args``: ``method="rollout"`` exports its rollout for ``horizon`` steps, ``method="step"`` one model step
    (any horizon; the caller loops). The metadata gains ``export_method`` and ``export_horizon`` (None for a
    step)."""
    return atomic_write_bytes(path, program_bytes(module, args, method=method, horizon=horizon, metadata=metadata,
                                                  requires_grad=requires_grad))


def program_bytes(module: torch.nn.Module, args: Optional[Sequence[torch.Tensor]] = None, *,
                  method: str = "rollout", horizon: Optional[int] = None,
                  metadata: Optional[Dict[str, Any]] = None, requires_grad: bool = False) -> bytes:
    """What :func:`save_program` writes."""
    meta = _metadata_of(module, metadata)
    frozen = frozen_copy(module, requires_grad=requires_grad, for_script=False)
    if args is None:
        if not callable(getattr(module, "program_inputs", None)):
            raise TypeError(f"save_program: give example inputs args for a {type(module).__name__} (only a "
                            "predictor with program_inputs() supplies its own)")
        frozen, args = _predictor_program(frozen, method, horizon)
        meta.update(export_method=method, export_horizon=int(horizon) if method == "rollout" else None)
    elif horizon is not None or method != "rollout":
        raise TypeError("save_program: method and horizon apply to a predictor, not with explicit args")
    args = tuple(args)
    batch = torch.export.Dim("batch", min=1)
    with _no_stack_traces():
        program = torch.export.export(frozen, args, dynamic_shapes=tuple({0: batch} for _ in args))
    buf = io.BytesIO()
    torch.export.save(program, buf, extra_files={METADATA_FILE: json.dumps(meta, sort_keys=True)})
    return hashed_archive(buf.getvalue())


def save_predictor(predictor: torch.nn.Module, ts_path: str | os.PathLike, pt2_path: str | os.PathLike, *,
                   method: str = "step", horizon: Optional[int] = None) -> Tuple[Path, Path]:
    """Write a predictor's ``.ts`` and ``.pt2`` (:func:`save_torchscript`, :func:`save_program` with ``method`` and
    ``horizon``), both or neither: both files are built in memory first, and when the second write fails the
    first file is put back as it was (or removed when there was none). Returns the two paths."""
    ts_data = torchscript_bytes(predictor)
    pt2_data = program_bytes(predictor, method=method, horizon=horizon)
    ts_path, pt2_path = Path(ts_path), Path(pt2_path)
    before = ts_path.read_bytes() if ts_path.is_file() else None
    atomic_write_bytes(ts_path, ts_data)
    try:
        atomic_write_bytes(pt2_path, pt2_data)
    except BaseException:
        if before is None:
            ts_path.unlink(missing_ok=True)
        else:
            atomic_write_bytes(ts_path, before)
        raise
    return ts_path, pt2_path


def _predictor_program(predictor: torch.nn.Module, method: str, horizon: Optional[int]
                       ) -> Tuple[torch.nn.Module, Tuple[torch.Tensor, ...]]:
    if method not in ("rollout", "step"):
        raise ValueError(f"method must be 'rollout' or 'step', got {method!r}")
    if method == "rollout" and (isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1):
        raise ValueError(f"a rollout program needs horizon >= 1 model steps, got {horizon!r}")
    if method == "step" and horizon is not None:
        raise ValueError(f"a step program takes no horizon (it is one model step; the caller loops), got {horizon}")
    args = predictor.program_inputs(method, horizon or 1)
    return (StepProgram(predictor) if method == "step" else predictor), args


def load_predictor(path: str | os.PathLike, *, map_location: Any = None, require_hash: bool = True,
                   warm_up: bool = True) -> Tuple[Any, Dict[str, Any]]:
    """``(module, metadata)`` of a ``.ts`` (TorchScript module) or ``.pt2`` (``program.module()``) written by
    :func:`save_torchscript` / :func:`save_program`: the content hash verified, nothing unpickled in full
    (see :func:`neurofuzzy.export.safe_load.load`, which this is with the TorchScript warning silenced).

    ``warm_up``: a TorchScript predictor's first calls run TorchScript's profiling executor, which is slow on a
    long rollout (3.8 s instead of 1.3 s for 600 steps of the physics-structured model); two rollouts of 2 steps
    for one vehicle (0.35 s) take that cost here, so the first real call runs at full speed."""
    with quiet_jit():
        module, meta = load(path, map_location=map_location, require_hash=require_hash)
    if warm_up and isinstance(module, torch.jit.ScriptModule) and hasattr(module, "rollout") \
            and hasattr(module, "fuzzy_nominal"):
        _warm_up(module)
    return module, meta


def _warm_up(m: torch.jit.ScriptModule) -> None:
    """Two 2-step rollouts of one vehicle at p0 (moving at 1 m/s when there is a state ``u``), results dropped."""
    nominal = m.fuzzy_nominal
    names = list(m.state_names)
    x = torch.zeros(1, len(names), dtype=nominal.dtype, device=nominal.device)
    if "u" in names:
        x[:, names.index("u")] = 1.0
    u = torch.zeros(1, 2, len(m.control_names), dtype=nominal.dtype, device=nominal.device)
    with torch.no_grad():
        for _ in range(2):
            m.rollout(x, u, nominal.reshape(1, -1))
