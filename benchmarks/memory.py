"""Peak memory and time of ``neurofuzzy simulate`` then ``neurofuzzy infosets`` on Q = 10^4 (or 10^5) x 60 s.

    python benchmarks/memory.py                  # a 10-point grid over 4 coefficients (Q = 11^4 = 14,641: the
                                                 # sampler adds the nominal to an even count), 60 s at h = 0.02 s
    python benchmarks/memory.py --points 17      # Q = 17^4 = 83,521; --points 18: Q = 19^4 = 130,321
    python benchmarks/memory.py --record-step 0  # store every step (what the data stage did before record_step)

Each command runs in its own process under ``/usr/bin/time -v`` (GNU time), which reports the peak resident set
size ("Maximum resident set size") and the wall time; both are printed per command with the machine's load. The
dataset stores one state every ``--record-step`` seconds (default 0.5 s: the ellipsoids' and the models' times),
so ``infosets`` bounds T = 121 clouds of Q points. The files go to a temporary folder (``--keep DIR`` keeps them).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import load_line  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

CONFIG = """
description = "benchmark: REMUS 100, a {p}-point grid over 4 fuzzy coefficients (Q = {q}), turn_dive, 60 s"
[vehicle]
preset = "remus100"
[fuzzy]
B = {{ spread = 0.01 }}
z_g = [0.016, 0.02, 0.024]
C_d = {{ spread = 0.15 }}
CL_delta_s = {{ spread = 0.1 }}
[sampling]
method = "grid"
points = {p}
max_size = 1000000
[maneuver]
name = "turn_dive"
[simulation]
duration = 60.0
step = 0.02
method = "rk4"
{record}
[simulation.x0]
z = 10.0
u = 1.3
"""


def timed_command(argv: list[str]) -> tuple[float, float, str]:
    """Run ``argv`` under GNU time: (peak RSS in GiB, wall seconds, the command's last output line)."""
    proc = subprocess.run(["/usr/bin/time", "-v", *argv], cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", proc.stderr).group(1)
    parts = [float(x) for x in wall.split(":")]
    seconds = sum(x * 60 ** (len(parts) - 1 - i) for i, x in enumerate(parts))
    last = (proc.stdout.strip().splitlines() or [""])[-1]
    return rss_kb / 2**20, seconds, last


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=10, help="grid points per coefficient (Q = points^4)")
    ap.add_argument("--record-step", type=float, default=0.5, help="seconds between stored states (0: every step)")
    ap.add_argument("--method", default="mvee", help="ellipsoid method of neurofuzzy infosets")
    ap.add_argument("--keep", metavar="DIR", help="write the files here and keep them")
    args = ap.parse_args(argv)
    if shutil.which("/usr/bin/time") is None:
        raise SystemExit("needs GNU time at /usr/bin/time (apt-get install time)")
    q = args.points ** 4  # (the grid sampler adds the nominal value to an even count: Q = (points + 1)^4 then)
    record = "" if args.record_step <= 0 else f"record_step = {args.record_step}"
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="nf_memory_"))
    folder.mkdir(parents=True, exist_ok=True)
    try:
        cfg = folder / "job.toml"
        cfg.write_text(CONFIG.format(p=args.points, q=q, record=record))
        data = folder / "dataset.pt"
        print(f"# {args.points}-point grid over 4 coefficients, 60 s at h = 0.02 s (3000 RK4 steps), stored every "
              f"{args.record_step if args.record_step > 0 else 0.02} s; {load_line()}", flush=True)
        for name, cmd in (("simulate", ["simulate", str(cfg), "--out", str(data), "--quiet"]),
                          ("infosets", ["infosets", str(data), "--method", args.method, "--quiet"])):
            rss, wall, last = timed_command([sys.executable, "-m", "neurofuzzy", *cmd])
            print(f"neurofuzzy {name:<9} peak RSS {rss:6.2f} GiB  wall {wall:7.1f} s   | {last}", flush=True)
        print(f"# after: {load_line()}")
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
