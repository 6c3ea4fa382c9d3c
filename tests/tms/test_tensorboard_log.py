"""What the target model space writes to TensorBoard, read back with TensorBoard's own EventAccumulator: every
split's ε-level against the rule count, the eq. 7 polish per epoch, the scale of complexity in one run, and hparams
whose status is the entry's real one (not SUCCESS for all); and the results are the same without a log folder."""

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
from neurofuzzy.tms.selection import SPLITS, CandidateResult
from neurofuzzy.utils import write_toml

ea_module = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData  # noqa: E402

TINY = Path(__file__).resolve().parents[1] / "pipeline" / "tiny_control.toml"
POLISH_EPOCHS = 3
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
    """The tiny run's splits and one candidate whose training ε-level (measured 0.0965, flown from the commands)
    is above ε* = 0.05, so eq. 7's polish runs (a few epochs) and the candidate ends inadequate; with a log
    folder and without one."""
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("tb")
    variant = root / "polish.toml"
    write_toml({"extends": str(TINY), "tms": {"epsilon_star": 0.05, "rules": [1], "baselines": [],
                                              "polish_epochs": POLISH_EPOCHS}}, variant)
    cfg = RunConfig.from_toml(variant)
    data = simulate(RunContext(config=cfg, out=root, executor=LocalExecutor(), progress=False, echo=None))
    logged = run_model_space(cfg, data.train, data.splits, root / "ck", root / "tensorboard")
    quiet = run_model_space(cfg, data.train, data.splits, None, None)
    return cfg, root / "tensorboard", logged, quiet


def test_logging_changes_no_result(polished):
    _, _, logged, quiet = polished
    assert [r.to_json() | {"fit_s": 0, "eval_s": 0} for r in logged.results] == \
        [r.to_json() | {"fit_s": 0, "eval_s": 0} for r in quiet.results]


def test_each_entry_logs_every_split_at_its_rule_count_and_its_real_status(polished):
    cfg, tb, logged, _ = polished
    by_name = {r.name: r for r in logged.results}
    assert by_name["C=1"].status == "inadequate" and "eq. 7 polish" in by_name["C=1"].message
    for folder, name, rules, status in [("candidate_C1", "C=1", 1, FAILURE),
                                        ("baseline_nominal", "nominal ODE", 0, UNKNOWN),
                                        ("baseline_secant", "secant physics", 0, UNKNOWN)]:
        acc = _read(tb / folder)
        for s in SPLITS:
            (event,) = acc.Scalars(f"epsilon/{s}")
            assert event.step == rules
            assert event.value == pytest.approx(by_name[name].epsilon(s), rel=1e-6)  # float32 in the event file
        hp, end = _hparams(acc)
        assert hp["name"] == name and hp["status"] == by_name[name].status and hp["rules"] == rules
        assert end == status, (folder, end)


def test_the_polish_logs_one_point_per_epoch(polished):
    _, tb, _, _ = polished
    acc = _read(tb / "candidate_C1")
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


def test_the_scale_of_complexity_is_one_run(polished):
    cfg, tb, logged, _ = polished
    acc = _read(tb / SCALE_RUN)
    by_name = {r.name: r for r in logged.results}
    for s in SPLITS:
        (c1,) = acc.Scalars(f"epsilon_{s}/candidates")
        assert c1.step == 1 and c1.value == pytest.approx(by_name["C=1"].epsilon(s), rel=1e-6)
        nominal = acc.Scalars(f"epsilon_{s}/baseline_nominal")  # a flat line over the rule counts
        assert [e.step for e in nominal] == list(cfg.tms.rules)
        assert nominal[0].value == pytest.approx(by_name["nominal ODE"].epsilon(s), rel=1e-6)
        assert acc.Scalars(f"epsilon_{s}/epsilon_star")[0].value == pytest.approx(0.05)


def test_an_adequate_candidate_ends_with_success(tmp_path):
    score = SplitScore(0.1, (0.1,), 0.1, 0.1, (0.0,) * 12, ("m", "vertex", 1.0), 4)
    result = CandidateResult("C=2", "candidate", 2, 10, {s: score for s in SPLITS}, True, "adequate")
    cfg = SimpleNamespace(tms=SimpleNamespace(rules=(1, 2), epsilon_star=0.25))
    _log_result(tmp_path, "candidate_C2", result, cfg, [])
    hp, end = _hparams(_read(tmp_path / "candidate_C2"))
    assert hp["status"] == "adequate" and hp["kind"] == "candidate" and end == SUCCESS
    (event,) = _read(tmp_path / SCALE_RUN).Scalars("epsilon_test/candidates")
    assert event.step == 2 and event.value == pytest.approx(0.1)
