"""Cases for the physics-structured fuzzy model (tests/tms/test_physics_model.py): REMUS 100 with the default
fuzzy coefficients (neurofuzzy/pipeline/default.toml), random states in the envelope, and the simulator's own
right-hand side and integrator as the references."""

from __future__ import annotations

import math

import torch

from neurofuzzy.dynamics import make_maneuver, remus100
from neurofuzzy.dynamics.forces import strip_positions
from neurofuzzy.dynamics.params import pack
from neurofuzzy.dynamics.rhs import rhs
from neurofuzzy.tms.physics_model import PhysicsFuzzyModel, model_config

#: the default config's fuzzy vector: z_g [0.016, 0.02, 0.024], C_d 0.42 ± 15 %, CL_δs 0.7 ± 10 %,
#: CL_δr 0.5 ± 10 %
NAMES = ("z_g", "C_d", "CL_delta_s", "CL_delta_r")
NOMINAL = (0.02, 0.42, 0.7, 0.5)
LOWER = (0.016, 0.42 * 0.85, 0.7 * 0.9, 0.5 * 0.9)
UPPER = (0.024, 0.42 * 1.15, 0.7 * 1.1, 0.5 * 1.1)
F64 = torch.float64


def config(**kw):
    return model_config(remus100().to_dict(), NAMES, LOWER, NOMINAL, UPPER, **kw)


def model(seed: int | None = None, scale: float = 0.2, **kw) -> PhysicsFuzzyModel:
    """A model of the default fuzzy vector; with ``seed`` its consequents are random (and its premise
    normalisation set)."""
    m = PhysicsFuzzyModel(config(**kw))
    if seed is not None:
        g = torch.Generator().manual_seed(seed)
        with torch.no_grad():
            m.anfis.consequent.copy_(scale * torch.randn(m.anfis.consequent.shape, generator=g, dtype=F64))
            m.z_mean.copy_(torch.tensor([1.4, 0.0], dtype=F64))
            m.z_scale.copy_(torch.tensor([0.3, 0.1], dtype=F64))
    return m


def vertices() -> torch.Tensor:
    """p0, then p0 with one coordinate at its lower or upper end: (1 + 2 n_p, param)."""
    lo, nom, hi = (torch.tensor(v, dtype=F64) for v in (LOWER, NOMINAL, UPPER))
    pts = [nom]
    for i in range(len(NAMES)):
        for end in (lo, hi):
            q = nom.clone()
            q[i] = end[i]
            pts.append(q)
    return torch.stack(pts)


def uniform_params(n: int, g: torch.Generator) -> torch.Tensor:
    lo, hi = torch.tensor(LOWER, dtype=F64), torch.tensor(UPPER, dtype=F64)
    return lo + torch.rand(n, len(NAMES), generator=g, dtype=F64) * (hi - lo)


def random_states(n: int, g: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Vehicle states (n, 12) and actuator positions (n, 3) across the envelope: any position and heading, roll to
    ±0.3 rad, pitch to ±0.4 rad, surge 0.5-2 m/s, sway/heave to ±0.2 m/s, rates to ±0.2 rad/s, fins to ±15°,
    600-1500 rpm (inside every saturation, so they serve as commands too)."""
    def r(*shape):
        return 2 * torch.rand(*shape, generator=g, dtype=F64) - 1

    x = torch.empty(n, 12, dtype=F64)
    x[:, :3] = 20 * r(n, 3)
    x[:, 3], x[:, 4], x[:, 5] = 0.3 * r(n), 0.4 * r(n), math.pi * r(n)
    x[:, 6] = 1.25 + 0.75 * r(n)
    x[:, 7:9], x[:, 9:] = 0.2 * r(n, 2), 0.2 * r(n, 3)
    a = torch.stack([math.radians(15) * r(n), math.radians(15) * r(n), 1050 + 450 * r(n)], 1)
    return x, a


def simulator_rates(x: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """[η̇, ν̇] (n, 12) of the simulator's right-hand side for vehicles with the coefficients p (n, param)."""
    vehicle = remus100(**{name: p[:, i].clone() for i, name in enumerate(NAMES)})
    y = torch.cat([x, a], 1).t()
    return rhs(y, a.t(), pack(vehicle, x.shape[0]), strip_positions(F64)).t()[:, :12]


def turn_dive_commands(duration: float, h: float, model_dt: float = 0.1) -> torch.Tensor:
    """The turn-and-dive maneuver (rpm step at 6 s, rudder zig-zag ±10° every 5 s from 2 s, stern planes ±5°
    at 4, 10 and 16 s) with every switch on the model's grid: commands on the grid of h, (N + 1, 3)."""
    n_model, r = int(round(duration / model_dt)), int(round(model_dt / h))
    coarse = make_maneuver("turn_dive", torch.arange(n_model + 1, dtype=F64) * model_dt, n0=800.0,
                           n1=1200.0, t_n=6.0, rudder_deg=10.0, rudder_half_period=5.0, t_rudder=2.0,
                           stern_deg=5.0, stern_times=(4.0, 10.0, 16.0)).commands
    return torch.cat([coarse[:-1].repeat_interleave(r, 0), coarse[-1:]], 0)


def held_means(commands: torch.Tensor, r: int) -> torch.Tensor:
    """Mean over each run of r fine steps of zero-order-held commands (the sample at t_k acts over [t_k, t_k+1),
    as ``simulate`` holds them; the last sample acts after the end): (batch, N r + 1, k) -> (batch, N, k)."""
    b, n1, k = commands.shape
    return commands[:, :-1].reshape(b, (n1 - 1) // r, r, k).mean(2)


def rk4_lag_error(h: float, lag: float, jump: float, steps: int = 10_000) -> float:
    """The largest error of classical RK4 at step h on the lag a' = (c − a)/T after a command jump, in closed form:
    RK4 multiplies a − c by R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 per step (z = −h/T), the exact lag by e^z, so
    after n steps the error is |jump| · |R(z)ⁿ − e^{nz}|, largest over n."""
    z = -h / lag
    R = 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24
    return abs(jump) * max(abs(R ** n - math.exp(n * z)) for n in range(1, steps + 1))


def piecewise_levels(q: int, duration: float, hold: float, g: torch.Generator) -> torch.Tensor:
    """Command levels (q, k, 3) for k = ceil(duration / hold) holds: fins ±15°/±10°, 600-1500 rpm (inside the
    saturation)."""
    k = int(math.ceil(duration / hold))
    return torch.stack([math.radians(15) * (2 * torch.rand(q, k, generator=g, dtype=F64) - 1),
                        math.radians(10) * (2 * torch.rand(q, k, generator=g, dtype=F64) - 1),
                        600 + 900 * torch.rand(q, k, generator=g, dtype=F64)], -1)


def on_grid(levels: torch.Tensor, hold: float, dt: float, duration: float) -> torch.Tensor:
    """The levels held ``hold`` seconds each, on the grid of dt: (q, k, 3) -> (q, N, 3)."""
    return levels.repeat_interleave(int(round(hold / dt)), 1)[:, :int(round(duration / dt))]
