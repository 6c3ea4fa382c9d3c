"""The exported files: content hash (a flipped byte is named), safe .pt2 loading (crafted files run nothing),
metadata round trip through a re-export, and the predictor's argument checks in the loaded files."""

import builtins
import io
import json
import math
import re
import zipfile

import pytest
import torch

from neurofuzzy.export import (FuzzyPredictor, load_predictor, read_metadata, save_predictor, save_program,
                               save_torchscript)
from neurofuzzy.export import safe_load
from neurofuzzy.export.files import torchscript_bytes
from tests.export.blocked import run_without_package
from tests.export.test_predictor import _inputs, _model

ENVELOPE = {"state_lo": [-1.0, -math.inf, 0.0, -2.0], "state_hi": [1.0, 2.0, math.inf, 2.0],
            "control_lo": [0.0, -1.0], "control_hi": [1.0, 1.0]}
EXTRA = {"vehicle": "REMUS 100", "epsilon_levels": {"test": 0.02, "validation": 0.03}}
DAMAGED = r"content hash mismatch \(file damaged or edited\); re-export it with `neurofuzzy export RUN_DIR`"


def _predictor() -> FuzzyPredictor:
    return FuzzyPredictor(_model(), fuzzy_lower=[0.8, 1.0, -0.2], fuzzy_nominal=[1.0, 2.0, 0.0],
                          fuzzy_upper=[1.1, 3.0, 0.1], state_names=["a", "b", "c", "d"], control_names=["u1", "u2"],
                          param_names=["k", "m", "c"], dt=0.5, epsilon_level=0.02, epsilon_star=0.05, rules=3,
                          envelope=ENVELOPE, extra_metadata=EXTRA)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """(predictor, its .ts, its .pt2 of a 7-step rollout)."""
    root = tmp_path_factory.mktemp("files")
    pred = _predictor()
    ts, pt2 = save_predictor(pred, root / "p.ts", root / "p.pt2", method="rollout", horizon=7)
    return pred, ts, pt2


def _entries(path):
    with zipfile.ZipFile(path) as z:
        return [(i.filename, z.read(i)) for i in z.infolist()]


def _write(path, entries, *, rehash=True):
    """A zip of ``entries`` [(name, bytes)], stored; with ``rehash`` the project's hash entry recomputed (what an
    editor who knows the format does)."""
    root = entries[0][0].split("/", 1)[0]
    rel = {n.split("/", 1)[1]: d for n, d in entries}
    if rehash:
        rel["extra/" + safe_load.HASH_FILE] = safe_load.content_hash(rel).encode()
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as z:
        for name, data in rel.items():
            z.writestr(f"{root}/{name}", data)
    return path


def _flip_byte_in(path, pattern, out):
    """Copy ``path`` to ``out`` with one byte flipped in the middle of the largest entry whose name matches
    ``pattern`` (the model's consequents; zip headers and CRC left as they were: what a damaged disk or a stray
    write does)."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = max((i for i in z.infolist() if re.search(pattern, i.filename)), key=lambda i: i.file_size)
    name_len, extra_len = int.from_bytes(data[info.header_offset + 26:info.header_offset + 28], "little"), \
        int.from_bytes(data[info.header_offset + 28:info.header_offset + 30], "little")
    start = info.header_offset + 30 + name_len + extra_len  # the entry's data, stored uncompressed
    data[start + info.file_size // 2] ^= 0x10
    out.write_bytes(bytes(data))
    return out


# --- the content hash ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,entry", [("ts", r"/data/\d+$"), ("pt2", r"/data/weights/weight_\d+$")])
def test_a_flipped_byte_in_tensor_data_is_named(files, tmp_path, kind, entry):
    pred, ts, pt2 = files
    bad = _flip_byte_in(ts if kind == "ts" else pt2, entry, tmp_path / f"predictor.{kind}")
    if kind == "ts":  # what torch alone makes of it: loads, and computes something else
        x0, u, p = _inputs()
        with torch.no_grad():
            assert not torch.equal(torch.jit.load(str(bad)).rollout(x0, u, p), pred.rollout(x0, u, p))
    with pytest.raises(ValueError, match=rf"predictor\.{kind}: {DAMAGED}"):
        load_predictor(bad)


@pytest.mark.parametrize("kind", ["ts", "pt2"])
def test_an_edited_entry_with_a_valid_crc_is_named(files, tmp_path, kind):
    """A tool that rewrites the zip (fresh CRC-32) but does not know the project's hash."""
    _, ts, pt2 = files
    entries = _entries(ts if kind == "ts" else pt2)
    i = next(k for k, (n, _) in enumerate(entries) if n.endswith("extra/metadata.json"))
    meta = json.loads(entries[i][1])
    meta["epsilon_level"] = 0.001  # a better-looking ε-level
    entries[i] = (entries[i][0], json.dumps(meta).encode())
    bad = _write(tmp_path / f"edited.{kind}", entries, rehash=False)
    with pytest.raises(ValueError, match=rf"edited\.{kind}: {DAMAGED}"):
        load_predictor(bad)


@pytest.mark.parametrize("kind", ["ts", "pt2"])
def test_read_metadata_is_the_loaders_metadata_and_checks_the_hash(files, tmp_path, kind):
    _, ts, pt2 = files
    path = ts if kind == "ts" else pt2
    assert read_metadata(path) == load_predictor(path)[1] and read_metadata(path)["fuzzy"]
    entries = _entries(path)
    i = next(k for k, (n, _) in enumerate(entries) if n.endswith("extra/metadata.json"))
    entries[i] = (entries[i][0], entries[i][1].replace(b'"', b"'", 1))
    with pytest.raises(ValueError, match=rf"edited\.{kind}: {DAMAGED}"):
        read_metadata(_write(tmp_path / f"edited.{kind}", entries, rehash=False))
    with pytest.raises(ValueError, match="unknown predictor file kind"):
        read_metadata(tmp_path / "x.pt")


def test_a_file_without_a_hash_is_refused_unless_asked(files, tmp_path):
    pred, _, _ = files
    plain = tmp_path / "plain.ts"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 1)), str(plain))
    with pytest.raises(ValueError, match=r"plain\.ts: no content hash .*pass require_hash=False"):
        load_predictor(plain)
    module, meta = load_predictor(plain, require_hash=False)
    assert meta == {} and module(torch.zeros(1, 2)).shape == (1, 1)


def test_the_hash_covers_every_entry_but_torchs_serialization_id(files):
    _, ts, _ = files
    rel = {n.split("/", 1)[1]: d for n, d in _entries(ts)}
    stored = rel["extra/" + safe_load.HASH_FILE].decode()
    assert stored == safe_load.content_hash(rel) and stored.startswith("sha256:") and len(stored) == 7 + 64
    assert safe_load.content_hash(dict(rel, **{".data/serialization_id": b"other"})) == stored
    for name in rel:
        if name not in (".data/serialization_id", "extra/" + safe_load.HASH_FILE):
            assert safe_load.content_hash(dict(rel, **{name: rel[name] + b"\0"})) != stored, name


def test_writing_twice_gives_the_same_content_hash(files):
    """torch writes the same entries each time (but the serialization id), so the hash names the content."""
    pred, ts, _ = files
    with zipfile.ZipFile(io.BytesIO(torchscript_bytes(pred))) as z:
        again = {i.filename.split("/", 1)[1]: z.read(i) for i in z.infolist()}
    first = {n.split("/", 1)[1]: d for n, d in _entries(ts)}
    assert safe_load.content_hash(again) == safe_load.content_hash(first)


# --- metadata: one object, reproduced by a re-export ----------------------------------------------------------
def test_reexport_from_the_loaded_files_metadata_reproduces_every_key(files, tmp_path):
    pred, ts, pt2 = files
    assert FuzzyPredictor.from_metadata(_model(), load_predictor(pt2)[1]).metadata() == pred.metadata()
    _, meta = load_predictor(ts)
    rebuilt = FuzzyPredictor.from_metadata(_model(), meta)
    assert rebuilt.metadata() == pred.metadata()
    again = save_predictor(rebuilt, tmp_path / "again.ts", tmp_path / "again.pt2", method="rollout", horizon=7)
    for first, second in zip((ts, pt2), again):
        a, b = load_predictor(first)[1], load_predictor(second)[1]
        assert sorted(a) == sorted(b)
        for key in a:
            assert a[key] == b[key], key
    assert meta["vehicle"] == "REMUS 100" and meta["epsilon_levels"] == EXTRA["epsilon_levels"]  # what re-export
    # used to drop
    assert meta["envelope"]["state_lo"][1] is None  # -inf as null
    assert torch.equal(rebuilt.state_lo, pred.state_lo) and torch.equal(rebuilt.fuzzy_upper, pred.fuzzy_upper)


def test_from_metadata_refuses_foreign_or_mismatched_metadata(files):
    pred, _, _ = files
    meta = pred.metadata()
    with pytest.raises(ValueError, match="not a fuzzy predictor's metadata"):
        FuzzyPredictor.from_metadata(_model(), {"format": "neurofuzzy.anfis"})
    with pytest.raises(ValueError, match="lacks rules"):
        FuzzyPredictor.from_metadata(_model(), {k: v for k, v in meta.items() if k != "rules"})
    with pytest.raises(ValueError, match=r"the model is float32 but the metadata says float64; cast the model"):
        FuzzyPredictor.from_metadata(_model().float(), meta)
    for key in ("dt", "controls", "actuators"):  # derived from the arguments and the model
        with pytest.raises(ValueError, match=f"extra_metadata may not set {key}"):
            FuzzyPredictor(_model(), fuzzy_lower=[0, 0, 0], fuzzy_nominal=[0, 0, 0], fuzzy_upper=[0, 0, 0],
                           state_names="abcd", control_names=["u1", "u2"], param_names="kmc", dt=0.5,
                           epsilon_level=0.0, epsilon_star=1.0, rules=3, extra_metadata={key: 1.0})


# --- argument checks, eager and in the loaded files -----------------------------------------------------------
def _bad_calls(m, x0, u, p):
    f32 = "expected float64 \\(the predictor's dtype\\), got float32; call {}\\.double\\(\\)"
    return [
        (lambda: m.rollout(x0.float(), u, p), f32.format("x0")),
        (lambda: m.rollout(x0, u, p.float()), f32.format("p")),
        (lambda: m.step(x0, u[:, 0].float(), p), f32.format("u")),
        (lambda: m.rollout(x0, u, p[:, :1]), r"p must have shape \(batch, 3\), one row of the parameters \[k, m, c\] "
                                             r"per vehicle; got \(5, 1\) \(it is not broadcast"),
        (lambda: m.rollout(x0, u, p[:1]), "p has batch size 1 but x has 5"),
        (lambda: m.rollout(x0[:, :3], u, p), r"x0 must have shape \(batch, 4\), one row of the states \[a, b, c, d\] "
                                             r"per vehicle; got \(5, 3\)"),
        (lambda: m.rollout(x0, u[:, 0], p), r"u must have shape \(batch, time, 2\), the controls \[u1, u2\]; got "
                                            r"\(5, 2\)"),
        (lambda: m.step(x0, u, p), r"u must have shape \(batch, 2\)"),
        (lambda: m.alpha_cut(1.5), r"alpha must lie in \[0, 1\] \(1: the nominal p0, 0: the support\), got 1\.5"),
        (lambda: m.alpha_cut(-0.1), r"alpha must lie in \[0, 1\]"),
        (lambda: m.alpha_tube(x0, u, torch.tensor([0.0, 2.0], dtype=torch.float64)),
         r"alphas must lie in \[0, 1\] .*got 2\.0?"),
        (lambda: m.alpha_tube(x0, u, torch.tensor([float("nan")], dtype=torch.float64)), r"alphas must lie in"),
    ]


def test_bad_arguments_are_refused_eager_and_in_the_loaded_ts(files):
    pred, ts, _ = files
    scripted, _ = load_predictor(ts)
    x0, u, p = _inputs()
    for module, error in ((pred, ValueError), (scripted, torch.jit.Error)):  # TorchScript wraps the ValueError
        for call, pattern in _bad_calls(module, x0, u, p):
            with pytest.raises(error, match=pattern):
                call()
    with torch.no_grad():  # and good calls still agree
        assert torch.equal(scripted.rollout(x0, u, p), pred.rollout(x0, u, p))
        assert torch.equal(scripted.alpha_cut(0.25)[0], pred.alpha_cut(0.25)[0])


def test_the_pt2_program_checks_dtype_and_shapes(files):
    pred, _, pt2 = files
    program, meta = load_predictor(pt2)
    assert meta["export_method"] == "rollout" and meta["export_horizon"] == 7
    x0, u, p = _inputs()
    with pytest.raises(RuntimeError, match="Tensor dtype mismatch! Expected: Double, Got: float"):
        program(x0.float(), u, p)
    with pytest.raises(Exception, match=r"p\.size\(\)\[1\] == 3|Expected input at .*p.* to be equal to 3"):
        program(x0, u, p[:, :1])
    with torch.no_grad():
        torch.testing.assert_close(program(x0, u, p), pred.rollout(x0, u, p), rtol=0, atol=1e-12)


# --- crafted .pt2 files: nothing runs through any documented path ---------------------------------------------
class _Touch:
    """Unpickling this opens (creates) the marker file."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return builtins.open, (self.path, "w")


def _pickled(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _crafts(pt2, folder):
    """{name: (crafted .pt2, its marker)}: each would create its marker through plain torch.export.load (and
    calling the module), each with the project's hash recomputed so that only the safety check stands between."""
    entries = _entries(pt2)
    out = {}

    def craft(name, change):
        marker = folder / f"{name}.marker"
        new = [(n, change(n, d, marker)) for n, d in entries]
        extra = getattr(change, "extra", None)
        if extra:
            new += [(entries[0][0].split("/", 1)[0] + "/" + extra[0], extra[1](marker))]
        out[name] = (_write(folder / f"{name}.pt2", new), marker)

    def sample_inputs(n, d, marker):
        return _pickled((_Touch(marker),)) if n.endswith("data/sample_inputs/model.pt") else d

    def pickled_weight(n, d, marker):
        if n.endswith("model_weights_config.json"):
            cfg = json.loads(d)
            first = next(iter(cfg["config"]))
            cfg["config"][first].update(use_pickle=True, path_name="weight_0")
            return json.dumps(cfg).encode()
        return _pickled(_Touch(marker)) if n.endswith("data/weights/weight_0") else d

    def guard(n, d, marker):
        if n.endswith("models/model.json"):
            prog = json.loads(d)
            prog["guards_code"].append(f"open({str(marker)!r}, 'w') is not None")
            return json.dumps(prog).encode()
        return d

    def expression(n, d, marker):
        if n.endswith("models/model.json"):
            text = d.decode()
            evil = f"Symbol('s4', positive=True, integer=True) + 0*len(open({str(marker)!r}, 'w').name)"
            return text.replace("Symbol('s4', positive=True, integer=True)", evil.replace("'", "\\u0027")).encode()
        return d

    def legacy_weights(n, d, marker):
        return d

    legacy_weights.extra = ("data/weights/model.pt", lambda marker: _pickled({"w": _Touch(marker)}))
    for name, change in (("sample_inputs", sample_inputs), ("pickled_weight", pickled_weight), ("guard", guard),
                         ("expression", expression), ("legacy_weights", legacy_weights)):
        craft(name, change)
    return out


def _plain_torch_runs(path, marker) -> bool:
    """What a user without neurofuzzy's checks gets: torch.export.load, .module(), one call; did the marker appear?"""
    try:
        m = torch.export.load(str(path)).module()
        m(torch.zeros(2, 4, dtype=torch.float64), torch.zeros(2, 7, 2, dtype=torch.float64),
          torch.tensor([[1.0, 2.0, 0.0]] * 2, dtype=torch.float64))
    except Exception:
        pass
    return marker.exists()


_SAFE_LOAD = """
    import json, sys
    sys.path.insert(0, sys.argv[1])
    from safe_load import load
    res = {}
    for path in sys.argv[2:]:
        try:
            load(path)
            res[path] = "loaded"
        except ValueError as exc:
            res[path] = str(exc)
    print(json.dumps(res))
"""


@pytest.fixture(scope="module")
def crafts(files, tmp_path_factory):
    return _crafts(files[2], tmp_path_factory.mktemp("crafts"))


@pytest.mark.slow
def test_each_crafted_program_runs_its_code_in_plain_torch(crafts):
    """The crafts are real: plain torch.export.load (+ .module() and a call) creates each marker (harmless empty
    files); the tests below show that no documented path does."""
    assert {name: _plain_torch_runs(*c) for name, c in crafts.items()} == {name: True for name in crafts}
    for _, marker in crafts.values():
        marker.unlink()


def test_load_predictor_and_predict_refuse_crafted_programs_in_one_line(crafts, tmp_path):
    for name, (path, marker) in crafts.items():
        with pytest.raises(ValueError, match=rf"{name}\.pt2: refused, ") as info:
            load_predictor(path)
        assert "\n" not in str(info.value), name
        assert not marker.exists(), name
    # neurofuzzy predict takes only the .ts: it refuses a .pt2 before reading it
    from neurofuzzy.cli import main

    (tmp_path / "c.csv").write_text("time,u1,u2\n0,0,0\n1,0,0\n")
    assert main(["predict", str(crafts["sample_inputs"][0]), str(tmp_path / "c.csv"), "--out",
                 str(tmp_path / "o.csv")]) == 2
    assert not any(m.exists() for _, m in crafts.values())


def test_the_readme_recipe_without_neurofuzzy_refuses_crafted_programs(files, crafts, tmp_path):
    """The README's way to load a .pt2 where neurofuzzy is not installed: a torch-only copy of safe_load.py."""
    (tmp_path / "safe_load.py").write_text(open(safe_load.__file__).read())
    pt2 = files[2]
    got = run_without_package(_SAFE_LOAD, str(tmp_path), *[str(p) for p, _ in crafts.values()], str(pt2))
    assert got.pop(str(pt2)) == "loaded"
    assert all(v.startswith(f"{p}: refused, ") for p, v in got.items()), got
    assert not any(m.exists() for _, m in crafts.values())


def test_the_checks_pass_what_the_project_writes(files):
    """The real file passes every check (the crafts above differ from it in one entry each)."""
    _, _, pt2 = files
    rel = {n.split("/", 1)[1]: d for n, d in _entries(pt2)}
    safe_load.check_program_entries(pt2, rel)
    assert safe_load._plain_expression("Symbol('s4', positive=True, integer=True)")
    assert safe_load._plain_expression("2*s4 + FloorDiv(s77, 2)")
    assert not safe_load._plain_expression("__import__('os')")
    assert not safe_load._plain_expression("exec(s0)")


def test_save_program_and_torchscript_write_any_module(tmp_path):
    lin = torch.nn.Linear(3, 2).double()
    ts = save_torchscript(lin, tmp_path / "l.ts", metadata={"what": "linear"})
    pt2 = save_program(lin, tmp_path / "l.pt2", (torch.zeros(2, 3, dtype=torch.float64),), metadata={"what": "l"})
    m, meta = load_predictor(ts)
    assert meta == {"what": "linear"} and json.loads(m.metadata_json) == meta
    f, meta = load_predictor(pt2)
    x = torch.randn(5, 3, dtype=torch.float64)
    with torch.no_grad():
        torch.testing.assert_close(f(x), lin(x))
    assert meta == {"what": "l"}
    with pytest.raises(TypeError, match="give example inputs args for a Linear"):
        save_program(lin, tmp_path / "x.pt2")
    with pytest.raises(ValueError, match=r"a rollout program needs horizon >= 1 model steps, got 0"):
        save_program(_predictor(), tmp_path / "x.pt2", horizon=0)
    assert not (tmp_path / "x.pt2").exists()


def test_program_export_does_not_run_prepare_script():
    """prepare_script() traces at one batch size: right for TorchScript, wrong for torch.export (it would fix the
    batch size), so only the TorchScript copy runs it."""
    from neurofuzzy.export.files import frozen_copy

    class Hooked(torch.nn.Linear):
        prepared = False

        def prepare_script(self):
            self.prepared = True

    assert frozen_copy(Hooked(2, 1)).prepared and not frozen_copy(Hooked(2, 1), for_script=False).prepared
    assert safe_load._plain_expression("Mul(Integer(60), Symbol('s44', positive=True, integer=True))")
