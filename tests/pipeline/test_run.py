"""`neurofuzzy run` (neurofuzzy.pipeline), end to end on a seconds-long maneuver-library run.

One run of ``tiny_control.toml`` (module fixture) is checked for its files, its selection rule, its claims
recomputed by an independent script (``experiments/check_run.py``), eq. 7's tube, the exported predictor (in a
process without neurofuzzy), resume and ``neurofuzzy predict``; the config's errors are pinned without a run.
"""

import copy
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from neurofuzzy.cli import main as cli_main
from neurofuzzy.data.maneuver_set import load_maneuver_set
from neurofuzzy.pipeline import RUN_FILES, RunConfig, run_pipeline
from neurofuzzy.pipeline.files import OPTIONAL_RUN_FILES
from neurofuzzy.pipeline.report import candidates_of
from neurofuzzy.pipeline.simulate import make_split, make_splits
from neurofuzzy.tms.flight import fly
from neurofuzzy.tms.model_classes import model_from_payload
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel
from neurofuzzy.tms.scores import score_predictions
from neurofuzzy.tms.selection import SELECTING, SPLITS, CandidateResult
from neurofuzzy.train import load_checkpoint
from neurofuzzy.utils import read_toml, write_toml
from tests.export.blocked import run_without_package

TINY = Path(__file__).with_name("tiny_control.toml")
ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "experiments" / "check_run.py"
SESSION_FILES = ("run.json", ".neurofuzzy.lock")  # rewritten by every session: the record and the folder's lock
RPM_OUTSIDE, RUDDER_OUTSIDE = 1525.0, 0.3  # rpm (the envelope stops at 1500), rad (15° = 0.26 rad)


@pytest.fixture(scope="module")
def tiny(tiny_run, tmp_path_factory):
    """The session's tiny run, copied (the resume test rewrites its record and lock)."""
    torch.set_num_threads(1)
    cfg, shared, result = tiny_run
    out = tmp_path_factory.mktemp("control") / "run"
    shutil.copytree(shared, out)
    summary = json.loads((out / RUN_FILES["summary"]).read_text())
    return cfg, out, result, summary


@pytest.fixture(scope="module")
def splits(tiny):
    cfg, out, _, _ = tiny
    return make_splits({s: load_maneuver_set(out / RUN_FILES[s]) for s in SPLITS}, cfg)


@pytest.fixture(scope="module")
def selected_model(tiny):
    _, out, _, _ = tiny
    ck = load_checkpoint(out / RUN_FILES["selected"], kind="selected-model")
    return model_from_payload(ck).eval()


def _check_run(run: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(CHECK), str(run)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})


def _first_adequate(candidates: list, eps_star: float):
    """The selection rule, restated: the first candidate in (counted flops, rules, parameters) order with ε ≤ ε*
    on every selecting split (a missing/non-finite ε, written as null, is not adequate)."""
    order = sorted((c for c in candidates if c["kind"] == "candidate"),
                   key=lambda c: (c["cost"]["flops"], c["rules"], c["parameters"]))
    ok = [c for c in order if all((c["scores"][s]["epsilon"] is not None) and c["scores"][s]["epsilon"] <= eps_star
                                  for s in SELECTING)]
    return ok[0]["name"] if ok else None


# ------------------------------------------------------------------------------------- 1. files and the rule
def test_every_output_file_exists(tiny):
    _, out, result, summary = tiny
    assert result.selected is not None and summary["selected"] == result.selected.name  # the config is tuned so
    for key, name in RUN_FILES.items():
        # the compiled predictor is written for a selected physics-structured model without rules only (this one
        # keeps its rules: tms.rules_min_gain = 0)
        assert (out / name).exists() != (key in OPTIONAL_RUN_FILES), key
    assert {p.name for p in (out / RUN_FILES["checkpoints"]).glob("candidate_*.pt")} == {
        "candidate_ts_physical_C1.pt", "candidate_physics_C1.pt", "candidate_physics_C2.pt"}
    assert any((out / RUN_FILES["tensorboard"]).iterdir())
    assert summary["predictor"] == {"torchscript": "predictor.ts", "export": "predictor.pt2", "compiled": None,
                                    "compiled_loader": None, "fastest": "predictor.ts"}


def test_summary_candidates_read_back_and_match_the_table(tiny):
    _, out, result, summary = tiny
    rows = candidates_of(summary)
    assert rows == [CandidateResult.from_json(c) for c in summary["candidates"]]
    as_json = [json.loads(json.dumps(r.to_json())) for r in rows]  # (to_json keeps tuples; JSON has lists)
    assert as_json == summary["candidates"]  # the one schema, both ways
    assert as_json == [json.loads(json.dumps(r.to_json())) for r in result.results]
    # the candidates in complexity order (counted flops per vehicle-step), then the baselines
    assert [r.name for r in rows] == ["TS physical C=1", "physics C=1", "physics C=2", "nominal ODE", "ARX"]
    flops = [r.cost["flops"] for r in rows[:3]]
    assert flops == sorted(flops) and all(isinstance(f, int) and f > 0 for f in flops)
    assert [r.model_class for r in rows] == ["TakagiSugenoModel", "PhysicsFuzzyModel", "PhysicsFuzzyModel", "",
                                             "ARXModel"]
    assert all(set(r.scores) == set(SPLITS) for r in rows)
    table = (out / RUN_FILES["table"]).read_text().strip().splitlines()
    body = [[cell.strip() for cell in line.strip("|").split("|")] for line in table[2:]]
    assert len(body) == len(rows)
    for cells, r in zip(body, rows):
        name = f"**{r.name}**" if r.name == summary["selected"] else r.name
        assert cells[:5] == [name, r.model_class or "–", "–" if r.rules is None else str(r.rules),
                             str(r.parameters), "–" if "flops" not in r.cost else f"{r.cost['flops']:,}"]
        assert cells[-1] == r.status
        shown = [float(v) for v in cells[7:11] + cells[12:13]]  # ε per split, test on the vertices: 3 digits
        for v, want in zip(shown, [r.epsilon(s) for s in SPLITS] + [r.scores["test"].vertices]):
            assert v == pytest.approx(want, rel=5e-3)


def test_selection_rule_holds(tiny):
    cfg, _, result, summary = tiny
    eps_star = summary["epsilon_star"]
    assert eps_star == cfg.tms.epsilon_star
    for c in summary["candidates"]:
        if c["kind"] == "candidate":
            adequate = all(c["scores"][s]["epsilon"] <= eps_star for s in SELECTING)
            assert c["adequate"] is adequate and c["status"] == ("adequate" if adequate else "inadequate")
        else:
            assert c["adequate"] is None and c["status"] == "baseline"
    assert summary["selected"] == _first_adequate(summary["candidates"], eps_star) == "physics C=1"
    # the scale of complexity: at each ε the first candidate in complexity order adequate at ε* = ε
    eps = [row["epsilon"] for row in summary["scale_of_complexity"]]
    assert eps[0] == 0.05 and eps[-1] == 1000 and eps == sorted(eps)
    assert [row["selected"] for row in summary["scale_of_complexity"]] == [
        _first_adequate(summary["candidates"], e) for e in eps]
    assert len({row["selected"] for row in summary["scale_of_complexity"]} - {None}) >= 2
    sel = next(c for c in summary["candidates"] if c["name"] == summary["selected"])
    assert summary["final"] == {"split": "test", "epsilon_level": sel["scores"]["test"]["epsilon"],
                                "vertices": sel["scores"]["test"]["vertices"],
                                "random": sel["scores"]["test"]["random"]}


def test_no_adequate_candidate_selects_none_and_exits_1(tiny, tmp_path, capsys):
    variant = tmp_path / "strict.toml"  # ε* far below what any candidate reaches; one candidate, no baselines and
    # no eq. 7 polish (it would train for seconds to reach the unreachable); float32 rollouts, which the fixture's
    # run does not cover, so that check_run below holds them to their claims too
    write_toml({"extends": str(TINY), "tms": {"epsilon_star": 1e-3, "rules": [1], "takagi_sugeno": [],
                                              "baselines": [], "polish_epochs": 0, "dtype": "float32"}}, variant)
    out = tmp_path / "run"
    assert cli_main(["run", str(variant), "--out", str(out), "--quiet"]) == 1
    summary = json.loads((out / RUN_FILES["summary"]).read_text())
    assert summary["selected"] is None and summary["final"] is None and summary["predictor"] is None
    assert _first_adequate(summary["candidates"], 1e-3) is None
    assert [c["status"] for c in summary["candidates"]] == ["inadequate", "baseline"]
    for key in ("torchscript", "export", "selected", "fig_trajectories"):
        assert not (out / RUN_FILES[key]).exists(), key
    assert "no candidate is adequate" in capsys.readouterr().out
    # a float32 model's reported ε bounds the float64 truth (not the truth rounded to float32)
    cfg = RunConfig.from_toml(variant)
    model = PhysicsFuzzyModel.from_payload(load_checkpoint(out / "checkpoints" / "candidate_physics_C1.pt")["model"])
    assert model.anfis.consequent.dtype == torch.float32
    _assert_in_reported_tube(model, make_splits({s: load_maneuver_set(out / RUN_FILES[s]) for s in SPLITS}, cfg),
                             summary["candidates"][0])
    check = _check_run(out)  # the float32 checkpoint reproduces its claims
    stdout, stderr = check.communicate(timeout=120)
    assert check.returncode == 0 and "rollouts in float32" in stdout and "BAD" not in stdout, stdout + stderr
    assert "ok   no predictor.ts without a selected model" in stdout


# --------------------------------------------------------------------- 2. the claims, recomputed from files
def test_claims_reproduce_and_a_tampered_summary_fails(tiny, tmp_path):
    _, out, _, summary = tiny
    tampered = tmp_path / "tampered"
    shutil.copytree(out, tampered)
    bad = copy.deepcopy(summary)
    sel = next(c for c in bad["candidates"] if c["name"] == bad["selected"])
    sel["scores"]["test"]["epsilon"] *= 1 + 1e-4  # 100 × the tolerance, far below what the table shows
    (tampered / RUN_FILES["summary"]).write_text(json.dumps(bad, indent=2))
    infosets = json.loads((out / RUN_FILES["infosets"]).read_text())
    # 1e-2: above the 4e-3 that the ellipsoid-derived rows allow (an iterative solver's certified gap, twice)
    infosets["j1_ratio"][0]["median"] *= 1 + 1e-2
    infosets["containment"][-1] *= 1 + 1e-2
    (tampered / RUN_FILES["infosets"]).write_text(json.dumps(infosets))
    good_p, bad_p = _check_run(out), _check_run(tampered)  # both at once: each is seconds of rollouts
    good, bad_out = good_p.communicate(timeout=120), bad_p.communicate(timeout=120)
    assert good_p.returncode == 0, good[0] + good[1]
    assert "BAD" not in good[0] and re.search(r"(\d+) of \1 claims reproduce", good[0]), good[0]
    assert "ok   predictor.ts: test ε-level = selected's" in good[0]
    assert bad_p.returncode == 1, bad_out[0] + bad_out[1]
    flagged = [line.split("recomputed")[0].strip() for line in bad_out[0].splitlines() if line.startswith("BAD")]
    assert flagged == ["BAD  physics C=1: test epsilon", "BAD  predictor.ts: test ε-level = selected's",
                       "BAD  predictor.ts: its epsilon_level attribute", "BAD  summary final.epsilon_level",
                       "BAD  information sets: j1_ratio (min, median, max × 2)",
                       "BAD  information sets: containment level (× 2)"]
    assert "ok   information sets: |J1 / J1* − 1|, dual bracket" in good[0]


# ------------------------------------------------------------------------------------- 3. the tube (eq. 7)
@torch.no_grad()
def _assert_in_reported_tube(model, splits: dict, candidate: dict) -> None:
    """Eq. 7 with the reported s: (x − x̂)ᵀ (s D_add)⁻¹ (x − x̂) ≤ 1 for every ok row and time of every split, x the
    float64 truth, x̂ the model flown from the commands in its own dtype; and s is the smallest such scale (the max is 1)."""
    dtype = next(t for t in model.state_dict().values() if t.is_floating_point()).dtype
    with torch.no_grad():
        for name, split in splits.items():
            d = split.data
            pred = fly(model, split, dtype=dtype)[..., :12].double()  # from the commands, closed loops flown
            s = candidate["scores"][name]["epsilon"]
            q = ((d.states - pred) ** 2 / (s * split.eps_add_rows()[:, None, :])).sum(-1)[split.ok]  # (ok rows, time)
            assert bool((q <= 1 + 1e-12).all()), (name, float(q.max()))
            assert float(q.max()) == pytest.approx(1.0, rel=1e-12), name


def test_every_true_trajectory_lies_in_the_reported_tube(tiny, splits, selected_model):
    _, _, _, summary = tiny
    _assert_in_reported_tube(selected_model, splits,
                             next(c for c in summary["candidates"] if c["name"] == summary["selected"]))


def test_stated_tolerances_are_the_tube_exactly(tiny):
    _, out, _, _ = tiny
    d = _tiny_dict()
    tol = {s: 0.1 for s in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")}
    d["tube"] = {"tolerances": tol}
    split = make_split("test", load_maneuver_set(out / RUN_FILES["test"]), RunConfig.from_dict(d))
    assert split.eps_add.dtype == torch.float64
    assert torch.equal(split.eps_add, torch.full_like(split.eps_add, 0.1 ** 2))  # 0.1 as stated, not float32's


def test_a_perfect_prediction_scores_zero(splits):
    for split in splits.values():
        score = score_predictions(split.data.states, split)
        assert score.epsilon == 0.0 and set(score.per_maneuver) == {0.0} and set(score.worst_deviation) == {0.0}


@torch.no_grad()
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_moving_a_prediction_away_never_lowers_the_score(splits, selected_model, seed):
    split = splits["validation"]
    d = split.data
    pred = selected_model.rollout(d.states[:, 0], d.controls, d.params)[..., :12].double()
    err = pred - d.states
    base = score_predictions(pred, split).epsilon
    # scaled errors: ε is the max of a quadratic form, so ε(x + λe) = λ² ε(x + e) (a known answer; (x + λe) − x
    # loses the digits of x below e's, ~1e-12 relative for x ≈ 100 m and e ≈ mm: hence rel=1e-9)
    levels = [score_predictions(d.states + lam * err, split).epsilon for lam in (0.0, 0.5, 1.0, 2.0, 3.0)]
    assert levels == sorted(levels) and levels[0] == 0.0
    for lam, level in zip((0.5, 2.0, 3.0), levels[1:2] + levels[3:]):
        assert level == pytest.approx(lam ** 2 * base, rel=1e-9)
    # any push that makes every |x̂ − x| larger (same sign as the error, random sizes) does not lower ε
    g = torch.Generator().manual_seed(seed)
    push = torch.rand(err.shape, generator=g, dtype=torch.float64) * err.abs().amax(dim=(0, 1))
    sign = torch.where(err >= 0, 1.0, -1.0).to(torch.float64)
    moved = score_predictions(pred + sign * push, split)
    assert moved.epsilon >= base
    assert all(a >= b for a, b in zip(moved.per_maneuver, score_predictions(pred, split).per_maneuver))


# ------------------------------------------------------------------------------------ 4. the exported files
def test_exported_predictor_without_the_package(tiny, splits, selected_model, tmp_path):
    _, out, _, summary = tiny
    test, train = splits["test"].data, splits["train"].data
    # a training trajectory, its 12 states and its commands (the envelope's actuator columns are not given):
    # inside by construction
    x_in, u_in = train.states[:1, :-1], train.controls[:1]
    u_rpm, u_rud = u_in.clone(), u_in.clone()
    u_rpm[0, 10, 2] = RPM_OUTSIDE
    u_rud[0, 20, 0] = RUDDER_OUTSIDE
    torch.save({"x0": test.states[:, 0], "u": test.controls, "p": test.params, "x_in": x_in, "u_in": u_in,
                "u_rpm": u_rpm, "u_rud": u_rud}, tmp_path / "inputs.pt")
    res = run_without_package("""
        import json, sys, torch
        ts, pt2, inputs, outp = sys.argv[1:5]
        d = torch.load(inputs, weights_only=True)
        m = torch.jit.load(ts)
        extra = {"metadata.json": ""}
        step = torch.export.load(pt2, extra_files=extra).module()
        with torch.no_grad():
            r = m.rollout(d["x0"], d["u"], d["p"])
            x = m.initial_state(d["x0"], d["u"][:, 0], d["p"])  # the actuators at the first command
            xs = [x]
            for k in range(d["u"].shape[1]):  # the one-step program, looped by the caller
                x = step(x, d["u"][:, k], d["p"])
                xs.append(x)
            inside = {k: m.in_envelope(d["x_in"], d[k]) for k in ("u_in", "u_rpm", "u_rud")}
        torch.save({"r": r, "e": torch.stack(xs, 1), **inside}, outp)
        meta = json.loads(extra["metadata.json"])
        print(json.dumps({"method": meta["export_method"], "eps": m.epsilon_level, "dt": m.dt,
                          "params": list(m.param_names), "has_envelope": m.has_envelope}))
    """, str(out / "predictor.ts"), str(out / "predictor.pt2"), str(tmp_path / "inputs.pt"), str(tmp_path / "o.pt"))
    sel = next(c for c in summary["candidates"] if c["name"] == summary["selected"])
    assert res == {"method": "step", "eps": sel["scores"]["test"]["epsilon"], "dt": 0.2,
                   "params": ["C_d", "CL_delta_r"], "has_envelope": True}
    got = torch.load(tmp_path / "o.pt", weights_only=True)
    with torch.no_grad():
        eager = selected_model.rollout(test.states[:, 0], test.controls, test.params)
    candidate = PhysicsFuzzyModel.from_payload(load_checkpoint(out / "checkpoints" / "candidate_physics_C1.pt")["model"])
    with torch.no_grad():
        assert torch.equal(candidate.rollout(test.states[:, 0], test.controls, test.params), eager)
    assert torch.equal(got["r"], eager)  # TorchScript (its traced right-hand side) = the eager candidate
    # torch.export's graph may fuse/reorder float64 operations: 50 steps agree to ~1e-13 of the states
    assert torch.allclose(got["e"], got["r"], rtol=1e-12, atol=1e-10)
    assert bool(got["u_in"].all())
    steps = torch.arange(u_in.shape[1])
    assert torch.equal(got["u_rpm"][0], steps != 10) and torch.equal(got["u_rud"][0], steps != 20)


# --------------------------------------------------------------------------------- 5. resume and predict
def test_resume_redoes_nothing_and_a_second_run_is_refused(tiny, capsys):
    cfg, out, result, summary = tiny
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name not in SESSION_FILES}
    again = run_pipeline(cfg, out, resume=True, progress=False, echo=print)
    printed = capsys.readouterr().out
    assert all(f"[{s}] (resumed)" in printed for s in ("simulate", "tms", "export", "report"))
    assert [r.to_json() for r in again.results] == [r.to_json() for r in result.results]
    assert again.summary["candidates"] == summary["candidates"] and again.selected.name == summary["selected"]
    now = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name not in SESSION_FILES}
    assert now == stamps  # nothing rewritten: no refit, no re-export, no new report or TensorBoard events
    with pytest.raises(ValueError, match=r"holds an earlier run; pass --resume to continue it, or choose an empty"):
        run_pipeline(cfg, out, progress=False, echo=None)
    assert cli_main(["run", str(TINY), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds an earlier run" in err[0]


def test_predict_on_the_run_folder(tiny, tmp_path, capsys):
    _, out, _, _ = tiny
    controls = tmp_path / "controls.csv"
    controls.write_text("time,delta_r,delta_s,n\n0,0.1,0.0,1200\n4,-0.1,0.05,1200\n10,0,0,1200\n")
    pred = tmp_path / "pred.csv"
    assert cli_main(["predict", str(out), str(controls), "--x0", "z=10,u=1.4", "--out", str(pred)]) == 0
    lines = pred.read_text().strip().splitlines()
    header = lines[0].split(",")
    assert header == ["time", "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "actual_delta_r",
                      "actual_delta_s", "actual_n", "in_envelope"]
    table = torch.tensor([[float(v) for v in line.split(",")] for line in lines[1:]], dtype=torch.float64)
    assert table.shape == (51, 17) and table[-1, 0] == pytest.approx(10.0)  # 10 s / Δτ 0.2 s + the start
    m = torch.jit.load(str(out / "predictor.ts"))
    u = torch.zeros(1, 50, 3, dtype=torch.float64)  # the step means of the held controls: steps 0-19 hold row 1
    u[0, :20] = torch.tensor([0.1, 0.0, 1200.0], dtype=torch.float64)
    u[0, 20:] = torch.tensor([-0.1, 0.05, 1200.0], dtype=torch.float64)
    x0 = torch.zeros(1, 12, dtype=torch.float64)
    x0[0, 2], x0[0, 6] = 10.0, 1.4
    with torch.no_grad():
        want = m.rollout(x0, u, m.fuzzy_nominal[None])[0]
    # the CLI averages the held controls over each step by differences of their integral, which can leave the last
    # bits of a constant off: the rollouts agree to ~1e-15 m, not bit for bit (the propeller's ~1200 rpm to a few
    # of its ulps, hence the relative part)
    assert torch.allclose(table[:, 1:16], want, rtol=1e-12, atol=1e-12)
    assert set(table[:, 16].tolist()) <= {0.0, 1.0}


# ---------------------------------------------------------------------------------------- 6. config errors
def _tiny_dict() -> dict:
    return read_toml(TINY)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["library"].update(bogus=1), r"^library\.bogus: unknown key \(valid keys in library: train, "
                                             r"validation, test, seeds, holdout_vectors, vector_seed, store_every, "
                                             r"chunk\)$"),
    (lambda d: d["tms"].update(epochs=3), r"^tms\.epochs: unknown key \(valid keys in tms: takagi_sugeno, rules, epsilon_star, "),
    (lambda d: d["library"]["validation"].update(barrel_roll=1),
     r"^library\.validation\.barrel_roll: unknown maneuver kind \(valid: depth_heading, multisine, prbs, "),
    (lambda d: d["library"].update(seeds=[0, 1, 0]),
     r"^library\.seeds: give three different seeds \(train, validation, test\), got \[0, 1, 0\]$"),
    (lambda d: d["tms"].update(dt=0.15), r"^tms\.dt: 0\.15 s is not a multiple of library\.store_every 0\.1 s$"),
    (lambda d: d["tms"].update(dt=0.33), r"^tms\.dt: 0\.33 s is not a multiple of simulation\.step 0\.05 s$"),
])
def test_config_errors_are_pinned(edit, message):
    d = _tiny_dict()
    RunConfig.from_dict(d)  # the tiny config itself is valid
    edit(d)
    with pytest.raises(ValueError, match=message):
        RunConfig.from_dict(d)


def test_the_tiny_config_reads():
    cfg = RunConfig.from_toml(TINY)
    assert cfg.tms.rules == (1, 2) and cfg.tms.baselines == ("arx",) and cfg.library.holdout_vectors == 3
    assert math.isclose(cfg.tms.dt, 0.2) and cfg.simulation.simulation.duration == 10.0


@pytest.mark.parametrize("body, message", [
    ({"extends": "single_maneuver"}, r"extends: the single-maneuver pipeline was retired"),
    ({"fuzzy": {"C_d": {"spread": 0.1}}, "maneuver": {"kind": "zigzag"}},
     r"library: missing section \[library\] .*a single-maneuver config: that pipeline was retired"),
])
def test_a_single_maneuver_config_is_refused_with_the_way_forward(tmp_path, body, message):
    write_toml(body, tmp_path / "old.toml")
    with pytest.raises(ValueError, match=message):
        RunConfig.from_toml(tmp_path / "old.toml")


def test_reexport_reproduces_every_metadata_key(tiny, tmp_path, capsys):
    """`neurofuzzy export RUN/selected.pt` writes predictor.ts and predictor.pt2 whose metadata equal the run's
    own files key by key (vehicle and controls included), and the same rollout."""
    from neurofuzzy.export import read_metadata

    _, out, _, _ = tiny
    assert cli_main(["export", str(out / "selected.pt"), "--out", str(tmp_path / "again")]) == 0
    capsys.readouterr()
    for name in ("predictor.ts", "predictor.pt2"):  # the files' metadata, read as load_predictor reads it
        meta, meta2 = read_metadata(out / name), read_metadata(tmp_path / "again" / name)
        assert meta2 == meta and {"vehicle", "controls", "envelope", "fuzzy"} <= set(meta), name
    m, m2 = torch.jit.load(str(out / "predictor.ts")), torch.jit.load(str(tmp_path / "again" / "predictor.ts"))
    x0 = torch.zeros(2, 12, dtype=torch.float64)
    x0[:, 2], x0[:, 6] = 10.0, 1.3
    u = torch.zeros(2, 20, 3, dtype=torch.float64)
    u[..., 2] = 1000.0
    p = m.fuzzy_nominal.expand(2, m.p_dim).clone()
    assert torch.equal(m.rollout(x0, u, p), m2.rollout(x0, u, p))
