"""``neurofuzzy export RUN_DIR|selected.pt [--out DIR] [--stem NAME] [--horizon N]``: write the predictors again.

Rebuilds the fuzzy predictor of a run's ``selected.pt`` (every metadata key of the original kept) and writes
``<stem>.ts`` (TorchScript) and ``<stem>.pt2`` (``torch.export``: one model step, or with ``--horizon N`` the
rollout of N steps unrolled), both or neither. Every argument is checked before anything is loaded or written.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="re-export a run's selected model as TorchScript (.ts) and torch.export (.pt2)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", metavar="RUN_DIR|selected.pt", help="a run folder, or its selected.pt")
    p.add_argument("--out", default=None, help="output folder (default: the folder of selected.pt)")
    p.add_argument("--stem", default="predictor", help="file name stem (default: predictor)")
    p.add_argument("--horizon", default=None, metavar="N",
                   help="make the .pt2 the rollout of N >= 1 model steps (default: one model step, any horizon)")
    p.set_defaults(func=_export)


def _horizon(text: str | None) -> int | None:
    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        n = None
    if n is None or n < 1:
        raise ValueError(f"--horizon must be a whole number of model steps >= 1, got {text!r}; leave it out for a "
                         "one-step .pt2 (any horizon)")
    return n


def _checkpoint(text: str) -> Path:
    path = Path(text)
    if path.is_dir():
        if not (path / "selected.pt").is_file():
            raise ValueError(f"{path} is a folder without selected.pt; give a run folder whose export stage ran, "
                             "or its selected.pt")
        return path / "selected.pt"
    if not path.is_file():
        raise ValueError(f"{path} does not exist; give a run folder or its selected.pt")
    return path


def _export(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_folder  # output paths checked before any work

    horizon = _horizon(args.horizon)
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*", args.stem or ""):
        raise ValueError(f"--stem must be a plain file name (letters, digits, _ . -), got {args.stem!r}")
    checkpoint = _checkpoint(args.checkpoint)
    out = Path(args.out) if args.out else checkpoint.resolve().parent
    check_output_folder(out, flag="--out" if args.out else None)

    from neurofuzzy.export import save_predictor
    from neurofuzzy.pipeline.export import predictor_from_checkpoint
    from neurofuzzy.utils.lock import RunFolderLock

    # the run folder is read and the output folder written under their locks: a run still writing either is not
    # exported from or overwritten (one line naming its pid); the same folder is locked once
    folders = list(dict.fromkeys([checkpoint.resolve().parent, out.resolve()]))
    locks = [RunFolderLock(f, command="export") for f in folders]
    try:
        for lock in locks:
            lock.acquire()
        pred, _ = predictor_from_checkpoint(checkpoint)
        method = "step" if horizon is None else "rollout"
        ts, pt2 = save_predictor(pred, out / f"{args.stem}.ts", out / f"{args.stem}.pt2", method=method,
                                 horizon=horizon)
    finally:
        for lock in locks:
            lock.release()
    what = "one model step" if horizon is None else f"a rollout of {horizon} steps"
    print(f"wrote {ts} and {pt2} ({what}; {pred.rules} rules, {pred.p_dim} fuzzy parameters, Δτ = {pred.dt:g} s)")
    return 0
