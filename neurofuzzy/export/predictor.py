"""The exported fuzzy predictor: a trained one-step model, its rollout, its α-level tube and its metadata.

The wrapped ``model`` is any TorchScript-able module with ``step(x, u, p)`` and ``rollout(x0, u, p)`` (the dynamic
fuzzy model of eq. 2, :class:`neurofuzzy.tms.FuzzyDynamicModel`). The predictor adds

- ``alpha_tube(x0, u, alphas)``: the α-level tube of states for the fuzzy parameter vector p̃. For each level α the
  α-cut of p̃ is a box [p'_α, p''_α] (p'_α = p' + α(p0 − p'), p''_α = p'' − α(p'' − p0)); the model is rolled out
  from the box's points (its 2^n_p corners and centre, or a fixed Sobol set when n_p > 8) and the tube at α is
  the elementwise [min, max] over those rollouts and over the rollouts of every requested level above α (their
  boxes lie inside the α box, so they are valid points of it). By Zadeh's extension principle the α-cut of the
  fuzzy state x̃(τ) is the image of the α-cut box; the hull of sampled points is exact for maps monotone in each
  p_i and an inner approximation otherwise. Taking the higher levels' points in makes the tubes nested by
  construction: a higher α never gives a wider band.
- the training envelope: ``in_envelope(x, u, margin)`` is True at each time where every state and control lies in
  its range [lo − margin·w, hi + margin·w] (w = hi − lo, the range's width; ``margin`` is a fraction of it, 0 by
  default, negative to shrink) and ``envelope_violations(x, u, margin)`` says which of them leave it. The ranges are
  the buffers ``state_lo/state_hi`` (state,) and ``control_lo/control_hi`` (control,), ±∞ when the predictor was
  built without an envelope (``has_envelope`` False: everything is inside). An infinite side has no width, so
  the margin moves neither side of a half-infinite range. NaN is never inside. x and u share (batch, time): for
  a rollout ``traj = rollout(x0, u, p)`` pass ``traj[:, :-1]`` and ``u`` (the state each control acts on).
- metadata as attributes: ``state_names``, ``control_names``, ``param_names``, ``p_dim``, ``dt`` (Δτ, s),
  ``fuzzy_lower/fuzzy_nominal/fuzzy_upper`` (the triangular specs ⟨p', p0, p''⟩), ``epsilon_level``,
  ``epsilon_star``, ``rules``, ``has_envelope``, ``format_version``, ``metadata_json`` (everything above and more,
  as JSON text; ``"envelope"`` holds ``state_names``, ``state_lo``, ``state_hi``, ``control_names``,
  ``control_lo``, ``control_hi`` with an infinite bound written as null, or is null without an envelope).

Shape:
    forward = rollout: x0 (batch, state), u (batch, time, control), p (batch, param) -> (batch, time + 1, state)
    step:    x (batch, state), u (batch, control), p (batch, param) -> (batch, state)
    alpha_tube: x0 (batch, state), u (batch, time, control), alphas (alpha,)
                -> (lower, upper), each (batch, alpha, time + 1, state)
    in_envelope: x (batch, time, state), u (batch, time, control) -> (batch, time) bool
    envelope_violations: x (batch, time, state), u (batch, time, control) -> (batch, time, state + control) bool
"""



import itertools
import json
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch
from torch import nn

from neurofuzzy.export.files import FILE_KEYS

__all__ = ["FuzzyPredictor", "box_points", "alpha_cut_points", "nest_alpha_envelopes", "PREDICTOR_FORMAT_VERSION",
           "ENVELOPE_KEYS", "BUILT_IN_KEYS"]

PREDICTOR_FORMAT_VERSION = 1
MAX_CORNER_PARAMS = 8  # 2^8 + 1 = 257 rollouts per α level; above that a fixed Sobol set of 257 points
ENVELOPE_KEYS = ("state_lo", "state_hi", "control_lo", "control_hi")
#: the metadata keys a predictor derives from its arguments (every other key is ``extra_metadata``)
BUILT_IN_KEYS = ("format", "format_version", "state_names", "control_names", "param_names", "p_dim", "dt",
                 "epsilon_level", "epsilon_star", "rules", "dtype", "fuzzy", "envelope")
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


def _dtype_name(d: torch.dtype) -> str:
    """A dtype's short name ("float32"), TorchScript-compatible."""
    if d == torch.float32:
        return "float32"
    if d == torch.float64:
        return "float64"
    if d == torch.float16:
        return "float16"
    if d == torch.bfloat16:
        return "bfloat16"
    if d == torch.int64:
        return "int64"
    if d == torch.int32:
        return "int32"
    if d == torch.bool:
        return "bool"
    return "a non-float dtype"


def _cast_hint(d: torch.dtype) -> str:
    if d == torch.float32:
        return ".float()"
    if d == torch.float64:
        return ".double()"
    return ".to(" + _dtype_name(d) + ")"


def _shape(t: torch.Tensor) -> str:
    return "(" + ", ".join([str(n) for n in t.shape]) + ")"


class FuzzyPredictor(nn.Module):
    """A trained dynamic fuzzy model with its fuzzy parameter specs and metadata (see the module docstring)."""

    state_names: List[str]
    control_names: List[str]
    param_names: List[str]
    p_dim: int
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
                             "arguments (or the file writer adds them)")
        self.model = model
        self.register_buffer("fuzzy_lower", lower)
        self.register_buffer("fuzzy_nominal", nominal)
        self.register_buffer("fuzzy_upper", upper)
        self.register_buffer("unit_points", box_points(n_p, dtype=dtype))  # (points, param)
        bounds = _envelope_tensors(envelope, len(state_names), len(control_names), dtype)
        for key in ENVELOPE_KEYS:
            self.register_buffer(key, bounds[key])  # (state,) or (control,)
        self.has_envelope = envelope is not None
        self.state_names = [str(s) for s in state_names]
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
                             f"reads {PREDICTOR_FORMAT_VERSION}")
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
        if pred.metadata()["dtype"] != metadata["dtype"]:
            raise ValueError(f"the model is {pred.metadata()['dtype']} but the metadata says {metadata['dtype']}; "
                             f"cast the model (.to(torch.{metadata['dtype']})) first")
        return pred

    def program_inputs(self, method: str, horizon: int, batch: int = 2) -> Tuple[torch.Tensor, ...]:
        """Example (x, u, p) for ``torch.export`` of ``step`` (``method="step"``) or of a ``horizon``-step rollout
        (:func:`neurofuzzy.export.save_program`): batch ``batch``, the nominal p0, a vehicle moving at 1 m/s when
        there is a state ``u`` (a resting vehicle is a poor example for data-dependent code paths)."""
        dtype = self.fuzzy_nominal.dtype
        x = torch.zeros(batch, len(self.state_names), dtype=dtype)
        if "u" in self.state_names:
            x[:, self.state_names.index("u")] = 1.0
        n_u = len(self.control_names)
        u = torch.zeros(batch, n_u, dtype=dtype) if method == "step" else torch.zeros(batch, horizon, n_u, dtype=dtype)
        return x, u, self.fuzzy_nominal.expand(batch, self.p_dim).clone()

    # ------------------------------------------------------------------ argument checks (scripted)
    def _check_dtype(self, t: torch.Tensor, name: str) -> None:
        want = self.fuzzy_nominal.dtype
        if not torch.jit.is_scripting():
            if torch.compiler.is_exporting():  # a program specialises on dtypes: keep the check as a graph op
                torch.ops.aten._assert_tensor_metadata.default(t, dtype=want)  # "Tensor dtype mismatch!"
        if t.dtype != want:
            raise ValueError(name + ": expected " + _dtype_name(want) + " (the predictor's dtype), got "
                             + _dtype_name(t.dtype) + "; call " + name + _cast_hint(want))

    def _check_state(self, x: torch.Tensor, name: str) -> None:
        n_x = self.state_lo.shape[0]
        if x.dim() != 2 or x.shape[1] != n_x:
            raise ValueError(name + " must have shape (batch, " + str(n_x) + "), one row of the states ["
                             + ", ".join(self.state_names) + "] per vehicle; got " + _shape(x))
        self._check_dtype(x, name)

    def _check_controls(self, u: torch.Tensor, x: torch.Tensor, over_time: bool) -> None:
        n_u = self.control_lo.shape[0]
        want = "(batch, time, " if over_time else "(batch, "
        if u.dim() != (3 if over_time else 2) or u.shape[-1] != n_u:
            raise ValueError("u must have shape " + want + str(n_u) + "), the controls [" + ", ".join(self.control_names)
                             + "]; got " + _shape(u))
        if u.shape[0] != x.shape[0]:
            raise ValueError("u has batch size " + str(u.shape[0]) + " but x has " + str(x.shape[0])
                             + "; give one control sequence per vehicle")
        self._check_dtype(u, "u")

    def _check_params(self, p: torch.Tensor, x: torch.Tensor) -> None:
        if p.dim() != 2 or p.shape[1] != self.p_dim:
            raise ValueError("p must have shape (batch, " + str(self.p_dim) + "), one row of the parameters ["
                             + ", ".join(self.param_names) + "] per vehicle; got " + _shape(p)
                             + " (it is not broadcast; the nominal is fuzzy_nominal.expand(batch, "
                             + str(self.p_dim) + "))")
        if p.shape[0] != x.shape[0]:
            raise ValueError("p has batch size " + str(p.shape[0]) + " but x has " + str(x.shape[0])
                             + "; give one parameter row per vehicle")
        self._check_dtype(p, "p")

    def _check_alpha(self, alpha: float) -> None:
        if not (alpha >= 0.0 and alpha <= 1.0):
            raise ValueError("alpha must lie in [0, 1] (1: the nominal p0, 0: the support), got " + str(alpha))

    def _check_alphas(self, alphas: torch.Tensor) -> None:
        if alphas.dim() != 1:
            raise ValueError("alphas must have shape (alpha,), got " + _shape(alphas))
        outside = ~((alphas >= 0.0) & (alphas <= 1.0))  # NaN too
        if bool(outside.any()):
            raise ValueError("alphas must lie in [0, 1] (1: the nominal p0, 0: the support), got "
                             + str(float(alphas[outside][0])))

    # ------------------------------------------------------------------ the model (scripted)
    def forward(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        return self.rollout(x0, u, p)

    @torch.jit.export
    def rollout(self, x0: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """x0 (batch, state), u (batch, time, control), p (batch, param) -> (batch, time + 1, state)."""
        self._check_state(x0, "x0")
        self._check_controls(u, x0, True)
        self._check_params(p, x0)
        return self.model.rollout(x0, u, p)

    @torch.jit.export
    def step(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """One model step Δτ: x (batch, state), u (batch, control), p (batch, param) -> (batch, state)."""
        self._check_state(x, "x")
        self._check_controls(u, x, False)
        self._check_params(p, x)
        return self.model.step(x, u, p)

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
        """α-level tube: x0 (batch, state), u (batch, time, control), alphas (alpha,) in [0, 1] ->
        (lower, upper), each (batch, alpha, time + 1, state)."""
        self._check_state(x0, "x0")
        self._check_controls(u, x0, True)
        pts = self.alpha_points(alphas)  # (alpha, points, param)
        n_a, n_s = pts.shape[0], pts.shape[1]
        b, t = x0.shape[0], u.shape[1]
        p = pts.reshape(1, n_a * n_s, -1).expand(b, n_a * n_s, pts.shape[2]).reshape(b * n_a * n_s, -1)
        xb = x0.unsqueeze(1).expand(b, n_a * n_s, x0.shape[1]).reshape(b * n_a * n_s, -1)
        ub = u.unsqueeze(1).expand(b, n_a * n_s, t, u.shape[2]).reshape(b * n_a * n_s, t, -1)
        traj = self.model.rollout(xb, ub, p).reshape(b, n_a, n_s, t + 1, -1)
        return nest_alpha_envelopes(traj.amin(dim=2), traj.amax(dim=2), alphas)  # (batch, alpha, time + 1, state)

    @torch.jit.export
    def envelope_violations(self, x: torch.Tensor, u: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        """Which states and controls leave the training envelope (widened by ``margin`` of each range's width):
        x (batch, time, state), u (batch, time, control) -> (batch, time, state + control) bool, states first in
        ``state_names`` order, then controls in ``control_names`` order."""
        if x.dim() != 3 or u.dim() != 3 or x.shape[0] != u.shape[0] or x.shape[1] != u.shape[1]:
            raise ValueError("envelope: x (batch, time, state) and u (batch, time, control) must share batch and "
                             "time; for a rollout pass traj[:, :-1] and u")
        if x.shape[2] != self.state_lo.shape[0] or u.shape[2] != self.control_lo.shape[0]:
            raise ValueError("envelope: x and u must have the predictor's state and control counts last")
        return torch.cat([_outside_range(x, self.state_lo, self.state_hi, margin),
                          _outside_range(u, self.control_lo, self.control_hi, margin)], dim=-1)

    @torch.jit.export
    def in_envelope(self, x: torch.Tensor, u: torch.Tensor, margin: float = 0.0) -> torch.Tensor:
        """True where every state and control lies in the training envelope (see the module docstring):
        x (batch, time, state), u (batch, time, control) -> (batch, time) bool."""
        return ~self.envelope_violations(x, u, margin).any(dim=-1)
