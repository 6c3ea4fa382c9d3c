"""experiments/tutorial.ipynb runs from top to bottom (nbclient, in a fresh kernel and a temporary folder), and what
it prints agrees with the files its run wrote."""

import json
import re
import subprocess
from pathlib import Path

import pytest

nbclient = pytest.importorskip("nbclient", reason="nbclient is in the test extra: pip install -e '.[test]'")
nbformat = pytest.importorskip("nbformat", reason="nbformat is in the test extra: pip install -e '.[test]'")
pytest.importorskip("ipykernel", reason="the notebook runs in an ipykernel: pip install -e '.[test]'")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "experiments" / "tutorial.ipynb"


@pytest.fixture(scope="module")
def executed(request):
    """The notebook as executed by ``tests/notebook_runner.py``: started at the session's start (``conftest.py``),
    or here when it was not."""
    from tests.conftest import notebook_run

    work, out, proc, log = notebook_run(request.config)
    try:
        proc.wait(timeout=300)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    err = log.read_text(errors="replace")
    nb = nbformat.read(out, as_version=4) if out.exists() else None
    assert nb is not None, err[-3000:]
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors and proc.returncode == 0, (errors[:1], err[-3000:])
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                     if o.output_type == "stream" and o.get("name") == "stdout")
    return work, nb, text


def test_every_cell_ran_and_wrote_into_its_own_folder(executed):
    work, nb, _ = executed
    assert all(o.output_type != "error" for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert sorted(p.name for p in work.iterdir()) == ["out"]
    out = work / "out" / "tutorial"
    for name in ("tube.png", "memberships.png", "predictor.png", "run/tms_complexity.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                 if "image/png" in o.get("data", {}))
    assert images == 4  # the tube, the scale of complexity, the memberships, the predictor
    assert "## Glossary" in (out / "run" / "report.md").read_text()


def test_what_it_prints_agrees_with_the_run_files(executed):
    work, _, text = executed
    summary = json.loads((work / "out" / "tutorial" / "run" / "summary.json").read_text())
    name, eps = re.search(r"^selected: (.+?) test ε-level (\S+)$", text, re.M).groups()
    # the notebook prints the ε-level with 3 significant digits
    assert name == summary["selected"] and float(eps) == pytest.approx(summary["final"]["epsilon_level"], rel=1e-2)
    statuses = dict(re.findall(r"^(TS \w+ C=\d+|physics C=\d+|nominal ODE|secant physics|ARX)\s+(\w+)\s+",
                               text, re.M))
    assert statuses == {c["name"]: c["status"] for c in summary["candidates"]}
    assert "every state inside its ellipsoid: True" in text
    steps = round(20.0 / summary["dt"])
    assert f"predictor rollout: (1, {steps + 1}, 15)" in text  # the 12 vehicle states and the 3 actuators
    assert re.search(r"inside the training envelope at \d+% of the steps", text)
    # 0.15 rad commanded at 5 s, a fin lag of 0.1 s: 1 s later the rudder is there (1 − e^{−10} of the way)
    assert float(re.search(r"^rudder 1 s after its command: (\S+) rad", text, re.M).group(1)) == pytest.approx(0.15,
                                                                                                          abs=1e-3)
