"""The user's commands under torchrun: `torchrun -m neurofuzzy simulate|infosets` (the launcher path; `run` is in
test_torchrun.py)."""


import torch

from neurofuzzy.cli import main
from neurofuzzy.data import load_dataset
from neurofuzzy.infosets import load_infosets
from neurofuzzy.utils import write_toml
from tests.distributed.test_torchrun import torchrun

SIM = {"vehicle": {"preset": "remus100"}, "fuzzy": {"C_d": {"spread": 0.15}, "CL_delta_r": {"spread": 0.1}},
       "sampling": {"method": "grid", "points": 3}, "simulation": {"duration": 5.0, "step": 0.05}}


def test_simulate_and_infosets_commands_under_torchrun_equal_one_process(tmp_path):
    cfg = write_toml(SIM, tmp_path / "sim.toml")
    one, two = tmp_path / "one.pt", tmp_path / "two.pt"
    proc, _ = torchrun("-m", "neurofuzzy", "simulate", cfg, "--out", two, "--quiet", done=two)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("wrote ") == 1  # rank 0 alone writes and reports
    assert main(["simulate", str(cfg), "--out", str(one), "--quiet"]) == 0  # one process: this one
    a, b = load_dataset(one), load_dataset(two)
    assert torch.allclose(a.states, b.states, rtol=0, atol=1e-12) and torch.equal(a.params.values, b.params.values)
    proc, _ = torchrun("-m", "neurofuzzy", "infosets", two, "--quiet", done=tmp_path / "two.infosets.pt")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert main(["infosets", str(one), "--quiet"]) == 0
    ea, eb = load_infosets(tmp_path / "one.infosets.pt").ellipsoids, load_infosets(tmp_path / "two.infosets.pt").ellipsoids
    assert torch.allclose(ea.shape, eb.shape, rtol=0, atol=1e-12)
