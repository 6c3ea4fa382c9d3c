"""The built-in default run, whole (about 3 minutes: marked slow, ``pytest -m slow``): its claims reproduce from
its files, the tube claim of eq. 7 holds on its training set at the reported scale, and the selected model is
adequate on every split and far better than the nominal ODE on every test maneuver."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    from neurofuzzy.pipeline import RunConfig, run_pipeline

    out = tmp_path_factory.mktemp("default") / "run"
    result = run_pipeline(RunConfig.from_toml(), out, progress=False, echo=None)
    return out, result


def test_every_claim_reproduces_from_the_run_files(default_run):
    out, _ = default_run
    done = subprocess.run([sys.executable, str(ROOT / "experiments" / "check_run.py"), str(out)],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]


def test_training_states_lie_in_the_tube_around_the_predictions_at_the_reported_scale(default_run):
    from neurofuzzy.pipeline.simulate import make_split
    from neurofuzzy.pipeline import RunConfig
    from neurofuzzy.data.maneuver_set import load_maneuver_set

    out, _ = default_run
    summary = json.loads((out / "summary.json").read_text())
    sel = next(r for r in summary["candidates"] if r["name"] == summary["selected"])
    s = sel["scores"]["train"]["epsilon"]
    split = make_split("train", load_maneuver_set(out / "train.pt"), RunConfig.from_toml())
    from neurofuzzy.train import load_checkpoint
    from neurofuzzy.tms.model_classes import model_from_payload

    model = model_from_payload(load_checkpoint(out / "selected.pt"))
    d, dt = split.data, model.z_mean.dtype
    from neurofuzzy.tms.flight import fly

    pred = fly(model, split, dtype=dt)[..., :12].double()  # from the commands, the closed loops around the model
    q = ((d.states - pred).square() / split.eps_add_rows()[:, None, :]).sum(-1)[split.ok]
    # inside, and s is the smallest such scale; 1e-6 relative: the float64 model flown here in one batch of the
    # whole split, as the run scored it (measured: equal to the last digit), with room for another BLAS's ordering
    assert float(q.max()) <= s * (1 + 1e-6) and float(q.max()) >= s * (1 - 1e-6)
    assert s <= summary["epsilon_star"]


def test_the_selected_model_is_adequate_everywhere_and_useful(default_run):
    out, _ = default_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["selected"] is not None
    sel = next(r for r in summary["candidates"] if r["name"] == summary["selected"])
    nom = next(r for r in summary["candidates"] if r["name"] == "nominal ODE")
    for split in ("train", "holdout_vectors", "validation", "test"):
        assert sel["scores"][split]["epsilon"] <= summary["epsilon_star"]
    ratios = [a / b for a, b in zip(sel["scores"]["test"]["per_maneuver"], nom["scores"]["test"]["per_maneuver"])]
    assert max(ratios) <= 0.5 and summary["verdict"]["useful"]
    prox = summary["proximity"]
    assert all(v == v for v in prox["lower"] + prox["upper"])  # no α-cut empty
    assert prox["upper"][0] >= prox["vertex_max"]
