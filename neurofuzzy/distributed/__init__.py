"""Past one process: the process group of a ``torchrun`` launch, sharding and fail-loud collectives.

    torchrun --nproc-per-node K -m neurofuzzy run CONFIG --out DIR       # the whole pipeline (one orchestrator:
                                                                          # neurofuzzy.pipeline, TorchrunExecutor)
    torchrun --nproc-per-node K -m neurofuzzy simulate|infosets ...      # one dataset, its ellipsoids

- :func:`is_distributed` / :func:`init_distributed`: the process group from torchrun's variables (gloo on CPU,
  NCCL with CUDA), timeouts, errors on one rank raised on all (``context``); :func:`gather_objects`,
  :func:`broadcast_object`, :func:`on_rank0`, :func:`agree`, :func:`barrier`;
- :func:`shard_bounds` / :func:`shard_sizes`: contiguous shards (``shard``), :func:`gather_rows` (``gather``);
- :func:`distributed_simulate_dataset`: rows of S_p sharded, gathered on rank 0 into the single-process dataset;
- :func:`distributed_infosets`: the gathered clouds, ellipsoids on rank 0: exact (``infosets``).

Results do not depend on the number of ranks; in one plain process every function is its single-process twin.
"""

from neurofuzzy.distributed.context import (DistContext, DistributedError, agree, barrier, broadcast_object,
                                            gather_objects, get_context, init_distributed, is_distributed, on_rank0,
                                            shutdown)
from neurofuzzy.distributed.gather import gather_rows
from neurofuzzy.distributed.infosets import distributed_infosets, distributed_infosets_from_arrays
from neurofuzzy.distributed.shard import shard_bounds, shard_sizes
from neurofuzzy.distributed.simulate import distributed_simulate_dataset

__all__ = [
    "is_distributed", "init_distributed", "get_context", "shutdown", "DistContext", "DistributedError",
    "barrier", "broadcast_object", "gather_objects", "on_rank0", "agree", "shard_bounds", "shard_sizes",
    "distributed_simulate_dataset", "distributed_infosets",
]
