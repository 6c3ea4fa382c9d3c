"""``neurofuzzy predict``: resampling of a controls table, the rollout, the α-tube, the envelope and every error
(on a small model without actuators, fast), then the commands of the controlled vehicle (the session's command
model): x0 without and with the actuator states, a command beyond saturation saturated and flagged, p outside the
support flagged."""

import csv
import math

import numpy as np
import pytest
import torch

from neurofuzzy.cli import main
from neurofuzzy.export import FuzzyPredictor, save_torchscript
from neurofuzzy.tms import DynamicModelConfig, FuzzyDynamicModel

STATES = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
CONTROLS = ["delta_r", "delta_s", "n"]
PARAMS = ["k", "m", "c"]
DT = 0.5
EXPECTED = "expected columns: time, delta_r (or delta_r_deg), delta_s (or delta_s_deg), n"

# A maneuver whose controls switch inside model steps, and its per-step means computed by hand (Δτ = 0.5 s):
#   step 0 [0, 0.5):   δr 0.1 for 0.2 s, 0.2 for 0.3 s -> 0.16;  δs 0 then -0.1 -> -0.06;  n 1000
#   step 1 [0.5, 1):   0.2, -0.1, 1200 (one switch, at the step's start)
#   step 2 [1, 1.5):   δr 0.2 for 0.3 s, 0 for 0.2 s -> 0.12;  δs -0.1 then 0.05 -> -0.04;  n 1200
#   step 3 [1.5, 2):   δr 0, 0.1, 0 for 0.1, 0.2, 0.2 s -> 0.04;  δs 0.05;  n 1200, 1000, 1200 -> 1120
# The last row only ends the maneuver: T = floor(2.0 / 0.5) = 4 steps.
MANEUVER = [(0.0, 0.1, 0.0, 1000), (0.2, 0.2, -0.1, 1000), (0.5, 0.2, -0.1, 1200), (1.3, 0.0, 0.05, 1200),
            (1.6, 0.1, 0.05, 1000), (1.8, 0.0, 0.05, 1200), (2.0, 0.0, 0.0, 0)]
BY_HAND = [[0.16, -0.06, 1000.0], [0.2, -0.1, 1200.0], [0.12, -0.04, 1200.0], [0.04, 0.05, 1120.0]]
AT_STEP_STARTS = [[0.1, 0.0, 1000.0], [0.2, -0.1, 1200.0], [0.2, -0.1, 1200.0], [0.0, 0.05, 1200.0]]
ENVELOPE = {"state_lo": [-1e3] * 12, "state_hi": [1e3] * 12, "control_lo": [-0.25, -0.25, 0.0],
            "control_hi": [0.25, 0.25, 1525.0]}


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _predictor(envelope) -> FuzzyPredictor:
    """An untrained 12-state REMUS-named model, scaled so that every control moves the states smoothly."""
    torch.manual_seed(0)
    model = FuzzyDynamicModel(DynamicModelConfig(n_states=12, n_controls=3, n_params=3, n_rules=2,
                                                 premise_states=(2, 6), dt=DT), dtype=torch.float64)
    with torch.no_grad():
        for prm in model.parameters():
            prm.copy_(0.3 * torch.randn_like(prm))
        model.x_scale.fill_(10.0)
        model.u_scale.copy_(torch.tensor([0.1, 0.1, 500.0]))
        model.dx_scale.fill_(0.1)
    return FuzzyPredictor(model, fuzzy_lower=[0.8, 1.0, -0.2], fuzzy_nominal=[1.0, 2.0, 0.0],
                          fuzzy_upper=[1.1, 3.0, 0.1], state_names=STATES, control_names=CONTROLS,
                          param_names=PARAMS, dt=DT, epsilon_level=0.02, epsilon_star=0.05, rules=2,
                          envelope=envelope)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """(eager predictor, run folder holding its predictor.ts, a predictor.ts without an envelope)."""
    root = tmp_path_factory.mktemp("predict")
    pred = _predictor(ENVELOPE)
    save_torchscript(pred, root / "run" / "predictor.ts")
    bare = save_torchscript(_predictor(None), root / "bare.ts")
    return pred, root / "run", bare


def _csv(path, header, rows):
    path.write_text("\n".join([",".join(header)] + [",".join(str(v) for v in r) for r in rows]) + "\n")
    return str(path)


def _read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=np.float64)


def _rollout(pred, controls, x0=None, p=None):
    x = torch.zeros(1, 12, dtype=torch.float64)
    for name, v in (x0 or {}).items():
        x[0, STATES.index(name)] = v
    pv = pred.fuzzy_nominal.clone().reshape(1, 3) if p is None else torch.tensor([p], dtype=torch.float64)
    with torch.no_grad():
        return pred.rollout(x, torch.tensor([controls], dtype=torch.float64), pv)[0].numpy()  # (time + 1, state)


def test_prediction_is_the_rollout_at_the_step_means_of_the_held_controls(saved, tmp_path, capsys):
    pred, run, _ = saved
    table = _csv(tmp_path / "c.csv", ["time", *CONTROLS], MANEUVER)
    out = tmp_path / "pred.csv"
    assert main(["predict", str(run), table, "--x0", "z=10, u=1.3", "--p", "m=2.5", "--out", str(out)]) == 0
    std = capsys.readouterr()
    assert std.err == "" and std.out.startswith(f"wrote {out}: 4 steps of Δτ = 0.5 s to t = 2 s")
    header, data = _read(out)
    assert header == ["time", *STATES, "in_envelope"]
    np.testing.assert_array_equal(data[:, 0], [0.0, 0.5, 1.0, 1.5, 2.0])
    expect = _rollout(pred, BY_HAND, {"z": 10.0, "u": 1.3}, [1.0, 2.5, 0.0])
    np.testing.assert_allclose(data[:, 1:13], expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(data[:, 13], 1)
    # the check discriminates: sampling the controls at the step starts instead moves the states by far more
    naive = _rollout(pred, AT_STEP_STARTS, {"z": 10.0, "u": 1.3}, [1.0, 2.5, 0.0])
    # (measured: 0.037; a 1 % change of any one control over the last step alone moves them by >= 1.2e-4)
    assert np.abs(naive - expect).max() > 1e-3


def test_degree_columns_give_the_same_prediction(saved, tmp_path, capsys):
    pred, run, _ = saved
    deg = [(t, math.degrees(r), math.degrees(s), n) for t, r, s, n in MANEUVER]
    table = _csv(tmp_path / "d.csv", ["n", "time", "delta_s_deg", "delta_r_deg"],  # any column order
                 [(n, t, s, r) for t, r, s, n in deg])
    assert main(["predict", str(run / "predictor.ts"), table, "--out", str(tmp_path / "d_pred.csv")]) == 0
    _, data = _read(tmp_path / "d_pred.csv")
    # degrees -> rad and back costs a few ulps
    np.testing.assert_allclose(data[:, 1:13], _rollout(pred, BY_HAND), rtol=1e-10, atol=1e-12)


def test_alpha_tube_columns(saved, tmp_path, capsys):
    pred, run, _ = saved
    table = _csv(tmp_path / "c.csv", ["time", *CONTROLS], MANEUVER)
    out = tmp_path / "tube.csv"
    assert main(["predict", str(run), table, "--x0", "u=1.3", "--alpha", "0,0.5,1", "--out", str(out)]) == 0
    assert "α-tube at 0, 0.5, 1" in capsys.readouterr().out
    header, data = _read(out)
    tube = [f"{s}_{side}_a{a}" for a in ("0", "0.5", "1") for s in STATES for side in ("lo", "hi")]
    assert header == ["time", *STATES, *tube, "in_envelope"]
    x0 = torch.zeros(1, 12, dtype=torch.float64)
    x0[0, 6] = 1.3
    with torch.no_grad():
        lo, hi = pred.alpha_tube(x0, torch.tensor([BY_HAND], dtype=torch.float64),
                                 torch.tensor([0.0, 0.5, 1.0], dtype=torch.float64))
    col = {name: data[:, i] for i, name in enumerate(header)}
    for i, a in enumerate(("0", "0.5", "1")):
        for j, s in enumerate(STATES):
            np.testing.assert_allclose(col[f"{s}_lo_a{a}"], lo[0, i, :, j].numpy(), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(col[f"{s}_hi_a{a}"], hi[0, i, :, j].numpy(), rtol=1e-12, atol=1e-12)
    # α = 1 is the nominal rollout
    np.testing.assert_allclose(col["z_lo_a1"], col["z"], rtol=1e-12, atol=1e-12)
    assert np.all(col["z_lo_a0"] <= col["z_lo_a0.5"] + 1e-12) and np.all(col["z_hi_a0.5"] <= col["z_hi_a0"] + 1e-12)


def test_leaving_the_envelope_warns_and_marks_the_rows(saved, tmp_path, capsys):
    _, run, _ = saved
    # δs = 0.4 rad (inside the 0.6 rad unit check, outside the training range ±0.25) over step 2 only
    rows = [(0.0, 0.0, 0.0, 1000), (1.0, 0.0, 0.4, 1000), (1.5, 0.0, 0.0, 1000), (2.0, 0.0, 0.0, 1000)]
    out = tmp_path / "w.csv"
    assert main(["predict", str(run), _csv(tmp_path / "c.csv", ["time", *CONTROLS], rows), "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["neurofuzzy predict: warning: the maneuver leaves the training envelope at t = 1 s "
                   "(1 of 5 time points; out of range: delta_s)"]
    _, data = _read(out)
    np.testing.assert_array_equal(data[:, -1], [1, 1, 0, 1, 1])


def test_a_predictor_without_an_envelope_has_no_envelope_column(saved, tmp_path, capsys):
    _, _, bare = saved
    out = tmp_path / "b.csv"
    assert main(["predict", str(bare), _csv(tmp_path / "c.csv", ["time", *CONTROLS], MANEUVER),
                 "--out", str(out)]) == 0
    assert "carries no training envelope; no in_envelope column" in capsys.readouterr().err
    assert _read(out)[0] == ["time", *STATES]


def test_a_float32_predictor_gets_float32_inputs(tmp_path, capsys):
    pred = _predictor(ENVELOPE)
    ts = save_torchscript(pred.to(torch.float32), tmp_path / "f32.ts")
    out = tmp_path / "f32.csv"
    assert main(["predict", str(ts), _csv(tmp_path / "c.csv", ["time", *CONTROLS], MANEUVER), "--x0", "u=1.3",
                 "--alpha", "0.5", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[1].split(",")[7] == "1.3"  # the float32 1.3, in its own shortest digits
    _, data = _read(out)
    # float32 against the float64 model: a few float32 ulps after 4 steps
    np.testing.assert_allclose(data[:, 1:13], _rollout(_predictor(ENVELOPE), BY_HAND, {"u": 1.3}), rtol=1e-5,
                               atol=1e-5)


GOOD = ["time,delta_r,delta_s,n", "0,0,0,1000", "0.5,0.1,0,1000", "1,0,0,1000"]


@pytest.mark.parametrize("lines,pattern", [
    ([], "c.csv is empty; " + EXPECTED),
    (["0,0,0,1000", "1,0,0,1000"], "c.csv has no header row; " + EXPECTED),
    (["time,delta_r,delta_s", "0,0,0", "1,0,0"], "c.csv: missing column(s) n; " + EXPECTED),
    (["time,delta_r,delta_s,n,rpm", "0,0,0,1000,1"], "c.csv: unknown column(s) rpm; " + EXPECTED),
    (["time,delta_r,delta_r,delta_s,n", "0,0,0,0,1000"], "c.csv: duplicate column(s) delta_r; " + EXPECTED),
    (["time,delta_r,delta_r_deg,delta_s,n", "0,0,0,0,1000"], "c.csv: both delta_r and delta_r_deg given"),
    (GOOD[:2] + ["0.5,abc,0,1000"], "c.csv, line 3, column 'delta_r': 'abc' is not a number"),
    (GOOD[:2] + ["0.5,0,nan,1000"], "c.csv, line 3, column 'delta_s': 'nan' is not a finite number"),
    (GOOD[:2] + ["0.5,0,0"], "c.csv, line 3: 3 values for 4 columns"),
    (GOOD[:3] + ["0.5,0,0,1000"], "c.csv: time must be strictly increasing; line 4 has 0.5 after 0.5"),
    (GOOD[:2] + ["0.4,0,0,1000", "0.3,0,0,1000"], "line 4 has 0.3 after 0.4"),
    (["time,delta_r,delta_s,n", "0.1,0,0,1000", "1,0,0,1000"], "c.csv: time must start at 0, got 0.1 (line 2)"),
    (GOOD[:2], "c.csv: need at least 2 rows (the maneuver from time 0 to its end), got 1"),
    (GOOD[:2] + ["0.3,0,0,1000"], "the maneuver lasts 0.3 s, shorter than one model step of 0.5 s"),
    (GOOD[:2] + ["0.5,0,5,1000", "1,0,0,1000"],
     "c.csv, line 3: delta_s = 5 rad looks like degrees (|delta_s| > 0.6 rad); name the column delta_s_deg"),
])
def test_bad_controls_tables_give_one_error_line(saved, tmp_path, capsys, lines, pattern):
    _, run, _ = saved
    (tmp_path / "c.csv").write_text("".join(line + "\n" for line in lines))
    _one_error_line(capsys, main(["predict", str(run), str(tmp_path / "c.csv"), "--out",
                                  str(tmp_path / "o.csv")]), pattern)
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("extra,pattern", [
    (["--x0", "zz=1"], "--x0: unknown state 'zz'; the predictor's states are x, y, z, phi, theta, psi, u, v, w, p, "
                       "q, r"),
    (["--x0", "z=1,z=2"], "--x0: 'z' given twice"),
    (["--x0", "z"], "--x0: 'z' is not NAME=VALUE (e.g. --x0 x=1.0)"),
    (["--x0", "z=abc"], "--x0 z: 'abc' is not a number"),
    (["--x0", "z=inf"], "--x0 z: 'inf' is not a finite number"),
    (["--p", "bogus=1"], "--p: unknown parameter 'bogus'; the predictor's parameters are k, m, c"),
    (["--alpha", "2"], "--alpha levels must lie in [0, 1], got 2"),
    (["--alpha=-0.5"], "--alpha levels must lie in [0, 1], got -0.5"),
    (["--alpha", "0.5,0.5"], "--alpha levels must be distinct, got 0.5,0.5"),
    (["--alpha", "a"], "--alpha: 'a' is not a number"),
])
def test_bad_options_give_one_error_line(saved, tmp_path, capsys, extra, pattern):
    _, run, _ = saved
    table = _csv(tmp_path / "c.csv", ["time", *CONTROLS], MANEUVER)
    _one_error_line(capsys, main(["predict", str(run), table, *extra, "--out", str(tmp_path / "o.csv")]), pattern)


def test_bad_paths_give_one_error_line(saved, tmp_path, capsys):
    _, run, _ = saved
    table = _csv(tmp_path / "c.csv", ["time", *CONTROLS], MANEUVER)
    out = str(tmp_path / "o.csv")
    (tmp_path / "empty").mkdir()
    _one_error_line(capsys, main(["predict", str(tmp_path / "empty"), table, "--out", out]),
                    "empty is a folder without predictor.ts; give a run folder or the predictor file")
    _one_error_line(capsys, main(["predict", str(tmp_path / "nope.ts"), table, "--out", out]),
                    "nope.ts does not exist; give predictor.ts or the run folder holding it")
    _one_error_line(capsys, main(["predict", table, table, "--out", out]),
                    "c.csv: predict needs the TorchScript predictor (.ts, with rollout and alpha_tube)")
    (tmp_path / "junk.ts").write_text("time,n\n")
    _one_error_line(capsys, main(["predict", str(tmp_path / "junk.ts"), table, "--out", out]),
                    "junk.ts: not an exported predictor (not a zip archive")
    foreign = tmp_path / "foreign.ts"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 1)), str(foreign))
    _one_error_line(capsys, main(["predict", str(foreign), table, "--out", out]),
                    "foreign.ts: no content hash (not written by neurofuzzy")
    other = save_torchscript(torch.nn.Linear(2, 1), tmp_path / "linear.ts")
    _one_error_line(capsys, main(["predict", str(other), table, "--out", out]),
                    "linear.ts is TorchScript but not a neurofuzzy fuzzy predictor (no rollout, alpha_tube, "
                    "state_names, control_names, param_names, dt, fuzzy_nominal)")
    _one_error_line(capsys, main(["predict", str(run), str(tmp_path / "none.csv"), "--out", out]),
                    "none.csv: no such file; give the controls table (.csv)")
    _one_error_line(capsys, main(["predict", str(run), str(tmp_path), "--out", out]), ": a folder; give the controls")
    (tmp_path / "latin1.csv").write_bytes("time,delta_r,delta_s,n\n0,0,0,1000 \xb0\n".encode("latin-1"))
    _one_error_line(capsys, main(["predict", str(run), str(tmp_path / "latin1.csv"), "--out", out]),
                    "latin1.csv is not UTF-8 text")
    _one_error_line(capsys, main(["predict", str(run), table, "--out", str(tmp_path / "no" / "o.csv")]),
                    f"--out {tmp_path / 'no' / 'o.csv'}: {tmp_path / 'no'} is not an existing folder")
    _one_error_line(capsys, main(["predict", str(run), table, "--out", str(tmp_path)]),
                    f"--out {tmp_path} is a folder where a file is needed; give a file name")
    assert not (tmp_path / "o.csv").exists()


def _one_error_line(capsys, code, pattern):
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("neurofuzzy predict: error: "), err[0]
    assert pattern in err[0], err[0]


# --- the commands of the controlled vehicle (the session's command model, Δτ = 0.1 s) --------------------------
#   step 0 [0, 0.1): 0.05, 0, 1000;  step 1 [0.1, 0.2): δr 0.05 then 0.1 -> 0.075, δs 0 then -0.05 -> -0.025,
#   n 1000 then 1200 -> 1100;  step 2: 0.1, -0.05, 1200;  steps 3, 4: 0, 0.05, 1100. T = 5 steps.
COMMANDS = [(0.0, 0.05, 0.0, 1000), (0.15, 0.1, -0.05, 1200), (0.3, 0.0, 0.05, 1100), (0.5, 0.0, 0.0, 0)]
COMMANDS_BY_HAND = [[0.05, 0.0, 1000.0], [0.075, -0.025, 1100.0], [0.1, -0.05, 1200.0], [0.0, 0.05, 1100.0],
                    [0.0, 0.05, 1100.0]]
MODEL_STATES = STATES + ["actual_delta_r", "actual_delta_s", "actual_n"]


def _command_rollout(pred, commands, x0, p=None):
    """The eager rollout of the session's predictor from x0 {name: value} (12 or 15 columns as named)."""
    n = 15 if "actual_n" in x0 else 12
    x = torch.zeros(1, n, dtype=torch.float64)
    for name, v in x0.items():
        x[0, MODEL_STATES.index(name)] = v
    pv = pred.fuzzy_nominal.clone().reshape(1, -1) if p is None else p
    with torch.no_grad():
        return pred.rollout(x, torch.tensor([commands], dtype=torch.float64), pv)[0].numpy()  # (time + 1, 15)


def test_commands_from_x0_without_and_with_the_actuator_states(command_files, tmp_path, capsys):
    pred = command_files.pred
    table = _csv(tmp_path / "c.csv", ["time", *CONTROLS], COMMANDS)
    out = tmp_path / "p12.csv"
    assert main(["predict", str(command_files.ts), table, "--x0", "z=10,u=1.3", "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""
    header, data = _read(out)
    assert header == ["time", *MODEL_STATES, "in_envelope"]
    np.testing.assert_allclose(data[:, 0], [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], rtol=0, atol=1e-12)
    expect = _command_rollout(pred, COMMANDS_BY_HAND, {"z": 10.0, "u": 1.3})
    np.testing.assert_allclose(data[:, 1:16], expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(data[0, 13:16], [0.05, 0.0, 1000.0], rtol=0, atol=1e-12)  # the first command
    np.testing.assert_array_equal(data[:, 16], 1)
    # the actuator states given: taken as given
    given = {"z": 10.0, "u": 1.3, "actual_delta_r": 0.0, "actual_delta_s": 0.0, "actual_n": 800.0}
    out15 = tmp_path / "p15.csv"
    assert main(["predict", str(command_files.ts), table, "--x0", ",".join(f"{k}={v}" for k, v in given.items()),
                 "--out", str(out15)]) == 0
    _, data15 = _read(out15)
    np.testing.assert_allclose(data15[:, 1:16], _command_rollout(pred, COMMANDS_BY_HAND, given), rtol=1e-12,
                               atol=1e-12)
    assert data15[0, 15] == 800.0 and 800.0 < data15[1, 15] < 1000.0  # the propeller spins up along its lag
    # some actuator states but not all: one line
    _one_error_line(capsys, main(["predict", str(command_files.ts), table, "--x0", "u=1.3,actual_n=800", "--out",
                                  str(tmp_path / "o.csv")]),
                    "--x0: give all of the actuator states actual_delta_r, actual_delta_s, actual_n or none (then "
                    "the actuators start at the first command, saturated); got only actual_n")


def test_a_command_beyond_saturation_is_saturated_and_flagged(command_files, tmp_path, capsys):
    """δr 0.4 rad over [0.2, 0.4) s and n 2000 rpm over [0.4, 0.6) s: beyond δ_max = 15° and n_max = 1525 rpm."""
    rows = [(0.0, 0.0, 0.0, 1000), (0.2, 0.4, 0.0, 1000), (0.4, 0.0, 0.0, 2000), (0.6, 0.0, 0.0, 1000),
            (0.8, 0.0, 0.0, 0)]
    out = tmp_path / "sat.csv"
    assert main(["predict", str(command_files.ts), _csv(tmp_path / "c.csv", ["time", *CONTROLS], rows), "--x0",
                 "z=10,u=1.3", "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "neurofuzzy predict: warning: the command delta_r lies beyond its saturation ±0.261799 rad from t = 0.2 s "
        "(2 of 8 model steps, at most 0.4 rad); the model saturates it as the vehicle does",
        "neurofuzzy predict: warning: the command n lies beyond its saturation ±1525 rpm from t = 0.4 s "
        "(2 of 8 model steps, at most 2000 rpm); the model saturates it as the vehicle does",
        "neurofuzzy predict: warning: the maneuver leaves the training envelope at t = 0.2 s (4 of 9 time points; "
        "out of range: delta_r, n)"]
    _, data = _read(out)
    d = math.radians(15.0)
    saturated = [[0, 0, 1000], [0, 0, 1000], [d, 0, 1000], [d, 0, 1000], [0, 0, 1525], [0, 0, 1525],
                 [0, 0, 1000], [0, 0, 1000]]
    expect = _command_rollout(command_files.pred, saturated, {"z": 10.0, "u": 1.3})
    # the 0.6 s switch lies 1e-16 s inside step 5 on the float grid: its mean differs from 1525 by ~1e-12 rpm
    np.testing.assert_allclose(data[:, 1:16], expect, rtol=1e-12, atol=1e-9)
    assert np.abs(data[:, 13]).max() <= d and data[:, 15].max() <= 1525.0  # the actuators never pass saturation
    np.testing.assert_array_equal(data[:, 16], [1, 1, 0, 0, 0, 0, 1, 1, 1])


def test_p_outside_the_support_is_computed_and_warned_about(command_files, tmp_path, capsys):
    table = _csv(tmp_path / "c.csv", ["time", *CONTROLS], COMMANDS)
    out = tmp_path / "far.csv"
    assert main(["predict", str(command_files.ts), table, "--x0", "z=10,u=1.3", "--p", "C_d=42", "--out",
                 str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == ("neurofuzzy predict: warning: p lies outside the fuzzy support the model was identified on: "
                      "C_d = 42 (support [0.357, 0.483]); the prediction extrapolates")
    p = command_files.pred.fuzzy_nominal.clone().reshape(1, -1)
    p[0, 1] = 42.0
    np.testing.assert_allclose(_read(out)[1][:, 1:16],
                               _command_rollout(command_files.pred, COMMANDS_BY_HAND, {"z": 10.0, "u": 1.3}, p),
                               rtol=1e-12, atol=1e-12)
