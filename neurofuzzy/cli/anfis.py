"""``neurofuzzy anfis fit|predict``: ANFIS on tabular data, MATLAB's convention (the last column is the target).

    neurofuzzy anfis fit TRAIN.csv [--check CHECK.csv] [--mfs K | --rules C --init fcm|subtractive|kmeans]
                         [--mf gbell] [--order 0|1] [--epochs E] [--optimizer hybrid|adam|varpro] [--polish]
                         [--print-rules [--params]] [--fis MODEL.fis] --out MODEL.ts
    neurofuzzy anfis predict MODEL.ts|MODEL.fis X.csv [--out PRED.csv]

``fit`` trains in float64 (hybrid: least squares + MATLAB step-size rule, or ``--optimizer adam|varpro``, optionally
``--polish``-ed by variable projection), restores the best epoch (by the checking error when given), prints
train/check RMSE and NDEI, and writes a float32 TorchScript predictor (B, inputs) -> (B, 1). ``predict`` takes X with the model's input count (or one more column, a target, for
which it also prints the RMSE) and writes one prediction per line. ``--print-rules`` prints the rules as text,
``--params`` (which implies it) each membership function's MATLAB parameters as well; ``--fis`` also writes the
trained model as a MATLAB Fuzzy Logic Toolbox ``.fis`` file, and ``predict`` evaluates a ``.fis`` file (written here
or by MATLAB) as MATLAB's ``evalfis`` does.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["register"]


def _mfs(text: str):
    try:
        parts = [int(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--mfs takes an integer or a comma list like 3,2,2, got {text!r}") from None
    if any(p < 1 for p in parts):
        raise argparse.ArgumentTypeError(f"--mfs entries must be >= 1, got {text!r}")
    return parts[0] if len(parts) == 1 else parts


def register(subparsers) -> None:
    p = subparsers.add_parser("anfis", help="fit / apply ANFIS (Takagi-Sugeno) models to tabular data",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="anfis_command", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    f = sub.add_parser("fit", help="train an ANFIS on TRAIN.csv and write a TorchScript predictor")
    f.add_argument("train", help="training table: inputs..., target (header row allowed)")
    f.add_argument("--check", help="checking table (same columns): best-epoch restore and early stopping")
    g = f.add_mutually_exclusive_group()
    g.add_argument("--mfs", type=_mfs, help="grid partition: MFs per input (K or K1,K2,...); default 2")
    g.add_argument("--rules", type=int, help="clustered rule base with C rules (see --init)")
    f.add_argument("--init", default="fcm", choices=["fcm", "subtractive", "kmeans"], help="clustering (with --rules)")
    f.add_argument("--mf", default="gbell", help="membership family: gbell, gauss, tri, trap, gauss2, ... (default gbell)")
    f.add_argument("--order", type=int, default=1, choices=[0, 1], help="consequent order (default 1)")
    f.add_argument("--epochs", type=int, default=100, help="training epochs (default 100)")
    f.add_argument("--optimizer", default="hybrid", choices=["hybrid", "adam", "varpro"],
                   help="hybrid: least squares + gradient (MATLAB); adam: gradient on everything; varpro: L-BFGS on "
                        "the premises with least-squares consequents (variable projection; --epochs of 20 "
                        "iterations, ends when it stalls)")
    f.add_argument("--polish", action="store_true",
                   help="after --optimizer, polish by variable projection (often lowers the error a lot)")
    f.add_argument("--ridge", type=float, default=0.0, help="ridge λ of the least-squares steps (default 0)")
    f.add_argument("--step-size", type=float, default=0.01, help="hybrid: initial step size (default 0.01)")
    f.add_argument("--lr", type=float, default=0.01, help="adam: learning rate (default 0.01)")
    f.add_argument("--patience", type=int, default=None, help="early stopping after this many epochs without gain")
    f.add_argument("--max-rules", type=int, default=1024, help="refuse grids above this rule count (default 1024)")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--threads", type=int, default=1, help="torch threads (default 1: fastest for small models)")
    f.add_argument("--plot", help="write the membership functions before/after training to this PNG")
    f.add_argument("--print-rules", action="store_true", help="print the rules as text")
    f.add_argument("--params", action="store_true",
                   help="with the rules, print each membership function's parameters (MATLAB's order; implies "
                        "--print-rules)")
    f.add_argument("--fis", help="also write the trained model as a MATLAB .fis file (Sugeno, float64 parameters)")
    f.add_argument("--out", required=True, help="output TorchScript file (MODEL.ts)")
    f.set_defaults(func=_fit)

    q = sub.add_parser("predict", help="apply a TorchScript ANFIS predictor to X.csv")
    q.add_argument("model", help="MODEL.ts written by 'neurofuzzy anfis fit', or a MATLAB Sugeno .fis file")
    q.add_argument("data", help="inputs (or inputs + target last); header row allowed")
    q.add_argument("--out", help="write predictions here (default: stdout)")
    q.set_defaults(func=_predict)


def _fit(args) -> int:
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.plot, flag="--plot", example="memberships.png")
    check_output_file(args.out, example="model.ts")
    check_output_file(args.fis, flag="--fis", example="model.fis")

    import copy

    import torch

    from neurofuzzy.anfis import (ANFIS, export_torchscript, membership_table, ndei, plot_memberships, read_table,
                                  rmse, rules_to_text, train_gradient, train_hybrid, train_varpro, write_fis)

    if args.epochs < 1:
        raise ValueError(f"--epochs must be at least 1, got {args.epochs}")
    if args.threads:
        torch.set_num_threads(args.threads)
    train = read_table(args.train, min_columns=2, what="training data")
    check = read_table(args.check, columns=train.data.shape[1], what="checking data") if args.check else None
    xt, yt = torch.from_numpy(train.inputs), torch.from_numpy(train.target)
    xc, yc = (torch.from_numpy(check.inputs), torch.from_numpy(check.target)) if check else (None, None)
    if args.rules is not None:
        model = ANFIS.from_clusters(xt, args.rules, mf=args.mf, order=args.order, init=args.init, seed=args.seed,
                                    dtype=torch.float64)
    else:
        model = ANFIS.from_grid(xt, args.mfs or 2, mf=args.mf, order=args.order, max_rules=args.max_rules,
                                dtype=torch.float64)
    before = copy.deepcopy(model)
    if args.ridge < 0:
        raise ValueError(f"--ridge must be >= 0, got {args.ridge}")
    common = dict(x_check=xc, y_check=yc, epochs=args.epochs, patience=args.patience, ridge=args.ridge)
    if args.optimizer == "hybrid":
        result = train_hybrid(model, xt, yt, step_size=args.step_size, **common)
    elif args.optimizer == "varpro":
        result = train_varpro(model, xt, yt, **common)
    else:
        result = train_gradient(model, xt, yt, lr=args.lr, lse_init=True, seed=args.seed, **common)
    if args.polish:
        first = result
        # at least train_varpro's own default of 50 epochs: it stops by itself once it stalls
        result = train_varpro(model, xt, yt, **dict(common, epochs=max(args.epochs, 50)))
        print(f"{args.optimizer}: best epoch {first.best_epoch + 1} of {first.epochs} ({first.seconds:.2f} s), "
              f"train RMSE {first.train_rmse[first.best_epoch]:.6g}; then variable projection:")
    cfg = model.config()
    part = "x".join(map(str, cfg.mfs_per_input)) if cfg.partition == "grid" else f"{args.init} clusters"
    print(f"anfis: {model.n_rules} rules ({part}, {cfg.mf}, order {cfg.order}), {model.num_parameters()} parameters, "
          f"{len(xt)} training rows" + (f", {len(xc)} checking rows" if check else "")
          + f"; best epoch {result.best_epoch + 1} of {result.epochs} ({result.seconds:.2f} s)")
    with torch.no_grad():
        print(f"train RMSE {rmse(model(xt), yt):.6g}  NDEI {ndei(model(xt), yt):.6g}")
        if check:
            print(f"check RMSE {rmse(model(xc), yc):.6g}  NDEI {ndei(model(xc), yc):.6g}")
    if args.print_rules or args.params:
        print(rules_to_text(model, input_names=train.names[:-1], output_names=train.names[-1:]))
    if args.params:
        print("membership functions:")
        print(membership_table(model, input_names=train.names[:-1]))
    if args.fis:
        ranges = [(float(c.min()), float(c.max())) for c in torch.cat([xt, yt.reshape(len(yt), -1)], 1).T]
        fis_path = write_fis(model, args.fis, input_names=train.names[:-1], output_names=train.names[-1:],
                             input_ranges=ranges[:-1], output_ranges=ranges[-1:])  # MATLAB's anfis: the data's ranges
        print(f"wrote {fis_path}")
    if args.plot:
        plot_memberships(model, args.plot, data=xt, before=before, input_names=train.names[:-1],
                         title="membership functions (dashed: before training)")
    out = export_torchscript(model.to(torch.float32), args.out, input_names=train.names[:-1],
                             output_names=train.names[-1:])
    print(f"wrote {out}")
    return 0


def _predict(args) -> int:
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.out, example="pred.csv")

    import numpy as np
    import torch

    from neurofuzzy.anfis import evaluate, read_fis, read_table, rmse
    from neurofuzzy.export import load_predictor

    if Path(args.model).suffix.lower() == ".fis":
        fis = read_fis(args.model, as_fis=True)
        module, meta = (lambda x: evaluate(fis, x)), {"n_inputs": fis.n_inputs, "dtype": "float64"}
    else:
        module, meta = load_predictor(args.model)
    n_in = meta.get("n_inputs")
    if n_in is None:
        raise ValueError(f"{args.model}: no neurofuzzy description inside; was it written by 'neurofuzzy anfis fit'?")
    table = read_table(args.data, what="input data")
    cols = table.data.shape[1]
    if cols not in (n_in, n_in + 1):
        raise ValueError(f"{args.data} has {cols} column(s); the model takes {n_in} input(s) "
                         f"(or {n_in + 1} columns with the target last)")
    x = torch.from_numpy(np.ascontiguousarray(table.data[:, :n_in])).to(getattr(torch, meta.get("dtype", "float32")))
    with torch.no_grad():
        y = module(x)
    lines = "\n".join(",".join(f"{v:.9g}" for v in row) for row in y.double().tolist()) + "\n"
    if args.out:
        Path(args.out).write_text(lines)
    else:
        sys.stdout.write(lines)
    if cols == n_in + 1:
        target = torch.from_numpy(table.data[:, n_in:])
        print(f"RMSE {rmse(y.double(), target):.6g} against the last column", file=sys.stderr if not args.out else sys.stdout)
    return 0
