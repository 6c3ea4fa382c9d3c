"""Small known systems for the TMS tests, simulated independently of neurofuzzy (scipy).

Linear system (one rule is adequate: its exact zero-order-hold discretisation is affine in x, u, p):
    ẋ1 = x2,  ẋ2 = −x1 − 0.6 x2 + u + p

Blended system (two rules are adequate, one is not):
    ẋ1 = −0.5 x1 + 2u,  ẋ2 = −x2 + 2 x1 tanh(x1) + p
Since 2 x1 tanh(x1) = σ(2x1)(2x1) + (1 − σ(2x1))(−2x1) with σ the logistic function, and two Gaussian
memberships of equal width normalise to a logistic, the right-hand side is exactly a 2-rule first-order TSK system
with premise x1; the map over Δτ is close to one. A single rule (a global linear model) cannot follow x2, which
grows with |x1| on both sides.

p is a triangular fuzzy number ⟨−0.5, 0, 0.5⟩; u is a piecewise-constant maneuver shared by every trajectory.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from scipy.integrate import solve_ivp

from neurofuzzy.tms import TrajectoryData

P_LOWER, P_NOMINAL, P_UPPER = -0.5, 0.0, 0.5
T_END, DT_DATA = 20.0, 0.05
SWITCH = (0.0, 5.0, 10.0, 15.0)
AMPLITUDE = (1.0, -0.6, 0.8, -1.0)


def control(t: float) -> float:
    k = int(np.searchsorted(SWITCH, t, side="right")) - 1
    return AMPLITUDE[max(k, 0)]


def linear_rhs(t, x, p):
    return [x[1], -x[0] - 0.6 * x[1] + control(t) + p]


def blended_rhs(t, x, p):
    return [-0.5 * x[0] + 2.0 * control(t), -x[1] + 2.0 * x[0] * np.tanh(x[0]) + p]


def simulate(rhs, params: np.ndarray) -> TrajectoryData:
    t = np.round(np.arange(0.0, T_END + 1e-9, DT_DATA), 10)
    states = []
    for p in params:
        sol = solve_ivp(rhs, (0.0, T_END), [0.0, 0.0], t_eval=t, args=(float(p),), rtol=1e-9, atol=1e-11,
                        max_step=0.02)
        states.append(sol.y.T)
    u = np.array([[control(ti)] for ti in t[:-1]])
    q = len(params)
    pt = torch.tensor(params, dtype=torch.float64)[:, None]
    return TrajectoryData(t=torch.tensor(t), states=torch.tensor(np.stack(states)),
                          controls=torch.tensor(u)[None].repeat(q, 1, 1), params=pt,
                          state_names=("x1", "x2"), control_names=("u",), param_names=("p",))


def grid_params(m: int) -> np.ndarray:
    return np.linspace(P_LOWER, P_UPPER, m)


def random_params(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(P_LOWER, P_UPPER, n)


@functools.lru_cache(maxsize=None)  # scipy simulation takes seconds; the containers are frozen, never mutated
def problem(kind: str, n_train: int = 5, n_holdout: int = 6, seed: int = 7):
    rhs = {"linear": linear_rhs, "blended": blended_rhs}[kind]
    return simulate(rhs, grid_params(n_train)), simulate(rhs, random_params(n_holdout, seed))


def every(data: TrajectoryData, k: int) -> TrajectoryData:
    """Every k-th sample of ``data`` (states sampled; the piecewise-constant controls, constant over k steps
    here because every switching time is a multiple of k·DT_DATA, sampled at the start of each new step)."""
    from dataclasses import replace

    return replace(data, t=data.t[::k], states=data.states[:, ::k], controls=data.controls[:, ::k])
