"""The predictor of a command model (commands in, actuators inside, 15 states out): both forms of x0, the actuators'
lags and saturation against the formula, saturation and support flags, the metadata, eager vs the loaded .ts and
.pt2, and both files in a process without neurofuzzy."""

import json

import pytest
import torch

from neurofuzzy.export import FuzzyPredictor
from tests.export.blocked import run_without_package
from tests.export.conftest import DELTA_MAX, DT, LOWER, N_MAX, NAMES, NOMINAL, UPPER, command_predictor, cruise

F64 = torch.float64
T_DELTA, T_N = 0.1, 1.0  # REMUS 100's fin and propeller lags (shared/reference/remus100.md)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_the_states_are_the_vehicles_then_the_actuators(command_files):
    m = command_files.scripted
    assert list(m.state_names)[:12] == ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
    assert list(m.actuator_state_names) == list(m.state_names)[12:] == ["actual_delta_r", "actual_delta_s",
                                                                        "actual_n"]
    assert list(m.control_names) == ["delta_r", "delta_s", "n"] and m.format_version == 2


def test_a_vehicle_only_x0_starts_the_actuators_at_the_first_saturated_command(command_files):
    pred, m = command_files.pred, command_files.scripted
    x0, u, p = cruise()
    u[:, 0, 0] = 0.5  # beyond δ_max: the actuator starts at δ_max(p)
    p[1, 4] = UPPER[4]
    with torch.no_grad():
        traj = pred.rollout(x0, u, p)
        x_start = torch.cat([x0, torch.stack([torch.tensor([NOMINAL[4], UPPER[4]], dtype=F64),
                                              torch.zeros(2, dtype=F64), torch.full((2,), 1000.0, dtype=F64)], 1)], 1)
        assert traj.shape == (2, 6, 15)
        assert torch.equal(traj[:, 0], x_start)
        assert torch.equal(pred.initial_state(x0, u[:, 0], p), x_start)
        assert torch.equal(pred.rollout(x_start, u, p), traj)  # the same start given as 15 columns
        assert torch.equal(m.rollout(x0, u, p), traj) and torch.equal(m.initial_state(x0, u[:, 0], p), x_start)
        other = x_start.clone()
        other[:, 14] = 600.0  # given actuator states are taken as given
        assert float(pred.rollout(other, u, p)[0, 1, 14]) < 1000.0


def test_the_actuators_follow_their_lags(command_files):
    """a(kΔτ) = s + (a(0) − s) e^{−kΔτ/T} for a held, saturated command s (the formula, typed here)."""
    x0, u, p = cruise(batch=1, steps=8)
    x = torch.cat([x0, torch.tensor([[0.0, 0.0, 500.0]], dtype=F64)], 1)
    u[:] = torch.tensor([0.4, -0.1, 2000.0], dtype=F64)  # rudder and propeller beyond saturation
    with torch.no_grad():
        traj = command_files.scripted.rollout(x, u, p)[0]  # (time + 1, 15)
    k = torch.arange(9, dtype=F64)
    want = torch.stack([DELTA_MAX * (1 - torch.exp(-k * DT / T_DELTA)), -0.1 * (1 - torch.exp(-k * DT / T_DELTA)),
                        N_MAX + (500.0 - N_MAX) * torch.exp(-k * DT / T_N)], 1)
    torch.testing.assert_close(traj[:, 12:], want, rtol=1e-13, atol=1e-12)  # a few ulps of exp


def test_step_takes_every_state_and_says_how_to_get_them(command_files):
    pred, m, step = command_files.pred, command_files.scripted, command_files.step
    x0, u, p = cruise()
    hint = r"x must have shape \(batch, 15\), .* got \(2, 12\): without the actuator states the model carries; " \
           r"call initial_state\(x0, u0, p\) first \(rollout does it itself\)"
    with pytest.raises(ValueError, match=hint):
        pred.step(x0, u[:, 0], p)
    with pytest.raises(torch.jit.Error, match=hint):
        m.step(x0, u[:, 0], p)
    with pytest.raises(Exception, match=r"x\.size\(\)\[1\] == 15"):  # the program's own guard names x
        step(x0, u[:, 0], p)
    with pytest.raises(ValueError, match=r"x0 must have shape \(batch, 12\), the vehicle states \[x, .*, r\] "
                                         r"\(the actuators then start .*\), or \(batch, 15\) with the actuator states "
                                         r"\[actual_delta_r, actual_delta_s, actual_n\]; got \(2, 13\)"):
        pred.rollout(torch.zeros(2, 13, dtype=F64), u, p)


def test_the_pt2_step_looped_equals_the_ts_rollout(command_files):
    m, step = command_files.scripted, command_files.step
    x0, u, p = cruise(batch=3, steps=6)
    with torch.no_grad():
        traj = m.rollout(x0, u, p)
        x = m.initial_state(x0, u[:, 0], p)
        xs = [x]
        for k in range(u.shape[1]):
            x = step(x, u[:, k], p)
            xs.append(x)
    # torch.export's graph may fuse/reorder float64 operations: ~1e-13 of the states over a few steps
    torch.testing.assert_close(torch.stack(xs, 1), traj, rtol=1e-12, atol=1e-10)


def test_the_alpha_tube_from_a_vehicle_only_x0(command_files):
    """Each point of the α-cut box starts its actuators at its own saturated first command (δ_max is fuzzy)."""
    m = command_files.scripted
    x0, u, p = cruise(batch=1, steps=3)
    u[:, 0, 0] = 0.5  # beyond every δ_max of the support
    with torch.no_grad():
        lo, hi = m.alpha_tube(x0, u, torch.tensor([0.0, 1.0], dtype=F64))
        nominal = m.rollout(x0, u, p)
    assert lo.shape == hi.shape == (1, 2, 4, 15)
    torch.testing.assert_close(lo[:, 1], nominal, rtol=0, atol=0)  # α = 1: the nominal p0 alone
    torch.testing.assert_close(hi[:, 1], nominal, rtol=0, atol=0)
    # the saturated rudder at t = 0 is the support's δ_max end, clipped exactly; 1e-14 (~45 ulps) leaves room for
    # an α-cut point computed as p' + α (p0 − p') by another kernel
    torch.testing.assert_close(lo[0, 0, 0, 12], torch.tensor(LOWER[4], dtype=F64), rtol=1e-14, atol=0)
    torch.testing.assert_close(hi[0, 0, 0, 12], torch.tensor(UPPER[4], dtype=F64), rtol=1e-14, atol=0)


def test_saturation_is_flagged_at_each_vehicles_limits(command_files):
    pred, m = command_files.pred, command_files.scripted
    x0, u, p = cruise(batch=2, steps=4)
    u[:, 1, 0] = 0.28  # beyond δ_max = 0.2618 at p0, inside 1.1 δ_max = 0.288
    u[:, 2, 2] = -1600.0  # beyond n_max whatever p
    u[:, 3, 1] = -DELTA_MAX  # at the limit: not beyond
    p[1, 4] = UPPER[4]
    want = torch.zeros(2, 4, 3, dtype=torch.bool)
    want[0, 1, 0] = want[:, 2, 2] = True
    with torch.no_grad():
        traj = pred.rollout(x0, u, p)
        for module in (pred, m):
            assert torch.equal(module.saturated(u, p), want)
            assert torch.equal(module.saturated(u), want[[0, 0]])  # default: the limits at p0
            torch.testing.assert_close(module.actuator_limits(p), torch.tensor(
                [[DELTA_MAX, DELTA_MAX, N_MAX], [UPPER[4], UPPER[4], N_MAX]], dtype=F64), rtol=0, atol=0)
            # the envelope's command ranges reach 0.3 rad: only the saturation takes these steps out
            assert module.in_envelope(traj[:, :-1], u, 0.0, p).tolist() == [[True, False, False, True],
                                                                              [True, True, False, True]]
            viol = module.envelope_violations(traj[:, :-1], u, 0.0, p)
            assert viol.shape == (2, 4, 18) and torch.equal(viol[..., 15:], want)
            # the vehicle states alone (the actuators unchecked): the same flags
            assert torch.equal(module.in_envelope(traj[:, :-1, :12], u, 0.0, p),
                               module.in_envelope(traj[:, :-1], u, 0.0, p))
            # a margin widens the training ranges, never the saturation
            assert not bool(module.in_envelope(traj[:, :-1], u, 10.0, p)[:, 2].any())


def test_p_outside_the_support_is_a_flag_not_an_error(command_files):
    pred, m = command_files.pred, command_files.scripted
    x0, u, p = cruise()
    p[1] = 100.0 * torch.tensor(UPPER, dtype=F64)  # every parameter at 100 times its support's upper end
    p[0, 1] = LOWER[1]  # the support's end is inside
    for module in (pred, m):
        assert module.outside_support(p).tolist() == [False, True]
        assert module.support_violations(p).tolist() == [[False] * 5, [True] * 5]
        with torch.no_grad():
            assert module.rollout(x0, u, p).shape == (2, 6, 15)  # computed all the same
    with torch.no_grad():
        assert command_files.step(pred.initial_state(x0, u[:, 0], p), u[:, 0], p).shape == (2, 15)


def test_the_metadata_say_what_u_is_and_where_the_actuators_are(command_files):
    meta, pred = command_files.meta, command_files.pred
    assert meta == pred.metadata() == json.loads(command_files.scripted.metadata_json)
    assert meta["format_version"] == 2 and meta["state_names"][12:] == ["actual_delta_r", "actual_delta_s",
                                                                       "actual_n"]
    text = meta["controls"]
    for phrase in ("the commands [delta_r, delta_s, n] (rad, rad, rpm)", "held over each model step of 0.1 s",
                   "their mean over the step where they change within it", "actuators are inside the model",
                   "x0 with 15 columns gives them", "x0 with 12 columns (the vehicle states) starts them at the "
                   "first command, saturated", "saturated(u, p)"):
        assert phrase in text, phrase
    act = meta["actuators"]
    assert act["states"] == ["actual_delta_r", "actual_delta_s", "actual_n"]
    assert act["lag"] == {"delta_r": "T_delta", "delta_s": "T_delta", "n": "T_n"}
    assert act["saturation"] == {"delta_r": "delta_max", "delta_s": "delta_max", "n": "n_max"}
    assert act["coefficients"] == {"T_delta": T_DELTA, "T_n": T_N, "delta_max": DELTA_MAX, "n_max": N_MAX}
    assert act["fuzzy_coefficients"] == ["delta_max"]
    # a re-export reproduces them from the model; metadata of another model's actuators are refused
    assert FuzzyPredictor.from_metadata(command_predictor().model, meta).metadata() == meta
    from neurofuzzy.dynamics import remus100
    from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config

    crisp = PhysicsFuzzyModel(model_config(remus100().to_dict(), NAMES[:4], LOWER[:4], NOMINAL[:4], UPPER[:4]))
    other = dict(meta, param_names=list(NAMES[:4]), p_dim=4, fuzzy={n: meta["fuzzy"][n] for n in NAMES[:4]})
    with pytest.raises(ValueError, match="its 'actuators' differ from the model's"):
        FuzzyPredictor.from_metadata(crisp, other)
    with pytest.raises(ValueError, match="format_version 1; this neurofuzzy reads 2"):
        FuzzyPredictor.from_metadata(command_predictor().model, dict(meta, format_version=1))


def test_both_files_without_the_package(command_files, tmp_path):
    """The README's recipe where neurofuzzy is not installed: torch.jit.load, safe_load.load of the .pt2."""
    from neurofuzzy.export import safe_load

    (tmp_path / "safe_load.py").write_text(open(safe_load.__file__).read())
    x0, u, p = cruise(batch=2, steps=4)
    u[:, 1, 0] = 0.5
    torch.save({"x0": x0, "u": u, "p": p}, tmp_path / "inputs.pt")
    res = run_without_package("""
        import json, sys, torch
        sys.path.insert(0, sys.argv[1])
        from safe_load import load
        d = torch.load(sys.argv[4], weights_only=True)
        m = torch.jit.load(sys.argv[2])
        step, meta = load(sys.argv[3])
        with torch.no_grad():
            r = m.rollout(d["x0"], d["u"], d["p"])
            x = m.initial_state(d["x0"], d["u"][:, 0], d["p"])
            xs = [x]
            for k in range(d["u"].shape[1]):
                x = step(x, d["u"][:, k], d["p"])
                xs.append(x)
        bad = d["x0"].clone()
        bad[1, 6] = float("nan")
        errors = []
        for call in (lambda: m.rollout(bad, d["u"], d["p"]), lambda: step(torch.cat([bad, r[:, 0, 12:]], 1),
                                                                            d["u"][:, 0], d["p"])):
            try:
                call()
                errors.append("")
            except Exception as exc:
                errors.append(str(exc).strip().splitlines()[-1])
        torch.save({"r": r, "e": torch.stack(xs, 1), "sat": m.saturated(d["u"], d["p"])}, sys.argv[5])
        print(json.dumps({"method": meta["export_method"], "controls": meta["controls"][:13], "errors": errors}))
    """, str(tmp_path), str(command_files.ts), str(command_files.pt2), str(tmp_path / "inputs.pt"),
        str(tmp_path / "out.pt"))
    tail = "; the predictor needs finite values (a NaN would run through the model into NaN states)"
    assert res == {"method": "step", "controls": "the commands ",
                   "errors": ["builtins.ValueError: x0[1, 6] (state u) is nan" + tail, "x holds NaN or inf" + tail]}
    got = torch.load(tmp_path / "out.pt", weights_only=True)
    with torch.no_grad():
        assert torch.equal(got["r"], command_files.pred.rollout(x0, u, p))
    torch.testing.assert_close(got["e"], got["r"], rtol=1e-12, atol=1e-10)
    assert got["sat"].nonzero().tolist() == [[0, 1, 0], [1, 1, 0]]


def test_a_model_without_actuators_keeps_its_own_interface():
    """Any one-step map (no actuators): x0 gives every state, nothing saturates, the metadata say so."""
    from tests.export.test_predictor import _inputs, _predictor

    pred = _predictor()
    x0, u, p = _inputs()
    assert pred.actuator_state_names == [] and pred.metadata()["actuators"] is None
    assert pred.metadata()["controls"].endswith("x0 gives all 4 states")
    assert not bool(pred.saturated(1e9 * u).any())
    assert bool(torch.isinf(pred.actuator_limits(p)).all())
    with torch.no_grad():
        assert torch.equal(pred.rollout(x0, u, p), pred.model.model.rollout(x0, u, p))
