"""Baseline one-step models beside the fuzzy candidates: a least-squares ARX model and a plain MLP.

Both are discrete-time maps with the interface of :class:`neurofuzzy.tms.model.FuzzyDynamicModel` (``step``,
``rollout``, ``num_parameters``, ``checkpoint_payload`` / ``from_payload``, TorchScript) on the 12-state AUV
layout [x, y, z, φ, θ, ψ, u, v, w, p, q, r] with controls [δ_r, δ_s, n] held over the step. They use the
invariances a careful user would build in, so the comparison is fair:

- regressors v = [x̄_reg, ū, p̄] with x_reg = [φ, θ, u, v, w, p, q, r]: no x, y, z or ψ (translation and heading
  invariance); x̄ = clamp((x − m_x)/s_x, −κ, κ), ū = (u − m_u)/s_u, p̄ = (p − m_p)/s_p;
- the increment is learned in the heading frame: Δʰ = [R(−ψ(τ)) [Δx, Δy], Δz, Δφ, ..., Δr] (angle increments
  wrapped to (−π, π]), normalised as g = (Δʰ − m_Δ)/s_Δ;
- bounded increments, as the fuzzy model: Δʰ = m_Δ + s_Δ ⊙ clamp(g, −b, b) and [Δx, Δy] = R(ψ(τ)) [Δʰ_x, Δʰ_y],
  so a rollout of T steps moves each heading-frame increment by at most b s_Δ from m_Δ and stays finite.

The ARX map is g = Θ [v, 1] (Θ: state × (inputs + 1)) fitted by one-step least squares in float64
(:func:`fit_arx`); the MLP is g = W₃ tanh(W₂ tanh(W₁ v + b₁) + b₂) + b₃ trained with Adam on one-step increments,
then on multi-step rollouts (:func:`fit_mlp`). Inside the bounds (κ = 6, b = 8 standard deviations, beyond the
data) the ARX map is exactly linear in the regressors.

Shape:
    step:       x (batch, state), u (batch, control), p (batch, param) -> (batch, state)
    rollout:    x0 (batch, state), u (batch, time, control), p (batch, param) -> (batch, time + 1, state)
    regressors: x (batch, state), u (batch, control), p (batch, param) -> (batch, inputs)
"""

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Dict, Final, Optional

import torch
from torch import nn

from neurofuzzy.tms.data import TrajectoryData

__all__ = ["BaselineConfig", "ARXModel", "MLPModel", "fit_arx", "fit_mlp", "init_mlp", "mlp_width", "STATE_NAMES",
           "REGRESSOR_STATES"]

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
REGRESSOR_STATES = (3, 4, 6, 7, 8, 9, 10, 11)  # phi, theta, u, v, w, p, q, r
_N_STATES, _N_CONTROLS, _PSI = 12, 3, 5
_ANGLES = (3, 4, 5)
_CHUNK = 200_000  # one-step rows per least-squares chunk (bounds the memory of the design matrix)


@dataclass(frozen=True)
class BaselineConfig:
    """Structure of a baseline (everything needed to rebuild it before ``load_state_dict``).

    ``hidden`` is the width of both hidden layers of the MLP; 0 for the ARX model.
    """

    n_params: int
    hidden: int = 0
    dt: float = 1.0
    state_clamp: float = 6.0  # κ, in standard deviations of the states
    increment_bound: float = 8.0  # b, in standard deviations of the one-step increments

    def __post_init__(self) -> None:
        for name in ("n_params", "hidden"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("dt", "state_clamp", "increment_bound"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def n_inputs(self) -> int:
        """Length of v = [x̄_reg, ū, p̄]."""
        return len(REGRESSOR_STATES) + _N_CONTROLS + self.n_params

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "BaselineConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown baseline config key(s) {unknown}; valid: {sorted(known)}")
        return cls(**d)


def _check_step_inputs(x: torch.Tensor, u: torch.Tensor, p: torch.Tensor, n_params: int, u_dims: int) -> None:
    """Eager-only shape checks of step (``u_dims`` = 2) and rollout (``u_dims`` = 3)."""
    if x.dim() != 2 or x.shape[1] != _N_STATES:
        raise ValueError(f"x must have shape (batch, {_N_STATES}), got {tuple(x.shape)}")
    b = x.shape[0]
    if u.dim() != u_dims or u.shape[0] != b or u.shape[-1] != _N_CONTROLS:
        form = "(batch, control)" if u_dims == 2 else "(batch, time, control)"
        raise ValueError(f"u must have shape {form} with batch {b} and {_N_CONTROLS} controls, got "
                         f"{tuple(u.shape)}")
    if tuple(p.shape) != (b, n_params):
        raise ValueError(f"p must have shape (batch, param) = {(b, n_params)}, got {tuple(p.shape)}")


class _HeadingFrameModel(nn.Module):
    """x(τ+1) = x(τ) + R_ψ(m_Δ + s_Δ ⊙ clamp(g(v), −b, b)), g given by the subclass (see the module docs)."""

    n_states: Final[int]
    n_controls: Final[int]
    n_params: Final[int]
    state_clamp: Final[float]
    increment_bound: Final[float]
    dt: Final[float]

    def __init__(self, config: BaselineConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None) -> None:
        super().__init__()
        self.config = config
        kw = {"dtype": dtype or torch.get_default_dtype(), "device": device}
        self.n_states, self.n_controls, self.n_params = _N_STATES, _N_CONTROLS, int(config.n_params)
        self.state_clamp = float(config.state_clamp)
        self.increment_bound = float(config.increment_bound)
        self.dt = float(config.dt)
        for name, n in (("x", len(REGRESSOR_STATES)), ("u", _N_CONTROLS), ("p", self.n_params),
                        ("dx", _N_STATES)):
            self.register_buffer(f"{name}_mean", torch.zeros(n, **kw))
            self.register_buffer(f"{name}_scale", torch.ones(n, **kw))
        self.register_buffer("regressor_index", torch.tensor(REGRESSOR_STATES, dtype=torch.long, device=device))

    def extra_repr(self) -> str:
        return f"params={self.n_params}, hidden={self.config.hidden}, dt={self.dt}"

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def normalised_increment(self, v: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError  # (batch, inputs) -> (batch, state); each subclass defines it

    @torch.jit.export
    def regressors(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """v = [x̄_reg, ū, p̄] (batch, inputs)."""
        xn = ((x.index_select(1, self.regressor_index) - self.x_mean) / self.x_scale)
        xn = xn.clamp(-self.state_clamp, self.state_clamp)
        return torch.cat([xn, (u - self.u_mean) / self.u_scale, (p - self.p_mean) / self.p_scale], dim=1)

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        if not torch.jit.is_scripting():
            _check_step_inputs(x, u, p, self.n_params, 2)
        g = self.normalised_increment(self.regressors(x, u, p))  # (batch, state)
        d = self.dx_mean + self.dx_scale * g.clamp(-self.increment_bound, self.increment_bound)
        c, s = torch.cos(x[:, 5]), torch.sin(x[:, 5])  # ψ (a literal: TorchScript reads no module globals)
        dxy = torch.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], dim=1)  # R(ψ) Δʰ_xy
        return x + torch.cat([dxy, d[:, 2:]], dim=1)

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.step(x, u, p)

    @torch.jit.export
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        if not torch.jit.is_scripting():
            _check_step_inputs(x0, u, p, self.n_params, 3)
        xs = [x0]
        x = x0
        for k in range(u.shape[1]):
            x = self.step(x, u[:, k], p)
            xs.append(x)
        return torch.stack(xs, dim=1)  # (batch, time + 1, state)

    def checkpoint_payload(self) -> Dict[str, Any]:
        """Plain values and tensors only, for ``save_checkpoint`` / ``torch.load(weights_only=True)``."""
        return {"model_class": type(self).__name__, "model_config": self.config.to_dict(),
                "state_dict": {k: v.detach().clone() for k, v in self.state_dict().items()}}

    @classmethod
    def from_payload(cls, payload: Dict[str, Any]) -> Any:
        if payload.get("model_class") != cls.__name__:
            raise ValueError(f"the payload holds a {payload.get('model_class')!r}, not a {cls.__name__}; load it "
                             f"with that class's from_payload")
        sd = payload["state_dict"]
        model = cls(BaselineConfig.from_dict(payload["model_config"]), dtype=sd["dx_scale"].dtype)
        model.load_state_dict(sd)
        return model


class ARXModel(_HeadingFrameModel):
    """g = Θ [v, 1]: a linear (ARX-type) map of the heading-frame increment, Θ = ``linear`` (state, inputs + 1)."""

    def __init__(self, config: BaselineConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None) -> None:
        if config.hidden != 0:
            raise ValueError(f"an ARX model has no hidden layer: config.hidden must be 0, got {config.hidden}")
        super().__init__(config, dtype=dtype, device=device)
        self.linear = nn.Linear(config.n_inputs, _N_STATES, dtype=dtype or torch.get_default_dtype(), device=device)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Θ = 0: the model starts as the mean increment m_Δ (in the heading frame)."""
        nn.init.zeros_(self.linear.weight)
        nn.init.zeros_(self.linear.bias)

    def normalised_increment(self, v: torch.Tensor) -> torch.Tensor:
        return self.linear(v)


class MLPModel(_HeadingFrameModel):
    """g = W₃ tanh(W₂ tanh(W₁ v + b₁) + b₂) + b₃ with ``hidden`` units in each hidden layer."""

    def __init__(self, config: BaselineConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None) -> None:
        if config.hidden < 1:
            raise ValueError(f"an MLP needs hidden >= 1 units, got {config.hidden}")
        super().__init__(config, dtype=dtype, device=device)
        kw = {"dtype": dtype or torch.get_default_dtype(), "device": device}
        h = config.hidden
        self.net = nn.Sequential(nn.Linear(config.n_inputs, h, **kw), nn.Tanh(), nn.Linear(h, h, **kw), nn.Tanh(),
                                 nn.Linear(h, _N_STATES, **kw))
        self.reset_parameters()

    @torch.no_grad()
    def reset_parameters(self, generator: Optional[torch.Generator] = None) -> None:
        """torch's default: every weight and bias ~ U(−1/√fan_in, 1/√fan_in), from ``generator`` when given."""
        for layer in self.net:
            if isinstance(layer, nn.Linear):
                bound = 1.0 / math.sqrt(layer.in_features)
                layer.weight.uniform_(-bound, bound, generator=generator)
                layer.bias.uniform_(-bound, bound, generator=generator)

    def normalised_increment(self, v: torch.Tensor) -> torch.Tensor:
        return self.net(v)


def mlp_width(n_inputs: int, n_parameters: int) -> int:
    """The hidden width h ≥ 1 whose parameter count h² + (n_inputs + 14) h + 12 is closest to ``n_parameters``."""
    if int(n_parameters) < 1:
        raise ValueError(f"n_parameters must be >= 1, got {n_parameters}")
    a = n_inputs + 1 + 1 + _N_STATES  # (n_inputs + 1) h + (h + 1) h + (h + 1) 12 = h² + a h + 12

    def count(h: int) -> int:
        return h * h + a * h + _N_STATES

    root = (-a + math.sqrt(a * a + 4.0 * max(n_parameters - _N_STATES, 0))) / 2.0
    cands = {max(1, math.floor(root)), max(1, math.ceil(root))}
    return min(sorted(cands), key=lambda h: abs(count(h) - n_parameters))


# --- data -------------------------------------------------------------------------------------------------------
def _check_data(data: Any) -> float:
    """The data's uniform step dt; ValueError for anything the baselines cannot fit."""
    if not isinstance(data, TrajectoryData):
        raise TypeError(f"data must be a TrajectoryData, got {type(data).__name__}")
    if data.n_states != _N_STATES or data.n_controls != _N_CONTROLS:
        raise ValueError(f"the baselines need the AUV layout of {_N_STATES} states {list(STATE_NAMES)} and "
                         f"{_N_CONTROLS} controls [delta_r, delta_s, n]; got {data.n_states} states and "
                         f"{data.n_controls} controls")
    t = data.t.double()
    dt = float(t[-1] - t[0]) / data.n_steps
    # 1e-3 dt: far below any real irregularity, far above float32 rounding of t (~1e-7 |t|)
    if float(((t[1:] - t[:-1]) - dt).abs().max()) > 1e-3 * dt:
        raise ValueError("the data's time grid t is not uniform; resample it first (neurofuzzy.tms.resample)")
    return dt


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


def _heading_increments(x: torch.Tensor, x_next: torch.Tensor) -> torch.Tensor:
    """Δʰ of the module docstring: [R(−ψ)[Δx, Δy], Δz, wrapped Δφ, Δθ, Δψ, Δu .. Δr] (rows, state)."""
    d = x_next - x
    c, s = torch.cos(x[:, _PSI]), torch.sin(x[:, _PSI])
    dxy = torch.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], dim=1)
    ang = _wrap(d[:, 3:6])
    return torch.cat([dxy, d[:, 2:3], ang, d[:, 6:]], dim=1)


def _rows(data: TrajectoryData, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """One-step rows (x(τ), u(τ), p, Δʰ(τ)) at the flat indices ``idx`` = b · n_steps + τ (rows,)."""
    n = data.n_steps
    b, k = idx // n, idx % n
    x = data.states[b, k]
    return x, data.controls[b, k], data.params[b], _heading_increments(x, data.states[b, k + 1])


def _scale(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and standard deviation over rows; a constant column gets scale 1 (it normalises to 0)."""
    mean = v.mean(dim=0)
    std = v.std(dim=0) if v.shape[0] > 1 else torch.ones_like(mean)
    return mean, torch.where(std > 1e-9 * (1.0 + mean.abs()), std, torch.ones_like(std))


@torch.no_grad()
def _set_normalisation(model: _HeadingFrameModel, data: TrajectoryData) -> None:
    """m, s of the regressor states, controls, params and the heading-frame increments (in float64)."""
    data = data.to(torch.float64)
    x = data.states[:, :-1].reshape(-1, _N_STATES)[:, list(REGRESSOR_STATES)]
    dx = torch.cat([_rows(data, i)[3] for i in torch.arange(data.n_batch * data.n_steps).split(_CHUNK)])
    for name, v in (("x", x), ("u", data.controls.reshape(-1, _N_CONTROLS)), ("p", data.params), ("dx", dx)):
        mean, scale = _scale(v)
        getattr(model, f"{name}_mean").copy_(mean)
        getattr(model, f"{name}_scale").copy_(scale)


def _normalised_targets(model: _HeadingFrameModel, dh: torch.Tensor) -> torch.Tensor:
    b = model.increment_bound
    return ((dh - model.dx_mean) / model.dx_scale).clamp(-b, b)


# --- ARX --------------------------------------------------------------------------------------------------------
@torch.no_grad()
def fit_arx(data: TrajectoryData, *, ridge: float = 1e-8) -> ARXModel:
    """Least-squares ARX baseline: min_Θ Σ ‖Θ [v, 1] − G‖² + λ‖Θ‖² over every one-step row, in float64.

    G = clamp((Δʰ − m_Δ)/s_Δ, −b, b) is the normalised heading-frame increment (module docstring); λ = ``ridge`` ·
    mean(diag ΦᵀΦ) with Φ the rows [v, 1] (relative, so it means the same at any scale); ``ridge = 0`` solves the
    normal equations by the rank-revealing least squares (a constant regressor then gets coefficient 0). The model
    has the data's dtype and step dt.
    """
    dt = _check_data(data)
    if not ridge >= 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    model = ARXModel(BaselineConfig(n_params=data.n_params, dt=dt), dtype=torch.float64)
    d64 = data.to(torch.float64)
    _set_normalisation(model, d64)
    n_terms = model.config.n_inputs + 1
    gram = torch.zeros(n_terms, n_terms, dtype=torch.float64)
    rhs = torch.zeros(n_terms, _N_STATES, dtype=torch.float64)
    for idx in torch.arange(data.n_batch * data.n_steps).split(_CHUNK):
        x, u, p, dh = _rows(d64, idx)
        phi = torch.cat([model.regressors(x, u, p), torch.ones(x.shape[0], 1, dtype=torch.float64)], dim=1)
        gram += phi.T @ phi
        rhs += phi.T @ _normalised_targets(model, dh)
    if ridge > 0:
        lam = ridge * float(gram.diagonal().mean().clamp_min(1e-12))
        theta = torch.linalg.solve(gram + lam * torch.eye(n_terms, dtype=torch.float64), rhs)
    else:
        theta = torch.linalg.lstsq(gram, rhs, driver="gelsd").solution
    model.linear.weight.copy_(theta[:-1].T)
    model.linear.bias.copy_(theta[-1])
    return model.to(data.states.dtype)


# --- MLP --------------------------------------------------------------------------------------------------------
_BATCH = 256  # one-step rows per Adam step
_ROWS_PER_EPOCH = 16_384  # one-step rows drawn afresh each epoch (the data may hold millions)
_WINDOWS = 32  # rollout windows per Adam step
_WINDOW_BATCHES = 8  # Adam steps per rollout epoch
_GRAD_CLIP = 1.0


def _cosine(opt: torch.optim.Optimizer, lr: float, i: int, n: int) -> None:
    """lr(i) from ``lr`` down to lr/10 along a half cosine over n steps."""
    for group in opt.param_groups:
        group["lr"] = lr * (0.1 + 0.45 * (1.0 + math.cos(math.pi * i / max(n, 1))))


def _one_step_phase(model: MLPModel, data: TrajectoryData, gen: torch.Generator, epochs: int, lr: float) -> None:
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    total = data.n_batch * data.n_steps
    n_opt = epochs * math.ceil(min(total, _ROWS_PER_EPOCH) / _BATCH)
    i = 0
    for _ in range(epochs):
        idx = torch.randint(total, (min(total, _ROWS_PER_EPOCH),), generator=gen)  # with replacement: cheap
        for rows in idx.split(_BATCH):
            x, u, p, dh = _rows(data, rows)
            loss = (model.normalised_increment(model.regressors(x, u, p)) - _normalised_targets(model, dh))
            _cosine(opt, lr, i, n_opt)
            opt.zero_grad(set_to_none=True)
            loss.square().mean().backward()
            opt.step()
            i += 1


def _rollout_phase(model: MLPModel, data: TrajectoryData, gen: torch.Generator, epochs: int, horizon: int,
                   lr: float) -> None:
    """Windows of ``horizon`` steps from random (trajectory, start); loss Σ ((x̂ − x)/s_state)² averaged."""
    spread = _scale(data.states.reshape(-1, _N_STATES))[1]  # (state,)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    n_opt = epochs * _WINDOW_BATCHES
    for i in range(n_opt):
        b = torch.randint(data.n_batch, (_WINDOWS,), generator=gen)
        k0 = torch.randint(data.n_steps - horizon + 1, (_WINDOWS,), generator=gen)
        k = k0[:, None] + torch.arange(horizon + 1)  # (windows, horizon + 1)
        truth = data.states[b[:, None], k]  # (windows, horizon + 1, state)
        pred = model.rollout(truth[:, 0], data.controls[b[:, None], k[:, :-1]], data.params[b])
        _cosine(opt, lr, i, n_opt)
        opt.zero_grad(set_to_none=True)
        ((pred[:, 1:] - truth[:, 1:]) / spread).square().mean().backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), _GRAD_CLIP)
        opt.step()


def init_mlp(data: TrajectoryData, *, n_parameters: int, seed: int = 0) -> MLPModel:
    """The untrained MLP of :func:`fit_mlp`: width from :func:`mlp_width`, normalisation from the data, torch's
    default init drawn from a generator seeded ``seed``; in the data's dtype."""
    dt = _check_data(data)
    n_inputs = BaselineConfig(n_params=data.n_params).n_inputs
    cfg = BaselineConfig(n_params=data.n_params, dt=dt, hidden=mlp_width(n_inputs, n_parameters))
    model = MLPModel(cfg, dtype=data.states.dtype)
    _set_normalisation(model, data)
    model.reset_parameters(torch.Generator().manual_seed(int(seed)))
    return model


def fit_mlp(data: TrajectoryData, *, n_parameters: int, seed: int = 0, epochs: int = 200, rollout_epochs: int = 15,
            horizon: int = 50, lr: float = 3e-3) -> MLPModel:
    """MLP baseline with about ``n_parameters`` weights (:func:`mlp_width`), trained in the data's dtype.

    1. :func:`init_mlp` (normalisation as :func:`fit_arx`, seeded default init).
    2. ``epochs`` epochs of Adam on one-step rows, each on 16 384 rows drawn afresh with replacement (batches of
       256): the loss is the mean squared error of the normalised increment g (the one-step problem of the fuzzy
       model's least-squares start).
    3. ``rollout_epochs`` epochs of 8 Adam steps on 32 windows of ``horizon`` steps from random starts, rolled out
       from the true state: loss mean(((x̂ − x)/s)²) with s the per-state standard deviation of the data;
       gradient norm clipped at 1. ``lr`` decays along a half cosine to lr/10 in each phase (phase 3 starts at
       lr/3).

    Deterministic for a seed (on one thread). About 20 s for the defaults on one thread, whatever the data's
    size, plus ~1 s per million one-step rows for the normalisation.
    """
    _check_data(data)
    if int(n_parameters) < 1:
        raise ValueError(f"n_parameters must be >= 1, got {n_parameters}")
    if int(epochs) < 1 or int(rollout_epochs) < 0:
        raise ValueError(f"epochs must be >= 1 and rollout_epochs >= 0, got {epochs} and {rollout_epochs}")
    if not 1 <= int(horizon) <= data.n_steps:
        raise ValueError(f"horizon must be in [1, {data.n_steps}] (the data's steps), got {horizon}")
    if not lr > 0:
        raise ValueError(f"lr must be > 0, got {lr}")
    model = init_mlp(data, n_parameters=n_parameters, seed=seed)
    gen = torch.Generator().manual_seed(int(seed) + 1)  # the sampling stream, apart from the init's
    _one_step_phase(model, data, gen, int(epochs), lr)
    if rollout_epochs:
        _rollout_phase(model, data, gen, int(rollout_epochs), int(horizon), lr / 3.0)
    return model.eval()
