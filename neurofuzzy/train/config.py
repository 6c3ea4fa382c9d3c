"""Settings of the plain-torch training loop (optimiser, schedule, clipping, checkpoint cadence).

A frozen dataclass that validates itself and round-trips through a plain dict (and so through TOML).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from neurofuzzy.utils.validate import integer, keys, real, table

__all__ = ["TrainConfig"]


@dataclass(frozen=True)
class TrainConfig:
    """How one model is trained.

    The learning rate follows a cosine from ``lr`` to ``lr * lr_final_ratio`` over ``epochs``:
    lr(e) = lr_f + ½ (lr − lr_f)(1 + cos(π e / epochs)). It is a pure function of the epoch, so a resumed run
    needs no scheduler state.
    """

    epochs: int = 120
    lr: float = 1e-2
    lr_final_ratio: float = 0.1
    weight_decay: float = 0.0
    grad_clip: float = 1.0  # max global gradient norm; 0 disables clipping
    batch_size: int = 64  # trajectories per optimiser step
    checkpoint_every: int = 10  # epochs between training-state checkpoints
    seed: int = 0

    def __post_init__(self) -> None:
        for name, lo in (("epochs", 1), ("batch_size", 1), ("checkpoint_every", 1), ("seed", 0)):
            integer(getattr(self, name), f"train.{name}", low=lo)
        real(self.lr, "train.lr", low=0.0, low_open=True)
        for name in ("lr_final_ratio", "weight_decay", "grad_clip"):
            real(getattr(self, name), f"train.{name}", low=0.0)

    def lr_at(self, epoch: int) -> float:
        lr_f = self.lr * self.lr_final_ratio
        return lr_f + 0.5 * (self.lr - lr_f) * (1.0 + math.cos(math.pi * min(epoch, self.epochs) / self.epochs))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "TrainConfig":
        keys(table(data, "train"), [f.name for f in fields(cls)], "train")
        return cls(**dict(data))

