"""Execute experiments/tutorial.ipynb from top to bottom in a fresh kernel and save the executed notebook.

    python tests/notebook_runner.py WORK OUT.ipynb      # the notebook runs with WORK as its folder

The notebook tests start this as a separate process when the test session begins (see ``tests/conftest.py``), so
the notebook's kernel runs on the second core while the single-threaded tests run on the first; the tests then
wait for it and read the executed notebook. Exit 0 when every cell ran (a cell's error is kept in the notebook
for the tests to report).
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "experiments" / "tutorial.ipynb"


def main() -> int:
    import nbclient
    import nbformat

    work, out = Path(sys.argv[1]), Path(sys.argv[2])
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([os.environ["PYTHONPATH"]]
                                                               if os.environ.get("PYTHONPATH") else []))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    try:
        nbclient.NotebookClient(nb, timeout=240, kernel_name="python3",
                                resources={"metadata": {"path": str(work)}}).execute()
    finally:
        nbformat.write(nb, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
