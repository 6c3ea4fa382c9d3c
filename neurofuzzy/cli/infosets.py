"""``neurofuzzy infosets DATASET [--method mvee|mintrace] [--eps-add E ...] [--alphas A ...] [--out PATH]``:
compute the information sets of an interval trajectory dataset (eqs. 4-7) and write them beside it."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from neurofuzzy.cli import with_threads_option

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "infosets",
        help="ellipsoidal information sets, J1 and the tube of a trajectory dataset",
        description="Bound the cloud of states at every time step by an ellipsoid (minimum volume or minimum "
                    "trace, eqs. 4-5), compute J1 (eq. 6) and the tube around the nominal trajectory (eq. 7), "
                    "and write them to PATH (default: DATASET's name with .infosets.pt).",
    )
    p.add_argument("dataset", metavar="DATASET", help="dataset file written by `neurofuzzy simulate`")
    p.add_argument("--method", default="mvee", help="ellipsoid method: mvee (default) or mintrace")
    p.add_argument("--eps-add", type=float, nargs="+", metavar="E",
                   help="tube D_add = diag(eps_add): one value or one per state (default: n x the data's "
                        "per-state max squared deviation from the nominal)")
    p.add_argument("--alphas", type=float, nargs="+", metavar="A", help="also the alpha-level fuzzy tube")
    p.add_argument("--tol", type=float, default=None, help="solver tolerance (relative gap)")
    p.add_argument("--out", metavar="PATH", help="information-sets file to write")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--threads", type=int, metavar="N", default=None,
                   help="torch/simulator threads (default: chosen by the size of the work; see "
                        "neurofuzzy.utils.threads)")
    p.set_defaults(func=run)


@with_threads_option
def run(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.out or Path(args.dataset).with_suffix(".infosets.pt"),
                      flag="--out" if args.out else None, example="dataset.infosets.pt")

    from neurofuzzy.data import load_dataset
    from neurofuzzy.infosets import compute_infosets, default_infosets_path, get_ellipsoid_method, save_infosets
    from neurofuzzy.utils import Progress

    from neurofuzzy.cli import launched_by_torchrun

    get_ellipsoid_method(args.method)  # fail early on a bad name
    main_rank = True
    if launched_by_torchrun():  # rank 0 computes from the gathered clouds: the single-process result, exactly
        from neurofuzzy.distributed import distributed_infosets as compute_infosets  # noqa: F811
        from neurofuzzy.distributed import get_context

        main_rank = get_context().is_main
    ds = load_dataset(args.dataset) if main_rank else None
    out = Path(args.out) if args.out else default_infosets_path(args.dataset)
    eps = None
    if args.eps_add is not None:
        eps = args.eps_add[0] if len(args.eps_add) == 1 else args.eps_add
    start = time.perf_counter()
    total = ds.t.shape[0] if ds is not None else 0
    with Progress(total, f"infosets ({args.method})", enabled=not args.quiet and main_rank) as bar:
        res = compute_infosets(ds, method=args.method, eps_add=eps, alphas=args.alphas, tol=args.tol, progress=bar)
    if res is None:  # a rank other than 0
        return 0
    save_infosets(res, out)
    print(f"wrote {out}: {res.summary()} [{time.perf_counter() - start:.1f} s]")
    return 0
