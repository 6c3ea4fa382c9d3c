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

**Cost.** A rollout runs in three passes. (1) What does not depend on the vehicle's motion, for all steps at
once: the actuators' lags (a loop of one multiply-add a step), ā, and every product of the actuators and p̄ that a
word holds (one column each: u²ā_s is then u · u · [ā_s]). (2) The loop over what feeds back, [φ, θ, ν]: every
word left (and the premises' z_j, z_j², and the rates T(φ, θ)ν(τ) of the midpoint's predictor, through a column
tan θ) is a product of at most three columns of one vector, gathered and multiplied at once (padded with the
column 1; from 64 vehicles on, without the padding, factor by factor in place: 121 rows gathered instead of 198
for the physical words, a few more operations); one matrix product gives the rules' consequents,
their logits and the predictor; a parameter that multiplies every word (z_g) is not a word of its own but a
second block of the consequents' rows, scaled by p̄_i (``_build_rollout_tables``); one more
gather-product-matmul gives the midpoint's rates of φ and θ, of ψ, and the velocity in the level frame
R_y(θ_½) R_x(φ_½) ν̄. (3) x, y, z and ψ, which no word reads, for all steps at once: ψ's increments summed in
step order, ψ_½, and the position's increments R_z(ψ_½) (R_y R_x ν̄) Δτ summed in step order. The loop's state is
feature-major ((φ, θ) and ν apart, each (state, batch) and contiguous from the first step on: a TorchScript loop
whose carried tensors change their strides after the first step ran 16-22 % slower at B = 33), so that every gather copies
whole rows, and the tables are built once a call.
``step`` is a rollout of one step. :meth:`TakagiSugenoModel.flops_per_step` counts the floating-point operations
of one vehicle-step by hand.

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

# The columns of the vector every word is a product of: [1, p̄ (param), x[3:15], ā, |ν|, |ā|, sin, cos, tan of φ and θ,
# the cross flow]
_STATE_COLUMNS = ("phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "a_r", "a_s", "a_n")
_TAIL_COLUMNS = (("m_r", "m_s", "m_n") + ("|u|", "|v|", "|w|", "|p|", "|q|", "|r|") + ("|m_r|", "|m_s|", "|m_n|")
                 + ("sin phi", "sin theta", "cos phi", "cos theta", "tan phi", "tan theta") + ("Y_cf", "N_cf"))
_GROUPED_BATCH = 64  # from this batch on, the loop's words are multiplied without padding (_grouped_products)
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

# the rates of φ and θ of T(φ, θ) ν(τ) (the midpoint's predictor) as words of the first vector: (row, coefficient,
# word). tan θ = sin θ / cos θ is a column, so that no word of the loop has more than three factors
_RATE_TERMS: Tuple[Tuple[int, float, Word], ...] = (
    (0, 1.0, ("p",)), (0, 1.0, ("sin phi", "tan theta", "q")), (0, 1.0, ("cos phi", "tan theta", "r")),
    (1, 1.0, ("cos phi", "q")), (1, -1.0, ("sin phi", "r")),
)

# The rollout's loop carries only what feeds back, (φ, θ) (2, batch) and ν (6, batch). The actuators follow their
# lags whatever the vehicle does, so they (and every product of theirs or of p̄ alone) are computed for all steps
# before the loop; x, y, z and ψ enter no word, so their kinematics is integrated after it, for all steps at once.
_EXO_FACTORS = ("a_r", "a_s", "a_n", "m_r", "m_s", "m_n", "|m_r|", "|m_s|", "|m_n|")  # after [1, p̄]: per step
_LOOP_STATE = ("phi", "theta", "u", "v", "w", "p", "q", "r")
_LOOP_TAIL = ("|u|", "|v|", "|w|", "|p|", "|q|", "|r|", "sin phi", "sin theta", "cos phi", "cos theta", "tan phi",
              "tan theta", "Y_cf", "N_cf")
# The midpoint's kinematics as 15 products of [1, ν̄, sin, cos, sec of (φ, θ)_½] (row, coefficient, word): the rates
# of φ and θ (rows 0, 1: T(φ, θ) ν̄), of ψ (row 2), and the velocity in the level frame R_y(θ) R_x(φ) (u, v, w)
# (rows 3-5), which R_z(ψ_½) turns into ẋ, ẏ, ż after the loop
_HALF_COLUMNS = ("1", "u", "v", "w", "p", "q", "r", "sf", "st", "cf", "ct", "secf", "sect")
_HALF_TERMS: Tuple[Tuple[int, float, Word], ...] = (
    (0, 1.0, ("p",)), (0, 1.0, ("sf", "st", "sect", "q")), (0, 1.0, ("cf", "st", "sect", "r")),
    (1, 1.0, ("cf", "q")), (1, -1.0, ("sf", "r")),
    (2, 1.0, ("sf", "sect", "q")), (2, 1.0, ("cf", "sect", "r")),
    (3, 1.0, ("ct", "u")), (3, 1.0, ("st", "sf", "v")), (3, 1.0, ("st", "cf", "w")),
    (4, 1.0, ("cf", "v")), (4, -1.0, ("sf", "w")),
    (5, -1.0, ("st", "u")), (5, 1.0, ("ct", "sf", "v")), (5, 1.0, ("ct", "cf", "w")),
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


def _gather_index(words: Sequence[Word], columns: Sequence[str], factors: int = _FACTORS) -> List[int]:
    """Column indices of the words' factors, factor-major ((factor, word) flattened: all first factors, then all
    second factors, ...), each word padded with the constant column 0 to ``factors`` factors."""
    where = {c: i for i, c in enumerate(columns)}
    table: List[List[int]] = []
    for word in words:
        if len(word) > factors:
            raise ValueError(f"word {word} has more than {factors} factors")
        table.append([where[c] for c in word] + [0] * (factors - len(word)))
    return [table[w][k] for k in range(factors) for w in range(len(words))]


def _factors(words: Sequence[Word]) -> int:
    return max([1] + [len(w) for w in words])


def _products(cols: torch.Tensor, index: torch.Tensor, n: int, factors: int = _FACTORS) -> torch.Tensor:
    """(..., n, batch): the products of ``factors`` gathered rows of ``cols`` (..., rows, batch) each (``index``
    factor-major), one gather and one product over the factors; where a gradient flows back through them, the
    factors multiplied one by one in the same order (the same bits: ``prod``'s backward costs several times the
    multiplications')."""
    shape = list(cols.shape[:-2]) + [factors, n, cols.shape[-1]]
    g = cols.index_select(-2, index).view(shape)
    if not (torch.is_grad_enabled() and cols.requires_grad):
        return g.prod(-3)
    parts = g.unbind(-3)
    out = parts[0]
    for k in range(1, factors):
        out = out * parts[k]
    return out


def _grouped_products(cols: torch.Tensor, index: torch.Tensor, prefix: List[int]) -> torch.Tensor:
    """:func:`_products` without the padding, at inference: (n, batch) with n = prefix[0], from the rows ``index``
    of ``cols`` (rows, batch) gathered as every word's first factor, then the second factors of the prefix[1] words
    that have one, ...; the words multiplied in place, factor by factor (the same products in the same order as
    ``prod`` over the padded factors: the padding is the exact 1). Gathers fewer rows than the padded form (121
    instead of 198 for the physical words), for a few more operations: worth it for large batches."""
    g = cols.index_select(0, index)
    n = prefix[0]
    words = g[:n]
    start = n
    for k in range(1, len(prefix)):
        words[:prefix[k]].mul_(g[start:start + prefix[k]])
        start += prefix[k]
    return words


class TakagiSugenoModel(nn.Module):
    """First-order TSK one-step model of the controlled vehicle with exact actuators and kinematics (see the
    module docstring). Learned: ``theta`` (regressors, rules, 6) in normalised units, and for C > 1 the premises'
    ``centres`` and ``log_sigma`` (rules, premise) in normalised units.

    Inference (eval mode, no gradient wanted for the weights) reads the loop's matrix from a cache instead of
    rebuilding it every call (:meth:`_tables`: in Python the cache is rebuilt whenever a weight or a normalisation
    changed; a TorchScript module keeps the one it was scripted with, so script it after its weights are final,
    or call ``train()`` on it to rebuild the matrix every call)."""

    __jit_ignored_attributes__ = ["_cache_stamp"]

    n_states: Final[int]
    n_controls: Final[int]
    n_params: Final[int]
    n_rules: Final[int]
    n_words: Final[int]
    dt: Final[float]
    n_blocks: Final[int]
    n_const: Final[int]
    n_vary: Final[int]
    n_loop: Final[int]
    const_factors: Final[int]
    vary_factors: Final[int]
    loop_factors: Final[int]
    half_factors: Final[int]
    n_half: Final[int]
    cross_flow: Final[bool]
    grouped_batch: Final[int]
    row_split: List[int]
    loop_prefix: List[int]

    def __init__(self, config: TakagiSugenoConfig, *, dtype: Optional[torch.dtype] = None, device: Any = None
                 ) -> None:
        super().__init__()
        self.config = config
        dtype = dtype or torch.float64
        kw = {"dtype": dtype, "device": device}
        self.n_states, self.n_controls, self.n_params = _N_STATE, _N_CONTROLS, config.n_params
        self.n_rules, self.dt = int(config.n_rules), float(config.dt)
        self.grouped_batch = _GROUPED_BATCH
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
        self.n_words = len(words)
        # the structure, rebuilt from the config (not in the state dict)
        fixed = {"persistent": False}
        longs = lambda v: torch.tensor(v, dtype=torch.long, device=device)  # noqa: E731
        self.register_buffer("gather", longs(_gather_index(words, columns)), **fixed)
        self._build_rollout_tables(words, fixed, kw)
        xi = torch.linspace(-0.5, 0.5, _STRIPS, **kw)
        length = float(Vehicle.from_dict(config.vehicle)["L"])
        self.register_buffer("strip_in", torch.stack([torch.ones_like(xi), length * xi], 1), **fixed)  # (strips, 2)
        self.register_buffer("strip_out", torch.stack([torch.ones_like(xi), xi]) / _STRIPS, **fixed)  # (2, strips)
        rates = torch.zeros(len(words), 2, **kw)
        for row, coef, w in _RATE_TERMS:
            rates[words.index(w), row] += coef
        self.register_buffer("rate_matrix", rates, **fixed)  # (words, 2): the predictor's rates of φ and θ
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
        # :meth:`loop_matrix` of the current weights, kept for inference (:meth:`_tables`); empty until needed
        self.register_buffer("loop_cache", torch.zeros(0, **kw), **fixed)
        self._cache_stamp = None  # (data_ptr, version, dtype) of what the cache was built from
        self.reset_parameters()

    def _build_rollout_tables(self, words: List[Word], fixed: Dict[str, bool], kw: Dict[str, Any]) -> None:
        """The rollout's words and tables (module docstring, "Cost"). Each word of :attr:`words` is split into

        - a parameter whose carriers are every word (``"all"``, z_g), if it has one: its words are the other words
          times p̄_i, so they share the other words' products and get a block of rows of the loop's matrix of their
          own, the block's product scaled by p̄_i (one multiply-add of 6 C rows instead of a product per word);
        - its exogenous factors (p̄, the actuators, their means): one precomputed column, constant over the rollout
          (``K:``, products of p̄ alone) or one per step (``V:``, computed for all steps before the loop);
        - its state factors (of [φ, θ, ν], |ν|, sin, cos, tan of (φ, θ), the cross flow): multiplied in the loop.

        The loop's word is the exogenous column times the state factors; equal ones (as sets) are one word."""
        device = kw["device"]
        longs = lambda v: torch.tensor(v, dtype=torch.long, device=device)  # noqa: E731
        config, c = self.config, self.n_rules
        p_cols = [f"P:{n}" for n in config.param_names]
        exo = set(p_cols) | set(_EXO_FACTORS)
        blocks = [n for n in config.param_names
                  if config.features == "physical" and P_CARRIERS.get(n, _DEFAULT_CARRIERS) == "all"]
        block_of = {f"P:{n}": i + 1 for i, n in enumerate(blocks)}
        const_mono: List[Word] = [()]
        vary_mono: List[Word] = []
        loop_words: List[Word] = []
        keys: List[Word] = []
        placed: List[Tuple[int, int]] = []  # (block, loop word) of each word
        for w in words:
            rest = list(w)
            b = 0
            for f in w:
                if f in block_of:
                    b = block_of[f]
                    rest.remove(f)
                    break
            e = tuple(sorted(f for f in rest if f in exo))
            st = tuple(f for f in rest if f not in exo)
            if any(f not in p_cols for f in e):
                if e not in vary_mono:
                    vary_mono.append(e)
                lw: Word = ("V:" + "*".join(e),) + st
            elif e:
                if e not in const_mono:
                    const_mono.append(e)
                lw = ("K:" + "*".join(e),) + st
            else:
                lw = st or ("1",)
            key = tuple(sorted(lw))
            if key not in keys:
                keys.append(key)
                loop_words.append(lw)
            placed.append((b, keys.index(key)))
        # the words with most factors first, so that those with at least k factors are a prefix for every k
        order = sorted(range(len(loop_words)), key=lambda j: -len(loop_words[j]))
        loop_words = [loop_words[j] for j in order]
        placed = [(b, order.index(j)) for b, j in placed]
        loop_columns = (["1"] + ["K:" + "*".join(e) for e in const_mono[1:]] + ["V:" + "*".join(e) for e in vary_mono]
                        + list(_LOOP_STATE) + list(_LOOP_TAIL))
        self.loop_words, self.loop_columns, self.block_params = loop_words, loop_columns, blocks
        # the hull's cross flow (the loop's last two columns) is computed only where a word reads it
        self.cross_flow = any(f in ("Y_cf", "N_cf") for w in loop_words for f in w)
        self.n_blocks, self.n_const, self.n_vary, self.n_loop = len(blocks), len(const_mono), len(vary_mono), len(
            loop_words)
        self.const_factors, self.vary_factors, self.loop_factors = (_factors(const_mono), _factors(vary_mono),
                                                                    _factors(loop_words))
        self.register_buffer("const_gather", longs(_gather_index(const_mono, ["1"] + p_cols, self.const_factors)),
                             **fixed)
        self.register_buffer("vary_gather", longs(_gather_index(vary_mono, ["1"] + p_cols + list(_EXO_FACTORS),
                                                                self.vary_factors)), **fixed)
        self.register_buffer("loop_gather", longs(_gather_index(loop_words, loop_columns, self.loop_factors)),
                             **fixed)
        # the same factors without the padding: every word's first factor, then the second factor of those that
        # have one, ... (:func:`_grouped_products`)
        self.loop_prefix = [sum(len(w) >= k for w in loop_words) for k in range(1, self.loop_factors + 1)]
        where = {col: i for i, col in enumerate(loop_columns)}
        self.register_buffer("loop_gather_grouped", longs([where[w[k]] for k in range(self.loop_factors)
                                                           for w in loop_words if len(w) > k]),
                             **fixed)
        self.register_buffer("loop_target", longs([b * len(loop_words) + j for b, j in placed]), **fixed)
        self.register_buffer("loop_word", longs([j for _, j in placed]), **fixed)
        self.register_buffer("block_rows", longs([1 + list(config.param_names).index(n) for n in blocks]), **fixed)
        # the loop's matrix rows: Δν of the rules (6 C) for each block (the first: no parameter), the logits (C > 1)
        self.row_split = [6 * c] * (1 + len(blocks)) + ([c] if c > 1 else []) + [2]
        # the midpoint's kinematics: (rows, terms), the rates of φ, θ (used in the loop) and Δτ × the rest (kept)
        kin = torch.zeros(6, len(_HALF_TERMS), **kw)
        for i, (row, coef, _) in enumerate(_HALF_TERMS):
            kin[row, i] = coef if row < 2 else coef * self.dt
        half_words = [t[2] for t in _HALF_TERMS]
        self.n_half, self.half_factors = len(half_words), _factors(half_words)
        self.register_buffer("half_gather", longs(_gather_index(half_words, _HALF_COLUMNS, self.half_factors)),
                             **fixed)
        self.register_buffer("rate_half", kin[:2].clone(), **fixed)  # the rates of φ, θ (in the loop)
        self.register_buffer("kept_half", kin[2:].clone(), **fixed)  # Δτ × the rest (kept for after it)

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
        """Floating-point operations per vehicle of one :meth:`step` (x with its actuator columns), counted by hand
        from its operations the way :func:`neurofuzzy.tms.cost.count_flops` counts aten operations: a pointwise operation (a multiply-add, a clamp, a transcendental function too) 1 per output
        element, a matrix product (n, k) @ (k, m) 2 k m per column (+ 1 per element for the add of ``addmm``), a
        reduction (prod, sum, softmax, cumsum, the extremes of the divergence check) 1 per input element; gathers,
        copies and the tables built from the weights (whatever the batch) count 0."""
        c, n_p = self.n_rules, self.n_params
        rows = sum(self.row_split)
        # once per vehicle and call: p̄, the lags' factors e^{−Δτ/T} (1/T, ·, exp), 1 − e^{−Δτ/T},
        # (T/Δτ)(1 − e^{−Δτ/T}) (/, 1/T, ·, expm1, −, ·), −limits, the products of p̄
        flops = 2 * n_p + 3 * 3 + 3 + 6 * 3 + 3 + self.const_factors * self.n_const
        # per step before the loop: saturation, the pull (1 − e^{−Δτ/T}) s, the lag, ā, |ā|, the exogenous columns
        flops += 3 + 3 + 3 + 2 * 3 + 3 + self.vary_factors * self.n_vary
        # the loop: sin, cos, tan of (φ, θ); the cross flow along the strips (where a word reads it); |ν|
        flops += 3 * 2 + (2 * 2 * _STRIPS + 2 * _STRIPS + 2 * _STRIPS * 2) * self.cross_flow + 6
        flops += self.loop_factors * self.n_loop + 2 * self.n_loop * rows  # the words' products, the matrix product
        flops += 6 * c * self.n_blocks  # each block's multiply-add
        if c > 1:
            flops += c + 6 * c + 6 * c  # softmax, the rules' weighted sum
        flops += 6 + 2 + 3 * 2 + 6  # the increment box, (φ, θ)_½, their cos, sin, 1/cos, ν̄
        flops += self.half_factors * self.n_half + (2 * self.n_half * 2 + 2) + 2 * self.n_half * 4 + 6  # kinematics,
        # ν(τ+1)
        # after the loop: ψ + Δψ, its predictor ψ_½ (sin, cos, ·, ·, +, cos, /, +), the sin and cos of ψ_½,
        # R_z(ψ_½) (4 ·, −, +), the position's increment
        flops += 1 + 8 + 2 + 6 + 3
        flops += 2 * 12  # the divergence check: the extremes of the vehicle states
        return flops

    # --- the tables the step reads (built once per rollout) --------------------------------------------------
    @torch.jit.export
    def step_matrix(self) -> torch.Tensor:
        """(words, out): the words' map to [the rules' logits (C > 1 only), their Δν (C · 6), the predictor's rates
        of φ and θ (2)], with the normalisations, m_Δ and s_Δ folded in."""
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

    @torch.jit.export
    def loop_matrix(self) -> torch.Tensor:
        """(rows, loop words): :meth:`step_matrix` on the rollout's words (:meth:`_build_rollout_tables`), rows
        [Δν of the rules (C · 6) for each block, the logits (C > 1 only), the predictor's rates of φ and θ (2)]."""
        c, n, nb = self.n_rules, self.n_loop, self.n_blocks
        sm = self.step_matrix()  # (words, out): [logits (C > 1), Δν (C · 6), rates (2)]
        lo = c if c > 1 else 0
        dnu = torch.zeros((1 + nb) * n, 6 * c, dtype=sm.dtype, device=sm.device)
        dnu = dnu.index_add(0, self.loop_target, sm[:, lo:lo + 6 * c]).view(1 + nb, n, 6 * c)
        rest = torch.zeros(n, lo + 2, dtype=sm.dtype, device=sm.device)  # a block's words have no logit or rate
        rest = rest.index_add(0, self.loop_word, torch.cat([sm[:, :lo], sm[:, lo + 6 * c:lo + 6 * c + 2]], 1))
        return torch.cat([dnu.transpose(1, 2).reshape((1 + nb) * 6 * c, n), rest.t()], 0).contiguous()

    def _tables(self) -> torch.Tensor:
        """:meth:`loop_matrix`, from the cache at inference (eval mode, and no gradient wanted for ``theta``),
        else built anew (what training differentiates)."""
        if not self.training and not (torch.is_grad_enabled() and self.theta.requires_grad):
            if torch.jit.is_scripting():
                if self.loop_cache.numel() > 0:
                    return self.loop_cache
            else:
                return self._cached_tables()
        return self.loop_matrix()

    @torch.jit.unused
    def _cached_tables(self) -> torch.Tensor:
        """The cache, rebuilt when a tensor :meth:`loop_matrix` reads was changed or replaced since it was made
        (under ``torch.export``/``torch.compile``, whose tensors have no storage, the matrix itself: part of the
        program)."""
        if torch.compiler.is_compiling():
            return self.loop_matrix()
        reads = (self.theta, self.centres, self.log_sigma, self.f_mean, self.f_scale, self.d_mean, self.d_scale,
                 self.z_mean, self.z_scale)
        stamp = tuple((t.data_ptr(), t._version, t.dtype) for t in reads)
        if stamp != self._cache_stamp or self.loop_cache.numel() == 0:
            with torch.no_grad():
                self.loop_cache = self.loop_matrix().detach()
            self._cache_stamp = stamp
        return self.loop_cache

    def __prepare_scriptable__(self) -> "TakagiSugenoModel":
        """Before ``torch.jit.script``: the cache filled for the current weights when in eval mode (the scripted
        module reads it at inference)."""
        if not self.training:
            self._cached_tables()
        return self

    def _head(self, p: torch.Tensor) -> torch.Tensor:
        """[1, p̄] (1 + param, batch)."""
        return torch.cat([torch.ones_like(p[:, :1]), (p - self.p_nominal) / self.p_half], 1).t()

    # --- the map, feature-major: every tensor of a step is (features, batch), so each gather copies whole rows --
    def _columns(self, x: torch.Tensor, am: torch.Tensor, head: torch.Tensor) -> torch.Tensor:
        """The vector every word is a product of (columns, batch): x (15, batch), ā (control, batch)."""
        ang = x[3:5]
        c = torch.cos(ang)
        f = torch.mm(self.strip_in, x[7:12:4])  # (strips, batch): the cross flow v + x_k r along the hull
        cf = torch.mm(self.strip_out, f * f.abs())  # (2, batch): mean of |f| f and of ξ |f| f
        s = torch.sin(ang)
        return torch.cat([head, x[3:15], am, x[6:12].abs(), am.abs(), s, c, s / c, cf], 0)

    def _words(self, cols: torch.Tensor) -> torch.Tensor:
        """(words, batch): each word the product of its four gathered columns."""
        return _products(cols, self.gather, self.n_words)

    def _mark(self, xs: torch.Tensor) -> torch.Tensor:
        """A vehicle state that is not finite or leaves the divergence box makes the vehicle NaN from then on:
        xs (batch, time, 15) -> the same."""
        veh = xs[..., :12]
        if not torch.jit.is_scripting():
            if torch.compiler.is_exporting():  # a program has no data-dependent branch: always the general case
                return self._marked(xs)
        # the common case in one pass over the states: the extremes of each state (NaN propagates through them)
        lo, hi = veh.amin((0, 1)), veh.amax((0, 1))
        if bool((torch.isfinite(lo) & torch.isfinite(hi) & (lo >= self.bound_low) & (hi <= self.bound_high)).all()):
            return xs
        return self._marked(xs)

    def _marked(self, xs: torch.Tensor) -> torch.Tensor:
        """:meth:`_mark`'s general case: every vehicle NaN from its first state outside the box or not finite."""
        veh = xs[..., :12]
        bad = ~torch.isfinite(veh).all(-1) | (veh < self.bound_low).any(-1) | (veh > self.bound_high).any(-1)
        bad = torch.cummax(bad.to(torch.int32), dim=1)[0] > 0  # (batch, time)
        veh = torch.where(bad.unsqueeze(-1), torch.full_like(veh, math.nan), veh)
        return torch.cat([veh, xs[..., 12:]], -1)

    @torch.jit.export
    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """(batch, 15): x0 as given when it has the actuator columns, else x0 with the actuators at sat(u0)."""
        return self.actuators.complete(x0, u0, p)

    @torch.jit.export
    def transition(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One step of Δτ without the divergence mark: x (batch, 12 or 15), the command u (batch, control) ->
        (batch, 15). The same operations as :meth:`rollout_unmarked`'s over one step (equal to it, to rounding),
        without its passes over all steps (what a closed loop calls every step)."""
        x = self.initial_state(x, u, p).t()  # (15, batch)
        dt = self.dt
        head = self._head(p)
        lim = self.actuators.limits(p).t()
        decay = self.actuators.decay(p, dt).t()
        const = _products(head, self.const_gather, self.n_const, self.const_factors)
        scale = head.index_select(0, self.block_rows).unbind(0)
        s = torch.clamp(u.t(), -lim, lim)  # (control, batch)
        a = x[12:15]
        a_next = torch.addcmul(s * (1.0 - decay), decay, a)
        am = torch.addcmul(s, a - s, self.actuators.mean_factor(p, dt).t())
        exo = _products(torch.cat([head, a, am, am.abs()], 0), self.vary_gather, self.n_vary, self.vary_factors)
        ang, nu = x[3:5], x[6:12]
        ang_next, nu_next, kept = self._advance(ang, nu, const, exo, scale, self._tables(), const[:1],
                                                self.increment_low.unsqueeze(1), self.increment_high.unsqueeze(1),
                                                self._grouped(x.shape[1], x, u, p))
        psi = x[5:6]
        psi_half = torch.add(psi, (torch.sin(ang[0:1]) * nu[4:5] + torch.cos(ang[0:1]) * nu[5:6]) / torch.cos(ang[1:2]),
                             alpha=0.5 * dt)
        sp, cp = torch.sin(psi_half), torch.cos(psi_half)
        fx, fy, fz = kept[1:2], kept[2:3], kept[3:4]
        pos = x[:3] + torch.cat([cp * fx - sp * fy, sp * fx + cp * fy, fz], 0)
        return torch.cat([pos, ang_next, psi + kept[0:1], nu_next, a_next], 0).t()

    def _grouped(self, b: int, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> bool:
        """Whether the loop's words may be multiplied in place without padding (:func:`_grouped_products`): a
        batch of at least ``_GROUPED_BATCH`` vehicles, no gradient wanted, not traced into a program."""
        if not torch.jit.is_scripting():
            if torch.compiler.is_compiling():
                return False
        if b < self.grouped_batch:
            return False
        if not torch.is_grad_enabled():
            return True
        return not (self.theta.requires_grad or self.centres.requires_grad or self.log_sigma.requires_grad
                    or x0.requires_grad or u.requires_grad or p.requires_grad)

    def _advance(self, ang: torch.Tensor, nu: torch.Tensor, const: torch.Tensor, exo: torch.Tensor,
                 scale: List[torch.Tensor], matrix: torch.Tensor, one: torch.Tensor, low: torch.Tensor,
                 high: torch.Tensor, grouped: bool) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One step of the loop over what feeds back: (φ, θ) (2, batch) and ν (6, batch), the constant and this
        step's exogenous columns, each block's p̄_i, the loop's matrix, ones (1, batch), the increment box (6, 1)
        -> ((φ, θ)(τ+1), ν(τ+1), Δτ [ψ̇, the level frame's velocity] at the midpoint (4, batch)). The two parts of
        the state are kept apart: joining and splitting them would cost two operations a step."""
        c, nb, dt, b = self.n_rules, self.n_blocks, self.dt, nu.shape[1]
        sin, cos = torch.sin(ang), torch.cos(ang)
        if self.cross_flow:
            f = torch.mm(self.strip_in, nu[1:6:4])  # (strips, batch): the cross flow v + x_k r along the hull
            cf = torch.mm(self.strip_out, f * f.abs())  # (2, batch): mean of |f| f and of ξ |f| f
            cols = torch.cat([const, exo, ang, nu, nu.abs(), sin, cos, sin / cos, cf], 0)
        else:  # the same columns without the last two, which no word reads
            cols = torch.cat([const, exo, ang, nu, nu.abs(), sin, cos, sin / cos], 0)
        if grouped:
            words = _grouped_products(cols, self.loop_gather_grouped, self.loop_prefix)
        else:
            words = _products(cols, self.loop_gather, self.n_loop, self.loop_factors)
        out = torch.mm(matrix, words).split(self.row_split)
        dnu = out[0]
        for j in range(nb):
            dnu = torch.addcmul(dnu, out[j + 1], scale[j])
        if c > 1:
            w = torch.softmax(out[nb + 1], 0)  # (rules, batch): w̄_c
            dnu = (w.unsqueeze(1) * dnu.view(c, 6, b)).sum(0)
        dnu = torch.clamp(dnu, low, high)
        ang_half = torch.add(ang, out[-1], alpha=0.5 * dt)  # φ, θ at the midpoint
        cos = torch.cos(ang_half)
        nu_mean = torch.add(nu, dnu, alpha=0.5)
        half = torch.cat([one, nu_mean, torch.sin(ang_half), cos, torch.reciprocal(cos)], 0)
        terms = _products(half, self.half_gather, self.n_half, self.half_factors)
        return torch.addmm(ang, self.rate_half, terms, alpha=dt), nu + dnu, torch.mm(self.kept_half, terms)

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One step of Δτ (module docstring), a diverged vehicle NaN: x (batch, 12 or 15), the command u
        (batch, control), p (batch, param) -> (batch, 15)."""
        return self._mark(self.transition(x, u, p).unsqueeze(1)).squeeze(1)

    def forward(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.step(x, u, p)

    @torch.jit.export
    def rollout_unmarked(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """:meth:`rollout` without the divergence mark (training windows): -> (batch, time + 1, 15).

        Three passes, feature-major ((features, batch) per step, so that every gather copies whole rows): the
        actuators and the exogenous columns for all steps; the loop over [φ, θ, ν]; ψ and the position for all
        steps (their increments, then running sums: the same additions, in the same order, as step by step)."""
        x = self.initial_state(x0, u[:, 0], p).t()  # (15, batch)
        b, n, dt = x.shape[1], u.shape[1], self.dt
        head = self._head(p)  # (1 + param, batch)
        lim = self.actuators.limits(p).t()
        decay = self.actuators.decay(p, dt).t()  # (control, batch)
        const = _products(head, self.const_gather, self.n_const, self.const_factors)  # (const, batch): 1, p̄ products
        scale = head.index_select(0, self.block_rows).unbind(0)  # each block's p̄_i (batch,)
        # the actuators: a(τ+1) = e^{−Δτ/T} a + (1 − e^{−Δτ/T}) s, s = sat(command)
        s = torch.clamp(u.permute(1, 2, 0), -lim, lim)  # (time, control, batch)
        a = x[12:15]
        acts = [a]
        for pull in (s * (1.0 - decay)).unbind(0):
            a = torch.addcmul(pull, decay, a)
            acts.append(a)
        act = torch.stack(acts, 0)  # (time + 1, control, batch)
        am = torch.addcmul(s, act[:-1] - s, self.actuators.mean_factor(p, dt).t())  # ā (time, control, batch)
        matrix = self._tables()
        low, high = self.increment_low.unsqueeze(1), self.increment_high.unsqueeze(1)
        # what feeds back: (φ, θ) (2, batch), ν (6, batch), contiguous as every step's (the loop's types stay the same)
        ang, nu = x[3:5].contiguous(), x[6:12].contiguous()
        angs, nus = [ang], [nu]
        kept: List[torch.Tensor] = []
        one = const[:1]
        grouped = self._grouped(b, x0, u, p)
        chunk = max(1, 16384 // b)  # steps whose exogenous columns are made at once (a temporary of ~1 MB)
        for start in range(0, n, chunk):
            k = min(chunk, n - start)
            am_k = am[start:start + k]
            base = torch.cat([head.unsqueeze(0).expand(k, head.shape[0], b), act[start:start + k], am_k, am_k.abs()],
                             1)
            vary = _products(base, self.vary_gather, self.n_vary, self.vary_factors)  # (k, vary, batch)
            for exo in vary.unbind(0):
                ang, nu, rest_k = self._advance(ang, nu, const, exo, scale, matrix, one, low, high, grouped)
                angs.append(ang)
                nus.append(nu)
                kept.append(rest_k)  # Δτ [ψ̇, the level frame's velocity] at the midpoint
        angs_all, nus_all = torch.stack(angs, 1), torch.stack(nus, 1)  # (2 and 6, time + 1, batch)
        rest = torch.stack(kept, 1)  # (4, time, batch)
        # ψ(τ+1) = ψ + Δτ ψ̇(η_½, ν̄), summed in step order; its predictor ψ_½ = ψ + (Δτ/2) ψ̇(η, ν(τ))
        psi = torch.cumsum(torch.cat([x[5:6].unsqueeze(1), rest[:1]], 1), 1)  # (1, time + 1, batch)
        phi, theta, q, r = angs_all[0, :-1], angs_all[1, :-1], nus_all[4, :-1], nus_all[5, :-1]
        psi_half = torch.add(psi[0, :-1], (torch.sin(phi) * q + torch.cos(phi) * r) / torch.cos(theta),
                             alpha=0.5 * dt)
        sp, cp = torch.sin(psi_half), torch.cos(psi_half)
        fx, fy, fz = rest[1], rest[2], rest[3]  # Δτ R_y(θ_½) R_x(φ_½) ν̄, turned by R_z(ψ_½)
        dpos = torch.stack([cp * fx - sp * fy, sp * fx + cp * fy, fz], 0)
        pos = torch.cumsum(torch.cat([x[:3].unsqueeze(1), dpos], 1), 1)  # (3, time + 1, batch)
        xs = torch.cat([pos, angs_all, psi, nus_all, act.permute(1, 0, 2)], 0)  # (15, time + 1, batch)
        return xs.permute(2, 1, 0)  # (batch, time + 1, 15)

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
        words = self._words(self._columns(x.t(), am.t(), self._head(p)))
        return words.index_select(0, self.regressor_rows).t()

    @torch.jit.export
    def premise_values(self, x: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """z (batch, premise) in physical units: x (batch, 15)."""
        xt = x.t()
        words = self._words(self._columns(xt, xt[12:15], self._head(p)))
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
