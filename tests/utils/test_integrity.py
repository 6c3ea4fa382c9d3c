"""Content hashes: the documented byte stream (re-typed by hand here), what changes the hash and what does not,
the checked loader and its policy for files without a hash."""

import hashlib
import struct
import warnings

import numpy as np
import pytest
import torch

from neurofuzzy.utils import (IntegrityError, UnverifiedFileWarning, atomic_torch_save, content_hash, file_digest,
                              load_torch_file)
from neurofuzzy.utils.integrity import HASH_KEY


def _framed(tag: bytes, payload: bytes) -> bytes:
    return tag + struct.pack("<Q", len(payload)) + payload


def test_hash_follows_the_documented_stream():
    # {"a": 1, "w": float32 [1, 2]} -> D(2) S(a) I(1) S(w) T(dtype|shape) <bytes>, keys sorted
    stream = (_framed(b"D", b"2") + _framed(b"S", b"a") + _framed(b"I", b"1") + _framed(b"S", b"w")
              + _framed(b"T", b"torch.float32|(2,)") + np.array([1.0, 2.0], dtype="<f4").tobytes())
    expected = "sha256:" + hashlib.sha256(stream).hexdigest()
    assert content_hash({"w": torch.tensor([1.0, 2.0]), "a": 1}) == expected
    assert content_hash(None) == "sha256:" + hashlib.sha256(b"N").hexdigest()
    assert content_hash(0.5) == "sha256:" + hashlib.sha256(b"F" + struct.pack("<d", 0.5)).hexdigest()


def test_what_changes_the_hash():
    base = {"w": torch.arange(6.0).reshape(2, 3), "cfg": {"lr": 0.1, "names": ["x", "y"]}, "n": 3}
    h = content_hash(base)
    assert content_hash({"n": 3, "cfg": {"names": ["x", "y"], "lr": 0.1}, "w": torch.arange(6.0).reshape(2, 3)}) == h
    assert content_hash({**base, "cfg": {"lr": 0.1, "names": ("x", "y")}}) == h  # a tuple may unpickle as a list
    assert content_hash({**base, "w": base["w"].t().contiguous().t()}) == h  # strides are not content
    w = base["w"].clone()
    w.view(torch.int32)[0, 1] ^= 1  # one flipped bit of one float
    changed = [{**base, "w": w}, {**base, "w": base["w"].reshape(3, 2)}, {**base, "w": base["w"].double()},
               {**base, "w": base["w"].view(torch.int32)}, {**base, "n": 4}, {**base, "n": 3.0}, {**base, "n": True},
               {**base, "cfg": {"lr": 0.1, "names": ["x", "z"]}}, {**base, "cfg": {"lr": -0.1, "names": ["x", "y"]}},
               {**base, "extra": None}, {**base, "cfg": {"lr": 0.1, "names": ["xy"]}}]
    assert len({content_hash(c) for c in changed} | {h}) == len(changed) + 1
    assert content_hash(-0.0) != content_hash(0.0)
    assert content_hash(torch.tensor([], dtype=torch.float32)) != content_hash(torch.tensor([], dtype=torch.int32))


def test_round_trip_and_raw_file(tmp_path):
    obj = {"w": torch.randn(4, 3, dtype=torch.float64), "mask": torch.tensor([True, False]),
           "half": torch.ones(3, dtype=torch.bfloat16), "meta": {"dtype": torch.float32, "shape": torch.Size([2])},
           "text": "ε-level", "none": None, "big": 2**70}
    path = atomic_torch_save(obj, tmp_path / "f.pt")
    assert HASH_KEY not in obj  # the caller's dict is not changed
    raw = torch.load(path, weights_only=True)
    assert raw[HASH_KEY] == content_hash(obj) and raw[HASH_KEY].startswith("sha256:")
    back = load_torch_file(path, what="test file")
    assert HASH_KEY not in back and set(back) == set(obj) and torch.equal(back["w"], obj["w"])
    assert back["meta"]["dtype"] == torch.float32 and back["big"] == 2**70


def test_save_refuses_what_it_cannot_hash(tmp_path):
    with pytest.raises(TypeError, match="holds a dict"):
        atomic_torch_save(torch.ones(2), tmp_path / "t.pt")
    with pytest.raises(TypeError, match=r"cannot hash payload\['s'\]: a set"):
        atomic_torch_save({"s": {1, 2}}, tmp_path / "s.pt")
    with pytest.raises(ValueError, match="reserved for the content hash"):
        atomic_torch_save({HASH_KEY: "x"}, tmp_path / "r.pt")
    assert list(tmp_path.iterdir()) == []  # refused before a byte was written


def test_files_without_a_hash(tmp_path, monkeypatch):
    old = tmp_path / "old.pt"
    torch.save({"format": "neurofuzzy.test", "w": torch.ones(2)}, old)
    with pytest.warns(UnverifiedFileWarning, match=r"old\.pt: this file carries no content hash"):
        assert torch.equal(load_torch_file(old, format_tag="neurofuzzy.test")["w"], torch.ones(2))
    with pytest.raises(IntegrityError, match=r"old\.pt: .*no content hash.*NEUROFUZZY_REQUIRE_HASH"):
        load_torch_file(old, require_hash=True)
    monkeypatch.setenv("NEUROFUZZY_REQUIRE_HASH", "1")
    with pytest.raises(IntegrityError, match="no content hash"):
        load_torch_file(old)
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "other", "w": torch.ones(2)}, foreign)  # foreign: named as such, not as unhashed
    with pytest.raises(ValueError, match=r"foreign\.pt: not a neurofuzzy file \(format tag 'other'"):
        load_torch_file(foreign, format_tag="neurofuzzy.test")


@pytest.mark.parametrize("key,value", [("content_hasx", None), (None, "sha256:" + "0" * 63 + "g"),
                                       (None, "sha257:" + "0" * 64)])
def test_a_damaged_hash_record_is_not_taken_for_an_old_file(tmp_path, key, value):
    path = atomic_torch_save({"w": torch.ones(3)}, tmp_path / "f.pt")
    raw = torch.load(path, weights_only=True)
    if key is not None:
        raw[key] = raw.pop(HASH_KEY)
    else:
        raw[HASH_KEY] = value
    torch.save(raw, path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(IntegrityError, match=r"f\.pt: .*(damaged|mismatch)"):
            load_torch_file(path)


def test_file_digest(tmp_path):
    p = tmp_path / "run.json"
    p.write_bytes(b'{"a": 1}\n')
    assert file_digest(p) == "sha256:" + hashlib.sha256(b'{"a": 1}\n').hexdigest()
    assert file_digest(p, algorithm="blake2b") == "blake2b:" + hashlib.blake2b(b'{"a": 1}\n').hexdigest()
    with pytest.raises(FileNotFoundError, match="nope.json"):
        file_digest(tmp_path / "nope.json")
    with pytest.raises(ValueError, match="unknown hash algorithm"):
        file_digest(p, algorithm="crc")
