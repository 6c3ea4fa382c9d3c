"""Information sets of an interval trajectory dataset: ellipsoids per time step, J1, the tube and the fuzzy tube.

``compute_infosets(dataset)`` takes the dataset's ok trajectories (status 0), turns them into clouds
G_x(t_tau) (T, Q, n), and returns an :class:`InformationSets`: the ellipsoids E_tau(pi_tau, D_tau) (eqs. 4-5, by a
registered method), J1(tau) (eq. 6) with v = per-state ranges, the tube E_tau(x*(tau), diag(eps_add)) of eq. (7)
around the nominal trajectory, and optionally the alpha-level fuzzy tube.

Default eps_add (when none is given): n times the per-state required eps of the data about x*, so every trajectory lies in
the tube (required scale s <= 1), floored at (1e-6 v_i)^2 for states that never deviate. The padding half-width of
degenerate clouds is tied to it: delta_i = 1e-3 sqrt(eps_add_i) (see :mod:`neurofuzzy.infosets.padding`).

Shape:
    states: (batch, time, state) -> clouds (time, batch, state)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from neurofuzzy.infosets.criteria import j1
from neurofuzzy.infosets.ellipsoid import Ellipsoids
from neurofuzzy.infosets.methods import get_ellipsoid_method
from neurofuzzy.infosets.padding import DEFAULT_PAD_REL
from neurofuzzy.infosets.tube import FuzzyTube, Tube, fuzzy_tube
from neurofuzzy.infosets.validation import as_points, as_positive_vector, auto_chunk

__all__ = ["InformationSets", "compute_infosets", "compute_infosets_from_arrays", "default_eps_add"]


@dataclass(frozen=True)
class InformationSets:
    t: torch.Tensor  # (time,)
    ellipsoids: Ellipsoids
    j1: torch.Tensor  # (time,)
    v: torch.Tensor  # (state,)
    tube: Tube
    delta: torch.Tensor  # (state,) padding half-width
    state_names: tuple
    method: str
    fuzzy: FuzzyTube | None = None
    info: dict = field(default_factory=dict)

    def summary(self) -> str:
        E = self.ellipsoids
        return (f"{len(E)} {self.method} ellipsoids in {E.n}-D; {int(E.padded.sum())} padded, "
                f"{int((~E.converged).sum())} not converged (max gap {float(E.tolerance.max()):.2e}, "
                f"median {int(E.iterations.median())} iterations); J1 max {float(self.j1.max()):.4g}")


def default_eps_add(states: torch.Tensor, nominal: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """n times the per-state max squared deviation of ``states`` (Q, T, n) from ``nominal`` (T, n), floored at
    (1e-6 v)^2; computed a time chunk at a time (no (Q, T, n) temporaries)."""
    n = states.shape[-1]
    req = torch.zeros(n, dtype=torch.float64)
    for a, b in _time_chunks(states.shape[0], states.shape[1], n):
        req = torch.maximum(req, ((states[:, a:b] - nominal[a:b]) ** 2).amax((0, 1)))
    return torch.maximum(n * req, (1e-6 * v) ** 2)


def _time_chunks(Q: int, T: int, n: int, budget: int = 2**27):
    """Slices [a, b) of the time axis whose (b - a, Q, n) float64 copy stays within ``budget`` bytes."""
    step = max(1, budget // (8 * max(Q, 1) * n))
    return [(a, min(T, a + step)) for a in range(0, T, step)]


def _state_ranges(states: torch.Tensor) -> torch.Tensor:
    """:func:`default_v` of (Q, T, n) trajectories without a transposed copy: (n,)."""
    r = states.amax((0, 1)) - states.amin((0, 1))
    return torch.where(r > 0, r, torch.ones_like(r))


def compute_infosets_from_arrays(t, states, nominal, *, membership=None, state_names=None, method: str = "mvee",
                                 eps_add=None, alphas=None, tol: float | None = None, progress=None,
                                 chunk_size: int | None = None, threads: int | None = None) -> InformationSets:
    """Information sets of trajectories ``states`` (Q, T, n) with central axis ``nominal`` (T, n).

    Memory: besides ``states`` itself, only one chunk of clouds is copied at a time (the method's ``chunk_size``
    clouds, by default as many as fit 128 MiB: see :func:`~neurofuzzy.infosets.validation.auto_chunk`), so 10^4
    trajectories of thousands of time steps need a few hundred MB on top of the data; the fuzzy tube (``alphas``)
    takes the whole (T, Q, n) cloud array."""
    states = torch.as_tensor(states)
    if states.dim() != 3:
        raise ValueError(f"states must be (Q, T, n) (batch, time, state); got shape {tuple(states.shape)}")
    if states.dtype != torch.float64:
        states = states.to(torch.float64)
    Q, T, n = states.shape
    t = torch.as_tensor(t, dtype=torch.float64)
    nominal = torch.as_tensor(nominal, dtype=torch.float64)
    if t.shape != (T,) or nominal.shape != (T, n):
        raise ValueError(f"t must be ({T},) and nominal ({T}, {n}); got {tuple(t.shape)} and {tuple(nominal.shape)}")
    fn = get_ellipsoid_method(method)
    chunk = auto_chunk(chunk_size, Q, n)
    as_points(states[:, :1].transpose(0, 1), name="states")  # shape, Q >= 2 (finiteness: per chunk below)
    v = _state_ranges(states)
    if not bool(torch.isfinite(v).all()):
        raise ValueError("states contain NaN or inf")
    eps = default_eps_add(states, nominal, v) if eps_add is None else as_positive_vector(eps_add, n, name="eps_add")
    delta = DEFAULT_PAD_REL * eps.sqrt()
    kw = {"delta": delta, "chunk_size": chunk, "threads": threads}
    if tol is not None:
        kw["tol"] = tol
    if method == "mintrace":
        kw["v"] = v
    parts = []
    for a in range(0, T, chunk):  # one chunk of clouds (time, batch, state) copied at a time
        parts.append(fn(states[:, a:a + chunk].transpose(0, 1).contiguous(), progress=progress, **kw))
    E = Ellipsoids.cat(parts)
    fz = None
    if alphas:
        if membership is None:
            raise ValueError("alphas need the parameter membership of every trajectory")
        fz = fuzzy_tube(as_points(states.transpose(0, 1), name="states"), membership, alphas, method=fn, **kw)
    names = tuple(state_names) if state_names is not None else tuple(f"x{i}" for i in range(n))
    return InformationSets(t=t, ellipsoids=E, j1=j1(E.shape, v), v=v, tube=Tube(nominal, eps), delta=delta,
                           state_names=names, method=method, fuzzy=fz, info={"Q": Q})


def compute_infosets(dataset, *, method: str = "mvee", eps_add=None, alphas=None, tol: float | None = None,
                     progress=None, chunk_size: int | None = None, threads: int | None = None) -> InformationSets:
    """Information sets of an :class:`~neurofuzzy.data.IntervalDataset` (its ok trajectories only; no copy of the
    states when all are ok)."""
    ok = dataset.status == 0
    if int(ok.sum()) < 2:
        raise ValueError(f"the dataset has {int(ok.sum())} ok trajectories; information sets need at least 2")
    if not bool(ok[dataset.nominal_index]):
        raise ValueError("the nominal trajectory (the tube's central axis) failed in the simulation")
    membership = dataset.params.membership[ok] if alphas else None
    states = dataset.states if bool(ok.all()) else dataset.states[ok]
    res = compute_infosets_from_arrays(dataset.t, states, dataset.nominal_trajectory,
                                       membership=membership, state_names=dataset.state_names, method=method,
                                       eps_add=eps_add, alphas=alphas, tol=tol, progress=progress,
                                       chunk_size=chunk_size, threads=threads)
    res.info.update({"n_failed": int((~ok).sum())})
    return res
