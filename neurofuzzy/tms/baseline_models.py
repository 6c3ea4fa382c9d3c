"""The ARX and MLP baselines as models of the controlled vehicle: commands in, the actuators inside, 15 states.

Both have the interface of every model of the target model space (:class:`~neurofuzzy.tms.flight.CommandModel`):
state x = [x, y, z, φ, θ, ψ, u, v, w, p, q, r, a_r, a_s, a_n] (the 12 vehicle states, then the actuator
positions the model carries), u the **commands** [δ_r, δ_s, n] held over the step, ``initial_state``, ``step``,
``rollout``, TorchScript. One step of length Δτ:

1. the actuators (:class:`~neurofuzzy.tms.actuators.ActuatorLags`) move exactly along their saturated first-order
   lags, a(Δτ) = s + (a(0) − s) e^{−Δτ/T}, s = sat(u), and their mean over the step is
   ā = s + (a(0) − s)(T/Δτ)(1 − e^{−Δτ/T});
2. the regressors v = clamp((f(x, ā, p) − m_f)/s_f, −κ, κ) from a feature map f of the states that matter
   (φ, θ, u, v, w, p, q, r: no x, y, z or ψ, so translation and heading invariance hold by construction), ā and p
   (:data:`FEATURES`: ``linear``; ``physical`` adds the products the vehicle's forces are made of: u|u|, v|v|, ...,
   the Coriolis products, sin θ, cos θ sin φ, cos θ cos φ, u²ā_r, u²ā_s, ā_n|ā_n|, u ā_n; ``physical_p`` adds
   every one of them times each normalised fuzzy parameter, the way p enters the forces);
3. a normalised increment g(v) (ARX: g = Θ [v, 1]; MLP: g = W₃ tanh(W₂ tanh(W₁ v + b₁) + b₂) + b₃), bounded as
   d = m_d + s_d ⊙ clamp(g, −b, b), advances the vehicle in one of two frames (:data:`FRAMES`):

   - ``kinematic`` (known kinematics): d = Δν, the body-velocity increments [Δu, Δv, Δw, Δp, Δq, Δr] only;
     ν(τ+1) = ν(τ) + d, and the positions and Euler angles follow η̇ = J(η)ν, J = diag(R_zyx(φ, θ, ψ),
     T_zyx(φ, θ)), by the trapezoid rule with an Euler predictor (Heun):
     η(τ+1) = η + Δτ/2 (J(η)ν(τ) + J(η + Δτ J(η)ν(τ)) ν(τ+1)) (exact for a straight line, second order on a
     circle);
   - ``heading``: d = Δʰ, all 12 increments learned, [Δx, Δy] in the heading frame of ψ(τ):
     [Δx, Δy] = R(ψ(τ)) [dʰ_x, dʰ_y];

4. a vehicle state that is not finite, or φ, θ, u, v, w, p, q, r outside the divergence box (the training data's
   range widened by its width on each side, buffers ``bound_low`` / ``bound_high``), makes the whole vehicle state
   NaN from then on: a diverged rollout is marked in the model's own output (its ε-level is then inf), not left
   to wander at the clamps.

Shape:
    step:        x (batch, 15), u (batch, control), p (batch, param) -> (batch, 15)
    rollout:     x0 (batch, 12 or 15), u (batch, time, control), p (batch, param) -> (batch, time + 1, 15)
    features:    x (batch, 12), ā (batch, control), p (batch, param) -> (batch, inputs)
"""

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Dict, Final, Optional, Tuple

import torch
from torch import nn

from neurofuzzy.tms.actuators import ActuatorLags, check_rollout_inputs

__all__ = ["BaselineConfig", "ARXModel", "MLPModel", "FEATURES", "FRAMES", "STATE_NAMES", "REGRESSOR_STATES",
           "n_features", "eta_dot", "kinematic_step"]

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
REGRESSOR_STATES = (3, 4, 6, 7, 8, 9, 10, 11)  # phi, theta, u, v, w, p, q, r
FEATURES = ("linear", "physical", "physical_p")
FRAMES = ("kinematic", "heading")
_N_LINEAR = len(REGRESSOR_STATES) + 3  # the states that matter and ā
_N_PHYSICAL = 30  # the products of ``_physical_features``
_N_VEHICLE, _N_STATE, _N_CONTROLS = 12, 15, 3


def n_features(features: str, n_params: int) -> int:
    """The length of v for a feature set (:data:`FEATURES`) and ``n_params`` fuzzy parameters."""
    base = _N_LINEAR + (_N_PHYSICAL if features != "linear" else 0)
    return base + n_params + (base * n_params if features == "physical_p" else 0)


@dataclass(frozen=True)
class BaselineConfig:
    """Structure of a baseline (everything that rebuilds it before ``load_state_dict``).

    ``vehicle`` (``Vehicle.to_dict()``) and ``param_names`` (the fuzzy parameters, in p's order) build the actuator
    block (its T_delta, T_n, delta_max, n_max are read from p when fuzzy); ``hidden`` is the width of both hidden
    layers of the MLP, 0 for the ARX model; ``features`` and ``frame`` as in the module docstring."""

    vehicle: Dict[str, Any]
    param_names: Tuple[str, ...]
    hidden: int = 0
    dt: float = 0.1
    features: str = "linear"
    frame: str = "kinematic"
    state_clamp: float = 6.0  # κ, in standard deviations of the features
    increment_bound: float = 8.0  # b, in standard deviations of the one-step increments

    def __post_init__(self) -> None:
        object.__setattr__(self, "param_names", tuple(str(n) for n in self.param_names))
        if not isinstance(self.vehicle, dict):
            raise TypeError(f"vehicle must be a Vehicle.to_dict() mapping, got {type(self.vehicle).__name__}")
        if int(self.hidden) < 0:
            raise ValueError(f"hidden must be >= 0, got {self.hidden}")
        for name in ("dt", "state_clamp", "increment_bound"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.features not in FEATURES:
            raise ValueError(f"unknown features {self.features!r}; valid: {list(FEATURES)}")
        if self.frame not in FRAMES:
            raise ValueError(f"unknown frame {self.frame!r}; valid: {list(FRAMES)}")

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def n_inputs(self) -> int:
        """Length of v."""
        return n_features(self.features, self.n_params)

    @property
    def n_outputs(self) -> int:
        """6 body-velocity increments (kinematic frame) or 12 state increments (heading frame)."""
        return 6 if self.frame == "kinematic" else _N_VEHICLE

    def to_dict(self) -> Dict[str, Any]:
        d = asdict(self)
        d["param_names"] = list(d["param_names"])
        return d

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "BaselineConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown baseline config key(s) {unknown}; valid: {sorted(known)}")
        return cls(**d)


# --- the known kinematics (free functions: TorchScript compiles them with the module) ------------------------------
def eta_dot(eta: torch.Tensor, nu: torch.Tensor) -> torch.Tensor:
    """η̇ = J(η)ν = [R_zyx(φ, θ, ψ) ν₁, T_zyx(φ, θ) ν₂]: eta (batch, 6), nu (batch, 6) -> (batch, 6)."""
    cf, sf = torch.cos(eta[:, 3]), torch.sin(eta[:, 3])
    ct, st = torch.cos(eta[:, 4]), torch.sin(eta[:, 4])
    cp, sp = torch.cos(eta[:, 5]), torch.sin(eta[:, 5])
    u, v, w, p, q, r = nu[:, 0], nu[:, 1], nu[:, 2], nu[:, 3], nu[:, 4], nu[:, 5]
    xd = cp * ct * u + (-sp * cf + cp * st * sf) * v + (sp * sf + cp * cf * st) * w
    yd = sp * ct * u + (cp * cf + sf * st * sp) * v + (-cp * sf + st * sp * cf) * w
    zd = -st * u + ct * sf * v + ct * cf * w
    phid = p + (sf * q + cf * r) * st / ct
    thetad = cf * q - sf * r
    psid = (sf * q + cf * r) / ct
    return torch.stack([xd, yd, zd, phid, thetad, psid], 1)


def kinematic_step(eta: torch.Tensor, nu0: torch.Tensor, nu1: torch.Tensor, h: float) -> torch.Tensor:
    """η(τ+1) by the trapezoid rule with an Euler predictor (module docstring): (batch, 6) each -> (batch, 6)."""
    k0 = eta_dot(eta, nu0)
    k1 = eta_dot(eta + h * k0, nu1)
    return eta + (0.5 * h) * (k0 + k1)


def _physical_features(x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """The products the forces are made of (physical units): x (batch, 12), ā (batch, 3) -> (batch, 30)."""
    phi, th = x[:, 3], x[:, 4]
    u, v, w, p, q, r = x[:, 6], x[:, 7], x[:, 8], x[:, 9], x[:, 10], x[:, 11]
    dr, ds, n = a[:, 0], a[:, 1], a[:, 2]
    uu = u * u
    return torch.stack([
        u * u.abs(), v * v.abs(), w * w.abs(), q * q.abs(), r * r.abs(),  # quadratic drag
        v * r.abs(), v.abs() * r, w * q.abs(), w.abs() * q,  # cross-flow drag of sway/yaw and heave/pitch
        u * v, u * w, u * q, u * r, v * r, w * q, v * p, w * p, p * q, q * r, p * r, v * w,  # Coriolis, lift
        torch.sin(th), torch.cos(th) * torch.sin(phi), torch.cos(th) * torch.cos(phi),  # restoring g(η)
        uu * dr, uu * ds, uu * dr * dr, uu * ds * ds,  # fin lift and drag
        n * n.abs(), u * n,  # thrust
    ], 1)


class _CommandBaseline(nn.Module):
    """The actuators, the feature map, the bounded increment and the frame (module docstring); ``increment`` is
    the subclass's."""

    n_states: Final[int]
    n_controls: Final[int]
    n_params: Final[int]
    feature_level: Final[int]
    kinematic: Final[bool]
    state_clamp: Final[float]
    increment_bound: Final[float]
    dt: Final[float]

    def __init__(self, config: BaselineConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None) -> None:
        super().__init__()
        self.config = config
        dtype = dtype or torch.get_default_dtype()
        kw = {"dtype": dtype, "device": device}
        self.n_states, self.n_controls, self.n_params = _N_STATE, _N_CONTROLS, config.n_params
        self.feature_level = FEATURES.index(config.features)
        self.kinematic = config.frame == "kinematic"
        self.state_clamp = float(config.state_clamp)
        self.increment_bound = float(config.increment_bound)
        self.dt = float(config.dt)
        self.actuators = ActuatorLags(config.vehicle, config.param_names, dtype=dtype)
        for name, n in (("p", self.n_params), ("f", config.n_inputs), ("d", config.n_outputs)):
            self.register_buffer(f"{name}_mean", torch.zeros(n, **kw))
            self.register_buffer(f"{name}_scale", torch.ones(n, **kw))
        self.register_buffer("bound_low", torch.full((_N_VEHICLE,), -math.inf, **kw))
        self.register_buffer("bound_high", torch.full((_N_VEHICLE,), math.inf, **kw))
        self.register_buffer("regressor_index", torch.tensor(REGRESSOR_STATES, dtype=torch.long, device=device))

    def extra_repr(self) -> str:
        c = self.config
        return f"params={list(c.param_names)}, features={c.features}, frame={c.frame}, hidden={c.hidden}, dt={c.dt}"

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def increment(self, v: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError  # (batch, inputs) -> (batch, outputs); each subclass defines it

    @torch.jit.export
    def features(self, x: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """f(x, ā, p) (batch, inputs), before normalisation: x (batch, 12), ā (batch, 3), p (batch, param)."""
        base = torch.cat([x.index_select(1, self.regressor_index), a], 1)  # (batch, 11)
        if self.feature_level >= 1:
            base = torch.cat([base, _physical_features(x, a)], 1)  # (batch, 41)
        pn = (p - self.p_mean) / self.p_scale  # (batch, param)
        if self.feature_level >= 2:
            return torch.cat([base, pn, (base[:, :, None] * pn[:, None, :]).flatten(1)], 1)
        return torch.cat([base, pn], 1)

    @torch.jit.export
    def regressors(self, x: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """v = clamp((f − m_f)/s_f, −κ, κ) (batch, inputs)."""
        v = (self.features(x, a, p) - self.f_mean) / self.f_scale
        return v.clamp(-self.state_clamp, self.state_clamp)

    @torch.jit.export
    def normalised_increment(self, x: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """g(v) before the bound (batch, outputs): x (batch, 12), ā (batch, control), p (batch, param)."""
        return self.increment(self.regressors(x, a, p))

    @torch.jit.export
    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """(batch, 15): x0 as given when it has the actuator columns, else x0 with the actuators at sat(u0)."""
        return self.actuators.complete(x0, u0, p)

    @torch.jit.export
    def advance(self, x: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
        """The vehicle state after the bounded increment d in the model's frame: x (batch, 12) -> (batch, 12)."""
        if self.kinematic:
            nu1 = x[:, 6:12] + d
            return torch.cat([kinematic_step(x[:, :6], x[:, 6:12], nu1, self.dt), nu1], 1)
        c, s = torch.cos(x[:, 5]), torch.sin(x[:, 5])
        dxy = torch.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], dim=1)  # R(ψ) Δʰ_xy
        return x + torch.cat([dxy, d[:, 2:]], dim=1)

    @torch.jit.export
    def transition(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One step of Δτ without the divergence mark (what training differentiates): x (batch, 15), the command
        u (batch, control) -> (batch, 15)."""
        s = self.actuators.saturate(u, p)
        a0 = x[:, 12:15]
        a1 = s + (a0 - s) * self.actuators.decay(p, self.dt)
        a_mean = s + (a0 - s) * self.actuators.mean_factor(p, self.dt)
        return torch.cat([self.vehicle_step(x[:, :12], a_mean, p), a1], 1)

    @torch.jit.export
    def vehicle_step(self, x: torch.Tensor, a: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The vehicle's step given the actuators' mean ā over it: x (batch, 12), ā (batch, control) ->
        (batch, 12) (training windows, whose actuators are known along the recorded commands, call it directly)."""
        g = self.normalised_increment(x, a, p)
        d = self.d_mean + self.d_scale * g.clamp(-self.increment_bound, self.increment_bound)
        return self.advance(x, d)

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One step of Δτ (module docstring), a diverged vehicle state NaN: x (batch, 15), the command u
        (batch, control) -> (batch, 15)."""
        nxt = self.transition(x, u, p)
        veh = nxt[:, :12]
        bad = ~torch.isfinite(veh).all(1) | (veh < self.bound_low).any(1) | (veh > self.bound_high).any(1)
        veh = torch.where(bad[:, None], torch.full_like(veh, math.nan), veh)  # diverged: NaN from now on
        return torch.cat([veh, nxt[:, 12:]], 1)

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.step(x, u, p)

    @torch.jit.export
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """x0 (batch, 12 or 15), commands u (batch, time, control) -> (batch, time + 1, 15)."""
        if not torch.jit.is_scripting():
            check_rollout_inputs(x0, u, p, self.n_params)
        x = self.initial_state(x0, u[:, 0], p)
        xs = [x]
        for k in range(u.shape[1]):
            x = self.step(x, u[:, k], p)
            xs.append(x)
        return torch.stack(xs, dim=1)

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
        model = cls(BaselineConfig.from_dict(payload["model_config"]), dtype=sd["d_scale"].dtype)
        model.load_state_dict(sd)
        return model


class ARXModel(_CommandBaseline):
    """g = Θ [v, 1]: increments linear in the regressors (an ARX model of the chosen features and frame)."""

    def __init__(self, config: BaselineConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None) -> None:
        if config.hidden != 0:
            raise ValueError(f"an ARX model has no hidden layer: config.hidden must be 0, got {config.hidden}")
        super().__init__(config, dtype=dtype, device=device)
        self.linear = nn.Linear(config.n_inputs, config.n_outputs, dtype=dtype or torch.get_default_dtype(),
                                device=device)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Θ = 0: the model starts as the mean increment m_d."""
        nn.init.zeros_(self.linear.weight)
        nn.init.zeros_(self.linear.bias)

    @torch.jit.export
    def increment(self, v: torch.Tensor) -> torch.Tensor:
        return self.linear(v)


class MLPModel(_CommandBaseline):
    """g = W₃ tanh(W₂ tanh(W₁ v + b₁) + b₂) + b₃ with ``hidden`` units in each hidden layer."""

    def __init__(self, config: BaselineConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None) -> None:
        if config.hidden < 1:
            raise ValueError(f"an MLP needs hidden >= 1 units, got {config.hidden}")
        super().__init__(config, dtype=dtype, device=device)
        kw = {"dtype": dtype or torch.get_default_dtype(), "device": device}
        h = config.hidden
        self.net = nn.Sequential(nn.Linear(config.n_inputs, h, **kw), nn.Tanh(), nn.Linear(h, h, **kw), nn.Tanh(),
                                 nn.Linear(h, config.n_outputs, **kw))
        self.reset_parameters()

    @torch.no_grad()
    def reset_parameters(self, generator: Optional[torch.Generator] = None) -> None:
        """torch's default: every weight and bias ~ U(−1/√fan_in, 1/√fan_in), from ``generator`` when given; the
        last layer scaled by 0.1 (the model starts near the mean increment)."""
        layers = [m for m in self.net if isinstance(m, nn.Linear)]
        for i, layer in enumerate(layers):
            bound = (1.0 if i + 1 < len(layers) else 0.1) / math.sqrt(layer.in_features)
            layer.weight.uniform_(-bound, bound, generator=generator)
            layer.bias.uniform_(-bound, bound, generator=generator)

    @torch.jit.export
    def increment(self, v: torch.Tensor) -> torch.Tensor:
        return self.net(v)
