import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.infosets import (compute_infosets, compute_infosets_from_arrays, default_infosets_path, load_infosets,
                                 save_infosets)
from tests.data.helpers import synthetic_dataset


def small_dataset():
    ds = synthetic_dataset(q_points=3, steps=6)
    ds.states[:, 0] = ds.states[0, 0]  # every trajectory starts from one state (t0 is a single-point cloud)
    return ds


def test_compute_from_dataset_and_roundtrip(tmp_path):
    ds = small_dataset()
    res = compute_infosets(ds, alphas=[0.0, 1.0])
    assert res.ellipsoids.center.shape == (7, 12) and res.j1.shape == (7,)
    assert res.ellipsoids.padded[0]
    assert float(res.tube.required_scale(ds.states)) <= 1.0  # default eps_add holds the data
    torch.testing.assert_close(res.delta, 1e-3 * res.tube.eps_add.sqrt())
    assert (res.ellipsoids.mahalanobis(ds.states.transpose(0, 1)) <= 1 + 1e-9).all()
    path = default_infosets_path(tmp_path / "remus.pt")
    assert path.name == "remus.infosets.pt"
    save_infosets(res, path)
    back = load_infosets(path)
    for a, b in [(res.ellipsoids.shape, back.ellipsoids.shape), (res.j1, back.j1), (res.tube.eps_add,
                 back.tube.eps_add), (res.fuzzy.ellipsoids[1].shape, back.fuzzy.ellipsoids[1].shape)]:
        assert torch.equal(a, b)
    assert back.state_names == res.state_names and back.method == "mvee"


def test_bad_files(tmp_path):
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "something else"}, foreign)
    with pytest.raises(ValueError, match="not a neurofuzzy information-sets file"):
        load_infosets(foreign)
    res = compute_infosets_from_arrays(torch.arange(3.0), torch.randn(4, 3, 2, dtype=torch.float64),
                                       torch.zeros(3, 2, dtype=torch.float64))
    good = save_infosets(res, tmp_path / "good.pt")
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good.read_bytes()[:100])
    with pytest.raises(ValueError, match="not a readable information-sets file"):
        load_infosets(trunc)
    with pytest.raises(FileNotFoundError, match="no such information-sets file"):
        load_infosets(tmp_path / "missing.pt")


def test_bad_arrays():
    with pytest.raises(ValueError, match=r"t must be \(3,\) and nominal \(3, 2\)"):
        compute_infosets_from_arrays(torch.arange(4.0), torch.randn(4, 3, 2), torch.zeros(3, 2))
    with pytest.raises(ValueError, match="unknown ellipsoid method"):
        compute_infosets_from_arrays(torch.arange(3.0), torch.randn(4, 3, 2), torch.zeros(3, 2), method="x")
    with pytest.raises(ValueError, match="eps_add must be finite and positive"):
        compute_infosets_from_arrays(torch.arange(3.0), torch.randn(4, 3, 2), torch.zeros(3, 2), eps_add=0.0)


def test_cli_infosets_and_plot(tmp_path, capsys):
    ds = small_dataset()
    data = ds.save(tmp_path / "d.pt")
    # a loose tol: this checks the plumbing; accuracy of mintrace is tested in test_mintrace.py
    assert main(["infosets", str(data), "--quiet", "--eps-add", "2.0", "--method", "mintrace", "--tol", "1e-2"]) == 0
    assert "wrote" in capsys.readouterr().out
    res = load_infosets(tmp_path / "d.infosets.pt")
    assert res.method == "mintrace" and torch.equal(res.tube.eps_add, torch.full((12,), 2.0, dtype=torch.float64))
    png = tmp_path / "d.png"
    assert main(["plot", str(data), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["infosets", str(data), "--method", "nope"]) == 2
    assert "unknown ellipsoid method 'nope'" in capsys.readouterr().err
    assert main(["infosets", str(data), "--eps-add", "-1", "--quiet"]) == 2
    assert "eps_add must be finite and positive" in capsys.readouterr().err
    assert main(["plot", str(data), "--out", str(tmp_path / "x.jpg")]) == 2


@pytest.mark.parametrize("method", ["mvee", "mintrace"])
def test_chunked_time_axis_gives_the_same_information_sets(method):
    """Clouds solved a few time steps at a time (the memory bound for large Q) give the same information sets as
    one solve of all of them, to the solver's tolerance (the batched active-set solver is not bit-identical across
    batch compositions)."""
    ds = small_dataset()
    whole = compute_infosets(ds, method=method, chunk_size=1024)
    chunked = compute_infosets(ds, method=method, chunk_size=2, threads=1)
    torch.testing.assert_close(chunked.tube.eps_add, whole.tube.eps_add, rtol=0, atol=0)
    torch.testing.assert_close(chunked.v, whole.v, rtol=0, atol=0)
    # the criterion each method minimises agrees to about its relative gap (1e-6 mvee, 1e-4 mintrace)
    crit = (lambda r: r.ellipsoids.log_volume()) if method == "mvee" else (lambda r: r.j1.log())
    assert float((crit(chunked) - crit(whole)).abs().max()) < (1e-5 if method == "mvee" else 1e-3)
    clouds = ds.states.transpose(0, 1)
    assert bool(chunked.ellipsoids.contains(clouds).all()) and bool(whole.ellipsoids.contains(clouds).all())


def test_nonfinite_states_are_refused():
    states = torch.randn(4, 3, 2, dtype=torch.float64)
    states[1, 2, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN or inf"):
        compute_infosets_from_arrays(torch.arange(3.0), states, torch.zeros(3, 2, dtype=torch.float64))
