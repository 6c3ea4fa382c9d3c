"""experiments/tutorial.ipynb runs from top to bottom (nbclient, in a fresh kernel and a temporary folder), and what
it prints agrees with the files its run wrote."""

import json
import os
import re
from pathlib import Path

import pytest

nbclient = pytest.importorskip("nbclient", reason="nbclient is in the test extra: pip install -e '.[test]'")
nbformat = pytest.importorskip("nbformat", reason="nbformat is in the test extra: pip install -e '.[test]'")
pytest.importorskip("ipykernel", reason="the notebook runs in an ipykernel: pip install -e '.[test]'")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "experiments" / "tutorial.ipynb"


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    work = tmp_path_factory.mktemp("tutorial")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([old] if old else []))  # the kernel finds the package
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        nbclient.NotebookClient(nb, timeout=240, kernel_name="python3",
                                resources={"metadata": {"path": str(work)}}).execute()
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH")
        else:
            os.environ["PYTHONPATH"] = old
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
    name, eps = re.search(r"^selected: (\S+) test ε-level (\S+)$", text, re.M).groups()
    assert name == summary["selected"] and float(eps) == pytest.approx(summary["final"]["epsilon_level"], rel=1e-2)
    statuses = dict(re.findall(r"^(C=\d+|nominal ODE|secant physics|ARX)\s+(\w+)\s+train", text, re.M))
    assert statuses == {c["name"]: c["status"] for c in summary["candidates"]}
    assert "every state inside its ellipsoid: True" in text
    steps = round(20.0 / summary["dt"])
    assert f"predictor rollout: (1, {steps + 1}, 12)" in text
    assert re.search(r"inside the training envelope at \d+% of the steps", text)
