"""The maneuver library: envelope, kinds, reproducibility, closed-loop behaviour, storage, row layout."""

import math
import tomllib

import numpy as np
import pytest
import tomli_w
import torch

from neurofuzzy.dynamics import (KINDS, DepthHeadingAutopilot, Envelope, ManeuverBatch, ManeuverKind, draw_maneuvers,
                                 register_maneuver_kind, remus100, simulate)

torch.set_num_threads(1)
F64 = torch.float64
BUILTIN = ("zigzag", "turning_circle", "depth_heading", "speed_change", "multisine", "prbs", "turn_dive")
ENV = Envelope(rudder_deg=8.0, stern_deg=6.0, rpm=(800.0, 1300.0), depth=(5.0, 20.0), speed=(1.0, 1.6))
T40 = torch.arange(801, dtype=F64) * 0.05  # 40 s
T60 = torch.arange(1201, dtype=F64) * 0.05  # 60 s
REPEAT = 2


@pytest.fixture(scope="module")
def drawn():
    """Two maneuvers of every kind in ENV, each on two vehicles, simulated for 40 s."""
    batch = draw_maneuvers(ENV, {k: 2 for k in BUILTIN}, T40, seed=7)
    vehicle = remus100(z_g=torch.tensor([0.0196, 0.0204], dtype=F64).repeat(len(batch)))
    return batch, simulate(vehicle, batch.x0_rows(REPEAT), batch.law(REPEAT), T40)


def _single(kind: str, params: dict, x0: torch.Tensor, t: torch.Tensor, envelope: Envelope = Envelope()):
    return ManeuverBatch((f"{kind}#0",), (kind,), x0[None], (params,), t, envelope)


def _x0(z: float = 10.0, u: float = 1.3) -> torch.Tensor:
    x0 = torch.zeros(12, dtype=F64)
    x0[2], x0[6] = z, u
    return x0


# --- envelope and errors
# ------------------------------------------------------------------------------------------
def test_envelope_validates_and_round_trips():
    e = Envelope.from_dict(ENV.to_dict())
    assert e == ENV and ENV.to_dict()["rpm"] == [800.0, 1300.0]
    with pytest.raises(ValueError, match=r"Envelope\.rudder_deg: expected a number in \(0, 15\] degrees, got 20"):
        Envelope(rudder_deg=20)
    with pytest.raises(ValueError, match=r"Envelope\.stern_deg: expected a number in \(0, 15\] degrees, got True"):
        Envelope(stern_deg=True)
    with pytest.raises(ValueError, match=r"Envelope\.rpm: expected a pair \[lo, hi\] with 0 < lo <= hi <= 1525 rpm, "
                                         r"got \(1600, 1700\)"):
        Envelope(rpm=(1600, 1700))
    with pytest.raises(ValueError, match=r"Envelope\.depth: expected a pair \[lo, hi\] with 0 <= lo <= hi m"):
        Envelope(depth=(12.0, 8.0))
    with pytest.raises(ValueError, match=r"Envelope\.speed: expected a pair \[lo, hi\] with 0 < lo <= hi m/s, "
                                         r"got \[0.0\]"):
        Envelope(speed=[0.0])
    with pytest.raises(ValueError, match=r"^Envelope\.rudder: unknown key \(valid keys in Envelope: rudder_deg, "):
        Envelope.from_dict({"rudder": 5.0})


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match=r"unknown maneuver kind 'spiral'; valid: depth_heading, multisine, "):
        draw_maneuvers(ENV, {"spiral": 1}, T40, seed=0)
    with pytest.raises(ValueError, match=r"counts\['prbs'\] must be an integer >= 0, got -1"):
        draw_maneuvers(ENV, {"prbs": -1}, T40, seed=0)
    with pytest.raises(ValueError, match=r"counts must ask for at least one maneuver, got \{'prbs': 0\}"):
        draw_maneuvers(ENV, {"prbs": 0}, T40, seed=0)
    with pytest.raises(ValueError, match=r"t must be a finite, strictly increasing \(N\+1,\) time grid"):
        draw_maneuvers(ENV, {"prbs": 1}, T40.flip(0), seed=0)
    with pytest.raises(ValueError, match=r"seed must be an integer, got 1.5"):
        draw_maneuvers(ENV, {"prbs": 1}, T40, seed=1.5)
    batch = draw_maneuvers(ENV, {"prbs": 1, "zigzag": 1}, T40, seed=0)
    with pytest.raises(ValueError, match=r"repeat must be an integer >= 1 \(vehicles per maneuver\), got 0"):
        batch.law(0)
    with pytest.raises(ValueError, match=r"this law drives Q = 6 rows \(M maneuvers x repeat\), got x of shape "
                                         r"\(4, 12\)"):
        batch.law(3)(0.0, torch.zeros(4, 12, dtype=F64), torch.zeros(4, 3, dtype=F64))
    bad = batch.to_dict()
    bad["maneuvers"][0]["params"]["rpm_levels"] = ["fast"]
    with pytest.raises(ValueError, match=r"maneuver 'prbs#0': params\.rpm_levels must be a finite number or a list"):
        ManeuverBatch.from_dict(bad)


def test_register_maneuver_kind():
    with pytest.raises(ValueError, match=r"maneuver kind 'prbs' is already registered \(pass overwrite=True"):
        register_maneuver_kind("prbs", KINDS["prbs"])
    with pytest.raises(TypeError, match="maneuver kind 'hover': expected a ManeuverKind, got function"):
        register_maneuver_kind("hover", lambda: None)
    with pytest.raises(TypeError, match="exactly one of schedule"):
        ManeuverKind(lambda *a: {})
    hover = ManeuverKind(lambda env, T, x0, gen: {"rpm": env.rpm[0]},
                         schedule=lambda p, tau: torch.tensor([0.0, 0.0, p["rpm"]], dtype=F64).expand(len(tau), 3))
    register_maneuver_kind("hover", hover)
    try:
        batch = draw_maneuvers(ENV, {"hover": 2}, T40, seed=0)
        out = batch.law(2)(1.0, batch.x0_rows(2), torch.zeros(4, 3, dtype=F64))
        assert batch.names == ("hover#0", "hover#1") and out[:, 2].tolist() == [800.0] * 4
    finally:
        KINDS.unregister("hover")


# --- every kind inside the envelope
# -------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", BUILTIN)
def test_kind_stays_inside_envelope(drawn, kind):
    batch, traj = drawn
    rows = [m * REPEAT + w for m, k in enumerate(batch.kinds) if k == kind for w in range(REPEAT)]
    assert len(rows) == 2 * REPEAT and traj.status[rows].tolist() == [0] * len(rows)
    c = traj.commands[rows]  # (rows, time, control)
    # 1e-12 absorbs the rounding of rpm_mid + amp (multisine) against the range's end
    assert float(c[..., 0].abs().max()) <= math.radians(ENV.rudder_deg) + 1e-12
    assert float(c[..., 1].abs().max()) <= math.radians(ENV.stern_deg) + 1e-12
    assert ENV.rpm[0] - 1e-9 <= float(c[..., 2].min()) and float(c[..., 2].max()) <= ENV.rpm[1] + 1e-9
    assert float(c[..., :2].abs().max()) > 0  # and it does move the fins
    x0 = batch.x0[[m for m, k in enumerate(batch.kinds) if k == kind]]
    assert bool(((x0[:, 2] >= 5.0) & (x0[:, 2] <= 20.0) & (x0[:, 6] >= 1.0) & (x0[:, 6] <= 1.6)).all())
    assert bool((x0[:, [0, 1, 3, 4, 5, 7, 8, 9, 10, 11]] == 0).all())


def test_seeds_reproduce_and_differ():
    counts = {k: 1 for k in BUILTIN}
    a, b = draw_maneuvers(ENV, counts, T40, seed=3), draw_maneuvers(ENV, counts, T40, seed=3)
    c = draw_maneuvers(ENV, counts, T40, seed=4)
    assert a.to_dict() == b.to_dict()
    assert all(pa != pc for pa, pc in zip(a.params, c.params)) and not torch.equal(a.x0, c.x0)
    x, act = a.x0_rows(1), torch.zeros(len(a), 3, dtype=F64)
    assert torch.equal(a.law(1)(12.0, x, act), b.law(1)(12.0, x, act))
    # the i-th maneuver of a kind does not depend on the other counts
    more = draw_maneuvers(ENV, {"zigzag": 3, "prbs": 2}, T40, seed=3)
    assert more.params[more.names.index("prbs#0")] == a.params[a.names.index("prbs#0")]


# --- closed-loop kinds
# --------------------------------------------------------------------------------------------
def test_zigzag_switches_when_heading_passes_threshold():
    params = {"rudder_deg": 10.0, "psi_deg": 10.0, "sign": 1.0, "t_start": 2.0, "rpm": 1200.0}
    batch = _single("zigzag", params, _x0(), T60)
    traj = simulate(remus100(), batch.x0_rows(1), batch.law(1), T60)
    assert traj.status.tolist() == [0]
    psi, dr = traj.states[0, :, 5].numpy(), traj.commands[0, :, 0].numpy()
    k0, A, A_psi = 40, math.radians(10.0), math.radians(10.0)  # t_start = 2 s at h = 0.05 s
    assert np.all(dr[:k0] == 0.0) and dr[k0] == pytest.approx(A)
    dpsi = psi - psi[k0]
    k1 = int(np.argmax(dpsi >= A_psi))  # first time the heading has turned A_psi to starboard
    assert k1 > k0 and np.all(dr[k0:k1] == A) and dr[k1] == -A  # the command at t_k sees psi(t_k)
    k2 = k1 + int(np.argmax(dpsi[k1:] <= -A_psi))
    assert k2 > k1 and np.all(dr[k1:k2] == -A) and dr[k2] == A
    # the whole history against the rule replayed on the recorded heading (numpy)
    s, want = 1.0, []
    for d in dpsi[k0:]:
        s = -s if s * d >= A_psi else s
        want.append(s * A)
    np.testing.assert_array_equal(dr[k0:], want)
    assert np.count_nonzero(np.diff(np.sign(dr[k0:]))) >= 4
    # calls repeated at one time (as simulate does at t_0 and t_N) give one answer
    law, x = batch.law(1), traj.states[:, k1]
    law(0.0, traj.states[:, 0], traj.actuators[:, 0])
    first = law(float(T60[k1]), x, traj.actuators[:, k1])
    assert torch.equal(first, law(float(T60[k1]), x, traj.actuators[:, k1])) and float(first[0, 0]) == -A


def test_depth_heading_reaches_reference_and_matches_autopilot():
    params = {"rpm": 1200.0, "depth0": 10.0, "heading0_deg": 0.0, "depth_times": [5.0], "depth": [13.0],
              "heading_times": [10.0], "heading_deg": [30.0], "rudder_limit_deg": 15.0, "stern_limit_deg": 15.0}
    batch = _single("depth_heading", params, _x0(), T60, Envelope(stern_deg=15.0))
    traj = simulate(remus100(), batch.x0_rows(1), batch.law(1), T60)
    assert traj.status.tolist() == [0]
    assert float(traj.states[0, -1, 2]) == pytest.approx(13.0, abs=0.5)
    assert float(traj.states[0, -1, 5]) == pytest.approx(math.radians(30.0), abs=math.radians(1.0))
    # with the envelope at the vehicle's fin limits the vehicle moves as under DepthHeadingAutopilot
    ap = DepthHeadingAutopilot(depth_steps=((0.0, 10.0), (5.0, 13.0)), heading_steps=((0.0, 0.0),
                                                                                      (10.0, math.radians(30.0))),
                               n=1200.0)
    ref = simulate(remus100(), batch.x0_rows(1), ap, T60[:401])  # both steps and the transients: 20 s
    torch.testing.assert_close(traj.actuators[:, :401], ref.actuators, rtol=0, atol=1e-9)
    torch.testing.assert_close(traj.states[:, :401], ref.states, rtol=0, atol=1e-9)


def test_depth_heading_commands_clipped_to_envelope():
    params = {"rpm": 1000.0, "depth0": 10.0, "heading0_deg": 0.0, "depth_times": [1.0], "depth": [15.0],
              "heading_times": [1.0], "heading_deg": [-60.0], "rudder_limit_deg": 5.0, "stern_limit_deg": 3.0}
    batch = _single("depth_heading", params, _x0(), T40)
    x = batch.x0_rows(1)
    out = batch.law(1)(2.0, x, torch.zeros(1, 3, dtype=F64))  # 5 m too shallow, 60 deg to port
    assert out[0].tolist() == pytest.approx([-math.radians(5.0), math.radians(3.0), 1000.0], abs=1e-15)


# --- storage and layout
# -------------------------------------------------------------------------------------------
def test_to_dict_from_dict_round_trip_through_toml(drawn):
    batch, traj = drawn
    back = ManeuverBatch.from_dict(tomllib.loads(tomli_w.dumps(batch.to_dict())))
    assert back.names == batch.names and back.kinds == batch.kinds and torch.equal(back.x0, batch.x0)
    assert back.envelope == batch.envelope and back.to_dict() == batch.to_dict()
    # the stored batch drives the same commands along the recorded run (closed-loop memory included)
    assert torch.equal(traj.commands, _replay(back, traj.t, traj.states, traj.actuators))


def _replay(batch: ManeuverBatch, t: torch.Tensor, states: torch.Tensor, actuators: torch.Tensor) -> torch.Tensor:
    """The batch's law evaluated in order along recorded states.  Shape: (batch, time, control)."""
    law = batch.law(states.shape[0] // len(batch))
    return torch.stack([law(float(t[k]), states[:, k], actuators[:, k]) for k in range(t.numel())], 1)


def test_rows_are_maneuver_major(drawn):
    batch, traj = drawn
    assert traj.batch_size == len(batch) * REPEAT
    torch.testing.assert_close(traj.states[:, 0], batch.x0.repeat_interleave(REPEAT, 0), rtol=0, atol=0)
    # an open-loop maneuver's rows share its commands; a closed-loop row answers to its own state only
    law, x = batch.law(3), batch.x0_rows(3)
    act = torch.zeros(x.shape[0], 3, dtype=F64)
    law(0.0, x, act)
    base = law(20.0, x, act)
    m = batch.kinds.index("turn_dive")
    assert torch.equal(base[3 * m: 3 * m + 3], base[3 * m].expand(3, 3))
    m = batch.kinds.index("depth_heading")
    x2 = x.clone()
    x2[3 * m + 1, 5] += math.pi  # one row turned about: its heading error changes sign
    changed = (law(20.0, x2, act) != base).any(1).nonzero().flatten().tolist()
    assert changed == [3 * m + 1]


def test_subset_reorders_rows():
    batch = draw_maneuvers(ENV, {"zigzag": 2, "depth_heading": 1, "prbs": 1}, T40, seed=1)
    mixed = batch.subset([0, 3, 2, 1])  # zig-zags no longer consecutive
    assert mixed.names == ("zigzag#0", "prbs#0", "depth_heading#0", "zigzag#1") and len(mixed) == 4
    assert batch.subset(slice(1, 3)).names == ("zigzag#1", "depth_heading#0")
    rows = torch.tensor([0, 1, 6, 7, 4, 5, 2, 3])  # mixed's rows in batch's layout (repeat 2)
    traj = simulate(remus100(), batch.x0_rows(2), batch.law(2), T40[:201])
    got = _replay(mixed, traj.t, traj.states[rows], traj.actuators[rows])
    assert torch.equal(got, traj.commands[rows])


def test_float32_simulation_reads_the_same_steps():
    batch = draw_maneuvers(ENV, {"prbs": 1, "zigzag": 1, "depth_heading": 1}, T40, seed=2)
    t32 = T40.to(torch.float32)  # grid times rounded to float32 (up to 2e-6 s off at 40 s)
    law64, law32 = batch.law(1), batch.law(1)
    x, act = batch.x0_rows(1), torch.zeros(3, 3, dtype=F64)
    for k in range(T40.numel()):
        assert torch.equal(law64(float(T40[k]), x, act), law32(float(t32[k]), x, act))
    traj = simulate(remus100(), batch.x0_rows(1).float(), batch.law(1), t32[:101], dtype=torch.float32)
    assert traj.commands.dtype == torch.float32 and traj.status.tolist() == [0, 0, 0]


def test_a_law_period_holds_the_closed_loop_commands_between_samples():
    """``law(repeat, period)``: the closed-loop kinds sample the state every ``period`` and hold their command in
    between (a digital autopilot, what a model with that step flies); the open-loop schedules are untouched, and
    at the sampling instants the commands are those of the law read at every step."""
    batch = draw_maneuvers(ENV, {"zigzag": 1, "depth_heading": 1, "prbs": 1}, T40, seed=3)
    assert batch.closed_loop == (True, True, False)
    vehicle = remus100()
    held = simulate(vehicle, batch.x0_rows(1), batch.law(1, period=0.5), T40)
    every = simulate(vehicle, batch.x0_rows(1), batch.law(1), T40)
    k = 10  # 0.5 s / 0.05 s
    c = held.commands  # (rows, time, control)
    blocks = c[:2, : (c.shape[1] - 1) // k * k].reshape(2, -1, k, 3)
    assert torch.equal(blocks, blocks[:, :, :1].expand_as(blocks)), "closed-loop commands change only at samples"
    assert not torch.equal(held.states[:2], every.states[:2])  # the sampling is real: the flights differ
    torch.testing.assert_close(held.commands[2], every.commands[2], rtol=0, atol=0)  # open loop: the schedule
    # the autopilot (no memory, unlike the zig-zag's switching side) read at a sampling instant returns what the
    # held law computed there
    law = batch.law(1)
    for j in (0, 10, 200):
        torch.testing.assert_close(law(float(T40[j]), held.states[:, j], held.actuators[:, j])[1], c[1, j],
                                   rtol=0, atol=0)


@pytest.mark.parametrize("period", [0.0, -0.1, 0.07])
def test_a_law_period_off_the_grid_is_refused(period):
    batch = draw_maneuvers(ENV, {"zigzag": 1}, T40, seed=3)
    with pytest.raises(ValueError, match="period must be a positive multiple of the time grid's"):
        batch.law(1, period=period)
