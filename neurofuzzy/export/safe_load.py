"""Loading an exported predictor file (``.ts`` or ``.pt2``) with its content hash checked and no unpickling of code.

This module needs only torch and the standard library (it imports nothing from neurofuzzy), so that a machine
without neurofuzzy can copy it and call ``load(path)``; :func:`neurofuzzy.export.load_predictor` is the same
function with torch's TorchScript deprecation warning silenced.

**The content hash.** Both kinds of file are zip archives. The project adds one entry, ``<root>/extra/`` +
:data:`HASH_FILE`, holding ``sha256:<hex>`` of every other entry: for each entry in name order, its name, a zero
byte, its length as 8 little-endian bytes and its bytes (``<root>/.data/serialization_id``, an identifier torch
writes afresh on every save, is left out). A flipped byte anywhere in tensor data, code or metadata changes the
hash (or breaks the zip's CRC-32), and :func:`load` refuses the file naming it. The hash detects damage and
editing by tools that do not know it; it is no signature (whoever edits a file can recompute it), which is why
the second check below does not rely on it.

**What is checked before torch sees a ``.pt2``** (torch 2.13's ``torch.export.load`` unpickles with full pickle
in several places: a weight or constant marked ``use_pickle``, an "opaque" constant, the legacy ``weights/model.pt``
file and the sample inputs when their ``weights_only`` load fails, and the pre-2.8 archive layout it falls back to
after any RuntimeError; ``sympy.sympify`` evaluates every symbolic-shape expression of the program, and
``ExportedProgram.module()`` executes the program's guard strings as Python): every entry must be one of the
layout torch writes for tensors (``data/weights/weight_<n>``, ``data/constants/tensor_<n>``, their JSON configs
with ``use_pickle`` false), the program JSON, the sample inputs (which must load with ``weights_only=True``) and
``extra/`` files; in the program JSON every symbolic expression must be a plain integer expression over shape
symbols, every guard a comparison of input sizes, every graph target a ``torch.ops`` / ``_operator`` / ``math``
name and every parameter or buffer name a dotted identifier. Anything else is refused with one line; then
``torch.export.load`` runs on the checked bytes (not on the file again). A ``.ts`` is read by TorchScript's own
unpickler, which builds only tensors, TorchScript classes and plain values.

Shape:
    whatever the exported module maps; see its ``metadata``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import zipfile
from pathlib import Path
from typing import Any, Dict, Tuple

__all__ = ["load", "read_metadata", "content_hash", "read_entries", "check_content_hash", "check_program_entries", "HASH_FILE",
           "METADATA_FILE", "REEXPORT_HINT"]

#: the content-hash entry, inside the archive's ``extra/`` folder
HASH_FILE = "neurofuzzy.sha256"
#: the metadata JSON entry, inside the archive's ``extra/`` folder (both kinds of file)
METADATA_FILE = "metadata.json"
#: what a user does with a damaged file
REEXPORT_HINT = "re-export it with `neurofuzzy export RUN_DIR`"
_VOLATILE = (".data/serialization_id",)  # rewritten by torch on every save: not content


def content_hash(entries: Dict[str, bytes]) -> str:
    """``sha256:<hex>`` of the entries (name -> bytes, names relative to the archive root), the hash entry and
    torch's serialization id left out (see the module docstring)."""
    h = hashlib.sha256()
    for name in sorted(entries):
        if name in _VOLATILE or name == "extra/" + HASH_FILE:
            continue
        data = entries[name]
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little"))
        h.update(data)
    return "sha256:" + h.hexdigest()


def read_entries(path: str | os.PathLike, data: bytes | None = None) -> Tuple[bytes, str, Dict[str, bytes]]:
    """(the file's bytes, its archive root folder, {entry name relative to the root: bytes}); a file that is not a
    one-folder zip archive, or whose CRC-32 fails, raises ``ValueError`` naming it."""
    path = Path(path)
    if data is None:
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such predictor file")
        data = path.read_bytes()
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            names = z.namelist()
            roots = {n.split("/", 1)[0] for n in names}
            if len(roots) != 1 or any("/" not in n for n in names):
                raise ValueError(f"{path}: not an exported predictor (a zip archive of one folder)")
            root = roots.pop()
            entries = {n.split("/", 1)[1]: z.read(n) for n in names}
    except zipfile.BadZipFile as exc:
        if "CRC" in str(exc) or "Bad magic" in str(exc):
            raise ValueError(f"{path}: content hash mismatch (file damaged or edited); {REEXPORT_HINT}") from None
        raise ValueError(f"{path}: not an exported predictor (not a zip archive: {exc})") from None
    except (EOFError, OSError) as exc:
        raise ValueError(f"{path}: not an exported predictor (truncated or unreadable: {exc})") from None
    return data, root, entries


def check_content_hash(path: str | os.PathLike, entries: Dict[str, bytes], *, require: bool = True) -> bool:
    """True when the stored hash matches; ``ValueError`` naming the file when it does not, or when there is none
    and ``require`` (False: a file without a hash passes unverified and the result is False)."""
    stored = entries.get("extra/" + HASH_FILE)
    if stored is None:
        if require:
            raise ValueError(f"{path}: no content hash (not written by neurofuzzy, or by a version before hashes); "
                             f"{REEXPORT_HINT}, or pass require_hash=False to load it unverified")
        return False
    if stored.decode("ascii", "replace").strip() != content_hash(entries):
        raise ValueError(f"{path}: content hash mismatch (file damaged or edited); {REEXPORT_HINT}")
    return True


# --------------------------------------------------------------------------------------------- .pt2 checks
_ALLOWED = [re.compile(p) for p in (
    r"archive_format", r"archive_version", r"byteorder", r"\.data/version", r"\.data/serialization_id",
    r"models/[A-Za-z0-9_]+\.json", r"data/weights/[A-Za-z0-9_]+_weights_config\.json", r"data/weights/weight_\d+",
    r"data/constants/[A-Za-z0-9_]+_constants_config\.json", r"data/constants/tensor_\d+",
    r"data/sample_inputs/[A-Za-z0-9_]+\.pt", r"extra/[A-Za-z0-9_.\-]+")]
_FQN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*")
_TARGET = re.compile(r"(torch\.ops\.[A-Za-z0-9_]+\.[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)?|_operator\.[a-z_]+|math\.[a-z_]+|"
                     r"torch\.sym_[a-z_]+)")
_SYMBOL_DECL = re.compile(r"Symbol\('[a-z]+\d+'(, (positive|integer|real|finite)=(True|False))*\)")
_SYMPY_NAMES = {"FloorDiv", "ModularIndexing", "Where", "PythonMod", "Mod", "CleanDiv", "CeilToInt", "FloorToInt",
                "CeilDiv", "Max", "Min", "Abs", "Eq", "Ne", "Ge", "Gt", "Le", "Lt", "And", "Or", "Not", "True",
                "False", "oo", "Integer", "Rational", "Add", "Mul", "Pow", "IntTrueDiv", "TruncToInt"}
_EXPR_TOKEN = re.compile(r"\s+|\d+|[A-Za-z][A-Za-z0-9]*|\*\*|//|[-+*/%(),<>=!]=?|=")
_GUARD_TOKEN = re.compile(r"\s+|L\['[A-Za-z_][A-Za-z0-9_]*'\]|\.(size|stride|storage_offset|dim)\(\)|\[\d+\]|\d+|"
                          r"==|!=|<=|>=|<|>|\+|-|\*|//|%|\(|\)|\band\b|\bor\b|\bnot\b")


def _only_tokens(text: str, token: "re.Pattern[str]") -> bool:
    pos = 0
    while pos < len(text):
        m = token.match(text, pos)
        if m is None or m.end() == pos:
            return False
        pos = m.end()
    return True


def _plain_expression(text: str) -> bool:
    """An integer expression over shape symbols (s0, u3 ...) and sympy's arithmetic names, nothing callable else."""
    text = _SYMBOL_DECL.sub("s0", text)
    if not _only_tokens(text, _EXPR_TOKEN):
        return False
    names = re.findall(r"[A-Za-z][A-Za-z0-9]*", text)
    return all(re.fullmatch(r"[a-z]+\d+", n) or n in _SYMPY_NAMES for n in names)


def _check_program_json(path, name: str, program: Any) -> None:
    def bad(what: str, value: Any) -> ValueError:
        return ValueError(f"{path}: refused, {name} holds {what} {str(value)[:80]!r} that torch would execute or "
                          f"unpickle; only programs of plain tensor operations load safely")

    def walk(o: Any, key: str) -> None:
        if isinstance(o, dict):
            for k, v in o.items():
                if key == "range_constraints" and not _plain_expression(str(k)):
                    raise bad("the symbol", k)
                walk(v, k)
        elif isinstance(o, list):
            for v in o:
                walk(v, key)
        elif isinstance(o, str):
            if key == "expr_str" and not _plain_expression(o):
                raise bad("the symbolic expression", o)
            if key == "guards_code" and not _only_tokens(o, _GUARD_TOKEN):
                raise bad("the guard", o)
            if key == "target" and not _TARGET.fullmatch(o):
                raise bad("the graph target", o)
            if key in ("parameter_name", "buffer_name", "tensor_constant_name", "fqn") and o and not _FQN.fullmatch(o):
                raise bad("the attribute name", o)
            if key in ("custom_obj_name", "class_fqn"):
                raise bad("the custom object", o)

    walk(program, "")


def check_program_entries(path: str | os.PathLike, entries: Dict[str, bytes]) -> None:
    """Refuse (``ValueError``, one line) a ``.pt2`` archive that ``torch.export.load`` could not load without
    executing code from it (see the module docstring)."""
    import torch

    for name in entries:
        if not any(p.fullmatch(name) for p in _ALLOWED):
            raise ValueError(f"{path}: refused, entry {name!r} is not one of the tensor, program and metadata files "
                             "a torch.export archive needs (torch would unpickle or run it)")
    if entries.get("archive_format", b"").strip() != b"pt2" or not any(n.startswith("models/") for n in entries):
        raise ValueError(f"{path}: not a torch.export program (no archive_format 'pt2' or no models/*.json)")
    for name, data in entries.items():
        if name.endswith("_config.json"):
            try:
                config = json.loads(data)["config"]
            except (ValueError, KeyError, TypeError):
                raise ValueError(f"{path}: refused, {name} is not a tensor config") from None
            for fqn, meta in config.items():
                if not _FQN.fullmatch(str(fqn)) or not isinstance(meta, dict) or meta.get("use_pickle") is not False \
                        or not re.fullmatch(r"(weight|tensor)_\d+", str(meta.get("path_name", ""))):
                    raise ValueError(f"{path}: refused, {name} stores {fqn!r} as a pickle or custom object; only raw "
                                     "tensors load without unpickling")
        elif name.startswith("models/"):
            try:
                program = json.loads(data)
            except ValueError:
                raise ValueError(f"{path}: refused, {name} is not JSON") from None
            _check_program_json(path, name, program)
        elif name.startswith("data/sample_inputs/"):
            try:
                torch.load(io.BytesIO(data), weights_only=True)
            except Exception as exc:  # any failure would make torch retry with full unpickling
                raise ValueError(f"{path}: refused, {name} does not load with weights_only=True "
                                 f"({type(exc).__name__}); torch would unpickle it in full") from None


# --------------------------------------------------------------------------------------------- loading
def _metadata(path, entries: Dict[str, bytes]) -> Dict[str, Any]:
    raw = entries.get("extra/" + METADATA_FILE)
    if raw is None:
        return {}
    try:
        meta = json.loads(raw)
    except ValueError:
        raise ValueError(f"{path}: its {METADATA_FILE} is not JSON; {REEXPORT_HINT}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: its {METADATA_FILE} is not a JSON object; {REEXPORT_HINT}")
    return meta


def read_metadata(path: str | os.PathLike, *, require_hash: bool = True) -> Dict[str, Any]:
    """The metadata of an exported ``.ts`` or ``.pt2`` without loading its program (a ``.pt2`` of the
    physics-structured model takes seconds to load): the content hash checked as :func:`load` checks it, then the
    archive's ``extra/metadata.json`` ({} when there is none). A ``.ts`` whose metadata lives only in the module's
    ``metadata_json`` attribute is loaded to read it."""
    path = Path(path)
    if path.suffix.lower() not in (".ts", ".pt2"):
        raise ValueError(f"{path}: unknown predictor file kind {path.suffix!r}; expected .ts (TorchScript) or .pt2 "
                         "(torch.export)")
    _, _, entries = read_entries(path)
    check_content_hash(path, entries, require=require_hash)
    meta = _metadata(path, entries)
    if not meta and path.suffix.lower() == ".ts":
        return load(path, require_hash=require_hash)[1]
    return meta


def load(path: str | os.PathLike, *, map_location: Any = None, require_hash: bool = True) -> Tuple[Any, Dict[str, Any]]:
    """``(module, metadata)`` of an exported ``.ts`` (a TorchScript module) or ``.pt2`` (``program.module()``, a
    callable ``torch.fx.GraphModule``), the content hash checked (a file without one is refused unless
    ``require_hash=False``) and a ``.pt2`` checked as the module docstring says. ``metadata`` is the archive's
    ``extra/metadata.json`` ({} when there is none). Errors: ``ValueError`` naming the file, one line."""
    import torch

    path = Path(path)
    kind = path.suffix.lower()
    if kind not in (".ts", ".pt2"):
        raise ValueError(f"{path}: unknown predictor file kind {path.suffix!r}; expected .ts (TorchScript) or .pt2 "
                         "(torch.export)")
    data, _, entries = read_entries(path)
    check_content_hash(path, entries, require=require_hash)
    meta = _metadata(path, entries)
    if kind == ".ts":
        try:
            module = torch.jit.load(io.BytesIO(data), map_location=map_location)
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"{path}: not a TorchScript file ({(str(exc).splitlines() or [repr(exc)])[0]})") from None
        if not meta and hasattr(module, "metadata_json"):
            meta = json.loads(module.metadata_json)
        return module, meta
    check_program_entries(path, entries)
    try:
        program = torch.export.load(io.BytesIO(data))
    except Exception as exc:  # torch raises several types for a foreign or truncated archive
        raise ValueError(f"{path}: not a torch.export program ({type(exc).__name__}: "
                         f"{(str(exc).splitlines() or [''])[0][:120]})") from None
    return program.module(), meta
