"""The fuzzy model of the controlled vehicle: nominal physics, the secants of the fuzzy parameters, TSK gains.

Rule c (c = 1..C):  if z_1 is Z_1^c and ... and z_m is Z_m^c
                    then g^c(v) = Θ_c v + θ_c0,   v = [z̄, δ]   (first-order TSK in the scheduling variables and p)

and the model of eq. 2 is one Runge–Kutta 4 step of length Δτ of

    η̇ = J(η) ν,      ν̇ = M̃(p)⁻¹ ( F(x, u; p0) + Σ_i δ_i ΔF_i(x, u) ⊙ (1 + g_i(v)) ),      g = Σ_c w̄_c g^c

with F, ΔF_i, M̃ and δ from :class:`~neurofuzzy.tms.physics.SecantPhysics` (the known structure of eq. 3: the
kinematics, the nominal physics, how p enters) and g (n_p × 6 outputs: one gain per parameter and force
component) from a :class:`neurofuzzy.anfis.ANFIS` whose premises read the scheduling variables z = h(x) (by default
the surge speed u and the pitch θ, normalised) and whose consequents are affine in [z̄, δ]. With g = 0 (the
consequents at zero, how the model starts) the model is the secant physics; the rules learn where and by how much
the secants miss: the curvature in p of a parameter that enters nonlinearly, and the cross terms between
parameters. x, y, z and ψ enter only through the kinematics (translation and heading invariance hold by
construction).

The controls u are the **commands** [δ_r, δ_s, n] (rad, rad, rpm), held over each model step (their mean over the
step where they change within it). The actuators are part of the model (:class:`~neurofuzzy.tms.actuators.
ActuatorLags`): their positions a are state columns 12-14, moved exactly along their lag over the step (RK4's
stages read a(0), a(Δτ/2), a(Δτ)); the forces take a, never the command. A rollout from a 12-column x0 starts the
actuators at the first saturated command (a vehicle trimmed on it), as the simulator does.
The model is TorchScript-ready after :meth:`PhysicsFuzzyModel.prepare_script` (which traces the right-hand side).

Shape:
    step:    x (batch, state) with state = 15 (12 vehicle states, 3 actuator positions), u (batch, control),
             p (batch, param) -> (batch, state)
    rollout: x0 (batch, 12 or 15), u (batch, time, control), p (batch, param) -> (batch, time + 1, 15)
    firing_strengths: x (batch, state), p (batch, param) -> (batch, rules)
    gains:   x (batch, state), p (batch, param) -> (batch, param, 6)
"""

from dataclasses import asdict, dataclass, field
from typing import Any, Dict, Final, List, Optional, Sequence, Tuple

import torch
from torch import nn

from neurofuzzy.anfis import ANFIS, ANFISConfig, get_membership
from neurofuzzy.tms.actuators import MODEL_STATE_NAMES, ActuatorLags
from neurofuzzy.tms.physics import SecantPhysics

__all__ = ["PhysicsModelConfig", "PhysicsFuzzyModel", "STATE_NAMES"]

STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
_FORCES = 6


@dataclass(frozen=True)
class PhysicsModelConfig:
    """Everything that rebuilds a :class:`PhysicsFuzzyModel` before ``load_state_dict``."""

    vehicle: Dict[str, Any]  # the base vehicle's ``Vehicle.to_dict()``
    param_names: Tuple[str, ...]
    lower: Tuple[float, ...]
    nominal: Tuple[float, ...]
    upper: Tuple[float, ...]
    n_rules: int = 1
    dt: float = 0.1
    substeps: int = 1
    premise_states: Tuple[str, ...] = ("u", "theta")
    mf: str = "gaussmf"
    knots: int = 1  # per side of each support: 1 = secants through the ends, K = piecewise linear in K pieces
    rules_active: bool = True  # False: the rules were dropped (g = 0), the model is the secant physics alone
    extra: Dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("param_names", "lower", "nominal", "upper", "premise_states"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        n = len(self.param_names)
        if not n or not (len(self.lower) == len(self.nominal) == len(self.upper) == n):
            raise ValueError(f"the model needs at least one fuzzy parameter and lower/nominal/upper for each; got "
                             f"names {list(self.param_names)}, {len(self.lower)}/{len(self.nominal)}/"
                             f"{len(self.upper)} values")
        if int(self.n_rules) < 1:
            raise ValueError(f"n_rules must be >= 1, got {self.n_rules}")
        if int(self.knots) < 1:
            raise ValueError(f"knots must be >= 1 per side of each support, got {self.knots}")
        if not float(self.dt) > 0 or int(self.substeps) < 1:
            raise ValueError(f"dt must be > 0 and substeps >= 1, got dt={self.dt}, substeps={self.substeps}")
        bad = [s for s in self.premise_states if s not in MODEL_STATE_NAMES]
        if bad or not self.premise_states:
            raise ValueError(f"premise_states must be state names from {list(MODEL_STATE_NAMES)}, got "
                             f"{list(self.premise_states)}")
        get_membership(self.mf)

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    def premise_indices(self) -> Tuple[int, ...]:
        return tuple(MODEL_STATE_NAMES.index(s) for s in self.premise_states)

    def anfis_config(self) -> ANFISConfig:
        n_z = len(self.premise_states)
        return ANFISConfig(n_inputs=n_z + self.n_params, n_outputs=self.n_params * _FORCES, partition="cluster",
                           n_rules=int(self.n_rules), premise_inputs=tuple(range(n_z)), mf=self.mf, order=1)

    def num_parameters(self) -> int:
        """Learned values: the premise MFs (per rule and premise input) and the consequents (none when the rules
        were dropped)."""
        if not self.rules_active:
            return 0
        per_mf = len(get_membership(self.mf).RAW)
        n_z, c = len(self.premise_states), int(self.n_rules)
        return per_mf * c * n_z + c * (n_z + self.n_params + 1) * self.n_params * _FORCES

    def to_dict(self) -> Dict[str, Any]:
        d = asdict(self)
        for k in ("param_names", "lower", "nominal", "upper", "premise_states"):
            d[k] = list(d[k])
        return d

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "PhysicsModelConfig":
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown physics model config key(s) {unknown}; valid: {sorted(known)}")
        return cls(**d)


class PhysicsFuzzyModel(nn.Module):
    """RK4 step of the secant physics with TSK gains on the parameter secants (see the module docstring)."""

    n_states: Final[int]
    n_controls: Final[int]
    n_params: Final[int]
    n_rules: Final[int]
    dt: Final[float]
    substeps: Final[int]
    rules_active: Final[bool]

    def __init__(self, config: PhysicsModelConfig, *, dtype: Optional[torch.dtype] = None,
                 device: Any = None) -> None:
        super().__init__()
        from neurofuzzy.dynamics import Vehicle

        self.config = config
        dtype = dtype or torch.float64
        self.n_states, self.n_controls, self.n_params = 15, 3, config.n_params
        self.n_rules, self.dt, self.substeps = int(config.n_rules), float(config.dt), int(config.substeps)
        self.rules_active = bool(config.rules_active)
        self.physics = SecantPhysics(Vehicle.from_dict(config.vehicle), config.param_names, config.lower,
                                     config.nominal, config.upper, dtype=dtype, knots=int(config.knots))
        self.actuators = ActuatorLags(config.vehicle, config.param_names, dtype=dtype)
        self.register_buffer("premise_index", torch.tensor(config.premise_indices(), dtype=torch.long))
        n_z = len(config.premise_states)
        self.register_buffer("z_mean", torch.zeros(n_z, dtype=dtype))
        self.register_buffer("z_scale", torch.ones(n_z, dtype=dtype))
        self.anfis = ANFIS(config.anfis_config(), dtype=dtype, device=device)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Premises centred at 0, consequents 0: the model starts as the secant physics."""
        self.anfis.reset_parameters()

    def extra_repr(self) -> str:
        cfg = self.config
        return (f"params={list(cfg.param_names)}, rules={cfg.n_rules}{'' if cfg.rules_active else ' (dropped)'}, "
                f"premise_states={list(cfg.premise_states)}, dt={cfg.dt}, substeps={cfg.substeps}")

    def num_parameters(self) -> int:
        """Learned values in use (0 when the rules were dropped)."""
        return sum(p.numel() for p in self.parameters()) if self.rules_active else 0

    def prepare_script(self) -> None:
        self.physics.prepare_script()

    # --- the map -------------------------------------------------------------------------------------------
    @torch.jit.export
    def anfis_inputs(self, x: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """v = [z̄, δ] (batch, inputs)."""
        z = (x.index_select(1, self.premise_index) - self.z_mean) / self.z_scale
        return torch.cat([z, self.physics.deviation(p)], dim=1)

    @torch.jit.export
    def firing_strengths(self, x: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.anfis.firing_strengths(self.anfis_inputs(x, p))

    @torch.jit.export
    def gains(self, x: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """g (batch, param, 6): the rules' gains on each parameter's force secant (0 = the secant itself)."""
        return self.anfis(self.anfis_inputs(x, p)).reshape(x.shape[0], self.n_params, 6)

    def derivative(self, x: torch.Tensor, a: torch.Tensor, p: torch.Tensor, mass: torch.Tensor) -> torch.Tensor:
        """ẋ of the vehicle: x (batch, 12), actuator positions a (batch, 3), p (batch, param), mass (8, batch) ->
        (batch, 12). Without rules the secant physics alone, its linear parameters folded into one right-hand
        side (:meth:`SecantPhysics.folded_forces`)."""
        if not self.rules_active:
            f = self.physics.folded_forces(x, a, p)
            return torch.cat([f[:, :6], self.physics.accelerations(f[:, 6:], mass)], dim=1)
        f0, dF = self.physics.secants(x, a, p)  # (batch, 12), (batch, param, 6)
        force = f0[:, 6:] + (dF * (1.0 + self.gains(x, p))).sum(1)
        return torch.cat([f0[:, :6], self.physics.accelerations(force, mass)], dim=1)

    @torch.jit.export
    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """(batch, 15): x0 as given when it has the actuator columns, else x0 with the actuators at sat(u0)."""
        return self.actuators.complete(x0, u0, p)

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """``substeps`` classical RK4 steps over Δτ of the vehicle, the command u held and the actuators moved
        exactly along their lags. A 12-column x is a vehicle trimmed on u (its actuators at sat(u))."""
        x = self.initial_state(x, u, p)
        mass = self.physics.mass(p)  # (8, batch)
        h = self.dt / self.substeps
        s = self.actuators.saturate(u, p)
        half, full = self.actuators.decay(p, 0.5 * h), self.actuators.decay(p, h)
        v, a = x[:, :12], x[:, 12:]
        for _ in range(self.substeps):
            a_mid, a_end = s + (a - s) * half, s + (a - s) * full
            k1 = self.derivative(v, a, p, mass)
            k2 = self.derivative(v + 0.5 * h * k1, a_mid, p, mass)
            k3 = self.derivative(v + 0.5 * h * k2, a_mid, p, mass)
            k4 = self.derivative(v + h * k3, a_end, p, mass)
            v = v + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            a = a_end
        return torch.cat([v, a], dim=1)

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.step(x, u, p)

    @torch.jit.export
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        x = self.initial_state(x0, u[:, 0], p)
        xs = [x]
        for k in range(u.shape[1]):
            x = self.step(x, u[:, k], p)
            xs.append(x)
        return torch.stack(xs, dim=1)  # (batch, time + 1, state)

    # --- self-description ----------------------------------------------------------------------------------
    def anfis_input_names(self) -> List[str]:
        return list(self.config.premise_states) + [f"δ {n}" for n in self.config.param_names]

    def checkpoint_payload(self) -> Dict[str, Any]:
        """Plain values and tensors only (``weights_only=True`` loading)."""
        return {"model_class": type(self).__name__, "model_config": self.config.to_dict(),
                "state_dict": {k: v.detach().clone() for k, v in self.state_dict().items()
                               if not k.startswith(("physics.", "actuators."))}}

    @classmethod
    def from_payload(cls, payload: Dict[str, Any]) -> "PhysicsFuzzyModel":
        kind = payload.get("model_class", "PhysicsFuzzyModel" if payload.get("model_kind") == "physics" else None)
        if kind != cls.__name__:
            raise ValueError(f"the payload holds a {kind!r}, not a {cls.__name__}; load it with "
                             f"neurofuzzy.tms.model_classes.model_from_payload")
        sd = payload["state_dict"]
        model = cls(PhysicsModelConfig.from_dict(payload["model_config"]), dtype=sd["anfis.consequent"].dtype)
        missing = model.load_state_dict(sd, strict=False)
        bad = [k for k in missing.missing_keys if not k.startswith(("physics.", "actuators."))] + list(missing.unexpected_keys)
        if bad:
            raise ValueError(f"physics model state does not match its config: {bad}")
        return model


def model_config(vehicle: Dict[str, Any], names: Sequence[str], lower: Sequence[float], nominal: Sequence[float],
                 upper: Sequence[float], **kw: Any) -> PhysicsModelConfig:
    """Shorthand for :class:`PhysicsModelConfig` from the fuzzy vector's specs."""
    return PhysicsModelConfig(vehicle=vehicle, param_names=tuple(names), lower=tuple(map(float, lower)),
                              nominal=tuple(map(float, nominal)), upper=tuple(map(float, upper)), **kw)
