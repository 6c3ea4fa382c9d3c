"""What the torchrun tests launch (and run once without torchrun as the single-process reference).

    python tests/distributed/job.py CONFIG OUT [--resume]
    torchrun --nproc-per-node 2 ... tests/distributed/job.py CONFIG OUT [--resume]

:func:`neurofuzzy.pipeline.run_pipeline` with the executor of the environment (the same call ``neurofuzzy run``
makes), into OUT.

Fault injection (tests only): with ``NF_TEST_DIE_RANK=r`` and ``NF_TEST_DIE_WHEN=GLOB``, rank r calls
``os._exit(1)`` as soon as a file matching GLOB appears in ``OUT/checkpoints`` (a watcher thread), i.e. mid-run;
with ``NF_TEST_HANG_RANK=r`` rank r joins the process group, then sleeps instead of reaching any collective.
"""

import os
import sys
import threading
import time
from pathlib import Path

import torch

torch.set_num_threads(1)


def _fault(out: Path) -> None:
    rank, when = os.environ.get("NF_TEST_DIE_RANK"), os.environ.get("NF_TEST_DIE_WHEN")
    if rank is None or when is None or os.environ.get("RANK", "0") != rank:
        return

    def watch():
        while not list((out / "checkpoints").glob(when)):
            time.sleep(0.02)
        print(f"rank {rank}: injected fault, exiting", file=sys.stderr, flush=True)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def main() -> int:
    from neurofuzzy.distributed import shutdown
    from neurofuzzy.pipeline import RunConfig, run_pipeline
    from neurofuzzy.pipeline.executor import executor_from_environment

    if os.environ.get("NF_TEST_TRACE_EXIT"):
        import faulthandler

        faulthandler.enable()  # a C++ abort then prints the Python frames it happened under
    config, out = sys.argv[1], Path(sys.argv[2])
    resume = "--resume" in sys.argv[3:]
    _fault(out)
    cfg = RunConfig.from_toml(config)
    executor = executor_from_environment()
    if os.environ.get("NF_TEST_HANG_RANK") == os.environ.get("RANK", "0"):
        time.sleep(3600)  # a stuck rank (in the group, never at a collective): the others must time out
    ok = False
    try:
        run_pipeline(cfg, out, resume=resume, progress=False, echo=print, executor=executor)
        ok = True
    finally:
        shutdown(sync=ok)
        if os.environ.get("NF_TEST_TRACE_EXIT"):
            print(f"rank {os.environ.get('RANK', '0')}: left the process group", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
