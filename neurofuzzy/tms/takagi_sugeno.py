"""The Takagi–Sugeno model of the controlled vehicle: eq. 2 read literally, the rules *are* the model (the cheap end
of the scale of complexity).

Rule c (c = 1..C):  if z_1 is Z_1^c and ... and z_m is Z_m^c
                    then ν(τ+1) = ν(τ) + Θ_cᵀ f(ξ(τ), ā(τ), p)

with ξ = [φ, θ, u, v, w, p, q, r] the dynamic states, ā the actuators' mean over the step, p the fuzzy parameters
and f the regressors (:data:`FEATURE_SETS`): ``linear`` is eq. 2 word for word, Θ_cᵀ f = A_c ξ + B_c ā + G_c p̄ + d_c;
``physical`` adds the products the vehicle's forces are made of (u|u|, the Coriolis products, sin θ, cos θ sin φ,
u²ā_s, ā_n|ā_n|, ...), the hull's cross-flow drag by strip theory (Y_cf = mean_k |f_k| f_k, N_cf = mean_k ξ_k |f_k| f_k,
f_k = v + ξ_k L r over the simulator's 21 strips: its shape, not its coefficient) and, for each fuzzy parameter, the
products it multiplies in eq. 3 (:data:`P_CARRIERS`: C_d·u|u|, CL_δs·u²ā_s, ...; z_g times every word, since z_g
also sets the mass matrix's coupling m z_g of sway with roll and of surge with pitch), so that one model stands for
the whole inclusion. p̄ = (p − p0)/((p'' − p')/2) is p on its support. The premises read z = h(x) (by default u,
θ, r and the propeller's actual rpm) through Gaussian memberships normalised over the rules,

    w̄_c = exp(ℓ_c) / Σ_k exp(ℓ_k),   ℓ_c = −Σ_j (z̄_j − c_cj)² / (2σ_cj²),   z̄ = (z − m_z)/s_z,

so ν(τ+1) = ν(τ) + Δν, Δν = m_Δ + s_Δ ⊙ Σ_c w̄_c Θ_cᵀ f̄ (f̄ = (f − m_f)/s_f), clamped to the increment box
[Δ_low, Δ_high] (the training increments' range widened by its width on each side: a bound, not a fit).

The rest is known structure, exact:

- the actuators (:class:`~neurofuzzy.tms.actuators.ActuatorLags`) move along their saturated first-order lags,
  a(τ+1) = s + (a(τ) − s) e^{−Δτ/T}, s = sat(command), with the mean ā = s + (a(τ) − s)(T/Δτ)(1 − e^{−Δτ/T});
- the kinematics η̇ = J(η)ν (J = diag(R_zyx(φ, θ, ψ), T_zyx(φ, θ))) by the midpoint rule,
  η(τ+1) = η + Δτ J(η_½) ν̄, ν̄ = (ν(τ) + ν(τ+1))/2, η_½ = η + (Δτ/2) J(η) ν(τ) (second order; exact for a
  straight line at any attitude);
- x, y, z and ψ enter only through the kinematics: translation and heading invariance hold by construction.

**Cost.** A step is a few large tensor operations: every word of f (and the premises' z_j, z_j², and the angle
rates J(η)ν(τ) of the midpoint's predictor) is a product of at most four columns of one vector, gathered and
multiplied at once; one matrix product gives the rules' logits, their consequents and the predictor; one more
gather-product-matmul gives the kinematics. Inside a rollout the state is kept feature-major (state, batch), so
that every gather copies whole rows, and the tables are built once. :meth:`TakagiSugenoModel.flops_per_step`
counts the floating-point operations of one vehicle-step by hand.

Shape:
    step:    x (batch, state) with state = 15 (12 vehicle states, 3 actuator positions), u (batch, control),
             p (batch, param) -> (batch, state)
    rollout: x0 (batch, 12 or 15), u (batch, time, control), p (batch, param) -> (batch, time + 1, 15)
    regressors: x (batch, 15), ā (batch, control), p (batch, param) -> (batch, inputs)  (f, physical units)
    firing_strengths: x (batch, 15), p (batch, param) -> (batch, rules)
"""

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, Dict, Final, List, Optional, Sequence, Tuple

import torch
from torch import nn

from neurofuzzy.dynamics import Vehicle
from neurofuzzy.tms.actuators import MODEL_STATE_NAMES, ActuatorLags, check_rollout_inputs

__all__ = ["TakagiSugenoConfig", "TakagiSugenoModel", "FEATURE_SETS", "P_CARRIERS"]

_N_VEHICLE, _N_STATE, _N_CONTROLS, _FACTORS = 12, 15, 3, 4

# The columns of the vector every word is a product of: [1, p̄ (param), x[3:15], ā, |ν|, |ā|, sin, cos, sec of φ and θ,
# the cross flow]
_STATE_COLUMNS = ("phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "a_r", "a_s", "a_n")
_TAIL_COLUMNS = (("m_r", "m_s", "m_n") + ("|u|", "|v|", "|w|", "|p|", "|q|", "|r|") + ("|m_r|", "|m_s|", "|m_n|")
                 + ("sin phi", "sin theta", "cos phi", "cos theta", "sec phi", "sec theta") + ("Y_cf", "N_cf"))
_STRIPS = 21  # the hull's cross-flow strips, x_k = ξ_k L, ξ_k = −1/2 + k/20 (as the simulator's strip theory)
_PREMISE_COLUMN = {"actual_delta_r": "a_r", "actual_delta_s": "a_s", "actual_n": "a_n"}

Word = Tuple[str, ...]
_LINEAR: Tuple[Word, ...] = tuple((s,) for s in ("phi", "theta", "u", "v", "w", "p", "q", "r", "m_r", "m_s", "m_n"))
_PHYSICAL: Tuple[Word, ...] = _LINEAR + (
    ("u", "|u|"), ("v", "|v|"), ("w", "|w|"), ("p", "|p|"), ("q", "|q|"), ("r", "|r|"),  # quadratic drag
    ("v", "|r|"), ("|v|", "r"), ("w", "|q|"), ("|w|", "q"),  # cross-flow drag of sway/yaw and heave/pitch
    ("Y_cf",), ("N_cf",),  # the hull's cross-flow drag by strip theory (exact in its shape, not in its scale)
    ("v", "v"), ("w", "w"), ("theta", "q"), ("theta", "r"),  # drag of the whole flow speed, turns at a pitch
    ("u", "v"), ("u", "w"), ("u", "p"), ("u", "q"), ("u", "r"), ("v", "w"), ("v", "p"), ("v", "r"), ("w", "p"),
    ("w", "q"), ("p", "q"), ("p", "r"), ("q", "r"),  # Coriolis, hull lift
    ("sin theta",), ("cos theta", "sin phi"), ("cos theta", "cos phi"),  # restoring g(η)
    ("u", "u", "m_r"), ("u", "u", "m_s"), ("u", "u", "m_r", "m_r"), ("u", "u", "m_s", "m_s"),  # fin lift, drag
    ("m_n", "|m_n|"), ("u", "m_n"),  # thrust
)
#: the regressors f of each feature set (the fuzzy parameters p̄, and their carriers for ``physical``, are added)
FEATURE_SETS: Dict[str, Tuple[Word, ...]] = {"linear": _LINEAR, "physical": _PHYSICAL}
#: the products each fuzzy parameter multiplies in eq. 3 (``physical`` regressors p̄_i · carrier; ``"all"``: every
#: word of the feature set); a parameter not named here multiplies the default carriers
P_CARRIERS: Dict[str, Any] = {
    # the restoring moments and roll/pitch damping, and through the mass matrix's coupling m z_g of (v, p) and
    # (u, q) every sway force in ṗ and every surge force in q̇
    "z_g": "all",
    "C_d": (("u", "|u|"), ("u", "w")),  # axial drag and its heave component
    "CL_delta_s": (("u", "u", "m_s"),),  # stern-plane lift (its drag, u²ā_s², is second order in ā_s)
    "CL_delta_r": (("u", "u", "m_r"),),  # rudder lift
}
_DEFAULT_CARRIERS: Tuple[Word, ...] = (("sin theta",), ("u", "|u|"), ("u", "u", "m_r"), ("u", "u", "m_s"),
                                       ("m_n", "|m_n|"), ("u", "r"), ("u", "q"))

# J(η_½) ν̄ as 20 products of [1, ν̄, sin, cos, sec of (φ, θ, ψ)_½], with their coefficient and row of η̇
_KIN_COLUMNS = ("1", "u", "v", "w", "p", "q", "r", "sf", "st", "sp", "cf", "ct", "cp", "secf", "sect", "secp")
_KIN_TERMS: Tuple[Tuple[int, float, Word], ...] = (
    (0, 1.0, ("cp", "ct", "u")), (0, -1.0, ("sp", "cf", "v")), (0, 1.0, ("cp", "st", "sf", "v")),
    (0, 1.0, ("sp", "sf", "w")), (0, 1.0, ("cp", "cf", "st", "w")),
    (1, 1.0, ("sp", "ct", "u")), (1, 1.0, ("cp", "cf", "v")), (1, 1.0, ("sf", "st", "sp", "v")),
    (1, -1.0, ("cp", "sf", "w")), (1, 1.0, ("st", "sp", "cf", "w")),
    (2, -1.0, ("st", "u")), (2, 1.0, ("ct", "sf", "v")), (2, 1.0, ("ct", "cf", "w")),
    (3, 1.0, ("p",)), (3, 1.0, ("sf", "st", "sect", "q")), (3, 1.0, ("cf", "st", "sect", "r")),
    (4, 1.0, ("cf", "q")), (4, -1.0, ("sf", "r")),
    (5, 1.0, ("sf", "sect", "q")), (5, 1.0, ("cf", "sect", "r")),
)
# T(φ, θ) ν(τ), the predictor's angle rates, as words of the first vector: (row, coefficient, word)
_RATE_TERMS: Tuple[Tuple[int, float, Word], ...] = (
    (0, 1.0, ("p",)), (0, 1.0, ("sin phi", "sin theta", "sec theta", "q")),
    (0, 1.0, ("cos phi", "sin theta", "sec theta", "r")),
    (1, 1.0, ("cos phi", "q")), (1, -1.0, ("sin phi", "r")),
    (2, 1.0, ("sin phi", "sec theta", "q")), (2, 1.0, ("cos phi", "sec theta", "r")),
)


@dataclass(frozen=True)
class TakagiSugenoConfig:
    """Everything that rebuilds a :class:`TakagiSugenoModel` before ``load_state_dict``.

    ``vehicle`` (``Vehicle.to_dict()``) gives the actuators; ``param_names`` and their support ``lower``/``nominal``/
    ``upper`` normalise p; ``premise_states`` are names of :data:`~neurofuzzy.tms.actuators.MODEL_STATE_NAMES`
    other than x, y, z, ψ; ``features`` a key of :data:`FEATURE_SETS`."""

    vehicle: Dict[str, Any]
    param_names: Tuple[str, ...]
    lower: Tuple[float, ...]
    nominal: Tuple[float, ...]
    upper: Tuple[float, ...]
    n_rules: int = 1
    dt: float = 0.1
    premise_states: Tuple[str, ...] = ("u", "theta", "r", "actual_n")
    features: str = "physical"

    def __post_init__(self) -> None:
        for name in ("param_names", "lower", "nominal", "upper", "premise_states"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        n = len(self.param_names)
        if not (len(self.lower) == len(self.nominal) == len(self.upper) == n):
            raise ValueError(f"give lower/nominal/upper for each of the {n} fuzzy parameters; got "
                             f"{len(self.lower)}/{len(self.nominal)}/{len(self.upper)} values")
        bad = [i for i in range(n) if not self.lower[i] <= self.nominal[i] <= self.upper[i]]
        if bad:
            i = bad[0]
            raise ValueError(f"parameter {self.param_names[i]!r}: need lower <= nominal <= upper, got "
                             f"{self.lower[i]}, {self.nominal[i]}, {self.upper[i]}")
        if int(self.n_rules) < 1:
            raise ValueError(f"n_rules must be >= 1, got {self.n_rules}")
        if not float(self.dt) > 0:
            raise ValueError(f"dt must be > 0, got {self.dt}")
        if self.features not in FEATURE_SETS:
            raise ValueError(f"unknown features {self.features!r}; valid: {sorted(FEATURE_SETS)}")
        allowed = [s for s in MODEL_STATE_NAMES if s not in ("x", "y", "z", "psi")]
        wrong = [s for s in self.premise_states if s not in allowed]
        if wrong or not self.premise_states or len(set(self.premise_states)) != len(self.premise_states):
            raise ValueError(f"premise_states must be distinct names from {allowed} (x, y, z and psi would break "
                             f"translation and heading invariance), got {list(self.premise_states)}")

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    def regressor_words(self) -> List[Word]:
        """The words of f, in Θ's row order: the constant (), the feature set, p̄, and for ``physical`` each
        parameter's carriers."""
        words: List[Word] = [()] + list(FEATURE_SETS[self.features])
        for name in self.param_names:
            words.append((f"P:{name}",))
        if self.features == "physical":
            for name in self.param_names:
                carriers = P_CARRIERS.get(name, _DEFAULT_CARRIERS)
                carriers = FEATURE_SETS[self.features] if carriers == "all" else carriers
                words += [(f"P:{name}",) + c for c in carriers if len(c) < _FACTORS]
        return words

    def to_dict(self) -> Dict[str, Any]:
        d = asdict(self)
        for k in ("param_names", "lower", "nominal", "upper", "premise_states"):
            d[k] = list(d[k])
        return d

    @classmethod
    def from_dict(cls, d: Dict[str, Any]) -> "TakagiSugenoConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown Takagi-Sugeno config key(s) {unknown}; valid: {sorted(known)}")
        return cls(**d)


def _gather_index(words: Sequence[Word], columns: Sequence[str]) -> List[int]:
    """Column indices of the words' factors, factor-major ((factor, word) flattened: all first factors, then all
    second factors, ...), each word padded with the constant column 0 to :data:`_FACTORS` factors."""
    where = {c: i for i, c in enumerate(columns)}
    table: List[List[int]] = []
    for word in words:
        if len(word) > _FACTORS:
            raise ValueError(f"word {word} has more than {_FACTORS} factors")
        table.append([where[c] for c in word] + [0] * (_FACTORS - len(word)))
    return [table[w][k] for k in range(_FACTORS) for w in range(len(words))]


def _products(cols: torch.Tensor, index: torch.Tensor, n: int) -> torch.Tensor:
    """(n, batch): the products of four gathered rows of ``cols`` (rows, batch) each (``index`` factor-major),
    as two multiplications of whole blocks."""
    g = cols.index_select(0, index).view(4, n, cols.shape[1])
    h = g[:2] * g[2:]
    return h[0] * h[1]


class TakagiSugenoModel(nn.Module):
    """First-order TSK one-step model of the controlled vehicle with exact actuators and kinematics (see the
    module docstring). Learned: ``theta`` (regressors, rules, 6) in normalised units, and for C > 1 the premises'
    ``centres`` and ``log_sigma`` (rules, premise) in normalised units."""

    n_states: Final[int]
    n_controls: Final[int]
    n_params: Final[int]
    n_rules: Final[int]
    n_words: Final[int]
    n_terms: Final[int]
    dt: Final[float]

    def __init__(self, config: TakagiSugenoConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None
                 ) -> None:
        super().__init__()
        self.config = config
        dtype = dtype or torch.float64
        kw = {"dtype": dtype, "device": device}
        self.n_states, self.n_controls, self.n_params = _N_STATE, _N_CONTROLS, config.n_params
        self.n_rules, self.dt = int(config.n_rules), float(config.dt)
        self.actuators = ActuatorLags(config.vehicle, config.param_names, dtype=dtype)
        columns = ["1"] + [f"P:{n}" for n in config.param_names] + list(_STATE_COLUMNS) + list(_TAIL_COLUMNS)
        premise = [_PREMISE_COLUMN.get(s, s) for s in config.premise_states]
        regressors = config.regressor_words()
        # every word of the first gather: the regressors, the premises' z_j and z_j², the predictor's rate words
        words: List[Word] = list(regressors)
        for z in premise:
            for w in ((z,), (z, z)):
                if w not in words:
                    words.append(w)
        for _, _, w in _RATE_TERMS:
            if w not in words:
                words.append(w)
        self.columns, self.words, self.regressors = columns, words, regressors
        self.n_words, self.n_terms = len(words), len(_KIN_TERMS)
        # the structure, rebuilt from the config (not in the state dict)
        fixed = {"persistent": False}
        self.register_buffer("gather", torch.tensor(_gather_index(words, columns), dtype=torch.long, device=device),
                             **fixed)
        kin_words = [t[2] for t in _KIN_TERMS]
        self.register_buffer("kin_gather", torch.tensor(_gather_index(kin_words, _KIN_COLUMNS), dtype=torch.long,
                                                        device=device), **fixed)
        kin = torch.zeros(6, len(_KIN_TERMS), **kw)
        for i, (row, coef, _) in enumerate(_KIN_TERMS):
            kin[row, i] = coef
        self.register_buffer("kin_matrix_t", kin, **fixed)  # (6, terms): η̇ = this @ terms
        xi = torch.linspace(-0.5, 0.5, _STRIPS, **kw)
        length = float(Vehicle.from_dict(config.vehicle)["L"])
        self.register_buffer("strip_in", torch.stack([torch.ones_like(xi), length * xi], 1), **fixed)  # (strips, 2)
        self.register_buffer("strip_out", torch.stack([torch.ones_like(xi), xi]) / _STRIPS, **fixed)  # (2, strips)
        rates = torch.zeros(len(words), 3, **kw)
        for row, coef, w in _RATE_TERMS:
            rates[words.index(w), row] += coef
        self.register_buffer("rate_matrix", rates, **fixed)  # (words, 3): the predictor's T(φ, θ) ν(τ)
        index = lambda ws: torch.tensor([words.index(w) for w in ws], dtype=torch.long, device=device)  # noqa: E731
        self.register_buffer("regressor_rows", index(regressors), **fixed)
        self.register_buffer("premise_rows", index([(z,) for z in premise]), **fixed)
        self.register_buffer("premise_sq_rows", index([(z, z) for z in premise]), **fixed)
        lo, nom, hi = (torch.tensor(v, **kw) for v in (config.lower, config.nominal, config.upper))
        half = 0.5 * (hi - lo)
        self.register_buffer("p_nominal", nom, **fixed)
        self.register_buffer("p_half", torch.where(half > 0, half, torch.ones_like(half)), **fixed)
        n_f, n_z = len(regressors), len(premise)
        for name, n in (("f", n_f), ("z", n_z), ("d", 6)):
            self.register_buffer(f"{name}_mean", torch.zeros(n, **kw))
            self.register_buffer(f"{name}_scale", torch.ones(n, **kw))
        self.register_buffer("increment_low", torch.full((6,), -math.inf, **kw))  # the increment box
        self.register_buffer("increment_high", torch.full((6,), math.inf, **kw))
        self.register_buffer("bound_low", torch.full((_N_VEHICLE,), -math.inf, **kw))  # the divergence box
        self.register_buffer("bound_high", torch.full((_N_VEHICLE,), math.inf, **kw))
        self.theta = nn.Parameter(torch.zeros(n_f, self.n_rules, 6, **kw))
        self.centres = nn.Parameter(torch.zeros(self.n_rules, n_z, **kw), requires_grad=self.n_rules > 1)
        self.log_sigma = nn.Parameter(torch.zeros(self.n_rules, n_z, **kw), requires_grad=self.n_rules > 1)
        self.reset_parameters()

    @torch.no_grad()
    def reset_parameters(self) -> None:
        """Θ = 0 (the model starts as the mean increment m_Δ), premises at the centre with unit width."""
        self.theta.zero_()
        self.centres.zero_()
        self.log_sigma.zero_()

    def extra_repr(self) -> str:
        c = self.config
        return (f"params={list(c.param_names)}, rules={c.n_rules}, features={c.features}, "
                f"regressors={len(self.regressors)}, premise_states={list(c.premise_states)}, dt={c.dt}")

    def num_parameters(self) -> int:
        """Learned values: the consequents, and the premises when there is more than one rule."""
        return self.theta.numel() + (self.centres.numel() + self.log_sigma.numel() if self.n_rules > 1 else 0)

    def flops_per_step(self) -> int:
        """Floating-point operations of one vehicle-step, counted by hand from :meth:`step`'s operations (an
        elementwise operation, a comparison of the clamps or a transcendental function counts 1 per element; a
        matrix product (n, k) @ (k, m) 2 k m per row; gathers and copies count 0)."""
        c, k = self.n_rules, self.n_words
        out = c * 7 + 3 if c > 1 else 9
        flops = 2 * 3 + 3 + 2 * 2 * 3  # saturation, a − s, the two lags' multiply-adds
        flops += 6 + 3 + 3 * 2  # |ν|, |ā|, sin, cos, 1/cos of (φ, θ)
        flops += 2 * 2 * _STRIPS + 2 * _STRIPS + 2 * _STRIPS * 2  # the cross flow along the strips
        flops += (_FACTORS - 1) * k + 2 * k * out  # the words' products, the one matrix product
        if c > 1:
            flops += 4 * c + 2 * 6 * c  # softmax (exp, sum, divide, max), the rules' weighted sum
        flops += 2 * 6 + 6 + 2 * 3 + 3 * 3 + 3  # bound, ν(τ+1), ν̄, η_½, sin/cos/sec of η_½
        flops += (_FACTORS - 1) * self.n_terms + 2 * self.n_terms * 6  # the kinematics' products and sum
        return flops

    # --- the tables the step reads (built once per rollout) --------------------------------------------------
    @torch.jit.export
    def step_matrix(self) -> torch.Tensor:
        """(words, out): the words' map to [the rules' logits (C > 1 only), their Δν (C · 6), the predictor's angle
        rates (3)], with the normalisations, m_Δ and s_Δ folded in."""
        k, c = self.n_words, self.n_rules
        dtype, device = self.theta.dtype, self.theta.device
        # consequents in physical units: Δν_c = m_Δ + s_Δ ⊙ Θ_cᵀ (f − m_f)/s_f
        th = self.theta / self.f_scale[:, None, None] * self.d_scale  # (regressors, rules, 6)
        cons = torch.zeros(k, c, 6, dtype=dtype, device=device)
        cons = cons.index_add(0, self.regressor_rows, th)
        bias = self.d_mean - (self.f_mean[:, None, None] * th).sum(0)  # (rules, 6)
        cons[0] = cons[0] + bias  # word 0 is the constant
        parts: List[torch.Tensor] = []
        if c > 1:
            # ℓ_c = −Σ_j a_cj (z_j − μ_cj)² with a = 1/(2σ² s_z²), μ = m_z + s_z c (z in physical units)
            a = 0.5 * torch.exp(-2.0 * self.log_sigma) / self.z_scale.square()  # (rules, premise)
            mu = self.z_mean + self.z_scale * self.centres
            logit = torch.zeros(k, c, dtype=dtype, device=device)
            logit = logit.index_add(0, self.premise_sq_rows, -a.t())
            logit = logit.index_add(0, self.premise_rows, (2.0 * a * mu).t())
            logit[0] = logit[0] - (a * mu.square()).sum(1)
            parts.append(logit)
        parts.append(cons.reshape(k, c * 6))
        parts.append(self.rate_matrix)
        return torch.cat(parts, 1)

    def _constants(self, p: torch.Tensor) -> List[torch.Tensor]:
        """Per-vehicle constants of the step, feature-major: [1, p̄] (1 + param, batch), the saturation limits, the
        lag decay and mean factor (control, batch), the increment box's ends (6, 1)."""
        pbar = (p - self.p_nominal) / self.p_half
        head = torch.cat([torch.ones_like(p[:, :1]), pbar], 1).t().contiguous()
        return [head, self.actuators.limits(p).t().contiguous(), self.actuators.decay(p, self.dt).t().contiguous(),
                self.actuators.mean_factor(p, self.dt).t().contiguous(), self.increment_low.unsqueeze(1),
                self.increment_high.unsqueeze(1)]

    # --- the map, feature-major: every tensor of a step is (features, batch), so each gather copies whole rows --
    def _columns(self, x: torch.Tensor, am: torch.Tensor, head: torch.Tensor) -> torch.Tensor:
        """The vector every word is a product of (columns, batch): x (15, batch), ā (control, batch)."""
        ang = x[3:5]
        c = torch.cos(ang)
        f = torch.mm(self.strip_in, x[7:12:4])  # (strips, batch): the cross flow v + x_k r along the hull
        cf = torch.mm(self.strip_out, f * f.abs())  # (2, batch): mean of |f| f and of ξ |f| f
        return torch.cat([head, x[3:15], am, x[6:12].abs(), am.abs(), torch.sin(ang), c, torch.reciprocal(c), cf], 0)

    def _words(self, cols: torch.Tensor) -> torch.Tensor:
        """(words, batch): each word the product of its four gathered columns."""
        return _products(cols, self.gather, self.n_words)

    def _advance(self, x: torch.Tensor, u: torch.Tensor, head: torch.Tensor, lim: torch.Tensor, decay: torch.Tensor,
                 mean_factor: torch.Tensor, low: torch.Tensor, high: torch.Tensor, matrix: torch.Tensor
                 ) -> torch.Tensor:
        """One step without the divergence mark, feature-major: x (15, batch), the command u (control, batch),
        ``matrix`` (out, words) -> (15, batch)."""
        b = x.shape[1]
        s = torch.clamp(u, -lim, lim)
        da = x[12:15] - s
        a1 = torch.addcmul(s, da, decay)
        am = torch.addcmul(s, da, mean_factor)  # ā
        out = torch.mm(matrix, self._words(self._columns(x, am, head)))  # (out, batch)
        c = self.n_rules
        if c > 1:
            w = torch.softmax(out[:c], 0)  # (rules, batch): w̄_c
            dnu = (w.unsqueeze(1) * out[c:7 * c].view(c, 6, b)).sum(0)
            rates = out[7 * c:]
        else:
            dnu, rates = out[:6], out[6:]
        dnu = torch.clamp(dnu, low, high)
        nu0 = x[6:12]
        nu1 = nu0 + dnu
        ang = torch.add(x[3:6], rates, alpha=0.5 * self.dt)  # the angles at the midpoint
        cm = torch.cos(ang)
        kin = torch.cat([head[:1], torch.add(nu0, dnu, alpha=0.5), torch.sin(ang), cm, torch.reciprocal(cm)], 0)
        terms = _products(kin, self.kin_gather, self.n_terms)
        eta1 = torch.addmm(x[:6], self.kin_matrix_t, terms, alpha=self.dt)
        return torch.cat([eta1, nu1, a1], 0)

    def _mark(self, xs: torch.Tensor) -> torch.Tensor:
        """A vehicle state that is not finite or leaves the divergence box makes the vehicle NaN from then on:
        xs (batch, time, 15) -> the same."""
        veh = xs[..., :12]
        bad = ~torch.isfinite(veh).all(-1) | (veh < self.bound_low).any(-1) | (veh > self.bound_high).any(-1)
        if not bool(bad.any()):
            return xs
        bad = torch.cummax(bad.to(torch.int32), dim=1)[0] > 0  # (batch, time)
        veh = torch.where(bad.unsqueeze(-1), torch.full_like(veh, math.nan), veh)
        return torch.cat([veh, xs[..., 12:]], -1)

    @torch.jit.export
    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """(batch, 15): x0 as given when it has the actuator columns, else x0 with the actuators at sat(u0)."""
        return self.actuators.complete(x0, u0, p)

    @torch.jit.export
    def transition(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One step of Δτ without the divergence mark (what training differentiates): x (batch, 12 or 15), the
        command u (batch, control) -> (batch, 15)."""
        x = self.initial_state(x, u, p)
        k = self._constants(p)
        return self._advance(x.t(), u.t(), k[0], k[1], k[2], k[3], k[4], k[5], self.step_matrix().t()).t()

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One step of Δτ (module docstring), a diverged vehicle NaN: x (batch, 12 or 15), the command u
        (batch, control), p (batch, param) -> (batch, 15)."""
        return self._mark(self.transition(x, u, p).unsqueeze(1)).squeeze(1)

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.step(x, u, p)

    @torch.jit.export
    def rollout_unmarked(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """:meth:`rollout` without the divergence mark (training windows): -> (batch, time + 1, 15)."""
        x = self.initial_state(x0, u[:, 0], p).t().contiguous()  # (15, batch)
        uf = u.permute(1, 2, 0).contiguous()  # (time, control, batch)
        k = self._constants(p)
        matrix = self.step_matrix().t().contiguous()
        xs = [x]
        for t in range(uf.shape[0]):
            x = self._advance(x, uf[t], k[0], k[1], k[2], k[3], k[4], k[5], matrix)
            xs.append(x)
        return torch.stack(xs, dim=0).permute(2, 0, 1)  # (batch, time + 1, 15)

    @torch.jit.export
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """x0 (batch, 12 or 15), commands u (batch, time, control), p (batch, param) -> (batch, time + 1, 15); a
        diverged vehicle is NaN from the step it left the divergence box."""
        if not torch.jit.is_scripting():
            check_rollout_inputs(x0, u, p, self.n_params)
        return self._mark(self.rollout_unmarked(x0, u, p))

    # --- what the fit and the reports read ----------------------------------------------------------------
    @torch.jit.export
    def regressors_of(self, x: torch.Tensor, am: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """f (batch, regressors) in physical units: x (batch, 15), ā (batch, control), p (batch, param)."""
        words = self._words(self._columns(x.t(), am.t(), self._constants(p)[0]))
        return words.index_select(0, self.regressor_rows).t()

    @torch.jit.export
    def premise_values(self, x: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """z (batch, premise) in physical units: x (batch, 15)."""
        xt = x.t()
        words = self._words(self._columns(xt, xt[12:15], self._constants(p)[0]))
        return words.index_select(0, self.premise_rows).t()

    @torch.jit.export
    def firing_strengths(self, x: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """w̄ (batch, rules): x (batch, 15)."""
        z = (self.premise_values(x, p) - self.z_mean) / self.z_scale
        ell = -0.5 * ((z.unsqueeze(1) - self.centres) * torch.exp(-self.log_sigma)).square().sum(-1)
        return torch.softmax(ell, 1)

    # --- self-description ----------------------------------------------------------------------------------
    def checkpoint_payload(self) -> Dict[str, Any]:
        """Plain values and tensors only (``torch.load(weights_only=True)``)."""
        return {"model_class": type(self).__name__, "model_config": self.config.to_dict(),
                "state_dict": {k: v.detach().clone() for k, v in self.state_dict().items()}}

    @classmethod
    def from_payload(cls, payload: Dict[str, Any]) -> "TakagiSugenoModel":
        if payload.get("model_class") != cls.__name__:
            raise ValueError(f"the payload holds a {payload.get('model_class')!r}, not a {cls.__name__}; load it "
                             f"with that class's from_payload")
        sd = payload["state_dict"]
        model = cls(TakagiSugenoConfig.from_dict(payload["model_config"]), dtype=sd["theta"].dtype)
        model.load_state_dict(sd)
        return model
