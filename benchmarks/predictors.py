"""The exported predictors of a run against the simulator they stand in for: a 60 s maneuver, the same vehicles.

    python benchmarks/predictors.py out/run              # every candidate, B = 1, 33, 256, median of 3
    python benchmarks/predictors.py out/run --load       # the same with one core kept busy by another process
    python benchmarks/predictors.py out/run --quick      # 100 steps, 1 repeat (a smoke test)
    python benchmarks/predictors.py out/run --rounds 3   # the whole comparison 3 times: medians and ranges

For every candidate of the run (``summary.json``), its model is rebuilt from its checkpoint and wrapped as the run
wraps the selected one (:class:`neurofuzzy.export.FuzzyPredictor` with the selected predictor's metadata), written
as TorchScript, and **loaded and timed in a separate Python process in which neurofuzzy cannot be imported** (what a
user who has only the ``.ts`` file runs), on one torch thread: ``rollout(x0, u, p)`` of the maneuver's 600 model
steps for B vehicles, after two warm-up calls, the median of ``--repeats`` calls.

The baseline, timed in this process on the same B vehicles (parameter vectors drawn from the fuzzy support), the
same x(0) and the same commands (held over each Δτ): ``neurofuzzy.dynamics.simulate`` as a user calls it (its C
kernel, RK4 at the run's simulation step, threads chosen by the work), and the same with ``threads=1``, in each
round ``--repeats`` times before the predictors are timed and as many times after: a round's baseline is the median
of its calls (a shared machine's speed drifts over the minutes the predictors take). Ratios are predictor ÷ simulator
(default call) in the same run; < 1 means the predictor is cheaper.

Where the run wrote a compiled predictor (``summary.json`` ``predictor.compiled``: a selected physics-structured
model without rules), it is timed the same way, loaded by its own standalone loader (``predictor_compiled_loader.py``)
on one thread and on the loader's default threads.

Also timed for the selected predictor (the shipped ``predictor.ts``): its ``alpha_tube`` of one α level (the
α-cut's corners and centre, 2^n_p + 1 rollouts) for one maneuver against simulating those vehicles, and
``neurofuzzy predict`` of one 60 s maneuver with ``--alpha 0,1`` (the whole command, process start included).

The maneuver is the run's first open-loop test maneuver (its commands, its x(0)). The load average is printed
before and after: other jobs share the machine; repeat before trusting a difference of less than ~30 %.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import busy_core, load_line, timed  # noqa: E402

F64 = torch.float64
SIZES = (1, 33, 256)

# Run in a fresh interpreter: neurofuzzy blocked from import, one thread; times every predictor at every B.
_TIMER = r'''
import importlib.abc, json, statistics, sys, time
class _Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "neurofuzzy" or name.startswith("neurofuzzy."):
            raise ImportError("neurofuzzy is blocked in this process")
sys.meta_path.insert(0, _Block())
import torch
torch.set_num_threads(1)
spec = json.load(open(sys.argv[1]))
inputs = torch.load(spec["inputs"], weights_only=True)
def median_time(fn, warmup):
    with torch.no_grad():
        for _ in range(warmup):
            fn()
        ts = []
        for _ in range(spec["repeats"]):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return statistics.median(ts)
out = {}
for name, path in spec["predictors"].items():
    m = torch.jit.load(path)
    dtype = m.fuzzy_nominal.dtype
    row = {}
    for b in spec["sizes"]:
        x0, u, p = (inputs[k][:b].to(dtype) for k in ("x0", "u", "p"))
        row[str(b)] = median_time(lambda: m.rollout(x0, u, p), 2)
    if spec["tube"] == name:
        x0, u = inputs["x0"][:1].to(dtype), inputs["u"][:1].to(dtype)
        alphas = torch.tensor([0.0], dtype=dtype)
        row["alpha_tube"] = median_time(lambda: m.alpha_tube(x0, u, alphas), 1)
    out[name] = row
    print(name, {k: round(v * 1e3, 2) for k, v in row.items()}, "ms", flush=True)
for name, (lib, loader) in spec["compiled"].items():  # the compiled predictor, by its own standalone loader
    import importlib.util
    mod_spec = importlib.util.spec_from_file_location("compiled_loader", loader)
    mod = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(mod)
    row = {}
    for threads in (1, None):
        c = mod.load_compiled_predictor(lib, threads=threads)
        for b in spec["sizes"]:
            x0, u, p = (inputs[k][:b].double() for k in ("x0", "u", "p"))
            row[f"{b}" if threads == 1 else f"{b}_default_threads"] = median_time(lambda: c.rollout(x0, u, p), 2)
    out[name] = row
    print(name, {k: round(v * 1e3, 2) for k, v in row.items()}, "ms", flush=True)
json.dump(out, open(spec["result"], "w"))
'''


def _maneuver(run: Path, steps: int):
    """(x0 (12,), model-grid commands (steps, 3), the split's ManeuverSet and maneuver index) of the first open-loop
    test maneuver."""
    from neurofuzzy.data.maneuver_set import load_maneuver_set
    from neurofuzzy.dynamics.library import ManeuverBatch

    ms = load_maneuver_set(run / "test.pt")
    summary = json.loads((run / "summary.json").read_text())
    dt = float(summary["dt"])
    batch = ManeuverBatch.from_dict(ms.maneuvers) if getattr(ms, "maneuvers", None) else None
    m = next((i for i in range(ms.n_maneuvers) if batch is None or not batch.closed_loop[i]), 0)
    _, states, commands = ms.on_model_grid(dt, field="commands")  # (maneuver, vector, time, ·)
    x0 = states[m, 0, 0, :12].to(F64)
    u = commands[m, 0, :steps].to(F64)
    return x0, u, dt, ms.names[m]


def _vehicles(run: Path, n: int, seed: int = 0):
    """n parameter vectors drawn uniformly from the fuzzy support (the training split's range of p)."""
    from neurofuzzy.data.maneuver_set import load_maneuver_set

    train = load_maneuver_set(run / "train.pt")
    p = train.params.to(F64)
    lo, hi = p.amin(0), p.amax(0)
    g = torch.Generator().manual_seed(seed)
    return lo + (hi - lo) * torch.rand(n, lo.numel(), generator=g, dtype=F64), list(train.fuzzy["names"])


def _export_all(run: Path, folder: Path) -> tuple[dict[str, str], str]:
    """Every candidate's predictor written to ``folder`` as TorchScript; the selected one is the shipped
    predictor.ts. Returns (name -> path, the selected's name)."""
    from neurofuzzy.export import FuzzyPredictor
    from neurofuzzy.export.files import torchscript_bytes
    from neurofuzzy.tms.model_classes import model_from_payload
    from neurofuzzy.train import load_checkpoint

    summary = json.loads((run / "summary.json").read_text())
    meta = load_checkpoint(run / "selected.pt")["predictor_metadata"]
    out = {}
    for c in summary["candidates"]:
        if c["kind"] != "candidate":
            continue
        if c["name"] == summary["selected"]:
            out[c["name"]] = str(run / "predictor.ts")
            continue
        payload = load_checkpoint(run / "checkpoints" / f"{c['checkpoint']}.pt")["model"]
        pred = FuzzyPredictor.from_metadata(model_from_payload(payload), meta).eval()
        path = folder / f"{c['checkpoint']}.ts"
        path.write_bytes(torchscript_bytes(pred))
        out[c["name"]] = str(path)
    return out, summary["selected"]


def _simulator(run: Path, x0, u, p, names, dt: float, threads):
    """A function simulating the B vehicles of p over the maneuver with the run's simulation settings."""
    from neurofuzzy.dynamics import simulate
    from neurofuzzy.pipeline import RunConfig
    from neurofuzzy.data.simulate import build_vehicle

    record = json.loads((run / "run.json").read_text())
    cfg = RunConfig.from_dict(record["config"])
    h = float(cfg.simulation.simulation.step)
    per = int(round(dt / h))
    steps = u.shape[0] * per
    t = torch.arange(steps + 1, dtype=F64) * h
    base = build_vehicle(cfg.simulation.vehicle)
    b = p.shape[0]
    vehicle = base.with_overrides(**{n: p[:, i] for i, n in enumerate(names)})
    controls = torch.cat([u.repeat_interleave(per, 0), u[-1:]], 0).unsqueeze(0).expand(b, steps + 1, 3).contiguous()
    x = x0.unsqueeze(0).expand(b, 12).contiguous()
    return lambda: simulate(vehicle, x, controls, t, actuator0=controls[:, 0], threads=threads)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a run folder of `neurofuzzy run` (summary.json, checkpoints/, ...)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=1, help="repeat the whole comparison (the simulator before and "
                    "after the predictors): each figure the median over the rounds, each ratio the median of the "
                    "rounds' own ratios, with their range")
    ap.add_argument("--quick", action="store_true", help="100 model steps, 1 repeat")
    ap.add_argument("--load", action="store_true", help="keep one core busy with another process")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    a = ap.parse_args(argv)
    a.run = a.run.resolve()  # the timing process runs in a temporary folder
    repeats = 1 if a.quick else a.repeats
    torch.set_num_threads(1)
    x0, u, dt, maneuver = _maneuver(a.run, 100 if a.quick else 600)
    p, names = _vehicles(a.run, max(SIZES))
    print(f"maneuver {maneuver}: {u.shape[0]} model steps of {dt:g} s; {load_line()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp, busy_core(a.load):
        tmp = Path(tmp)
        paths, selected = _export_all(a.run, tmp)
        xs = x0.unsqueeze(0).expand(max(SIZES), 12).contiguous()
        torch.save({"x0": xs, "u": u.unsqueeze(0).expand(max(SIZES), *u.shape).contiguous(), "p": p},
                   tmp / "inputs.pt")
        summary = json.loads((a.run / "summary.json").read_text())
        files = summary.get("predictor") or {}
        compiled = {} if not files.get("compiled") else {
            f"{selected}, compiled ({files['compiled']}, one thread)": (str(a.run / files["compiled"]),
                                                                       str(a.run / files["compiled_loader"]))}
        spec = {"inputs": str(tmp / "inputs.pt"), "predictors": paths, "sizes": list(SIZES), "repeats": repeats,
                "tube": selected, "result": str(tmp / "result.json"), "compiled": compiled}
        (tmp / "spec.json").write_text(json.dumps(spec))
        rounds = []  # (the simulator's medians, the predictors' times) of each round
        for r in range(1, a.rounds + 1):
            samples = {b: {"default": [], "threads=1": []} for b in SIZES}

            def time_simulator(when: str) -> None:
                for b in SIZES:
                    for key, threads in (("default", None), ("threads=1", 1)):
                        samples[b][key] += timed(_simulator(a.run, x0, u, p[:b], names, dt, threads), repeats)[1]
                    print(f"round {r}, simulator B={b} ({when}): default "
                          f"{statistics.median(samples[b]['default']) * 1e3:.2f} ms, threads=1 "
                          f"{statistics.median(samples[b]['threads=1']) * 1e3:.2f} ms (the round's samples so far)",
                          flush=True)

            time_simulator("before the predictors")
            done = subprocess.run([sys.executable, "-c", _TIMER, str(tmp / "spec.json")], cwd=tmp, text=True,
                                  env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ""})
            if done.returncode:
                print("the timing process failed", file=sys.stderr)
                return 1
            time_simulator("after them")
            # the round's baseline: the median of its samples before and after (a machine's speed drifts)
            rounds.append(({b: {k: statistics.median(v) for k, v in samples[b].items()} for b in SIZES},
                           json.loads((tmp / "result.json").read_text())))
        sim = {b: {k: statistics.median(rd[0][b][k] for rd in rounds) for k in ("default", "threads=1")}
               for b in SIZES}
        pred = {name: {key: statistics.median(rd[1][name][key] for rd in rounds) for key in row}
                for name, row in rounds[0][1].items()}
        # each round's ratio against that round's own baseline, then their median and range over the rounds
        ratio = {name: {b: [rd[1][name][str(b)] / rd[0][b]["default"] for rd in rounds] for b in SIZES}
                 for name in pred}
        # the α-tube's vehicles simulated directly: the 2^n_p corners of the support and the nominal
        corners = _alpha_points(a.run)
        tube_sim = timed(_simulator(a.run, x0, u, corners, names, dt, None), repeats)[0]
        predict_s = _predict_cli(a.run, x0, u, dt, tmp, repeats)
    rows = []
    for name, row in pred.items():
        r = {"candidate": name, **{f"ms_b{b}": row[str(b)] * 1e3 for b in SIZES},
             **{f"ratio_b{b}": statistics.median(ratio[name][b]) for b in SIZES},
             **{f"ratio_range_b{b}": [min(ratio[name][b]), max(ratio[name][b])] for b in SIZES}}
        rows.append(r)
    print(f"\n{load_line()}")
    print("| candidate | " + " | ".join(f"B = {b}: ms (÷ simulator)" for b in SIZES) + " |")
    print("|---|" + "---|" * len(SIZES))
    print("| simulator, default call | " + " | ".join(f"{sim[b]['default'] * 1e3:.1f}" for b in SIZES) + " |")
    print("| simulator, threads=1 | " + " | ".join(f"{sim[b]['threads=1'] * 1e3:.1f}" for b in SIZES) + " |")
    for r in rows:
        spread = (lambda b: f", {r[f'ratio_range_b{b}'][0]:.3g}-{r[f'ratio_range_b{b}'][1]:.3g}") if a.rounds > 1 \
            else (lambda b: "")
        print(f"| {r['candidate']}{' (selected)' if r['candidate'] == selected else ''} | "
              + " | ".join(f"{r[f'ms_b{b}']:.1f} ({r[f'ratio_b{b}']:.3g}×{spread(b)})" for b in SIZES) + " |")
        extra = pred[r["candidate"]]
        if f"{SIZES[0]}_default_threads" in extra:
            print("| the same, the loader's default threads | " + " | ".join(
                f"{extra[f'{b}_default_threads'] * 1e3:.1f} ({extra[f'{b}_default_threads'] / sim[b]['default']:.3g}×)"
                for b in SIZES) + " |")
    tube = pred[selected].get("alpha_tube")
    print(f"\nα-tube of one level ({corners.shape[0]} rollouts of the selected predictor): {tube * 1e3:.1f} ms; "
          f"simulating those {corners.shape[0]} vehicles: {tube_sim * 1e3:.1f} ms ({tube / tube_sim:.3g}×)")
    print(f"neurofuzzy predict of one maneuver with --alpha 0,1 (the whole command): {predict_s:.2f} s")
    if a.json:
        a.json.write_text(json.dumps({"simulator_s": {str(b): v for b, v in sim.items()}, "predictors": rows,
                                      "selected": selected, "alpha_tube_s": tube, "alpha_tube_simulator_s": tube_sim,
                                      "predict_cli_s": predict_s, "load": load_line()}, indent=2))
    return 0


def _alpha_points(run: Path) -> torch.Tensor:
    """The support's 2^n_p corners and p0 (the α = 0 cut's points of the α-tube)."""
    import itertools

    from neurofuzzy.data.maneuver_set import load_maneuver_set

    train = load_maneuver_set(run / "train.pt")
    fz = train.fuzzy
    lo, nom, hi = (torch.tensor(fz[k], dtype=F64) for k in ("lower", "nominal", "upper"))
    corners = [torch.where(torch.tensor(c, dtype=torch.bool), hi, lo)
               for c in itertools.product((False, True), repeat=lo.numel())]
    return torch.stack([nom] + corners)


def _predict_cli(run: Path, x0, u, dt: float, tmp: Path, repeats: int) -> float:
    """Median wall time of ``neurofuzzy predict RUN CONTROLS.csv --alpha 0,1`` (a fresh process each time)."""
    names = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
    csv = tmp / "controls.csv"
    lines = ["time,delta_r,delta_s,n"] + [f"{k * dt:.6g},{r:.9g},{s:.9g},{n:.9g}" for k, (r, s, n) in
                                          enumerate(u.tolist())] + [f"{u.shape[0] * dt:.6g},0,0,0"]
    csv.write_text("\n".join(lines) + "\n")
    x0s = ",".join(f"{n}={v:.9g}" for n, v in zip(names, x0.tolist()))
    cmd = [sys.executable, "-m", "neurofuzzy", "predict", str(run), str(csv), "--x0", x0s, "--alpha", "0,1",
           "--out", str(tmp / "pred.csv")]
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        times.append(time.perf_counter() - t0)
        if done.returncode:
            raise RuntimeError(f"neurofuzzy predict failed: {done.stderr[-500:]}")
    return statistics.median(times)


if __name__ == "__main__":
    sys.exit(main())
