"""Training machinery that knows no model: the loop, its config, checkpoints and TensorBoard logging.

``neurofuzzy.tms`` uses its checkpoints and TensorBoard logger for the candidates of the target model space.
"""

from neurofuzzy.train.checkpoint import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION, CheckpointError, load_checkpoint,
                                         save_checkpoint)
from neurofuzzy.train.config import TrainConfig
from neurofuzzy.train.logging import TensorBoardLogger
from neurofuzzy.train.loop import LoopState, NonFiniteLossError, make_optimizer, train_loop

__all__ = ["TrainConfig", "train_loop", "NonFiniteLossError", "TensorBoardLogger", "save_checkpoint", "load_checkpoint",
           "CheckpointError"]
