"""``neurofuzzy export CHECKPOINT [--out DIR]``: write the TorchScript and torch.export predictors again."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="re-export a checkpoint as TorchScript (.ts) and torch.export (.pt2)",
                       description="Rebuild the fuzzy predictor of a run's selected.pt or of any candidate's "
                                   "checkpoints/<name>.result.pt and write predictor.ts and predictor.pt2.")
    p.add_argument("checkpoint", help="selected.pt, or checkpoints/<candidate>.result.pt of a run")
    p.add_argument("--out", default=None, help="output folder (default: beside the checkpoint)")
    p.add_argument("--stem", default="predictor", help="file name stem (default: predictor)")
    p.add_argument("--dataset", default=None, help="the run's dataset.pt, for a candidate checkpoint")
    p.add_argument("--horizon", type=int, default=None, help="rollout steps of the .pt2 program")
    p.set_defaults(func=_export)


def _export(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_folder  # output paths checked before any work
    check_output_folder(args.out or Path(args.checkpoint).resolve().parent, flag="--out" if args.out else None)

    from neurofuzzy.export import save_program, save_torchscript
    from neurofuzzy.pipeline.export import predictor_from_checkpoint

    pred, horizon = predictor_from_checkpoint(args.checkpoint, dataset=args.dataset)
    out = Path(args.out) if args.out else Path(args.checkpoint).resolve().parent
    ts = save_torchscript(pred, out / f"{args.stem}.ts")
    if horizon == 0 and args.horizon is None:  # a physics-structured model: its .pt2 is one step (any horizon)
        pt2 = save_program(pred, out / f"{args.stem}.pt2", method="step")
    else:
        pt2 = save_program(pred, out / f"{args.stem}.pt2", horizon=args.horizon or horizon)
    print(f"wrote {ts} and {pt2} ({pred.rules} rules, {pred.p_dim} fuzzy parameters, Δτ = {pred.dt:g} s)")
    return 0
