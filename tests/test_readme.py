"""The README's Python snippets run as written (the pipeline one on the tests' seconds-long config instead of the
built-in default), and the predictor snippet runs where neurofuzzy cannot be imported, as it claims."""

import os
import re
import shutil
from pathlib import Path

import pytest
import torch

from tests.export.blocked import run_without_package

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "pipeline" / "tiny_control.toml"


def _python_blocks() -> list:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def _block(marker: str) -> str:
    found = [b for b in _python_blocks() if marker in b]
    assert len(found) == 1, f"expected one README python block containing {marker!r}, found {len(found)}"
    return found[0]


@pytest.fixture
def in_tmp(tmp_path):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        yield tmp_path
    finally:
        os.chdir(cwd)


def test_readme_has_the_snippets_this_file_runs():
    assert len(_python_blocks()) == 5


def test_compiled_predictor_snippet(in_tmp):
    """The README's compiled-predictor recipe on a compiled physics model without rules in out/run (what `neurofuzzy
    run` writes when it selects one), with the previous snippet's x0, u, p and x: it rolls out and steps, equal to the
    torch model."""
    import dataclasses

    import torch

    from neurofuzzy.dynamics import remus100
    from neurofuzzy.export.compiled import compile_physics_predictor
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config

    cfg = model_config(vehicle=remus100().to_dict(), names=("C_d", "CL_delta_r"), lower=(0.357, 0.45),
                       nominal=(0.42, 0.5), upper=(0.483, 0.55), n_rules=1, dt=0.1)
    model = PhysicsFuzzyModel(dataclasses.replace(cfg, rules_active=False))
    if compile_physics_predictor(model, in_tmp / "out" / "run" / "predictor_compiled.so", verbose=False) is None:
        pytest.skip("no working C compiler")
    B, T = 4, 30
    x0 = torch.zeros(B, 12, dtype=torch.float64)
    x0[:, 2], x0[:, 6] = 10.0, 1.3
    u = torch.zeros(B, T, 3, dtype=torch.float64)
    u[..., 2], u[:, 5:, 0] = 1000.0, 0.15
    p = torch.tensor([[0.42, 0.5]], dtype=torch.float64).expand(B, 2).contiguous()
    x = model.initial_state(x0, u[:, 0], p)
    scope = {"x0": x0, "u": u, "p": p, "x": x}
    exec(compile(_block("predictor_compiled_loader"), "README compiled predictor", "exec"), scope)
    with torch.no_grad():
        assert torch.allclose(scope["traj"], model.rollout(x0, u, p), rtol=1e-10, atol=1e-10)
        assert torch.allclose(scope["x1"], model.step(x, u[:, 0], p), rtol=1e-10, atol=1e-10)


def test_quick_start_snippet(capsys):
    scope: dict = {}
    exec(compile(_block("make_maneuver"), "README quick start", "exec"), scope)
    assert tuple(scope["traj"].states.shape) == (27, 3001, 12)
    assert bool(torch.isfinite(scope["traj"].states).all())
    assert "torch.Size([3001, 12]) torch.Size([3001, 12, 12])" in capsys.readouterr().out
    # every state of the cloud lies in its ellipsoid {x: (x − c)ᵀ D⁻¹ (x − c) ≤ 1} (the printed shapes are not
    # the whole point); D⁻¹ applied by a plain solve, not the package's Cholesky path
    E, pts = scope["E"], scope["traj"].states.transpose(0, 1)
    d = pts - E.center.unsqueeze(1)  # (T, Q, n)
    q = (d * torch.linalg.solve(E.shape, d.mT).mT).sum(-1)
    assert float(q.max()) <= 1 + 1e-6


def test_pipeline_and_predictor_snippets(in_tmp, capsys, tiny_run):
    code = _block("run_pipeline")
    assert "RunConfig.from_toml()" in code and "resume=True" in code
    # the session's tiny run (the same config) stands for an interrupted run of the snippet: the snippet resumes it
    # (every stage loads from the files), which is what `resume=True` promises; the pipeline itself runs in the
    # fixture
    shutil.copytree(tiny_run[1], in_tmp / "out" / "python_run")
    scope: dict = {}
    exec(compile(code.replace("RunConfig.from_toml()", f"RunConfig.from_toml({str(TINY)!r})"),
                 "README pipeline", "exec"), scope)
    assert scope["result"].selected is not None
    printed = capsys.readouterr().out.split("\n")[-2]  # "<selected name> <its test ε-level>"
    assert printed.startswith(scope["result"].selected.name + " ") and float(printed.split()[-1]) > 0
    run = in_tmp / "out" / "python_run"
    assert (run / "predictor.ts").is_file() and (run / "predictor.pt2").is_file()
    assert sorted(p.name for p in (in_tmp / "out").iterdir()) == ["python_run"]  # not the first command's out/run

    predictor = _block("predictor.ts")
    shutil.copy(ROOT / "neurofuzzy" / "export" / "safe_load.py", in_tmp)  # the recipe's torch-only .pt2 loader
    shutil.copytree(run, in_tmp / "out" / "run")  # the recipe reads the folder `neurofuzzy run --out out/run` fills
    report = run_without_package(
        # a user's script beside the copied safe_load.py: its folder is on sys.path (python -I leaves it off)
        f"import os, sys\nos.chdir({str(in_tmp)!r})\nsys.path.insert(0, {str(in_tmp)!r})\n" + predictor
        + "\nprint(json.dumps({'traj': list(traj.shape), 'lo': list(lo.shape), 'inside': list(inside.shape),"
          " 'finite': bool(torch.isfinite(traj).all() and torch.isfinite(x).all()),"
          " 'same': float((x - traj[:, -1]).abs().max()), 'method': meta.get('model', '')}))",
        timeout=300)
    assert report["traj"] == [4, 301, 15] and report["lo"] == [1, 3, 301, 15] and report["inside"] == [4, 300]
    assert report["finite"] and "physics" in report["method"]
    # the .pt2 step program looped in Python and the TorchScript rollout: measured 0.0 on the float64 tiny config;
    # the bound leaves room for a float32 config, whose two graphs may order operations differently
    assert report["same"] < 1e-4
    capsys.readouterr()


def test_anfis_snippet(in_tmp, capsys):
    scope: dict = {}
    exec(compile(_block("mackey_glass_pairs"), "README ANFIS", "exec"), scope)
    out = capsys.readouterr().out
    assert float(out.split("check NDEI ")[1].split()[0]) <= 0.0072  # issue 4's bound
    assert out.splitlines()[1].startswith("rule 1: if x(t-18) is A1 and")
    loaded = torch.jit.load(str(in_tmp / "out" / "anfis" / "mg.ts"))  # its own folder
    assert sorted(p.name for p in in_tmp.iterdir()) == ["out"] and sorted(p.name for p in (in_tmp / "out").iterdir()) \
        == ["anfis"]
    xc = scope["xc"].float()
    with torch.no_grad():
        torch.testing.assert_close(loaded(xc).reshape(-1), scope["model"](xc).reshape(-1))


def _section(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def test_glossary_is_the_reports_word_for_word():
    """README's glossary carries every entry of the one written into report.md (neurofuzzy.pipeline.report)."""
    from neurofuzzy.pipeline.report import GLOSSARY, glossary_markdown

    section = _section("Glossary")
    for line in glossary_markdown().splitlines():
        assert line in section, f"README's Glossary lacks or differs from: {line[:80]}..."
    terms = {"ε-level", "ε*", "D_add", "splits", "status", "verdict", "α-cuts", "necessity", "J1", "in_envelope"}
    assert all(any(t in term for term, _ in GLOSSARY) for t in terms)
    assert "NOT USEFUL" in section and "holdout_vectors" in section


def test_every_snippet_says_what_it_prints_and_how_long_it_takes():
    text = (ROOT / "README.md").read_text()
    for marker in ("make_maneuver", "run_pipeline", "mackey_glass_pairs", "predictor.ts"):
        after = text[text.index(_block(marker)) + len(_block(marker)):][:900]
        assert re.search(r"prints", after) and re.search(r"takes about \d", after), marker
