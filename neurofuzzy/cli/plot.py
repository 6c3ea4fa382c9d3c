"""``neurofuzzy plot DATASET [--infosets PATH] --out PNG``: draw position, depth and angles against time with the
ellipsoid bounds and the tube, and 2-D projections of the information sets."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plot",
        help="plot a dataset's trajectories with their ellipsoid bounds and tube (PNG)",
        description="Draw x, y, z and the Euler angles against time with the projection of each ellipsoid "
                    "(center +/- sqrt(D_ii)) and the tube of eq. 7, plus x-y and x-z projections of the ellipsoids.",
    )
    p.add_argument("dataset", metavar="DATASET", help="dataset file written by `neurofuzzy simulate`")
    p.add_argument("--infosets", metavar="PATH", help="information sets (default: beside DATASET; computed with "
                                                        "mvee if that file does not exist)")
    p.add_argument("--out", required=True, metavar="PNG", help="image to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from neurofuzzy.utils.paths import check_output_file  # output paths checked before any work
    check_output_file(args.out, example="tube.png")

    from neurofuzzy.cli import CLIError
    from neurofuzzy.data import load_dataset
    from neurofuzzy.infosets import compute_infosets, default_infosets_path, load_infosets
    from neurofuzzy.infosets.plot import plot_tube

    if not str(args.out).lower().endswith(".png"):
        raise CLIError(f"--out must name a .png file; got {args.out}")
    ds = load_dataset(args.dataset)
    path = Path(args.infosets) if args.infosets else default_infosets_path(args.dataset)
    if path.is_file():
        res = load_infosets(path)
    elif args.infosets:
        raise FileNotFoundError(f"no such information-sets file: {path}")
    else:
        res = compute_infosets(ds)
    ok = ds.status == 0
    if res.ellipsoids.center.shape != ds.states[ok].shape[1:]:
        raise CLIError(f"{path} does not match {args.dataset}: ellipsoids {tuple(res.ellipsoids.center.shape)} vs "
                       f"states {tuple(ds.states[ok].shape[1:])}")
    out = plot_tube(args.out, ds.t, ds.states[ok], res.ellipsoids, state_names=ds.state_names, axis=res.tube.axis,
                    eps_add=res.tube.eps_add, title=f"{Path(args.dataset).name}: {res.summary()}")
    print(f"wrote {out}")
    return 0
