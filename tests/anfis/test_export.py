import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings

import pytest
import torch

from neurofuzzy.anfis import ANFIS, MEMBERSHIP_FUNCTIONS, export_program, export_torchscript, script_model
from neurofuzzy.export import load_predictor, safe_load


def _model(partition="cluster", mf="gbellmf", order=1, tnorm="prod", dtype=torch.float32, outputs=2):
    g = torch.Generator().manual_seed(0)
    X = torch.rand(64, 3, generator=g, dtype=torch.float64)
    Y = torch.stack([X[:, 0] * X[:, 1], torch.sin(3 * X[:, 2])] [:outputs], 1)
    if partition == "grid":
        m = ANFIS.from_grid(X, [2, 3], n_outputs=outputs, mf=mf, order=order, tnorm=tnorm, premise_inputs=[0, 2], y=Y)
    else:
        m = ANFIS.from_clusters(X, 4, n_outputs=outputs, mf=mf, order=order, tnorm=tnorm, premise_inputs=[1, 2], y=Y)
    return m.to(dtype), X.to(dtype)


@pytest.mark.parametrize("partition", ["grid", "cluster"])
@pytest.mark.parametrize("mf", sorted(MEMBERSHIP_FUNCTIONS))
def test_scripted_equals_eager(partition, mf):
    model, X = _model(partition, mf)
    scripted = script_model(model)
    with torch.no_grad():
        torch.testing.assert_close(scripted(X), model(X), rtol=0, atol=0)
        torch.testing.assert_close(scripted.firing_strengths(X), model.firing_strengths(X), rtol=0, atol=0)


@pytest.mark.parametrize("order,tnorm", [(0, "prod"), (1, "min")])
def test_scripted_and_exported_equal_eager_other_variants(tmp_path, order, tnorm):
    model, X = _model("grid", "gaussmf", order=order, tnorm=tnorm)
    with torch.no_grad():
        torch.testing.assert_close(script_model(model)(X), model(X), rtol=0, atol=0)
        export_program(model, tmp_path / "m.pt2")
        torch.testing.assert_close(load_predictor(tmp_path / "m.pt2")[0](X), model(X), rtol=1e-6, atol=1e-7)


def test_exported_program_dynamic_batch(tmp_path):
    model, X = _model("cluster", "gaussmf", dtype=torch.float64)
    path = export_program(model, tmp_path / "m.pt2")
    prog, meta = load_predictor(path)
    assert meta["format"] == "neurofuzzy.anfis" and meta["n_inputs"] == 3 and meta["input_names"] == ["x1", "x2", "x3"]
    with torch.no_grad():
        for b in (1, 5, 64):
            torch.testing.assert_close(prog(X[:b]), model(X[:b]), rtol=1e-12, atol=1e-12)


def test_torchscript_metadata_and_no_deprecation_warning(tmp_path):
    model, X = _model()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        path = export_torchscript(model, tmp_path / "m.ts", input_names=["a", "b", "c"], metadata={"source": "t"})
        module, meta = load_predictor(path)
    assert meta["n_inputs"] == 3 and meta["n_outputs"] == 2 and meta["input_names"] == ["a", "b", "c"]
    assert meta["output_names"] == ["y1", "y2"] and meta["source"] == "t"
    # the names and the description are attributes of the module too (what torch.jit.load alone shows)
    assert module.input_names == ["a", "b", "c"] and module.output_names == ["y1", "y2"]
    assert json.loads(module.metadata_json) == meta
    rebuilt = ANFIS.from_config(meta["config"])
    rebuilt.load_state_dict(model.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(module(X), rebuilt(X), rtol=0, atol=0)
    bad = tmp_path / "junk.ts"
    bad.write_text("not a model")
    with pytest.raises(ValueError, match="junk.ts: not an exported predictor"):
        load_predictor(bad)
    with pytest.raises(ValueError, match=r"input_names must name each of the model's 3 inputs, got 2"):
        export_torchscript(model, tmp_path / "n.ts", input_names=["a", "b"])
    assert not (tmp_path / "n.ts").exists()


def test_saved_models_run_in_a_fresh_process_without_the_package(tmp_path):
    model, X = _model("grid", "gbellmf")
    export_torchscript(model, tmp_path / "m.ts")
    export_program(model, tmp_path / "m.pt2")
    torch.save(X, tmp_path / "x.pt")
    shutil.copy(safe_load.__file__, tmp_path / "safe_load.py")  # the README's recipe: a torch-only copy
    site = os.path.dirname(os.path.dirname(torch.__file__))  # torch's site-packages, without .pth processing
    code = textwrap.dedent(f"""
        import sys
        sys.path.append({site!r})
        try:
            import neurofuzzy
        except ImportError:
            pass
        else:
            raise SystemExit("neurofuzzy is importable: " + str(neurofuzzy.__file__))
        import torch
        sys.path.insert(0, ".")
        from safe_load import load
        x = torch.load("x.pt")
        with torch.no_grad():
            torch.save(torch.jit.load("m.ts")(x), "y_ts.pt")
            f, meta = load("m.pt2")
            assert meta["n_inputs"] == 3, meta
            torch.save(f(x), "y_pt2.pt")
        print("ok")
    """)
    # -I: no PYTHONPATH/user site/cwd on sys.path; -S: no site-packages .pth files (the editable install's finder)
    res = subprocess.run([sys.executable, "-I", "-S", "-W", "ignore", "-c", code], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr + res.stdout
    with torch.no_grad():
        expect = model(X)
    assert torch.equal(torch.load(tmp_path / "y_ts.pt"), expect)
    torch.testing.assert_close(torch.load(tmp_path / "y_pt2.pt"), expect, rtol=1e-6, atol=1e-7)
