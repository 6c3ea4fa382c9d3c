"""The Takagi–Sugeno rollout of this checkout against the same model class at another git revision, in one process.

    python benchmarks/ts_versions.py out/run --against 7dbef7a          # B = 33, 256, 13 alternated calls each
    python benchmarks/ts_versions.py out/run --against HEAD~2 --sizes 1 33 256 --calls 21

Where two versions differ by less than a shared machine's drift over minutes, timing them in separate runs
cannot tell them apart. Here both live in one process: the revision's ``neurofuzzy/tms/takagi_sugeno.py``
(``git show REV:...``, imported from a temporary folder beside this checkout's package) and this checkout's, each
candidate's checkpoint loaded into both, both scripted, on one thread; then their 600-step rollouts alternate,
``--calls`` each after two warm-up calls, and the median of each is compared. The largest difference of their
trajectories is printed beside (rounding, where the revision changed the order of operations).

The maneuver: constant commands from rest at the cruise speed, the same for every candidate and both versions.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_line, ts_candidates, ts_inputs  # noqa: E402

F64 = torch.float64
STEPS = 600
SOURCE = "neurofuzzy/tms/takagi_sugeno.py"


def _module_at(rev: str, folder: Path):
    """The model module as it was at ``rev``, imported under another name."""
    root = Path(__file__).resolve().parent.parent
    text = subprocess.run(["git", "show", f"{rev}:{SOURCE}"], cwd=root, check=True, capture_output=True,
                          text=True).stdout
    path = folder / "takagi_sugeno_at_revision.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("takagi_sugeno_at_revision", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # TorchScript resolves the class through its module
    spec.loader.exec_module(mod)
    return mod


def _scripted(mod, payload):
    sd = payload["state_dict"]
    model = mod.TakagiSugenoModel(mod.TakagiSugenoConfig.from_dict(payload["model_config"]), dtype=sd["theta"].dtype)
    model.load_state_dict(sd)
    return torch.jit.script(model.eval())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a run's folder (summary.json, checkpoints/)")
    ap.add_argument("--against", required=True, help="the git revision to compare with")
    ap.add_argument("--sizes", type=int, nargs="+", default=[33, 256])
    ap.add_argument("--calls", type=int, default=13)
    args = ap.parse_args(argv)
    from neurofuzzy.tms import takagi_sugeno as current
    from neurofuzzy.train import load_checkpoint

    torch.set_num_threads(1)
    names = ts_candidates(args.run)
    if not names:
        print(f"{args.run}: no Takagi-Sugeno candidate in summary.json", file=sys.stderr)
        return 2
    print(load_line())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        other = _module_at(args.against, Path(tmp))
        for name, ckpt in names:
            payload = load_checkpoint(args.run / "checkpoints" / f"{ckpt}.pt")["model"]
            then, now = _scripted(other, payload), _scripted(current, payload)
            for b in args.sizes:
                x0, u, p = ts_inputs(now, b, STEPS)
                times = {"then": [], "now": []}
                with torch.no_grad():
                    for m in (then, now):
                        m.rollout(x0, u, p)
                        m.rollout(x0, u, p)
                    diff = (then.rollout(x0, u, p) - now.rollout(x0, u, p)).abs().max().item()
                    for _ in range(args.calls):
                        for key, m in (("then", then), ("now", now)):
                            t = time.perf_counter()
                            m.rollout(x0, u, p)
                            times[key].append(time.perf_counter() - t)
                t_then, t_now = statistics.median(times["then"]), statistics.median(times["now"])
                rows.append((name, b, t_then, t_now, diff))
                print(f"{name}, B = {b}: {args.against} {1e3 * t_then:.1f} ms, this checkout {1e3 * t_now:.1f} ms "
                      f"({t_now / t_then:.3f}x); largest difference {diff:.2g}", flush=True)
    print(load_line())
    print(f"\n| candidate | B | {args.against}: ms | this checkout: ms | ratio | largest difference |")
    print("|---|---|---|---|---|---|")
    for name, b, t_then, t_now, diff in rows:
        print(f"| {name} | {b} | {1e3 * t_then:.1f} | {1e3 * t_now:.1f} | {t_now / t_then:.3f} | {diff:.2g} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
