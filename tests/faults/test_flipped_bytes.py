"""One flipped byte in a file the project wrote is detected, with a message naming the file.

Each kind of file (dataset, information sets, training checkpoint, maneuver set, plain ``atomic_torch_save``) gets
a flipped byte in the middle of every tensor record, and a sample of 400 positions flipped in turn (every byte of
the file with ``-m slow``): each flip either makes the loader raise ``ValueError`` naming
the file, or loads a value equal to the original (bytes that carry no content: zip padding, the serialisation id).
Nothing loads a different value, and nothing is taken for an old file without a hash.
"""

import random
import struct
import warnings
import zipfile

import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.utils import UnverifiedFileWarning
from tests.faults.kinds import KINDS, make


_KNOWN: dict = {}  # kinds with a known gap (none: file_format.py's damaged end record is now one line)


def record_spans(path):
    """{record name: (start, end)} of each stored record's bytes in the file (torch zips are uncompressed)."""
    spans = {}
    with zipfile.ZipFile(path) as z, open(path, "rb") as fh:
        for info in z.infolist():
            fh.seek(info.header_offset)
            head = fh.read(30)
            name_len, extra_len = struct.unpack("<HH", head[26:30])
            start = info.header_offset + 30 + name_len + extra_len
            spans[info.filename.split("/", 1)[1]] = (start, start + info.compress_size)
    return spans


def flipped(data: bytes, i: int) -> bytes:
    return data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:]


def same(a, b) -> bool:
    """Equal values, by an independent comparison (not the content hash)."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape and \
            bool(torch.equal(a, b) or (a.is_floating_point() and torch.equal(a.isnan(), b.isnan())
                                       and torch.equal(a.nan_to_num(), b.nan_to_num())))
    if hasattr(a, "__dataclass_fields__"):
        return type(a) is type(b) and all(same(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dict__") and not isinstance(a, type):
        return type(a) is type(b) and same(vars(a), vars(b))
    return type(a) is type(b) and (a == b or (a != a and b != b))


def outcome(path, load, original):
    """"detected" (ValueError naming the file), "harmless" (the same value) or a description of the failure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnverifiedFileWarning)
        try:
            value = load(path)
        except ValueError as exc:
            return "detected" if str(path) in str(exc) else f"unnamed: {exc}"
        except UnverifiedFileWarning as exc:
            return f"taken for an old file: {exc}"
    return "harmless" if same(original, value) else "SILENTLY DIFFERENT"


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_flipped_byte_in_each_tensor_record(tmp_path, kind):
    path, load = make(kind, tmp_path)
    original, data = load(path), path.read_bytes()
    tensors = {name: span for name, span in record_spans(path).items() if name.startswith("data/")}
    assert tensors
    for name, (a, b) in tensors.items():
        path.write_bytes(flipped(data, (a + b) // 2))
        with pytest.raises(ValueError, match=rf"{path}: content hash mismatch — the .* was damaged or edited after "
                                             r"it was written"):
            load(path)
    path.write_bytes(data)
    assert same(original, load(path))


@pytest.mark.parametrize("kind,every", [(k, False) for k in sorted(KINDS)]
                         + [pytest.param(k, True, marks=[pytest.mark.slow] + _KNOWN.get(k, [])) for k in sorted(KINDS)])
def test_every_flip_is_detected_or_harmless(tmp_path, kind, every):
    path, load = make(kind, tmp_path)
    original, data = load(path), path.read_bytes()
    spans = record_spans(path)
    tensor_bytes = {i for name, (a, b) in spans.items() if name.startswith("data/") for i in range(a, b)}
    if every:
        positions = range(len(data))  # every byte (slow: 2-4 ms a flip)
    else:  # a sample: 200 anywhere, 150 in the pickle, 50 in tensor data
        rng = random.Random(kind)
        positions = sorted(set(rng.sample(range(len(data)), 200)) | set(rng.sample(range(*spans["data.pkl"]), 150))
                           | set(rng.sample(sorted(tensor_bytes), 50)))
    seen = {}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Detected pickle protocol")  # a flipped protocol byte
        for i in positions:
            path.write_bytes(flipped(data, i))
            seen.setdefault(outcome(path, load, original), []).append(i)
    bad = {k: v[:5] for k, v in seen.items() if k not in ("detected", "harmless")}
    assert not bad, bad
    # the rest: zip padding, the serialisation id, and storage bytes outside every view (the information sets'
    # axis is a view into the dataset's whole states storage, which torch.save writes out in full)
    assert len(seen["detected"]) > 0.5 * len(positions)


def test_a_damaged_dataset_is_named_at_the_command_line(tmp_path, capsys):
    path, _ = make("dataset", tmp_path)
    a, b = record_spans(path)["data/1"]  # the states
    path.write_bytes(flipped(path.read_bytes(), (a + b) // 2))
    out = tmp_path / "i.pt"
    assert main(["infosets", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{path}: content hash mismatch — the dataset was damaged" in err
    assert "restore it from a copy or simulate it again" in err and "delete" not in err and not out.exists()
