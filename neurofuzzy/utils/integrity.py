"""Content hashes of the files the project writes, and the one checked loader of ``torch.save`` files.

Every dict the project stores with :func:`neurofuzzy.utils.atomic_torch_save` carries, under the key
:data:`HASH_KEY`, the SHA-256 of its content: ``"sha256:<64 hex digits>"``. The hash is taken over a canonical
byte stream of the value, not over the file's bytes (a ``torch.save`` zip holds a random serialisation id, so two
saves of one value differ byte for byte), in a fixed order:

- a dict: its entries sorted by (key type, key), each key then its value; the hash key itself is left out at the
  top level;
- a list or tuple: its length, then its items in order;
- a tensor: dtype, shape, then its elements' bytes in row-major order (contiguous, on the CPU; the bytes are
  hashed in place, without a copy when the tensor is already contiguous on the CPU);
- a str, bytes, int, float (its 8 IEEE bytes, so NaN payloads and −0.0 count), bool, complex, None, torch.dtype,
  torch.device: a type tag, then its value.

Each item is framed by a one-byte type tag and, for variable-length items, its length, so that no two different
values give one stream. A flipped byte inside tensor data, a record, the pickle or the hash itself therefore either
stops ``torch.load`` or changes the recomputed hash: :func:`verify_content_hash` raises :class:`IntegrityError`
naming the file. A flipped byte in bytes that carry no content (the zip's padding, its serialisation id) changes
nothing that is loaded and is not reported.

**Files without a hash** (written before hashes were added) load with an :class:`UnverifiedFileWarning` naming the
file, so existing run folders stay readable; set ``NEUROFUZZY_REQUIRE_HASH=1`` (or pass ``require_hash=True``) to
refuse them instead. A file whose hash record is present but damaged (the key or the value off by a byte) is never
taken for an old file: it is refused as damaged.

:func:`file_digest` hashes a file's raw bytes (for JSON and CSV files, and for recording in ``run.json`` which
files a stage consumed).
"""

from __future__ import annotations

import hashlib
import os
import re
import struct
import warnings
from pathlib import Path
from typing import Any

__all__ = ["HASH_KEY", "HASH_ALGORITHM", "IntegrityError", "UnverifiedFileWarning", "content_hash", "with_content_hash",
           "verify_content_hash", "load_torch_file", "file_digest"]

#: top-level key of a stored dict that holds its content hash
HASH_KEY = "content_hash"
#: the hash function (``hashlib`` name), written as the prefix of the stored digest
HASH_ALGORITHM = "sha256"
_PREFIX = HASH_ALGORITHM + ":"
_DIGEST_LEN = len(_PREFIX) + 64
_REQUIRE_ENV = "NEUROFUZZY_REQUIRE_HASH"


class IntegrityError(ValueError):
    """A stored file whose content does not match the hash written with it (damaged or edited)."""


class UnverifiedFileWarning(UserWarning):
    """A stored file without a content hash (written before hashes were added): loaded unchecked."""


# ---------------------------------------------------------------------------------------------------- hashing
def _frame(h, tag: bytes, payload: bytes) -> None:
    h.update(tag + struct.pack("<Q", len(payload)) + payload)


def _feed_tensor(h, t, where: str) -> None:
    import torch

    if t.layout != torch.strided:
        t = t.to_dense()
    if t.is_quantized:
        raise TypeError(f"cannot hash {where}: a quantized tensor; store its int_repr() and scales instead")
    t = t.detach().resolve_conj().resolve_neg().cpu().contiguous()  # no copy when already so
    _frame(h, b"T", f"{t.dtype}|{tuple(t.shape)}".encode())
    flat = t.reshape(-1)
    if flat.numel():
        h.update(flat.view(torch.uint8).numpy())  # the elements' bytes, hashed in place


def _feed(h, obj: Any, where: str) -> None:
    import torch

    if obj is None:
        h.update(b"N")
    elif isinstance(obj, bool):
        h.update(b"B1" if obj else b"B0")
    elif isinstance(obj, int):
        _frame(h, b"I", str(int(obj)).encode())
    elif isinstance(obj, float):
        h.update(b"F" + struct.pack("<d", obj))
    elif isinstance(obj, complex):
        h.update(b"C" + struct.pack("<dd", obj.real, obj.imag))
    elif isinstance(obj, str):
        _frame(h, b"S", obj.encode("utf-8", "surrogatepass"))
    elif isinstance(obj, (bytes, bytearray)):
        _frame(h, b"Y", bytes(obj))
    elif isinstance(obj, torch.Tensor):
        _feed_tensor(h, obj, where)
    elif isinstance(obj, dict):
        items = sorted(obj.items(), key=lambda kv: (type(kv[0]).__name__, repr(kv[0])))
        _frame(h, b"D", str(len(items)).encode())
        for k, v in items:
            _feed(h, k, where)
            _feed(h, v, f"{where}[{k!r}]")
    elif isinstance(obj, (list, tuple)):  # one tag for both: a pickled tuple may come back as either
        _frame(h, b"L", str(len(obj)).encode())
        for i, v in enumerate(obj):
            _feed(h, v, f"{where}[{i}]")
    elif isinstance(obj, (torch.dtype, torch.device)):
        _frame(h, b"t", f"{type(obj).__name__}:{obj}".encode())
    else:
        raise TypeError(f"cannot hash {where}: a {type(obj).__name__}; store only tensors and plain values "
                        "(dict, list, tuple, str, bytes, int, float, bool, None)")


def content_hash(obj: Any) -> str:
    """``"sha256:<hex>"`` over the canonical byte stream of ``obj`` (see the module docstring); for a dict, the
    entry :data:`HASH_KEY` is left out, so a stored dict's hash can be recomputed from the loaded dict."""
    h = hashlib.new(HASH_ALGORITHM)
    if isinstance(obj, dict) and HASH_KEY in obj:
        obj = {k: v for k, v in obj.items() if k != HASH_KEY}
    _feed(h, obj, "payload")
    return _PREFIX + h.hexdigest()


def with_content_hash(obj: dict) -> dict:
    """A shallow copy of ``obj`` with its content hash under :data:`HASH_KEY` (``obj`` is not changed)."""
    if not isinstance(obj, dict):
        raise TypeError(f"a stored file holds a dict of tensors and plain values (so that it can carry its content "
                        f"hash); got a {type(obj).__name__}: wrap it, e.g. {{'value': obj}}")
    if HASH_KEY in obj:
        raise ValueError(f"the key {HASH_KEY!r} is reserved for the content hash; rename that entry")
    return {**obj, HASH_KEY: content_hash(obj)}


# ---------------------------------------------------------------------------------------------------- checking
def _near(a: str, b: str) -> bool:
    """Same length and at most one character apart (one damaged byte)."""
    return len(a) == len(b) and sum(x != y for x, y in zip(a, b)) <= 1


def _looks_like_digest(v: Any) -> bool:
    if not isinstance(v, str) or len(v) != _DIGEST_LEN:
        return False
    bad = sum(x != y for x, y in zip(v[: len(_PREFIX)], _PREFIX))
    bad += sum(c not in "0123456789abcdef" for c in v[len(_PREFIX):])
    return bad <= 1


def _damaged_record(obj: dict) -> bool:
    """A hash record that a damaged byte has bent out of shape (its key or its value off by one character)."""
    return any((isinstance(k, str) and _near(k, HASH_KEY)) or _looks_like_digest(v) for k, v in obj.items())


def _required(require_hash: bool | None) -> bool:
    if require_hash is not None:
        return require_hash
    return os.environ.get(_REQUIRE_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def _default_advice(what: str) -> str:
    return f"restore the {what} from a copy, or write it again with the neurofuzzy command that made it"


def verify_content_hash(obj: Any, path: str | os.PathLike, *, what: str = "file", format_tag: str | None = None,
                        advice: str | None = None, require_hash: bool | None = None) -> Any:
    """Check a loaded dict against the content hash stored in it; remove the hash entry and return the dict.

    ``what`` names the file kind in messages ("dataset", "information-sets file", ...); ``advice`` is the
    message's last clause (by default: restore it or write it again, never "delete it": the file may be the user's
    input). With ``format_tag``, a dict without a hash whose ``"format"`` entry is not that tag is returned as is,
    for the caller to refuse as foreign with its own message; so are objects other than dicts.

    Raises :class:`IntegrityError` (a ``ValueError``) naming ``path`` when the hash does not match or its record
    is damaged, or when the file has no hash and hashes are required.
    """
    if not isinstance(obj, dict):
        return obj
    advice = advice or _default_advice(what)
    stored = obj.pop(HASH_KEY, None)
    if stored is None:
        if _damaged_record(obj):
            raise IntegrityError(f"{path}: the content hash record of this {what} is damaged — the file was damaged "
                                 f"after it was written; {advice}")
        if format_tag is not None and obj.get("format") != format_tag:
            return obj  # foreign: the caller says so
        msg = (f"{path}: this {what} carries no content hash (written by a neurofuzzy before content hashes were "
               "added)")
        if _required(require_hash):
            raise IntegrityError(f"{msg}, and {_REQUIRE_ENV} is set; {advice}, or unset {_REQUIRE_ENV} to load it "
                                 "unverified")
        warnings.warn(f"{msg}; loaded without an integrity check (write it again to add one)",
                      UnverifiedFileWarning, stacklevel=3)
        return obj
    if not isinstance(stored, str) or not stored.startswith(_PREFIX):
        raise IntegrityError(f"{path}: the content hash record of this {what} is damaged ({str(stored)[:24]!r} is "
                             f"not a {HASH_ALGORITHM} digest); {advice}")
    try:
        actual = content_hash(obj)
    except TypeError as exc:
        raise IntegrityError(f"{path}: the {what} holds a value that neurofuzzy never writes ({exc}); "
                             f"{advice}") from None
    if actual != stored:
        n = len(_PREFIX)
        raise IntegrityError(
            f"{path}: content hash mismatch — the {what} was damaged or edited after it was written (stored "
            f"{stored[n:n + 12]}…, content gives {actual[n:n + 12]}…); {advice}")
    return obj


def load_torch_file(path: str | os.PathLike, *, what: str = "file", format_tag: str | None = None,
                    advice: str | None = None, map_location: Any = "cpu", require_hash: bool | None = None) -> dict:
    """The checked loader of a file written by :func:`neurofuzzy.utils.atomic_torch_save`.

    Reads with ``torch.load(weights_only=True)`` (tensors and plain containers only; no pickled code runs),
    requires a dict (with ``format == format_tag`` when given), verifies its content hash
    (:func:`verify_content_hash`) and returns it without the hash entry.

    Raises ``FileNotFoundError`` / ``IsADirectoryError`` for a wrong path and ``ValueError`` naming the file for
    anything that is not an intact file of this kind (:class:`IntegrityError` when the content was changed).
    """
    import torch

    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder; give the {what}'s file name")
    if not path.is_file():
        raise FileNotFoundError(f"no such {what}: {path}")
    advice = advice or _default_advice(what)
    try:
        obj = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError, RuntimeError, EOFError... for damaged or foreign files
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{path}: not a readable {what} — truncated, damaged or not written by neurofuzzy "
                         f"(weights_only load failed: {first[:160]}); {advice}") from None
    if not isinstance(obj, dict):
        raise ValueError(f"{path}: not a neurofuzzy {what} (a torch file holding a {type(obj).__name__})")
    verify_content_hash(obj, path, what=what, format_tag=format_tag, advice=advice, require_hash=require_hash)
    if format_tag is not None and obj.get("format") != format_tag:
        raise ValueError(f"{path}: not a neurofuzzy {what} (format tag {obj.get('format')!r}, expected "
                         f"{format_tag!r})")
    return obj


def file_digest(path: str | os.PathLike, *, algorithm: str = HASH_ALGORITHM) -> str:
    """``"<algorithm>:<hex>"`` of the file's raw bytes, read in 1 MiB blocks (for run records: which exact files a
    stage consumed). A missing path raises ``FileNotFoundError`` naming it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file to hash: {path}")
    if not re.fullmatch(r"[a-z0-9_]+", algorithm) or algorithm not in hashlib.algorithms_available:
        raise ValueError(f"unknown hash algorithm {algorithm!r}; use 'sha256' or 'blake2b'")
    h = hashlib.new(algorithm)
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return f"{algorithm}:{h.hexdigest()}"
