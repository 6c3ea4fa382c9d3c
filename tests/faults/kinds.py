"""Every kind of file the project writes that a test can make in milliseconds, with its loader.

``KINDS[name](folder) -> (path, load)``: writes a small file of that kind and returns its path and a loader taking
a path (the project's own loader for that kind).
"""

from pathlib import Path

import torch

from neurofuzzy.data import load_dataset
from neurofuzzy.data.maneuver_set import ManeuverSet, load_maneuver_set
from neurofuzzy.infosets import compute_infosets, load_infosets, save_infosets
from neurofuzzy.train import load_checkpoint, save_checkpoint
from neurofuzzy.utils import atomic_torch_save, load_torch_file
from tests.data.helpers import synthetic_dataset


def dataset(folder: Path):
    return synthetic_dataset(q_points=3, steps=6).save(folder / "dataset.pt"), load_dataset


def infosets(folder: Path):
    ds = synthetic_dataset(q_points=3, steps=6)
    path = save_infosets(compute_infosets(ds), folder / "dataset.infosets.pt")
    return path, load_infosets


def checkpoint(folder: Path):
    gen = torch.Generator().manual_seed(1)
    payload = {"model": {"centers": torch.randn(2, 12, generator=gen), "theta": torch.randn(2, 13, 12, generator=gen)},
               "epoch": 40, "scores": {"epsilon_level": 1.158, "rules": 2}}
    path = save_checkpoint(folder / "checkpoints" / "C2.pt", payload, kind="tms.result", fingerprint="f00d")
    return path, lambda p: load_checkpoint(p, kind="tms.result", fingerprint="f00d")


def maneuver_set(folder: Path):
    gen = torch.Generator().manual_seed(2)
    M, W, T1 = 2, 3, 6
    ms = ManeuverSet(t=torch.linspace(0, 0.5, T1, dtype=torch.float64),
                     states=torch.randn(M, W, T1, 12, generator=gen, dtype=torch.float64),
                     actuators=torch.randn(M, W, T1 - 1, 3, generator=gen, dtype=torch.float64),
                     commands=torch.randn(M, W, T1 - 1, 3, generator=gen, dtype=torch.float64),
                     status=torch.zeros(M, W, dtype=torch.int8), params=torch.randn(W, 2, generator=gen),
                     names=("zigzag_0", "dive_1"), kinds=("zigzag", "dive"),
                     fuzzy={"names": ["z_g", "C_d"], "lower": [0.016, 0.38], "nominal": [0.02, 0.42],
                            "upper": [0.024, 0.46]},
                     vehicle={"name": "remus100"}, maneuvers={"kind": ["zigzag", "dive"]},
                     roles=("nominal", "vertex", "random"), nominal_index=0)
    return ms.save(folder / "train.pt"), load_maneuver_set


def plain(folder: Path):
    obj = {"format": "neurofuzzy.selected", "weights": torch.arange(40, dtype=torch.float32),
           "epsilon_level": 1.158, "rules": 2, "names": ["x", "y"]}
    return atomic_torch_save(obj, folder / "selected.pt"), lambda p: load_torch_file(p, what="selected model")


KINDS = {"dataset": dataset, "infosets": infosets, "checkpoint": checkpoint, "maneuver_set": maneuver_set,
         "plain": plain}


_MADE: dict = {}


def make(kind: str, folder: Path):
    """Write a file of ``kind`` into ``folder`` (made once per test session, then copied: the information sets
    take a second to compute); returns (path, load)."""
    import tempfile

    if kind not in _MADE:
        src = Path(tempfile.mkdtemp(prefix=f"nf-{kind}-"))
        path, load = KINDS[kind](src)
        _MADE[kind] = (path.relative_to(src), path.read_bytes(), load)
    rel, data, load = _MADE[kind]
    path = folder / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path, load
