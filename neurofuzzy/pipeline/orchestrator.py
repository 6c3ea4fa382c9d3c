"""The one orchestrator of ``neurofuzzy run``: the list of stages, run in order in one process or under torchrun.

    result = run_pipeline(RunConfig.from_toml(), "out/run")
    result.selected.name, result.selected.epsilon("test")

Each stage is a module of this package with ``run(ctx, *inputs) -> output`` and ``load(ctx, *inputs) -> output``
(the same output from its files, for ``--resume``); its inputs are the outputs of the stages it names, all typed:

=============  =====================================  ===========================================================
stage          output                                 inputs
=============  =====================================  ===========================================================
simulate       :class:`~.simulate.Datasets`           –
tms            :class:`~neurofuzzy.tms.ModelSpaceResult`  simulate
proximity      :class:`~.proximity.ProximityResult`   simulate, tms
infosets       :class:`~neurofuzzy.tms.InfosetAgreement`  simulate, tms
export         :class:`~.export.ExportedPredictor`    simulate, tms
report         :class:`~.report.Report`               simulate, tms, proximity, infosets, export
=============  =====================================  ===========================================================

A stage marked ``everywhere`` runs on every rank (its work is spread by the executor:
:mod:`neurofuzzy.pipeline.executor`); the others run on rank 0 only. A stage marked ``background`` (infosets and export: ~7 s of
ellipsoids and ~10 s of ``torch.export`` and C compilation on the default run) starts in a forked process as soon
as its inputs exist and runs beside the stages listed before it (after the tms stage: proximity, infosets and
export side by side); at its turn its lines are printed, its output is loaded from the files it wrote and it is
marked done (in one process with a fork start method; under torchrun, or without fork, it runs in turn). Every stage is marked done in ``run.json``
(:class:`~neurofuzzy.pipeline.record.RunRecord`) once its files are written, with the SHA-256 of each of them;
``resume=True`` checks those digests (a file changed since its stage wrote it is named, and the run stops), loads
the finished stages and continues with the first unfinished one.

The folder is locked for the whole run (:class:`~neurofuzzy.utils.lock.RunFolderLock`, held by rank 0): a second
``neurofuzzy run`` or ``export`` on it stops at once with the holder's pid; temporary files that a killed run left
are removed when the lock is taken.
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Callable, Iterator

import torch

from neurofuzzy.pipeline import export, infosets, proximity, report, simulate, tms
from neurofuzzy.pipeline.config import RunConfig
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.executor import LocalExecutor
from neurofuzzy.pipeline.record import RunRecord
from neurofuzzy.tms.selection import CandidateResult
from neurofuzzy.utils import RunFolderLock, file_digest

__all__ = ["Stage", "STAGES", "run_pipeline", "RunResult"]


@dataclass(frozen=True)
class Stage:
    name: str
    module: ModuleType  # with run(ctx, *inputs) and load(ctx, *inputs)
    needs: tuple[str, ...] = ()
    everywhere: bool = False
    files: tuple[str, ...] = ()  # what it writes (RUN_FILES keys; a folder: every .pt file in it)
    # started in a forked process as soon as its inputs exist, beside the stages before it in the list (one
    # process, a fork start method); its output is then its ``load`` from the files it wrote
    background: bool = False


STAGES = (
    Stage("simulate", simulate, (), everywhere=True, files=("train", "holdout_vectors", "validation", "test")),
    Stage("tms", tms, ("simulate",), everywhere=True, files=("checkpoints",)),
    Stage("proximity", proximity, ("simulate", "tms"), files=("proximity",)),
    Stage("infosets", infosets, ("simulate", "tms"), background=True, files=("infosets",)),
    Stage("export", export, ("simulate", "tms"), background=True,
          files=("torchscript", "export", "selected", "compiled", "compiled_source", "compiled_loader")),
    Stage("report", report, ("simulate", "tms", "proximity", "infosets", "export"),
          files=("summary", "report", "table", "fig_complexity", "fig_proximity", "fig_trajectories")),
)


def _written(ctx: RunContext, stage: Stage) -> dict[str, str]:
    """Relative path -> SHA-256 of every file ``stage`` wrote (those that exist: a run with no selected model
    writes no predictor)."""
    paths = []
    for key in stage.files:
        p = ctx.path(key)
        paths += sorted(p.glob("*.pt")) if p.is_dir() else [p] if p.is_file() else []
    return {str(p.relative_to(ctx.out)): file_digest(p) for p in paths}


def _check_written(ctx: RunContext, stage: Stage) -> None:
    """A resumed stage's files are the ones it wrote (their digests in ``run.json``), else a one-line error."""
    recorded = (ctx.record.stages.get(stage.name) or {}).get("files")
    if recorded is None:
        return  # a record written before digests were kept
    for rel, digest in recorded.items():
        path = ctx.out / rel
        if not path.is_file():
            raise ValueError(f"{path}: missing, but the {stage.name} stage wrote it (run.json); restore it, or start "
                             f"a new run in another --out")
        now = file_digest(path)
        if now != digest:
            raise ValueError(f"{path}: changed since the {stage.name} stage wrote it (run.json has {digest[:19]}…, "
                             f"the file is {now[:19]}…); restore it, or start a new run in another --out")


@dataclass(frozen=True, eq=False)
class RunResult:
    """What a run returns (on rank 0; other ranks get None): the scale of complexity, the selection, the summary
    document as written to ``summary.json`` and each stage's wall time."""

    out_dir: Path
    results: tuple[CandidateResult, ...]
    selected: CandidateResult | None
    summary: dict
    seconds: dict[str, float] = field(default_factory=dict)


def run_pipeline(config: RunConfig, out_dir: str | os.PathLike, *, resume: bool = False, progress: bool = True,
                 echo: Callable[[str], None] | None = print, executor: Any = None) -> RunResult | None:
    """Run every stage into ``out_dir`` (see the module docstring). ``executor``: this process by default, or a
    :class:`~neurofuzzy.pipeline.executor.TorchrunExecutor` (``neurofuzzy run`` under torchrun picks it).

    The model-space stages use ``tms.threads`` torch threads (when > 0), restored afterwards; the simulation and
    the information sets choose theirs by the work (:mod:`neurofuzzy.utils.threads`)."""
    executor = executor or LocalExecutor()
    out = Path(out_dir)

    lock = RunFolderLock(out, command="run --resume" if resume else "run")

    def open_record() -> RunRecord:
        lock.acquire()  # refused at once, naming the holder, if another process has the folder
        try:
            lock.remove_stale_temps()  # what a killed run left half-written
            return RunRecord(out, config.fingerprint(), config.to_dict(), resume=resume)
        except BaseException:
            lock.release()
            raise

    try:
        return _locked(config, out, resume, progress, echo, executor, open_record)
    finally:
        lock.release()


def _locked(config, out, resume, progress, echo, executor, open_record) -> RunResult | None:
    record = executor.main(open_record, "opening the run record")
    done = executor.share(None if record is None else sorted(record.stages), "the stages done")
    ctx = RunContext(config=config, out=out, executor=executor, record=record, progress=progress,
                     echo=echo if executor.is_main else None)
    torch.manual_seed(config.tms.seed)
    outputs, seconds = _run_stages(ctx, set(done))
    executor.barrier("end of the run")
    if not executor.is_main:
        return None
    space = outputs["tms"]
    record.mark_times(seconds)
    ctx.say(report.final_line(outputs["report"].document))
    return RunResult(out_dir=out, results=space.results, selected=space.selected,
                     summary=outputs["report"].document, seconds=seconds)


#: stages whose heavy work is a C kernel that picks its threads by the size of the work (its blocks taken in
#: turn by the threads, so a busy core takes fewer); the other stages run on ``tms.threads`` torch threads
_KERNEL_STAGES = ("simulate", "infosets")


@contextlib.contextmanager
def _stage_threads(config: RunConfig, name: str) -> Iterator[None]:
    """``tms.threads`` torch threads for a stage of small batched torch work (one thread is fastest on few cores:
    benchmarks/run.py), restored afterwards; a kernel stage keeps the caller's setting, so that the kernels'
    own choice by the work (:mod:`neurofuzzy.utils.threads`) is not taken for a user's setting of one thread."""
    if name in _KERNEL_STAGES or not config.tms.threads:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(config.tms.threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class _Background:
    """A stage's ``run`` in a forked process (its lines kept for the stage's turn in the output): start it, then
    :meth:`join` for (its lines, its own wall time or its error) once the stages before it are done."""

    def __init__(self, ctx: RunContext, stage: Stage, args: list) -> None:
        import multiprocessing

        self._mp = multiprocessing.get_context("fork")
        self._recv, send = self._mp.Pipe(duplex=False)
        self._proc = self._mp.Process(target=self._child, args=(ctx, stage, args, send), daemon=True)
        self._proc.start()
        send.close()

    @staticmethod
    def _child(ctx: RunContext, stage: Stage, args: list, send: Any) -> None:
        from dataclasses import replace

        from neurofuzzy.utils.threads import set_threads

        # one thread: it shares the cores with the stages beside it, and a forked child must not start an OpenMP
        # team (the parent's, copied by fork, would deadlock it: measured, the infosets stage hung)
        torch.set_num_threads(1)
        set_threads(1)
        lines: list[str] = []
        start = time.perf_counter()
        try:
            with _stage_threads(ctx.config, stage.name):
                stage.module.run(replace(ctx, echo=lines.append), *args)
            send.send(("ok", lines, time.perf_counter() - start))
        except BaseException as exc:  # noqa: BLE001 (every error goes back to the parent, which raises it)
            try:
                send.send(("error", lines, exc))
            except Exception:  # an exception that does not pickle: its type and message
                send.send(("error", lines, RuntimeError(f"{type(exc).__name__}: {exc}")))
        finally:
            send.close()

    def join(self) -> tuple[list[str], float | BaseException]:
        """(the lines it said, its wall time in seconds or the error it raised)."""
        try:
            kind, lines, value = self._recv.recv()
        except EOFError:  # the process died without a word (killed, out of memory)
            self._proc.join()
            return [], RuntimeError(f"the background stage's process ended with exit code {self._proc.exitcode} "
                                    f"before it finished")
        self._proc.join()
        return lines, value


def _can_fork(ctx: RunContext) -> bool:
    import multiprocessing

    return ctx.executor.world_size == 1 and "fork" in multiprocessing.get_all_start_methods()


def _run_stages(ctx: RunContext, done: set[str]) -> tuple[dict[str, Any], dict[str, float]]:
    outputs: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    started: dict[str, _Background] = {}
    for stage in STAGES:
        resumed = stage.name in done
        ctx.say(f"[{stage.name}]" + (" (resumed)" if resumed else "")
                + (f" on {ctx.executor.world_size} ranks" if ctx.executor.world_size > 1 else ""))
        start = time.perf_counter()
        if stage.name in started:  # it ran beside the stages before it: its files are written, load them
            lines, own = started.pop(stage.name).join()
            for line in lines:
                ctx.say(line)
            if isinstance(own, BaseException):
                raise own
            outputs[stage.name] = stage.module.load(ctx, *[outputs[n] for n in stage.needs])
            ctx.record.mark(stage.name, files=_written(ctx, stage))
            seconds[stage.name] = round(own, 2)  # its own wall time, beside the stages it overlapped
            continue
        fn = stage.module.load if resumed else stage.module.run
        args = [outputs[n] for n in stage.needs]
        if resumed:
            ctx.executor.main(lambda stage=stage: _check_written(ctx, stage), f"checking the {stage.name} files")
        if stage.everywhere:
            with _stage_threads(ctx.config, stage.name):
                value = fn(ctx, *args)
            if not resumed:
                ctx.executor.main(lambda stage=stage: ctx.record.mark(stage.name, files=_written(ctx, stage)),
                                  f"recording the {stage.name} stage")
        else:
            def main_only(fn=fn, args=args, stage=stage, resumed=resumed):
                with _stage_threads(ctx.config, stage.name):
                    value = fn(ctx, *args)
                if not resumed:
                    ctx.record.mark(stage.name, files=_written(ctx, stage))
                return value
            value = ctx.executor.main(main_only, f"the {stage.name} stage")
        outputs[stage.name] = value
        seconds[stage.name] = round(time.perf_counter() - start, 2)
        for later in STAGES:  # a background stage whose inputs now exist starts beside the next stages
            if (later.background and later.name not in outputs and later.name not in started
                    and later.name not in done and all(n in outputs for n in later.needs) and _can_fork(ctx)):
                started[later.name] = _Background(ctx, later, [outputs[n] for n in later.needs])
    return outputs, seconds
