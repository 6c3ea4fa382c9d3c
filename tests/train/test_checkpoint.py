import os

import pytest
import torch

from neurofuzzy.train import CheckpointError, TrainConfig, load_checkpoint, save_checkpoint


def test_roundtrip_keeps_header_and_payload(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"w": torch.arange(3.0), "epoch": 4, "cfg": {"a": [1, 2]}}, kind="k", fingerprint="abc")
    obj = load_checkpoint(path, kind="k", fingerprint="abc")
    assert obj["format"] == "neurofuzzy.checkpoint" and obj["version"] == 1 and obj["epoch"] == 4
    assert torch.equal(obj["w"], torch.arange(3.0)) and obj["cfg"] == {"a": [1, 2]}


def test_foreign_kind_and_run_are_refused(tmp_path):
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"x": 1}, kind="k", fingerprint="abc")
    with pytest.raises(CheckpointError, match="holds 'k', expected 'other'"):
        load_checkpoint(path, kind="other")
    with pytest.raises(CheckpointError, match="different run"):
        load_checkpoint(path, kind="k", fingerprint="xyz")
    torch.save({"state_dict": {}}, tmp_path / "plain.pt")  # a torch file without our header
    with pytest.raises(CheckpointError, match="not a neurofuzzy checkpoint"):
        load_checkpoint(tmp_path / "plain.pt")


@pytest.mark.parametrize("damage", ["random", "truncated"])
def test_corrupt_files_are_refused(tmp_path, damage):
    path = tmp_path / "c.pt"
    save_checkpoint(path, {"w": torch.randn(100)}, kind="k")
    data = path.read_bytes()
    path.write_bytes(os.urandom(512) if damage == "random" else data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(path, kind="k")


class _Evil:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))  # would create the marker file if unpickled


def test_pickled_code_is_never_executed(tmp_path):
    marker = tmp_path / "executed"
    path = tmp_path / "evil.pt"
    with open(path, "wb") as fh:
        torch.save({"format": "neurofuzzy.checkpoint", "payload": _Evil(str(marker))}, fh)
    with pytest.raises(CheckpointError, match="refusing checkpoint"):
        load_checkpoint(path)
    assert not marker.exists()


def test_train_config_validation():
    with pytest.raises(ValueError, match=r"^train\.lr: expected a number in \(0, inf\], got 0$"):
        TrainConfig(lr=0.0)
    with pytest.raises(ValueError, match=r"^train\.epochs: expected an integer, got float 2\.5$"):
        TrainConfig(epochs=2.5)
    with pytest.raises(ValueError, match=r"^train\.epoch_count: unknown key \(valid keys in train: epochs, lr, "):
        TrainConfig.from_dict({"epoch_count": 3})
    cfg = TrainConfig(epochs=10, lr=1.0, lr_final_ratio=0.1)
    assert cfg.lr_at(0) == pytest.approx(1.0) and cfg.lr_at(10) == pytest.approx(0.1)
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
