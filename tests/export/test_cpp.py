"""libtorch C++ loads the exported TorchScript predictor and gives the Python rollout (slow: compiles C++)."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import torch

CPP = Path(__file__).resolve().parents[2] / "experiments" / "cpp"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_cpp_loads_the_torchscript_predictor(command_files):
    """The session's command model (12-column x0 from C++, 15 states back)."""
    subprocess.run(["bash", str(CPP / "build.sh")], check=True, capture_output=True, timeout=600)
    out = subprocess.run([str(CPP / "load_predictor"), str(command_files.ts)], check=True, capture_output=True,
                         text=True, timeout=120).stdout
    got = re.search(r"states (\d+), rollout \[(\d+), (\d+), (\d+)\], final depth (\S+) m, final propeller (\S+) rpm",
                    out)
    assert got is not None, out
    x0 = torch.zeros(2, 12, dtype=torch.float64)
    x0[:, 2], x0[:, 6] = 10.0, 1.3
    u = torch.zeros(2, 10, 3, dtype=torch.float64)
    u[..., 2] = 1000.0
    pred = command_files.pred
    with torch.no_grad():
        ref = pred.rollout(x0, u, pred.fuzzy_nominal.expand(2, pred.p_dim))[0, 10]
    assert "rules 1" in out and [int(got.group(i)) for i in range(1, 5)] == [15, 2, 11, 15]
    assert float(got.group(5)) == pytest.approx(float(ref[2]), rel=1e-5)  # C++ prints 6 significant digits
    assert float(got.group(6)) == pytest.approx(float(ref[14]), rel=1e-5)
