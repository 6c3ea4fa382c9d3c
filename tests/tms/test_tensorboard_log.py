"""What the target model space writes to TensorBoard, read back with TensorBoard's own EventAccumulator: every
split's ε-level against the counted flops, the eq. 7 polish and the Takagi–Sugeno refinement per epoch (with a
held-out curve) and the premises' memberships, the scale of complexity in one run, and hparams whose status is the
entry's real one (not SUCCESS for all); and the results are the same without a log folder."""

import json
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch

from neurofuzzy.pipeline import RunConfig
from neurofuzzy.pipeline.context import RunContext
from neurofuzzy.pipeline.executor import LocalExecutor
from neurofuzzy.pipeline.simulate import run as simulate
from neurofuzzy.tms.model_space import SCALE_RUN, _log_result, run_model_space
from neurofuzzy.tms.scores import SplitScore
from neurofuzzy.tms.selection import SPLITS, CandidateResult, scale_of_complexity
from neurofuzzy.utils import write_toml

ea_module = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData  # noqa: E402

TINY = Path(__file__).resolve().parents[1] / "pipeline" / "tiny_control.toml"
POLISH_EPOCHS = 3
REFINE_EPOCHS = 4
# STATUS_UNKNOWN, STATUS_SUCCESS, STATUS_FAILURE in tensorboard/plugins/hparams/api.proto
UNKNOWN, SUCCESS, FAILURE = 0, 1, 2


def _read(folder: Path):
    acc = ea_module.EventAccumulator(str(folder))
    acc.Reload()
    return acc


def _hparams(acc) -> tuple[dict, int]:
    """(hparams of the session start, the session end's status) of one run."""
    content = {tag: HParamsPluginData.FromString(raw) for tag, raw in acc.PluginTagToContent("hparams").items()}
    start = content["_hparams_/session_start_info"].session_start_info.hparams
    values = {k: (v.string_value if v.HasField("string_value") else v.number_value) for k, v in start.items()}
    return values, content["_hparams_/session_end_info"].session_end_info.status


@pytest.fixture(scope="module")
def polished(tmp_path_factory):
    """The tiny run's splits, one Takagi–Sugeno candidate of two rules refined for REFINE_EPOCHS epochs, and one
    physics candidate whose training ε-level (measured 0.0965, flown from the commands) is above ε* = 0.05, so
    eq. 7's polish runs (a few epochs) and it ends inadequate; the secant baseline beside them; with a log folder
    and without one."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("tb")
    variant = root / "polish.toml"
    write_toml({"extends": str(TINY), "tms": {"epsilon_star": 0.05, "rules": [1], "baselines": ["secant"],
                                              "takagi_sugeno": ["physical:2"], "refine_epochs": REFINE_EPOCHS,
                                              "polish_epochs": POLISH_EPOCHS}}, variant)
    cfg = RunConfig.from_toml(variant)
    data = simulate(RunContext(config=cfg, out=root, executor=LocalExecutor(), progress=False, echo=None))
    logged = run_model_space(cfg, data.train, data.splits, root / "ck", root / "tensorboard")
    quiet = run_model_space(cfg, data.train, data.splits, None, None)
    return cfg, root / "tensorboard", logged, quiet


_VARIABLE = {"fit_s": 0, "eval_s": 0, "cost": 0}  # wall times, and the cost's measured μs


def test_logging_changes_no_result(polished):
    _, _, logged, quiet = polished
    # compared as JSON text: a diverged rollout's worst deviations are NaN, which is never == itself
    assert [json.dumps(r.to_json() | _VARIABLE, sort_keys=True) for r in logged.results] == \
        [json.dumps(r.to_json() | _VARIABLE, sort_keys=True) for r in quiet.results]
    assert [r.cost["flops"] for r in logged.results if r.cost] == [r.cost["flops"] for r in quiet.results if r.cost]


def test_each_entry_logs_every_split_at_its_flops_and_its_real_status(polished):
    cfg, tb, logged, _ = polished
    by_name = {r.name: r for r in logged.results}
    assert by_name["physics C=1"].status == "inadequate" and "eq. 7 polish" in by_name["physics C=1"].message
    for folder, name, status in [("candidate_physics_C1", "physics C=1", FAILURE),
                                 ("candidate_ts_physical_C2", "TS physical C=2", FAILURE),
                                 ("baseline_nominal", "nominal ODE", UNKNOWN),
                                 ("baseline_secant", "secant physics", UNKNOWN)]:
        acc = _read(tb / folder)
        flops = int(by_name[name].cost.get("flops", 0))
        for s in SPLITS:
            (event,) = acc.Scalars(f"epsilon/{s}")
            assert event.step == flops
            assert event.value == pytest.approx(by_name[name].epsilon(s), rel=1e-6)  # float32 in the event file
        hp, end = _hparams(acc)
        assert hp["name"] == name and hp["status"] == by_name[name].status and hp["flops"] == flops
        assert end == status, (folder, end)


def test_the_polish_logs_one_point_per_epoch(polished):
    _, tb, _, _ = polished
    acc = _read(tb / "candidate_physics_C1")
    for key in ("loss", "fit", "excess", "epsilon"):
        events = acc.Scalars(f"polish/{key}")
        assert [e.step for e in events] == list(range(POLISH_EPOCHS))
        assert all(e.value >= 0 for e in events)
    # the loss is fit + λ · excess, as the polish computes it
    lam = 10.0
    for lo, f, e in zip(acc.Scalars("polish/loss"), acc.Scalars("polish/fit"), acc.Scalars("polish/excess")):
        assert lo.value == pytest.approx(f.value + lam * e.value, rel=1e-5)  # three float32 event values
    # ε over the windows is above ε* (the reason the polish ran) at least at the start
    assert acc.Scalars("polish/epsilon")[0].value > 0.05


def test_the_takagi_sugeno_refinement_logs_its_curves_and_the_premises(polished):
    _, tb, logged, _ = polished
    acc = _read(tb / "candidate_ts_physical_C2")
    for key in ("loss", "fit", "excess", "epsilon", "held_out_epsilon"):
        events = acc.Scalars(f"refine/{key}")
        assert [e.step for e in events] == list(range(REFINE_EPOCHS)), key
        assert all(e.value >= 0 for e in events)
    # the held-out curve is the validation maneuvers' ε-level, not the windows': it differs from refine/epsilon
    assert [e.value for e in acc.Scalars("refine/held_out_epsilon")] != [e.value for e in acc.Scalars("refine/epsilon")]
    assert "premises/membership_functions" in acc.Tags()["images"]


def test_the_scale_of_complexity_is_one_run(polished):
    cfg, tb, logged, _ = polished
    acc = _read(tb / SCALE_RUN)
    cands = [r for r in logged.results if r.kind == "candidate"]
    events = acc.Scalars("candidates/selecting_epsilon")
    assert sorted(e.step for e in events) == sorted(int(r.cost["flops"]) for r in cands)
    for e in events:
        r = next(r for r in cands if int(r.cost["flops"]) == e.step)
        assert e.value == pytest.approx(min(r.selecting_level(), 1e30), rel=1e-6)
    rows = scale_of_complexity(logged.results)
    by_name = {r.name: r for r in cands}
    assert [e.value for e in acc.Scalars("scale/selected_flops")] == [
        0 if row["selected"] is None else by_name[row["selected"]].cost["flops"] for row in rows]


def test_an_adequate_candidate_ends_with_success(tmp_path):
    score = SplitScore(0.1, (0.1,), 0.1, 0.1, (0.0,) * 12, ("m", "vertex", 1.0), 4)
    result = CandidateResult("C=2", "candidate", 2, 10, {s: score for s in SPLITS}, True, "adequate",
                             cost={"flops": 1234})
    cfg = SimpleNamespace(tms=SimpleNamespace(rules=(1, 2), epsilon_star=0.25))
    _log_result(tmp_path, "candidate_C2", result, cfg, [])
    acc = _read(tmp_path / "candidate_C2")
    hp, end = _hparams(acc)
    assert hp["status"] == "adequate" and hp["kind"] == "candidate" and end == SUCCESS
    (event,) = acc.Scalars("epsilon/test")
    assert event.step == 1234 and event.value == pytest.approx(0.1)
