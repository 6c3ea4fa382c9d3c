"""The physics-structured fuzzy model of REMUS 100 (neurofuzzy.tms.physics, physics_model, physics_fit)
against independent references: the simulator's right-hand side and integrator for the secant physics, a
constructed trim for its equilibria, data of known gains for the least squares, a process without neurofuzzy
for the exported files, and the symmetries of the kinematics.

The fuzzy vector is the default config's (z_g [0.016, 0.02, 0.024], C_d 0.42 ± 15 %, CL_δs 0.7 ± 10 %,
CL_δr 0.5 ± 10 %); float64 throughout.
"""

import copy
import io
import math

import pytest
import torch

from neurofuzzy.dynamics import remus100, simulate
from neurofuzzy.tms.data import TrajectoryData
from neurofuzzy.tms.flight import model_tracks
from neurofuzzy.tms.physics_fit import fit_physics_model
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, PhysicsModelConfig
from neurofuzzy.utils.jit import quiet_jit
from tests.export.blocked import run_without_package
from tests.tms import physics_problems as pp

F64 = torch.float64


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def physics():
    return pp.model().physics


def _secant_rates(physics, x, a, p):
    """[η̇, M̃⁻¹ F̃] of the secant physics, F̃ = F(p0) + Σ_i δ_i ΔF_i."""
    f0, dF = physics.secants(x, a, p)
    return torch.cat([f0[:, :6], physics.accelerations(f0[:, 6:] + dF.sum(1), physics.mass(p))], 1)


# --- 1. the secant physics against the simulator's right-hand side ------------------------------------------
_VERTEX_IDS = ["p0"] + [f"{n}_{end}" for n in pp.NAMES for end in ("lower", "upper")]


@pytest.mark.parametrize("k", range(len(_VERTEX_IDS)), ids=_VERTEX_IDS)
def test_secants_equal_the_simulator_at_p0_and_one_coordinate_vertices(physics, k):
    g = torch.Generator().manual_seed(k)
    x, a = pp.random_states(64, g)
    p = pp.vertices()[k].expand(64, len(pp.NAMES))
    ref = pp.simulator_rates(x, a, p)  # remus100(these coefficients), pack, rhs (cross-flow by strips)
    got = _secant_rates(physics, x, a, p)
    # rows 0-5 the kinematics, 6-11 ν̇; |ref| up to ~14, measured differences <= 5e-15
    torch.testing.assert_close(got, ref, rtol=0, atol=1e-10)
    torch.testing.assert_close(got[:, :6], ref[:, :6], rtol=0, atol=1e-12)  # measured 0: the same J(η) ν


def test_secants_are_exact_inside_the_support_for_force_linear_parameters(physics):
    """C_d, CL_δs, CL_δr enter the forces linearly and not M: the secant is the function, anywhere in the
    support."""
    g = torch.Generator().manual_seed(10)
    x, a = pp.random_states(256, g)
    p = pp.uniform_params(256, g)
    p[:, 0] = pp.NOMINAL[0]
    torch.testing.assert_close(_secant_rates(physics, x, a, p), pp.simulator_rates(x, a, p), rtol=0,
                               atol=1e-10)  # measured <= 2e-15


def test_secants_approximate_z_g_inside_the_support(physics):
    """z_g enters M (m z_g, m z_g²) and the roll/pitch damping (∝ √(W z_g M)) nonlinearly: the secant misses
    a little of its effect between the vertices, and only there."""
    g = torch.Generator().manual_seed(11)
    x, a = pp.random_states(256, g)
    p = pp.uniform_params(256, g)
    ref, got = pp.simulator_rates(x, a, p), _secant_rates(physics, x, a, p)
    torch.testing.assert_close(got[:, :6], ref[:, :6], rtol=0, atol=1e-12)  # the kinematics do not see p
    err = (got - ref)[:, 6:].norm(dim=1) / ref[:, 6:].norm(dim=1)
    # of the z_g effect itself (ν̇ at p against ν̇ with z_g at p0)
    p_nom = p.clone()
    p_nom[:, 0] = pp.NOMINAL[0]
    effect = (ref - pp.simulator_rates(x, a, p_nom))[:, 6:].norm()
    missed = (got - ref)[:, 6:].norm() / effect
    # relative ‖Δν̇‖ per state: measured median 5.1e-4, worst of 256 9.4e-4
    assert float(err.median()) > 1e-4 and float(err.max()) < 3e-3
    assert 1e-3 < float(missed) < 0.02  # measured 0.0054: the secant carries 99.5 % of the z_g effect
    # exactness returns at the ends of z_g's support
    p_end = p.clone()
    p_end[:, 0] = torch.where(p[:, 0] > pp.NOMINAL[0], torch.tensor(pp.UPPER[0], dtype=F64),
                              torch.tensor(pp.LOWER[0], dtype=F64))
    p_end[:, 1:] = torch.tensor(pp.NOMINAL[1:], dtype=F64)
    torch.testing.assert_close(_secant_rates(physics, x, a, p_end), pp.simulator_rates(x, a, p_end),
                               rtol=0, atol=1e-10)


# --- 2. equilibria ------------------------------------------------------------------------------------------
def _bisect(f, lo, hi, n=100):
    """Root of an increasing f (batch,) -> (batch,) between lo and hi, per batch entry."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        below = f(mid) < 0
        lo, hi = torch.where(below, mid, lo), torch.where(below, hi, mid)
    return 0.5 * (lo + hi)


def test_balanced_forces_give_zero_accelerations_at_any_p(physics):
    """A constructed trim: straight level run at surge u, the propeller speed n balancing the drag (X̃ = 0)
    and the roll angle φ balancing the propeller torque against the righting moment z_g W sin φ (K̃ = 0); by
    symmetry and neutral buoyancy Y = Z = M = N = 0. At random p of the support (z_g inside it too) the
    accelerations vanish and a model step moves the vehicle along its heading at u without changing ν or the
    attitude. The physics at fixed actuator positions: the step is given the 12 vehicle states and the trim's
    actuators a as the command (inside the saturation), i.e. a vehicle trimmed on a, whose actuators stay at a."""
    g = torch.Generator().manual_seed(20)
    b = 16
    p = pp.uniform_params(b, g)
    x = torch.zeros(b, 12, dtype=F64)
    x[:, :3] = 20 * torch.rand(b, 3, generator=g, dtype=F64)
    x[:, 5] = math.pi * (2 * torch.rand(b, generator=g, dtype=F64) - 1)
    x[:, 6] = 1.0 + 0.8 * torch.rand(b, generator=g, dtype=F64)
    a = torch.zeros(b, 3, dtype=F64)

    def force(x, a):
        f0, dF = physics.secants(x, a, p)
        return f0[:, 6:] + dF.sum(1)

    def x_of_n(n):
        return force(x, torch.stack([a[:, 0], a[:, 1], n], 1))[:, 0]

    a[:, 2] = _bisect(x_of_n, torch.zeros(b, dtype=F64), torch.full((b,), 1525.0, dtype=F64))

    def minus_k_of_phi(phi):
        xp = x.clone()
        xp[:, 3] = phi
        return -force(xp, a)[:, 3]

    half = torch.full((b,), 0.5, dtype=F64)
    x[:, 3] = _bisect(minus_k_of_phi, -half, half)
    assert float(x[:, 3].abs().min()) > 1e-3  # a real roll trim, not the trivial φ = 0
    F = force(x, a)
    assert float(F.abs().max()) < 1e-10  # measured 1.1e-14 (bisection to the last bit; |φ| 3-9 mrad)
    mass = physics.mass(p)
    assert float(physics.accelerations(F, mass).abs().max()) < 1e-11  # measured 3e-16
    model = pp.model()
    x1 = model.step(x, a, p)  # (b, 15): the vehicle, then its actuators
    assert torch.equal(model.step(torch.cat([x, a], 1), a, p), x1)  # the same vehicle with its actuators given
    assert torch.equal(x1[:, 12:], a)  # a lag at its command does not move: sat(a) + (a − sat(a)) e^{−h/T} = a
    dt = model.dt
    expect = x.clone()
    expect[:, 0] += dt * x[:, 6] * torch.cos(x[:, 5])
    expect[:, 1] += dt * x[:, 6] * torch.sin(x[:, 5])
    torch.testing.assert_close(x1[:, :12], expect, rtol=0, atol=1e-10)  # measured 4.6e-18


def test_accelerations_are_linear_in_the_force_and_the_mass_is_invertible(physics):
    g = torch.Generator().manual_seed(21)
    p = torch.cat([pp.vertices(), pp.uniform_params(64, g)])
    n = p.shape[0]
    mass = physics.mass(p)
    f1, f2 = (torch.randn(n, 6, generator=g, dtype=F64) for _ in range(2))
    acc = physics.accelerations
    assert torch.equal(acc(torch.zeros(n, 6, dtype=F64), mass), torch.zeros(n, 6, dtype=F64))
    torch.testing.assert_close(acc(2.5 * f1 - 0.7 * f2, mass),
                               2.5 * acc(f1, mass) - 0.7 * acc(f2, mass), rtol=1e-12, atol=1e-14)
    torch.testing.assert_close(physics.times_mass(acc(f1, mass), mass), f1, rtol=1e-12, atol=1e-14)
    # M̃(p) is symmetric positive definite on the whole support (so F̃ = 0 ⇔ ν̇ = 0): both 2x2 blocks and
    # the diagonal entries
    m11, m15, m55, m22, m24, m44, m33, m66 = mass
    assert bool((m11 > 0).all() and (m22 > 0).all() and (m33 > 0).all() and (m66 > 0).all())
    assert bool((m11 * m55 - m15 ** 2 > 0).all() and (m22 * m44 - m24 ** 2 > 0).all())
    # and equals the simulator's M at p0 and the vertices: M (M⁻¹ e) = e for the packed inverse
    from neurofuzzy.dynamics.params import pack

    v = pp.vertices()
    vp = pack(remus100(**{nm: v[:, i].clone() for i, nm in enumerate(pp.NAMES)}), v.shape[0])
    e = torch.eye(6, dtype=F64)
    inv_cols = [torch.stack([vp.i_uu * c[0] + vp.i_uq * c[4], vp.i_vv * c[1] + vp.i_vp * c[3],
                             vp.i_ww * c[2], vp.i_vp * c[1] + vp.i_pp * c[3],
                             vp.i_uq * c[0] + vp.i_qq * c[4], vp.i_rr * c[5]], 1) for c in e]
    for col, c in zip(inv_cols, e):
        torch.testing.assert_close(physics.times_mass(col, physics.mass(v)), c.expand(v.shape[0], 6),
                                   rtol=0, atol=1e-12)


# --- 3. the zero-gain model against the simulator -----------------------------------------------------------
def test_zero_gain_model_follows_the_simulator_over_a_maneuver():
    """RK4 of the secant physics at Δτ = 0.1 s (2 substeps) against ``simulate`` at h = 0.02 s (RK4), 20 s,
    at p0 and at the z_g-upper vertex, the model given the simulator's commands (held over each 0.1 s, as the
    simulator holds them) and nothing else: its actuators start at the first command, as the simulator's do
    (``actuator0``), and follow their saturation and lags inside the model.

    Trajectories 0-1: the turn-and-dive maneuver (commands switch on the 0.1 s grid; the fins step by up to 20°
    and 10°, the propeller by 400 rpm, and lag them by T_δ = 0.1 s and T_n = 1 s). The model moves its actuators
    along the exact lag; the simulator integrates the lag by RK4 at h, and that RK4 error (in closed form,
    ``rk4_lag_error``: 2.0e-6 rad rudder, 1.0e-6 rad stern planes, 2.0e-7 rpm) is all that separates the two
    actuator tracks. The vehicle states then differ by the model's RK4 error: measured 3.1e-6 m (1.1e-7 m at 4
    substeps, where the simulator's own error at h = 0.02 s shows: 2.1e-7 m at 8 substeps, 2.2e-8 m against
    ``simulate`` at h = 0.01 s).
    Trajectories 2-3: constant commands with the actuators started at them, so they are constant: only the two
    RK4 errors remain."""
    h, duration, r = 0.02, 20.0, 5
    cmd = pp.turn_dive_commands(duration, h)  # (1001, 3)
    const = torch.tensor([math.radians(10), math.radians(4), 1200.0], dtype=F64)
    controls = torch.stack([cmd, cmd, const.expand_as(cmd), const.expand_as(cmd)])  # (4, 1001, 3)
    p = pp.vertices()[[0, 2, 0, 2]]  # p0, z_g upper (exact for the secants), twice
    vehicle = remus100(**{name: p[:, i].clone() for i, name in enumerate(pp.NAMES)})
    x0 = torch.zeros(4, 12, dtype=F64)
    x0[:, 2], x0[:, 6] = 10.0, 1.5
    t = torch.arange(int(round(duration / h)) + 1, dtype=F64) * h
    traj = simulate(vehicle, x0, controls, t, method="rk4", actuator0=controls[:, 0], strict=True)
    ref, act = traj.states[:, ::r], traj.actuators[:, ::r]  # (4, 201, 12), (4, 201, 3) on the model's grid
    u = pp.held_means(controls, r)  # (4, 200, 3): the commands, constant over each 0.1 s here
    model = PhysicsFuzzyModel(pp.config(dt=0.1, substeps=2))
    with torch.no_grad():
        out = model.rollout(x0, u, p)  # (4, 201, 15) from the 12 vehicle states
    assert out.shape == (4, 201, 15)
    # the actuators: the simulator's RK4 error on each lag after the largest command jump (each jump settles
    # before the next: rudder every 5 s, stern planes every 6 s, one propeller step), and nothing else — the
    # error peaks 5 fine steps (fins) and 50 (propeller) after a switch, both on the model's grid, so the
    # measured error is the bound (to 4e-5 of it); rtol 1e-3 leaves the rounding of the two tracks (~1e-16 rad,
    # ~1e-13 rpm) far below it
    veh = remus100()
    jumps = (cmd[1:] - cmd[:-1]).abs().amax(0)  # (3,) 20°, 10°, 400 rpm
    bound = torch.tensor([pp.rk4_lag_error(h, float(veh[T]), float(j))
                          for T, j in zip(("T_delta", "T_delta", "T_n"), jumps)], dtype=F64)
    lag_err = (out[:2, :, 12:] - act[:2]).abs().amax(dim=(0, 1))
    torch.testing.assert_close(lag_err, bound, rtol=1e-3, atol=0)  # measured 2.02e-6 rad, 1.01e-6 rad, 2.0e-7 rpm
    assert float((out[2:, :, 12:] - act[2:]).abs().max()) == 0.0  # held at the command in both
    out = out[..., :12]
    pos = (out - ref)[..., :3].norm(dim=-1).amax(1)  # (4,) largest position error over 20 s
    effect = (ref[1] - ref[0])[:, :3].norm(dim=-1).max()  # what the z_g vertex does to the maneuver
    # the RK4 errors (solver tolerances), bounds 3x the measured or more
    assert float(pos[:2].max()) < 1e-5  # measured 3.1e-6 at p0 and at z_g upper: the model's RK4 error
    assert float(pos[2:].max()) < 1e-5  # measured 2.7e-7 (3.8e-8 at 4 substeps)
    assert float(effect) > 1e4 * float(pos.max())  # the z_g vertex moves the path by 0.19 m
    assert float((out - ref)[:2, :, 3:6].abs().max()) < 1e-5  # measured 1.2e-6 rad
    assert float((out - ref)[..., 3:].abs().max()) < 1e-4  # angles and velocities, measured 9.3e-6


# --- 4. identification --------------------------------------------------------------------------------------
# (param, force) pairs whose secant ΔF carries the force: z_g on K, M; C_d on X; CL_δs on Z, M; CL_δr on Y, N
_DOMINANT = [(0, 3), (0, 4), (1, 0), (2, 2), (2, 4), (3, 1), (3, 5)]


def _fit_errors(true, x0, levels, p, dt, hold, duration):
    """Roll ``true`` out on held commands, fit a fresh model of the same config on the 12 vehicle states and the
    commands (as the simulator's data gives them); the relative RMS errors of the fitted gains on the dominant
    secants, and of the fitted force corrections Σ_i δ_i ΔF_ij g_ij per force component, the secants at the
    model's actuator positions averaged over each step (where the fit takes them)."""
    u = pp.on_grid(levels, hold, dt, duration)
    t = torch.arange(u.shape[1] + 1, dtype=F64) * dt
    with torch.no_grad():
        xs = true.rollout(x0, u, p)  # (q, n + 1, 15)
    data = TrajectoryData(t=t, states=xs[..., :12], controls=u, params=p)
    fresh = PhysicsFuzzyModel(true.config)
    fit_physics_model(fresh, data)
    q, n = u.shape[:2]
    _, means = model_tracks(true.actuators, data, dt)  # (q, n, 3)
    x, a = xs[:, :-1].reshape(q * n, 15), means.reshape(q * n, 3)
    pr = p[:, None].expand(q, n, p.shape[1]).reshape(q * n, -1)
    with torch.no_grad():
        g_true, g_fit = true.gains(x, pr), fresh.gains(x, pr)
        _, dF = true.physics.secants(x[:, :12], a, pr)
    rel = (g_fit - g_true).square().mean(0).sqrt() / g_true.square().mean(0).sqrt()
    c_true, c_fit = (dF * g_true).sum(1), (dF * g_fit).sum(1)
    force = (c_fit - c_true).square().mean(0).sqrt() / c_true.square().mean(0).sqrt()
    return torch.stack([rel[i, j] for i, j in _DOMINANT]), force


def test_least_squares_recovers_known_gains_to_first_order_in_the_step():
    """Data from a 1-rule model with known consequents (0.2 N(0, 1) each; premises from a first fit on data
    of the secant physics), 8 random p of the support, 12 s of commands held 2 s (the model's actuators follow
    them through their lags); a fresh model fitted on the vehicle states and the commands.

    The least squares takes the force residual M̃ (ν(τ+1) − ν̂(τ+1)) / Δτ for Σ_i δ_i ΔF_i(x(τ), ā) g_i(x(τ)):
    the gain at the start of the step and the secant at the step's mean actuator positions ā, their effect on ν
    linear over it. The data's model re-evaluates both at every RK4 stage, and the correction moves the state
    inside the step, which the other forces answer (a pitch-rate change enters the heave force as m u q, a
    yaw-rate change the sway force as m u r). So the fit is exact only as Δτ → 0 and its error is first order
    in Δτ: at Δτ = 0.1 s (the default) the gains on the dominant secants are recovered to 4-36 % (measured
    below), and halving Δτ on the same maneuvers halves every error (ratios measured 0.47-0.52; 0.47-0.53 over
    seeds 40-42). Sway and heave are the weak components: their corrections are small next to the yaw and
    pitch corrections that leak into them, so their errors depend on the draw (heave 26-96 %, sway 18-76 %
    over seeds 40-42; heave 6-8 % with gains on Z alone), while X, K, M, N stay within 7, 27, 9, 13 % over
    those seeds."""
    duration, hold = 12.0, 2.0
    g = torch.Generator().manual_seed(40)
    q = 8
    p = pp.uniform_params(q, g)
    levels = pp.piecewise_levels(q, duration, hold, g)
    x0 = torch.zeros(q, 12, dtype=F64)
    x0[:, 2], x0[:, 6] = 10.0, 1.0 + 0.8 * torch.rand(q, generator=g, dtype=F64)
    dt = 0.1
    # data of the secant physics alone: the fit finds no gain (the residual is zero to rounding)
    u = pp.on_grid(levels, hold, dt, duration)
    t = torch.arange(u.shape[1] + 1, dtype=F64) * dt
    true = PhysicsFuzzyModel(pp.config(dt=dt, substeps=2))
    with torch.no_grad():
        xs = true.rollout(x0, u, p)
    fit_physics_model(true, TrajectoryData(t=t, states=xs[..., :12], controls=u, params=p))
    x, pr = xs[:, :-1].reshape(-1, 15), p[:, None].expand(q, u.shape[1], 4).reshape(-1, 4)
    with torch.no_grad():
        # measured 2.2e-12: the fit's own actuator track (e^{−Δτ/T} per step) and the data's (two substeps of
        # e^{−Δτ/2T}) differ in the last bits (9e-13 rpm, a few ulps), and so does the residual
        assert float(true.gains(x, pr).abs().max()) < 1e-9
    # known gains
    with torch.no_grad():
        true.anfis.consequent.copy_(0.2 * torch.randn(true.anfis.consequent.shape, generator=g, dtype=F64))
    gain_err, force_err = _fit_errors(true, x0, levels, p, dt, hold, duration)
    # measured: gains [0.226, 0.088, 0.052, 0.356, 0.040, 0.266, 0.097] in the order of _DOMINANT; force
    # corrections [0.059, 0.177, 0.261, 0.223, 0.070, 0.097] for X, Y, Z, K, M, N. Bounds 1.4 x measured.
    gain_bound = torch.tensor([0.32, 0.125, 0.073, 0.50, 0.056, 0.37, 0.135], dtype=F64)
    force_bound = torch.tensor([0.083, 0.25, 0.365, 0.31, 0.098, 0.135], dtype=F64)
    assert bool((gain_err < gain_bound).all()), gain_err
    assert bool((force_err < force_bound).all()), force_err
    # the same gains at Δτ = 0.05 s on the same maneuvers: every error halves (first order in Δτ)
    payload = true.checkpoint_payload()
    payload["model_config"] = pp.config(dt=0.05, substeps=2).to_dict()
    half = PhysicsFuzzyModel.from_payload(payload)
    gain_half, force_half = _fit_errors(half, x0, levels, p, 0.05, hold, duration)
    for ratio in (gain_half / gain_err, force_half / force_err):
        assert bool(((ratio > 0.4) & (ratio < 0.6)).all()), ratio  # measured 0.47-0.52


def test_fit_refuses_data_of_another_step_or_parameter_count():
    model = PhysicsFuzzyModel(pp.config())
    g = torch.Generator().manual_seed(41)
    x = torch.randn(2, 4, 12, generator=g, dtype=F64)
    u = torch.randn(2, 3, 3, generator=g, dtype=F64)
    p = pp.uniform_params(2, g)
    slow = TrajectoryData(t=torch.arange(4, dtype=F64) * 0.2, states=x, controls=u, params=p)
    with pytest.raises(ValueError, match=r"data step 0\.2 s differs from the model step 0\.1 s; resample"):
        fit_physics_model(model, slow)
    three = TrajectoryData(t=torch.arange(4, dtype=F64) * 0.1, states=x, controls=u, params=p[:, :3])
    with pytest.raises(ValueError, match=r"data has \(states, controls, params\) = \(12, 3, 3\); the model "
                                         r"needs \(12, 3, 4\)"):
        fit_physics_model(model, three)


# --- 5. TorchScript and torch.export ------------------------------------------------------------------------
def _inputs(b, steps, seed):
    """x0 (b, 12) of the 12 vehicle states, random commands u (b, steps, 3) inside the saturation, p (b, param)."""
    g = torch.Generator().manual_seed(seed)
    x, _ = pp.random_states(b, g)
    x[:, 3:5] *= 0.3
    u = torch.stack([pp.random_states(b, g)[1] for _ in range(steps)], 1)  # (b, steps, 3)
    return x, u, pp.uniform_params(b, g)


def test_torchscript_file_runs_without_the_package_at_any_batch_size(tmp_path):
    """The right-hand side is traced at one batch size (3 x the force points) by prepare_script; the scripted
    file, loaded where neurofuzzy cannot be imported, must roll out exactly like eager at other batch
    sizes, from the 12 vehicle states (actuators at the first command) and from a 15-column x0 that gives
    the actuators."""
    model = pp.model(seed=50)
    scripted = copy.deepcopy(model)
    scripted.prepare_script()
    with quiet_jit():
        sm = torch.jit.script(scripted)
        torch.jit.save(sm, str(tmp_path / "m.ts"))
    cases = {f"b{b}": _inputs(b, 8, 51 + b) for b in (1, 7)}
    x, u, p = _inputs(3, 8, 55)
    a0 = pp.random_states(3, torch.Generator().manual_seed(56))[1]  # actuators away from the first command
    cases["b3_actuators"] = (torch.cat([x, a0], 1), u, p)
    eager = {}
    with torch.no_grad():
        for k, (x, u, p) in cases.items():
            eager[k] = model.rollout(x, u, p)
            torch.testing.assert_close(sm.rollout(x, u, p), eager[k], rtol=0, atol=1e-12)
    torch.save({k: {"x": x, "u": u, "p": p} for k, (x, u, p) in cases.items()}, tmp_path / "inputs.pt")
    out = run_without_package("""
        import json, sys, torch
        torch.set_num_threads(1)
        m = torch.jit.load(sys.argv[1])
        d = torch.load(sys.argv[2], weights_only=True)
        with torch.no_grad():
            res = {k: m.rollout(v["x"], v["u"], v["p"]) for k, v in d.items()}
        torch.save(res, sys.argv[3])
        print(json.dumps({"dt": m.dt, "substeps": m.substeps, "params": m.n_params}))
    """, str(tmp_path / "m.ts"), str(tmp_path / "inputs.pt"), str(tmp_path / "out.pt"))
    assert out == {"dt": 0.1, "substeps": 1, "params": 4}
    res = torch.load(tmp_path / "out.pt", weights_only=True)
    for k in cases:
        assert res[k].shape == eager[k].shape
        torch.testing.assert_close(res[k], eager[k], rtol=0, atol=1e-12)  # measured: identical


class _Step(torch.nn.Module):
    """What ``save_program(method="step")`` exports: one model step."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, x, u, p):
        return self.model.step(x, u, p)


def test_torch_export_of_the_step_is_dynamic_in_the_batch():
    model = pp.model(seed=52, substeps=1)  # one substep: half the graph (and the export time) of two
    x, u, p = _inputs(2, 1, 53)
    batch = torch.export.Dim("batch", min=1)
    program = torch.export.export(_Step(model).eval(), (x, u[:, 0], p),
                                  dynamic_shapes=({0: batch}, {0: batch}, {0: batch}))
    for b in (1, 5):
        x, u, p = _inputs(b, 1, 54 + b)
        with torch.no_grad():
            torch.testing.assert_close(program.module()(x, u[:, 0], p), model.step(x, u[:, 0], p),
                                       rtol=0, atol=1e-12)


# --- 6. checkpoints and config ------------------------------------------------------------------------------
def test_checkpoint_payload_round_trip_gives_identical_rollouts():
    model = pp.model(seed=60, substeps=2)
    buf = io.BytesIO()
    torch.save(model.checkpoint_payload(), buf)
    buf.seek(0)
    payload = torch.load(buf, weights_only=True)
    assert payload["model_class"] == "PhysicsFuzzyModel"
    back = PhysicsFuzzyModel.from_payload(payload)
    assert back.config == model.config
    x, u, p = _inputs(3, 6, 61)
    with torch.no_grad():
        assert torch.equal(back.rollout(x, u, p), model.rollout(x, u, p))
    bad = dict(payload, state_dict={k: v for k, v in payload["state_dict"].items() if k != "z_mean"})
    with pytest.raises(ValueError, match=r"physics model state does not match its config: \['z_mean'\]"):
        PhysicsFuzzyModel.from_payload(bad)


@pytest.mark.parametrize("change, message", [
    (dict(n_rules=0), r"n_rules must be >= 1, got 0"),
    (dict(dt=0.0), r"dt must be > 0 and substeps >= 1, got dt=0\.0, substeps=1"),
    (dict(substeps=0), r"dt must be > 0 and substeps >= 1, got dt=0\.1, substeps=0"),
    (dict(premise_states=("u", "speed")), r"premise_states must be state names from \[.*\], got \['u', "
                                          r"'speed'\]"),
    (dict(premise_states=()), r"premise_states must be state names from \[.*\], got \[\]"),
    (dict(mf="bogus"), r"unknown membership function 'bogus'"),
    (dict(lower=(0.016, 0.357, 0.63)), r"the model needs at least one fuzzy parameter and lower/nominal/"
                                       r"upper for each; got names \['z_g', 'C_d', 'CL_delta_s', "
                                       r"'CL_delta_r'\], 3/4/4 values"),
    (dict(param_names=(), lower=(), nominal=(), upper=()), r"the model needs at least one fuzzy parameter"),
], ids=["rules", "dt", "substeps", "premise", "no-premise", "mf", "lengths", "no-params"])
def test_bad_config_values_are_refused(change, message):
    d = pp.config().to_dict()
    d.update({k: list(v) if isinstance(v, tuple) else v for k, v in change.items()})
    with pytest.raises(ValueError, match=message):
        PhysicsModelConfig.from_dict(d)


def test_config_from_dict_refuses_unknown_keys_and_round_trips():
    cfg = pp.config(n_rules=3, substeps=2)
    assert PhysicsModelConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match=r"unknown physics model config key\(s\) \['rules'\]"):
        PhysicsModelConfig.from_dict({**cfg.to_dict(), "rules": 3})


# --- 7. symmetries ------------------------------------------------------------------------------------------
def test_rollout_is_translation_and_heading_invariant():
    """Shift x0's position by d and turn its heading by a: the path is the old one turned by a about the start
    and shifted by d, ψ is shifted by a, everything else is unchanged (random gains, 10 s of random
    commands; the actuator columns do not see the shift)."""
    model = pp.model(seed=70)
    x0, u, p = _inputs(3, 100, 71)
    d = torch.tensor([123.0, -45.0, 7.5], dtype=F64)
    ang = 1.1
    x1 = x0.clone()
    x1[:, :3] += d
    x1[:, 5] += ang
    with torch.no_grad():
        r0, r1 = model.rollout(x0, u, p), model.rollout(x1, u, p)
    c, s = math.cos(ang), math.sin(ang)
    rel = r0[..., :3] - x0[:, None, :3]
    expect = r0.clone()
    expect[..., 0] = x0[:, None, 0] + d[0] + c * rel[..., 0] - s * rel[..., 1]
    expect[..., 1] = x0[:, None, 1] + d[1] + s * rel[..., 0] + c * rel[..., 1]
    expect[..., 2] = r0[..., 2] + d[2]
    expect[..., 5] = r0[..., 5] + ang
    # paths of up to 18 m: rounding of cos/sin of the shifted heading, measured 1.4e-13
    torch.testing.assert_close(r1, expect, rtol=0, atol=1e-9)


# --- the secant physics without rules: the linear parameters folded ------------------------------------------
@pytest.mark.parametrize("knots", [1, 2])
def test_dropped_rules_fold_the_linear_parameters_and_change_nothing_else(knots):
    """A model whose rules were dropped (rules_active=False) evaluates the linear parameters (C_d, CL_δs, CL_δr
    here) in one right-hand side at p_L; the same model with its rules kept at zero gains sums one secant per
    parameter: the rollouts agree to rounding, for p on and beyond the support (the secants are flat there), and
    the dropped model has no learned values and fewer force points."""
    from dataclasses import replace

    from neurofuzzy.dynamics import remus100
    from neurofuzzy.tms.physics_model import model_config

    names = ("z_g", "C_d", "CL_delta_s", "CL_delta_r")
    lo, nom, hi = (0.016, 0.357, 0.63, 0.45), (0.02, 0.42, 0.7, 0.5), (0.024, 0.483, 0.77, 0.55)
    cfg = model_config(remus100().to_dict(), names, lo, nom, hi, n_rules=1, knots=knots)
    kept, dropped = PhysicsFuzzyModel(cfg), PhysicsFuzzyModel(replace(cfg, rules_active=False))
    assert dropped.physics.fold and not dropped.physics.linear[0] and all(dropped.physics.linear[1:])
    assert dropped.physics.n_fold_points + 1 < kept.physics.n_points  # p_L, p0 and z_g's knots against all
    assert dropped.num_parameters() == 0 and kept.num_parameters() > 0
    g = torch.Generator().manual_seed(7)
    b = 24
    x = torch.zeros(b, 12, dtype=torch.float64)
    x[:, 3:] = 0.05 * torch.randn(b, 9, generator=g, dtype=torch.float64)
    x[:, 6] += 1.5
    u = torch.empty(b, 15, 3, dtype=torch.float64)
    u[..., :2] = 0.3 * torch.randn(b, 15, 2, generator=g, dtype=torch.float64)
    u[..., 2] = 900.0 + 500.0 * torch.rand(b, 15, generator=g, dtype=torch.float64)
    lo_t, hi_t = torch.tensor(lo, dtype=torch.float64), torch.tensor(hi, dtype=torch.float64)
    p = lo_t + (hi_t - lo_t) * (1.6 * torch.rand(b, 4, generator=g, dtype=torch.float64) - 0.3)  # some beyond
    with torch.no_grad():
        a, d = kept.rollout(x, u, p), dropped.rollout(x, u, p)
    assert torch.allclose(d, a, rtol=1e-11, atol=1e-12), float((d - a).abs().max())
