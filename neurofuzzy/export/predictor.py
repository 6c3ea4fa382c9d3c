"""The exported fuzzy predictor: a trained model of the controlled vehicle, its rollout, α-level tube and metadata.

The wrapped ``model`` is a **command model** (:mod:`neurofuzzy.export.command`; the physics-structured fuzzy model
:class:`neurofuzzy.tms.PhysicsFuzzyModel` of eq. 2): its controls u are the commands [δ_r, δ_s, n], the control of
eq. 1 that an autopilot or a planner issues, and its actuators (saturation, first-order lags) are inside it, their
positions its last states (``actuator_state_names``: for REMUS actual_delta_r, actual_delta_s, actual_n after the
12 vehicle states). A command held over a model step Δτ is what the model takes (the mean over the step where the
command changes within it). x0 may give the actuator states (all ``state_names``) or only the vehicle's (then the
actuators start at the first command, saturated: a vehicle trimmed on it); a step ``x`` always has them all
(:meth:`FuzzyPredictor.initial_state` makes one). A model without actuators (any ``step``/``rollout`` map) is
taken as it is (x0 gives every state; nothing saturates). The predictor adds

- ``alpha_tube(x0, u, alphas)``: the α-level tube of states for the fuzzy parameter vector p̃. For each level α the
  α-cut of p̃ is a box [p'_α, p''_α] (p'_α = p' + α(p0 − p'), p''_α = p'' − α(p'' − p0)); the model is rolled out
  from the box's points (its 2^n_p corners and centre, or a fixed Sobol set when n_p > 8) and the tube at α is
  the elementwise [min, max] over those rollouts and over the rollouts of every requested level above α (their
  boxes lie inside the α box, so they are valid points of it). By Zadeh's extension principle the α-cut of the
  fuzzy state x̃(τ) is the image of the α-cut box; the hull of sampled points is exact for maps monotone in each
  p_i and an inner approximation otherwise. Taking the higher levels' points in makes the tubes nested by
  construction: a higher α never gives a wider band.
- flags, never errors (a user may probe outside what the model knows):
  ``saturated(u, p)``: True where a command lies beyond its actuator's saturation (|δ| > δ_max, |n| > n_max; the
  model saturates it as the vehicle does). ``in_envelope(x, u, margin, p)``: True at each time where every state
  and command lies in the training envelope [lo − margin·w, hi + margin·w] (w = hi − lo, the range's width;
  ``margin`` a fraction of it, 0 by default, negative to shrink) and no command is saturated;
  ``envelope_violations(x, u, margin, p)`` says which of them leave it. x may hold every state or only the
  vehicle's (the actuator states then go unchecked). The ranges are the buffers ``state_lo/state_hi`` (state,)
  and ``control_lo/control_hi`` (control,), ±∞ when the predictor was built without an envelope
  (``has_envelope`` False: then only saturation flags). An infinite side has no width, so the margin moves neither
  side of a half-infinite range. NaN is never inside. x and u share (batch, time): for a rollout
  ``traj = rollout(x0, u, p)`` pass ``traj[:, :-1]`` and ``u`` (the state each command acts on).
  ``outside_support(p)`` / ``support_violations(p)``: a parameter vector outside the fuzzy support [p', p'']
  (where the model was identified).
- argument checks (:mod:`neurofuzzy.export.inputs`): dtype, shape, a batch or time length of 0, an empty
  ``alphas``, NaN or inf in x0, x, u or p each raise ``ValueError`` naming the argument; in the ``torch.export``
  program of one step, dtype, NaN/inf and a batch of 0 raise ``RuntimeError`` with such a line.
- metadata as attributes: ``state_names``, ``actuator_state_names``, ``control_names``, ``param_names``, ``p_dim``,
  ``dt`` (Δτ, s), ``fuzzy_lower/fuzzy_nominal/fuzzy_upper`` (the triangular specs ⟨p', p0, p''⟩),
  ``epsilon_level``, ``epsilon_star``, ``rules``, ``has_envelope``, ``format_version``, ``metadata_json``
  (everything above and more, as JSON text: ``"controls"`` says what u is, ``"actuators"`` the actuators' law and
  coefficients, ``"envelope"`` holds ``state_names``, ``state_lo``, ``state_hi``, ``control_names``,
  ``control_lo``, ``control_hi`` with an infinite bound written as null, or is null without an envelope).

Shape:
    forward = rollout: x0 (batch, state) or (batch, state − actuator), u (batch, time, control),
                       p (batch, param) -> (batch, time + 1, state)
    initial_state: x0 as for rollout, u0 (batch, control), p (batch, param) -> (batch, state)
    step:    x (batch, state), u (batch, control), p (batch, param) -> (batch, state)
    alpha_tube: x0 as for rollout, u (batch, time, control), alphas (alpha,)
                -> (lower, upper), each (batch, alpha, time + 1, state)
    saturated: u (batch, time, control), p (batch, param) -> (batch, time, control) bool
    in_envelope: x (batch, time, state or state − actuator), u (batch, time, control) -> (batch, time) bool
    envelope_violations: x, u as for in_envelope -> (batch, time, x's columns + control) bool
    outside_support: p (batch, param) -> (batch,) bool;  support_violations: -> (batch, param) bool
"""

import itertools
import json
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch
from torch import nn

from neurofuzzy.export.command import PlainModel, actuator_metadata, is_command_model
from neurofuzzy.export.files import FILE_KEYS
from neurofuzzy.export.inputs import check_batch, check_dtype, check_finite, shape_text

__all__ = ["FuzzyPredictor", "box_points", "alpha_cut_points", "nest_alpha_envelopes", "alpha_tube_inputs",
           "alpha_tube_of", "PREDICTOR_FORMAT_VERSION",
           "ENVELOPE_KEYS", "BUILT_IN_KEYS"]

#: 2: the controls are the commands and the state carries the actuators (1: actuator positions in, 12 states)
PREDICTOR_FORMAT_VERSION = 2
MAX_CORNER_PARAMS = 8  # 2^8 + 1 = 257 rollouts per α level; above that a fixed Sobol set of 257 points
ENVELOPE_KEYS = ("state_lo", "state_hi", "control_lo", "control_hi")
#: the metadata keys a predictor derives from its arguments and its model (every other key is ``extra_metadata``)
BUILT_IN_KEYS = ("format", "format_version", "state_names", "control_names", "param_names", "p_dim", "dt",
                 "epsilon_level", "epsilon_star", "rules", "dtype", "fuzzy", "envelope", "controls", "actuators")
FORMAT_NAME = "neurofuzzy-fuzzy-predictor"


def box_points(n_params: int, *, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Unit points s in [-1, 1]^n_p mapped onto an α-cut box: the centre, then the corners (or Sobol points).

    Shape: -> (points, param); row 0 is the centre (the nominal vector at every α).
    """
    if n_params == 0:
        return torch.zeros(1, 0, dtype=dtype)
    if n_params <= MAX_CORNER_PARAMS:
        corners = torch.tensor(list(itertools.product((-1.0, 1.0), repeat=n_params)), dtype=dtype)
    else:
        from scipy.stats import qmc

        unit = qmc.Sobol(d=n_params, scramble=True, seed=0).random(256)
        corners = torch.as_tensor(2.0 * unit - 1.0, dtype=dtype)
    return torch.cat([torch.zeros(1, n_params, dtype=dtype), corners], dim=0)


def alpha_cut_points(lower: torch.Tensor, nominal: torch.Tensor, upper: torch.Tensor, unit: torch.Tensor,
                     alphas: torch.Tensor) -> torch.Tensor:
    """Unit box points mapped onto each α-cut box [p'_α, p''_α] of triangular numbers ⟨p', p0, p''⟩ (a negative
    unit coordinate moves toward p'_α, a positive one toward p''_α): lower/nominal/upper (param,), unit
    (points, param), alphas (alpha,) -> (alpha, points, param)."""
    a = alphas.to(nominal.dtype).reshape(-1, 1, 1)  # (alpha, 1, 1)
    s = unit.unsqueeze(0)  # (1, points, param)
    down = (1.0 - a) * (nominal - lower)  # p0 − p'_α
    up = (1.0 - a) * (upper - nominal)  # p''_α − p0
    return nominal + torch.where(s < 0, s * down, s * up)


def nest_alpha_envelopes(lo: torch.Tensor, hi: torch.Tensor, alphas: torch.Tensor
                         ) -> Tuple[torch.Tensor, torch.Tensor]:
    """Make per-α envelopes nested (a lower α's band contains every higher α's), as α-cuts are: lo/hi
    (batch, alpha, ...) with the α axis in the order of ``alphas``; the running min/max from the highest α down."""
    order = torch.argsort(alphas, descending=True)  # highest α first
    inverse = torch.argsort(order)
    lo = torch.cummin(lo.index_select(1, order), dim=1).values.index_select(1, inverse)
    hi = torch.cummax(hi.index_select(1, order), dim=1).values.index_select(1, inverse)
    return lo, hi


def alpha_tube_inputs(pts: torch.Tensor, x0: torch.Tensor, u: torch.Tensor
                      ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The rollout inputs of an α-tube, every vehicle at every point: pts (alpha, points, param), x0 (batch,
    state), u (batch, time, control) -> x0, u, p of (batch · alpha · points) rows, batch-major."""
    n_a, n_s, n_p = pts.shape[0], pts.shape[1], pts.shape[2]
    b, t = x0.shape[0], u.shape[1]
    p = pts.reshape(1, n_a * n_s, n_p).expand(b, n_a * n_s, n_p).reshape(b * n_a * n_s, n_p)
    xb = x0.unsqueeze(1).expand(b, n_a * n_s, x0.shape[1]).reshape(b * n_a * n_s, -1)
    ub = u.unsqueeze(1).expand(b, n_a * n_s, t, u.shape[2]).reshape(b * n_a * n_s, t, -1)
    return xb, ub, p


def alpha_tube_of(traj: torch.Tensor, batch: int, pts: torch.Tensor, alphas: torch.Tensor
                  ) -> Tuple[torch.Tensor, torch.Tensor]:
    """The nested α-level envelopes of the rollouts ``traj`` (batch · alpha · points, time + 1, state) of
    :func:`alpha_tube_inputs`: -> (lower, upper), each (batch, alpha, time + 1, state)."""
    traj = traj.reshape(batch, pts.shape[0], pts.shape[1], traj.shape[1], traj.shape[2])
    return nest_alpha_envelopes(traj.amin(dim=2), traj.amax(dim=2), alphas)


def _outside_range(v: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor, margin: float) -> torch.Tensor:
    """True where v leaves [lo − margin·w, hi + margin·w], w = hi − lo (0 where a side is infinite, so that
    ±∞ stays ±∞ and 0·∞ never makes a NaN); NaN is outside. v (..., n), lo/hi (n,) -> (..., n) bool."""
    w = hi - lo
    w = torch.where(torch.isfinite(w), w, torch.zeros_like(w))
    return ~((v >= lo - margin * w) & (v <= hi + margin * w))


def _envelope_tensors(envelope: Optional[Dict[str, Sequence[float]]], n_x: int, n_u: int, dtype: torch.dtype
                      ) -> Dict[str, torch.Tensor]:
    """The four envelope vectors (±∞ for None), checked: exactly ENVELOPE_KEYS, right lengths, lo <= hi, no NaN."""
    if envelope is None:
        inf = math.inf
        return {"state_lo": torch.full((n_x,), -inf, dtype=dtype), "state_hi": torch.full((n_x,), inf, dtype=dtype),
                "control_lo": torch.full((n_u,), -inf, dtype=dtype),
                "control_hi": torch.full((n_u,), inf, dtype=dtype)}
    from neurofuzzy.utils.validate import exact_names as check_exact_names

    check_exact_names(envelope, ENVELOPE_KEYS, "envelope", noun="the keys ")
    out = {k: torch.as_tensor(envelope[k], dtype=dtype).reshape(-1) for k in ENVELOPE_KEYS}
    for side, n, what in (("state", n_x, "states"), ("control", n_u, "controls")):
        lo, hi = out[f"{side}_lo"], out[f"{side}_hi"]
        if lo.shape != (n,) or hi.shape != (n,):
            raise ValueError(f"envelope {side}_lo/{side}_hi must each have {n} entries (one per {what[:-1]}), "
                             f"got {lo.numel()} and {hi.numel()}")
        if bool(torch.isnan(lo).any() | torch.isnan(hi).any()):
            raise ValueError(f"envelope {side}_lo/{side}_hi contain NaN; use -inf/inf for an unbounded side")
        bad = torch.nonzero(lo > hi).reshape(-1).tolist()
        if bad:
            raise ValueError(f"envelope {side}_lo exceeds {side}_hi for {what} at indices {bad}; need lo <= hi")
    return out


def _json_bounds(v: torch.Tensor) -> List[Optional[float]]:
    """A bound vector as JSON-safe floats, an infinite entry as None (JSON has no infinity)."""
    return [float(a) if math.isfinite(float(a)) else None for a in v.tolist()]



def controls_text(control_names: Sequence[str], actuator_states: Sequence[str], n_states: int, dt: float) -> str:
    """The metadata's ``"controls"``: what u is, where the actuators are, what x0 may give."""
    names = ", ".join(control_names)
    held = (f"held over each model step of {dt:g} s (their mean over the step where they change within it)")
    if not actuator_states:
        return f"the model's controls [{names}], {held}; x0 gives all {n_states} states"
    n_vehicle = n_states - len(actuator_states)
    units = " (rad, rad, rpm)" if list(control_names) == ["delta_r", "delta_s", "n"] else ""
    return (f"the commands [{names}]{units}: the control u of eq. 1 that an autopilot or a "
            f"planner issues, {held}. The actuators are inside the model (see \"actuators\": each command is "
            f"saturated as the vehicle saturates it, then follows a first-order lag); their positions are the "
            f"states {', '.join(actuator_states)}. x0 with {n_states} columns gives them; x0 with {n_vehicle} "
            f"columns (the vehicle states) starts them at the first command, saturated (a vehicle trimmed on it); "
            f"step(x, u, p) takes all {n_states} (initial_state(x0, u0, p) makes them). A command beyond its "
            f"saturation is flagged by saturated(u, p) and in_envelope(x, u, margin, p)")


class FuzzyPredictor(nn.Module):
    """A trained model of the controlled vehicle with its fuzzy parameter specs and metadata (see the module
    docstring)."""

    state_names: List[str]
    actuator_state_names: List[str]
    control_names: List[str]
    param_names: List[str]
    p_dim: int
    n_actuators: int
    dt: float
    epsilon_level: float
    epsilon_star: float
    rules: int
    has_envelope: bool
    format_version: int
    metadata_json: str

    def __init__(self, model: nn.Module, *, fuzzy_lower: Sequence[float], fuzzy_nominal: Sequence[float],
                 fuzzy_upper: Sequence[float], state_names: Sequence[str], control_names: Sequence[str],
                 param_names: Sequence[str], dt: float, epsilon_level: float, epsilon_star: float, rules: int,
                 extra_metadata: Optional[Dict[str, Any]] = None,
                 envelope: Optional[Dict[str, Sequence[float]]] = None) -> None:
        super().__init__()
        dtype = next((b for b in model.buffers() if b.is_floating_point()), torch.zeros((), dtype=torch.float64)).dtype
        lower, nominal, upper = (torch.as_tensor(v, dtype=dtype).reshape(-1)
                                 for v in (fuzzy_lower, fuzzy_nominal, fuzzy_upper))
        n_p = len(param_names)
        if not (lower.shape == nominal.shape == upper.shape == (n_p,)):
            raise ValueError(f"fuzzy specs must each have {n_p} entries (one per parameter {list(param_names)})")
        if bool((lower > nominal).any()) or bool((nominal > upper).any()):
            raise ValueError("fuzzy specs must satisfy p' <= p0 <= p'' for every parameter")
        clash = sorted(set(extra_metadata or {}) & set(BUILT_IN_KEYS + FILE_KEYS))
        if clash:
            raise ValueError(f"extra_metadata may not set {', '.join(clash)}: the predictor derives them from its "
                             "arguments and its model (or the file writer adds them)")
        commands = is_command_model(model)
        n_x, n_u = len(state_names), len(control_names)
        if commands and int(getattr(model, "n_states", n_x)) != n_x:
            raise ValueError(f"the model carries {model.n_states} states but {n_x} state_names were given "
                             f"({list(state_names)}); name the vehicle states, then the actuator states")
        self.model = model if commands else PlainModel(model, n_u, dtype)
        self.register_buffer("fuzzy_lower", lower)
        self.register_buffer("fuzzy_nominal", nominal)
        self.register_buffer("fuzzy_upper", upper)
        self.register_buffer("unit_points", box_points(n_p, dtype=dtype))  # (points, param)
        bounds = _envelope_tensors(envelope, n_x, n_u, dtype)
        for key in ENVELOPE_KEYS:
            self.register_buffer(key, bounds[key])  # (state,) or (control,)
        self.has_envelope = envelope is not None
        self.state_names = [str(s) for s in state_names]
        self.n_actuators = n_u if commands else 0  # one position per command, the last states
        self.actuator_state_names = self.state_names[n_x - self.n_actuators:] if commands else []
        self.control_names = [str(s) for s in control_names]
        self.param_names = [str(s) for s in param_names]
        self.p_dim = n_p
        self.dt = float(dt)
        self.epsilon_level = float(epsilon_level)
        self.epsilon_star = float(epsilon_star)
        self.rules = int(rules)
        self.format_version = PREDICTOR_FORMAT_VERSION
        meta = {
            "format": FORMAT_NAME, "format_version": PREDICTOR_FORMAT_VERSION,
            "state_names": self.state_names, "control_names": self.control_names, "param_names": self.param_names,
            "p_dim": n_p, "dt": self.dt, "epsilon_level": self.epsilon_level, "epsilon_star": self.epsilon_star,
            "rules": self.rules, "dtype": str(dtype).replace("torch.", ""),
            "fuzzy": {name: [float(a), float(b), float(c)]
                      for name, a, b, c in zip(self.param_names, lower, nominal, upper)},
            "envelope": None if envelope is None else dict(
                {k: _json_bounds(bounds[k]) for k in ENVELOPE_KEYS},
                state_names=self.state_names, control_names=self.control_names),
            "controls": controls_text(self.control_names, self.actuator_state_names, n_x, self.dt),
            "actuators": actuator_metadata(model, self.control_names, self.state_names),
        }
        meta.update(extra_metadata or {})
        self.metadata_json = json.dumps(meta, sort_keys=True)

    # ------------------------------------------------------------------ metadata (Python only, not scripted)
    def metadata(self) -> Dict[str, Any]:
        """Everything the predictor's files say about it, as a plain JSON-able dict (``metadata_json`` parsed)."""
        return json.loads(self.metadata_json)

    @classmethod
    def from_metadata(cls, model: nn.Module, metadata: Dict[str, Any]) -> "FuzzyPredictor":
        """The predictor of ``model`` described by ``metadata`` (a :meth:`metadata` dict, or a file's metadata from
        :func:`neurofuzzy.export.load_predictor`: its ``export_method``/``export_horizon`` describe the file and
        are dropped). Every other key is reproduced: ``from_metadata(m, d).metadata() == d`` less those."""
        if not isinstance(metadata, dict) or metadata.get("format") != FORMAT_NAME:
            raise ValueError(f"not a fuzzy predictor's metadata (format {metadata.get('format')!r} is not "
                             f"{FORMAT_NAME!r})" if isinstance(metadata, dict) else
                             f"metadata must be a dict, got {type(metadata).__name__}")
        if metadata.get("format_version") != PREDICTOR_FORMAT_VERSION:
            raise ValueError(f"predictor metadata format_version {metadata.get('format_version')!r}; this neurofuzzy "
                             f"reads {PREDICTOR_FORMAT_VERSION} (version 1 took the actuator positions, not the "
                             "commands: such a model cannot be re-exported; run the pipeline again)")
        missing = [k for k in BUILT_IN_KEYS if k not in metadata]
        if missing:
            raise ValueError(f"predictor metadata lacks {', '.join(missing)}")
        names, fz = list(metadata["param_names"]), metadata["fuzzy"]
        if sorted(fz) != sorted(names):
            raise ValueError(f"predictor metadata: fuzzy specs for {sorted(fz)} but param_names {names}")
        env = metadata["envelope"]
        envelope = None if env is None else {
            k: [(-math.inf if k.endswith("_lo") else math.inf) if v is None else float(v) for v in env[k]]
            for k in ENVELOPE_KEYS}
        pred = cls(model, fuzzy_lower=[fz[n][0] for n in names], fuzzy_nominal=[fz[n][1] for n in names],
                   fuzzy_upper=[fz[n][2] for n in names], state_names=metadata["state_names"],
                   control_names=metadata["control_names"], param_names=names, dt=metadata["dt"],
                   epsilon_level=metadata["epsilon_level"], epsilon_star=metadata["epsilon_star"],
                   rules=metadata["rules"], envelope=envelope,
                   extra_metadata={k: v for k, v in metadata.items() if k not in BUILT_IN_KEYS + FILE_KEYS})
        own = pred.metadata()
        if own["dtype"] != metadata["dtype"]:
            raise ValueError(f"the model is {own['dtype']} but the metadata says {metadata['dtype']}; "
                             f"cast the model (.to(torch.{metadata['dtype']})) first")
        for key in ("actuators", "controls"):
            if own[key] != metadata[key]:
                raise ValueError(f"predictor metadata: its {key!r} differ from the model's ({metadata[key]!r} "
                                 f"against {own[key]!r}); give the model these metadata were written for")
        return pred

    def program_inputs(self, method: str, horizon: int, batch: int = 2) -> Tuple[torch.Tensor, ...]:
        """Example (x, u, p) for ``torch.export`` of ``step`` (``method="step"``) or of a ``horizon``-step rollout
        (:func:`neurofuzzy.export.save_program`): batch ``batch``, the nominal p0, every state (the actuators
        included), a vehicle moving at 1 m/s when there is a state ``u`` (a resting vehicle is a poor example for
        data-dependent code paths)."""
        dtype = self.fuzzy_nominal.dtype
        x = torch.zeros(batch, len(self.state_names), dtype=dtype)
        if "u" in self.state_names:
            x[:, self.state_names.index("u")] = 1.0
        n_u = len(self.control_names)
        u = torch.zeros(batch, n_u, dtype=dtype) if method == "step" else torch.zeros(batch, horizon, n_u, dtype=dtype)
        return x, u, self.fuzzy_nominal.expand(batch, self.p_dim).clone()

    # ------------------------------------------------------------------ argument checks (scripted)
    def _check_state(self, x: torch.Tensor, name: str, vehicle_only: bool) -> None:
        """x (batch, state) [or (batch, state − actuator) when ``vehicle_only`` is allowed], finite, dtype."""
        n_x = self.state_lo.shape[0]
        n_v = n_x - self.n_actuators
        given = x.shape[1] if x.dim() == 2 else -1
        if given != n_x and not (vehicle_only and self.n_actuators > 0 and given == n_v):
            states = "[" + ", ".join(self.state_names) + "]"
            if self.n_actuators == 0:
                raise ValueError(name + " must have shape (batch, " + str(n_x) + "), one row of the states "
                                 + states + " per vehicle; got " + shape_text(x))
            if vehicle_only:
                raise ValueError(name + " must have shape (batch, " + str(n_v) + "), the vehicle states ["
                                 + ", ".join(self.state_names[:n_v]) + "] (the actuators then start at the first "
                                 "command, saturated), or (batch, " + str(n_x) + ") with the actuator states ["
                                 + ", ".join(self.actuator_state_names) + "]; got " + shape_text(x))
            hint = ""
            if given == n_v:
                hint = ": without the actuator states the model carries; call initial_state(x0, u0, p) first " \
                       "(rollout does it itself)"
            raise ValueError(name + " must have shape (batch, " + str(n_x) + "), one row of the states " + states
                             + " per vehicle; got " + shape_text(x) + hint)
        check_batch(x, name)
        check_dtype(x, self.fuzzy_nominal.dtype, name)
        check_finite(x, name, "state", self.state_names)

    def _check_controls(self, u: torch.Tensor, x: torch.Tensor, over_time: bool, name: str = "u") -> None:
        n_u = self.control_lo.shape[0]
        want = "(batch, time, " if over_time else "(batch, "
        if u.dim() != (3 if over_time else 2) or u.shape[-1] != n_u:
            raise ValueError(name + " must have shape " + want + str(n_u) + "), the controls ["
                             + ", ".join(self.control_names) + "]; got " + shape_text(u))
        if u.shape[0] != x.shape[0]:
            raise ValueError(name + " has batch size " + str(u.shape[0]) + " but x has " + str(x.shape[0])
                             + "; give one control sequence per vehicle")
        if over_time and u.shape[1] == 0:
            raise ValueError(name + " has a time length of 0 steps; give at least one control per vehicle, "
                             + name + " (batch, time >= 1, " + str(n_u) + ")")
        check_dtype(u, self.fuzzy_nominal.dtype, name)
        check_finite(u, name, "control", self.control_names)

    def _check_params(self, p: torch.Tensor, x: torch.Tensor) -> None:
        if p.dim() != 2 or p.shape[1] != self.p_dim:
            raise ValueError("p must have shape (batch, " + str(self.p_dim) + "), one row of the parameters ["
                             + ", ".join(self.param_names) + "] per vehicle; got " + shape_text(p)
                             + " (it is not broadcast; the nominal is fuzzy_nominal.expand(batch, "
                             + str(self.p_dim) + "))")
        if p.shape[0] != x.shape[0]:
            raise ValueError("p has batch size " + str(p.shape[0]) + " but x has " + str(x.shape[0])
                             + "; give one parameter row per vehicle")
        check_dtype(p, self.fuzzy_nominal.dtype, "p")
        check_finite(p, "p", "parameter", self.param_names)

    def _check_alpha(self, alpha: float) -> None:
        if not (alpha >= 0.0 and alpha <= 1.0):
            raise ValueError("alpha must lie in [0, 1] (1: the nominal p0, 0: the support), got " + str(alpha))

    def _check_alphas(self, alphas: torch.Tensor) -> None:
        if alphas.dim() != 1:
            raise ValueError("alphas must have shape (alpha,), got " + shape_text(alphas))
        if alphas.shape[0] == 0:
            raise ValueError("alphas is empty; give at least one level in [0, 1], e.g. torch.tensor([0.0, 0.5, 1.0])")
        outside = ~((alphas >= 0.0) & (alphas <= 1.0))  # NaN too
        if bool(outside.any()):
            raise ValueError("alphas must lie in [0, 1] (1: the nominal p0, 0: the support), got "
                             + str(float(alphas[outside][0])))

    def _params_or_nominal(self, p: Optional[torch.Tensor], batch: int) -> torch.Tensor:
        if p is None:
            return self.fuzzy_nominal.expand(batch, self.p_dim)
        if p.dim() != 2 or p.shape[1] != self.p_dim or p.shape[0] != batch:
            raise ValueError("p must have shape (" + str(batch) + ", " + str(self.p_dim) + "), one row of the "
                             "parameters [" + ", ".join(self.param_names) + "] per vehicle; got " + shape_text(p))
        return p

    # ------------------------------------------------------------------ the model (scripted)
    def forward(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.rollout(x0, u, p)

    @torch.jit.export
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """x0 (batch, state) or (batch, state − actuator), u (batch, time, control) the commands, p (batch, param)
        -> (batch, time + 1, state), the actuator states included."""
        self._check_state(x0, "x0", True)
        self._check_controls(u, x0, True)
        self._check_params(p, x0)
        return self.model.rollout(x0, u, p)

    @torch.jit.export
    def initial_state(self, x0: torch.Tensor, u0: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """The state a rollout starts from: x0 as given when it has every state, else the vehicle states with the
        actuators at the first command u0, saturated: x0 (batch, state or state − actuator), u0 (batch, control)
        -> (batch, state)."""
        self._check_state(x0, "x0", True)
        self._check_controls(u0, x0, False, "u0")
        self._check_params(p, x0)
        return self.model.initial_state(x0, u0, p)

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One model step Δτ, the command u held: x (batch, state), u (batch, control), p (batch, param) ->
        (batch, state)."""
        self._check_state(x, "x", False)
        self._check_controls(u, x, False)
        self._check_params(p, x)
        return self.model.step(x, u, p)

    @torch.jit.export
    def actuator_limits(self, p: torch.Tensor) -> torch.Tensor:
        """Each command's saturation, |u_j| <= limit_j (inf without actuators): p (batch, param) ->
        (batch, control)."""
        self._check_params(p, p)
        return self.model.actuators.limits(p)

    @torch.jit.export
    def alpha_cut(self, alpha: float) -> Tuple[torch.Tensor, torch.Tensor]:
        """The α-cut box [p'_α, p''_α] of the fuzzy parameter vector (α in [0, 1]): two (param,) tensors."""
        self._check_alpha(alpha)
        lo = self.fuzzy_lower + alpha * (self.fuzzy_nominal - self.fuzzy_lower)
        hi = self.fuzzy_upper - alpha * (self.fuzzy_upper - self.fuzzy_nominal)
        return lo, hi

    @torch.jit.export
    def alpha_points(self, alphas: torch.Tensor) -> torch.Tensor:
        """Parameter vectors on each α-cut box: alphas (alpha,) in [0, 1] -> (alpha, points, param)."""
        self._check_alphas(alphas)
        return alpha_cut_points(self.fuzzy_lower, self.fuzzy_nominal, self.fuzzy_upper, self.unit_points, alphas)

    @torch.jit.export
    def alpha_tube(self, x0: torch.Tensor, u: torch.Tensor, alphas: torch.Tensor
                   ) -> Tuple[torch.Tensor, torch.Tensor]:
        """α-level tube: x0 (batch, state) or (batch, state − actuator), u (batch, time, control), alphas (alpha,)
        in [0, 1] -> (lower, upper), each (batch, alpha, time + 1, state)."""
        self._check_state(x0, "x0", True)
        self._check_controls(u, x0, True)
        pts = self.alpha_points(alphas)  # (alpha, points, param)
        xb, ub, p = alpha_tube_inputs(pts, x0, u)
        # each point's own actuators; (batch, alpha, time + 1, state) each
        return alpha_tube_of(self.model.rollout(xb, ub, p), x0.shape[0], pts, alphas)

    # ------------------------------------------------------------------ flags (scripted)
    @torch.jit.export
    def saturated(self, u: torch.Tensor, p: Optional[torch.Tensor] = None) -> torch.Tensor:
        """True where a command lies beyond its actuator's saturation (the model saturates it as the vehicle
        does): u (batch, time, control), p (batch, param) the vehicles' parameters (the limits when one of them
        is fuzzy; default p0) -> (batch, time, control) bool. NaN counts as beyond."""
        if u.dim() != 3 or u.shape[2] != self.control_lo.shape[0]:
            raise ValueError("saturated: u must have shape (batch, time, " + str(self.control_lo.shape[0])
                             + "), the commands [" + ", ".join(self.control_names) + "]; got " + shape_text(u))
        lim = self.model.actuators.limits(self._params_or_nominal(p, u.shape[0])).to(u.dtype)  # (batch, control)
        return ~(u.abs() <= lim.unsqueeze(1))

    @torch.jit.export
    def envelope_violations(self, x: torch.Tensor, u: torch.Tensor, margin: float = 0.0,
                            p: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Which states and commands leave the training envelope (widened by ``margin`` of each range's width) and
        which commands lie beyond their saturation (whatever the margin): x (batch, time, state) or (batch, time,
        state − actuator), u (batch, time, control), p (batch, param) for the saturation limits (default p0) ->
        (batch, time, x's columns + control) bool, the states first in ``state_names`` order, then the commands
        in ``control_names`` order."""
        if x.dim() != 3 or u.dim() != 3 or x.shape[0] != u.shape[0] or x.shape[1] != u.shape[1]:
            raise ValueError("envelope: x (batch, time, state) and u (batch, time, control) must share batch and "
                             "time; for a rollout pass traj[:, :-1] and u")
        n_x = self.state_lo.shape[0]
        if (x.shape[2] != n_x and x.shape[2] != n_x - self.n_actuators) or u.shape[2] != self.control_lo.shape[0]:
            vehicle = ""
            if self.n_actuators > 0:
                vehicle = " (or " + str(n_x - self.n_actuators) + ", the vehicle states without the actuators)"
            raise ValueError("envelope: x must have the predictor's " + str(n_x) + " states last" + vehicle
                             + " and u its " + str(self.control_lo.shape[0]) + " controls; got " + shape_text(x)
                             + " and " + shape_text(u))
        k = x.shape[2]
        controls = _outside_range(u, self.control_lo, self.control_hi, margin) | self.saturated(u, p)
        return torch.cat([_outside_range(x, self.state_lo[:k], self.state_hi[:k], margin), controls], dim=-1)

    @torch.jit.export
    def in_envelope(self, x: torch.Tensor, u: torch.Tensor, margin: float = 0.0,
                    p: Optional[torch.Tensor] = None) -> torch.Tensor:
        """True where every state and command lies in the training envelope and no command is saturated (see
        the module docstring): x (batch, time, state or state − actuator), u (batch, time, control) ->
        (batch, time) bool."""
        return ~self.envelope_violations(x, u, margin, p).any(dim=-1)

    @torch.jit.export
    def support_violations(self, p: torch.Tensor) -> torch.Tensor:
        """Which parameters lie outside the fuzzy support [p', p''] (where the model was identified; the model
        still computes there, on what it learned inside): p (batch, param) -> (batch, param) bool; NaN is
        outside."""
        if p.dim() != 2 or p.shape[1] != self.p_dim:
            raise ValueError("p must have shape (batch, " + str(self.p_dim) + "), one row of the parameters ["
                             + ", ".join(self.param_names) + "] per vehicle; got " + shape_text(p))
        return ~((p >= self.fuzzy_lower) & (p <= self.fuzzy_upper))

    @torch.jit.export
    def outside_support(self, p: torch.Tensor) -> torch.Tensor:
        """True for a parameter vector with any parameter outside the fuzzy support: p (batch, param) -> (batch,)
        bool."""
        return self.support_violations(p).any(dim=-1)
