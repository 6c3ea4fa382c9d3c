"""The known structure of eq. 3 that the fuzzy model of the controlled vehicle carries: nominal physics and the way
the fuzzy parameters enter it, by secants through the vertices of their support.

For the n_p fuzzy parameters p̃_i = ⟨p'_i, p0_i, p''_i⟩ the vehicle is evaluated at V = 1 + 2 n_p points: the
nominal p0, and p0 with one coordinate moved to its upper end p''_i (i = 1..n_p) or to its lower end p'_i. At each
point the right-hand side gives the kinematic rates η̇ = J(η)ν (independent of p) and the generalised forces
F(x, u; p) = τ + τ_liftdrag + τ_crossflow − (C_RB + C_A + D)ν − g(η) (eq. 3's right-hand side before M⁻¹). With the
normalised parameter deviation

    δ_i = (p_i − p0_i) / (p''_i − p0_i)  if p_i ≥ p0_i,      δ_i = (p_i − p0_i) / (p0_i − p'_i)  otherwise

(δ ∈ [−1, 1]^n_p on the support) the forces and the mass matrix are taken on the secants of each coordinate:

    F̃(x, u; p) = F(x, u; p0) + Σ_i δ_i ΔF_i(x, u),   ΔF_i = F(p'' side) − F(p0)  or  F(p0) − F(p' side)
    M̃(p)       = M(p0) + Σ_i δ_i ΔM_i,               ν̇ = M̃(p)⁻¹ F̃(x, u; p)

This is exact at p0 and at the 2 n_p one-coordinate vertices, and exact everywhere on the support for a parameter
that enters the forces linearly and not the mass matrix (drag and lift coefficients: C_d, CL_δr, CL_δs, ...).
Interpolating forces and M (not accelerations) keeps the equilibria right: F̃ = 0 ⇔ ν̇ = 0 for every p, so a
vehicle in trim is not pushed by the curvature of M(p)⁻¹ (interpolated accelerations make a neutrally damped mode,
sway, drift by centimetres a minute). The fuzzy rules of :mod:`neurofuzzy.tms.physics_model` learn gains on the ΔF_i
(the cross terms and the curvature in p that secants miss).

M(p) of this vehicle couples only (u, q) and (v, p) (r_bg = [0, 0, z_g], diagonal M_A), so M̃ is eight numbers
[M11, M15, M55, M22, M24, M44, M33, M66] and its inverse two 2×2 blocks and two reciprocals.

The forces come from :func:`neurofuzzy.dynamics.rhs.rhs_rows` (the simulator's own right-hand side) with M⁻¹ set to
the identity; :meth:`SecantPhysics.prepare_script` swaps that Python call for a trace of it before TorchScript
compiles the model.

Shape:
    x (batch, state) with state = 12, u (batch, control) the actual actuator values, p (batch, param)
    forces: -> (points, batch, state), rows 0-5 η̇, rows 6-11 [X, Y, Z, K, M, N]
    mass: p (batch, param) -> (8, batch)
"""

from typing import Any, Final, List, Sequence, Tuple

import torch
from torch import nn

__all__ = ["SecantPhysics"]

_INVERSE_FIELDS = ("i_uu", "i_uq", "i_qq", "i_vv", "i_vp", "i_pp", "i_ww", "i_rr")
_IDENTITY = {"i_uu": 1.0, "i_uq": 0.0, "i_qq": 1.0, "i_vv": 1.0, "i_vp": 0.0, "i_pp": 1.0, "i_ww": 1.0,
             "i_rr": 1.0}


class _Forces(nn.Module):
    """[η̇, F] of the simulator's right-hand side with M⁻¹ = I: xr (12, n), ar (3, n), P (fields, n) -> (12, n).

    The cross-flow strips are summed as one (strips, n) tensor: 12 operations instead of the unrolled sum's 105,
    which matters for the small batches a predictor is called with (per-operation overhead dominates there)."""

    def __init__(self, dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        from neurofuzzy.dynamics.forces import strip_positions

        # in float64, then cast: a float32 linspace differs from it in the last bit at 9 of the 21 strips, which
        # made a model built in float32 differ from the same model cast with .to(float32)
        self.register_buffer("xi", strip_positions(torch.float64).to(dtype))

    def forward(self, xr: torch.Tensor, ar: torch.Tensor, P: torch.Tensor) -> torch.Tensor:
        from neurofuzzy.dynamics.params import VehicleParams
        from neurofuzzy.dynamics.rhs import rhs_rows

        a = tuple(ar.unbind(0))
        rows = rhs_rows(tuple(xr.unbind(0)) + a, a, VehicleParams(*P.unbind(0)), self.xi)
        return torch.stack(rows[:12], 0)


def _blocks(i_a: torch.Tensor, i_b: torch.Tensor, i_c: torch.Tensor) -> Tuple[torch.Tensor, ...]:
    det = i_a * i_c - i_b * i_b
    return i_c / det, -i_b / det, i_a / det


def _probe_states(seed: int, k: int = 64) -> Tuple[torch.Tensor, torch.Tensor]:
    """k random states (12, k) and actuator values (3, k) of a typical range, float64: where the structure of the
    forces in p is probed."""
    g = torch.Generator().manual_seed(seed)
    span = torch.tensor([0, 0, 0, 0.5, 0.5, 3.1, 1.0, 0.3, 0.3, 0.5, 0.5, 0.5], dtype=torch.float64)
    x = (2 * torch.rand(12, k, generator=g, dtype=torch.float64) - 1) * span[:, None]
    x[6] += 1.3
    a = (2 * torch.rand(3, k, generator=g, dtype=torch.float64) - 1) * torch.tensor([[0.26], [0.26], [0.0]],
                                                                                   dtype=torch.float64)
    a[2] = 300.0 + 1200.0 * torch.rand(k, generator=g, dtype=torch.float64)
    return x, a


def _linear_in_forces(P: torch.Tensor, ends: List[Tuple[int, int]], up_w: torch.Tensor,
                      down_w: torch.Tensor) -> List[bool]:
    """Whether the forces are linear in each parameter (equal slopes to its two ends, to 1e-9 relative, at 64
    random states and actuator values of a typical range): then one force point serves the whole support.
    ``ends[i]`` are the columns of P at p0 with p_i at its upper and at its lower end; column 0 is p0."""
    x, a = _probe_states(0)
    k = x.shape[1]
    fn = _Forces(torch.float64)

    def forces(j: int) -> torch.Tensor:
        return fn(x, a, P[:, j:j + 1].expand(P.shape[0], k))[6:]  # (6, k)

    f0, out = forces(0), []
    for i, (up, down) in enumerate(ends):
        s_up, s_down = (forces(up) - f0) / up_w[i], (f0 - forces(down)) / down_w[i]
        scale = s_up.abs().max().clamp_min(1e-300)
        out.append(bool(((s_up - s_down).abs().max() <= 1e-9 * scale).item()))
    return out


def _folds(P: torch.Tensor, P_mixed: torch.Tensor, t: torch.Tensor, ends: List[int], up_w: torch.Tensor) -> bool:
    """Whether the forces at the mixed points ``P_mixed`` (fields, m: several linear parameters moved at once by
    ``t`` (m, linear)) equal F(p0) + Σ_i t_i (F(p_i'') − F(p0)) / (p_i'' − p0_i) to 1e-9 relative, at 64 random
    states and actuator values: the linear parameters do not multiply each other in the forces."""
    x, a = _probe_states(2)
    k = x.shape[1]
    fn = _Forces(torch.float64)

    def forces(col: torch.Tensor) -> torch.Tensor:
        return fn(x, a, col[:, None].expand(P.shape[0], k))[6:]  # (6, k)

    f0 = forces(P[:, 0])
    slopes = [(forces(P[:, e]) - f0) / up_w[j] for j, e in enumerate(ends)]
    for r in range(P_mixed.shape[1]):
        want = f0 + sum(t[r, j] * slopes[j] for j in range(len(ends)))
        got = forces(P_mixed[:, r])
        if not bool(((got - want).abs() <= 1e-9 * want.abs().max().clamp_min(1e-300)).all()):
            return False
    return True


class SecantPhysics(nn.Module):
    """Nominal physics with the fuzzy parameters entering by secants (see the module docstring)."""

    n_params: Final[int]
    n_points: Final[int]
    fold: Final[bool]
    n_fold_points: Final[int]

    def __init__(self, vehicle: Any, names: Sequence[str], lower: Sequence[float], nominal: Sequence[float],
                 upper: Sequence[float], *, dtype: torch.dtype = torch.float64, knots: int = 1) -> None:
        super().__init__()
        from neurofuzzy.dynamics.params import VehicleParams, pack

        lo, nom, hi = (torch.as_tensor([float(v) for v in s], dtype=torch.float64) for s in (lower, nominal, upper))
        n, K = len(names), int(knots)
        if not (lo.shape == nom.shape == hi.shape == (n,)):
            raise ValueError(f"lower, nominal and upper need {n} entries each (one per parameter {list(names)})")
        if bool((lo > nom).any()) or bool((nom > hi).any()):
            raise ValueError("every fuzzy parameter needs lower <= nominal <= upper")
        if K < 1:
            raise ValueError(f"knots must be >= 1 per side of each support, got {knots}")
        self.names = [str(s) for s in names]
        self.n_params, self.knots = n, K
        up_w, down_w = (hi - nom).clamp_min(1e-300), (nom - lo).clamp_min(1e-300)
        # every knot p0 + (k/K)(p'' − p0) e_i and p0 − (k/K)(p0 − p') e_i, k = 1..K; point 0 is p0
        pts = [nom.clone()]
        where: dict[tuple[int, int], int] = {}
        for i in range(n):
            for k in range(-K, K + 1):
                if k:
                    v = nom.clone()
                    v[i] = nom[i] + (k / K) * (up_w[i] if k > 0 else down_w[i])
                    where[(i, k)] = len(pts)
                    pts.append(v)
        pts = torch.stack(pts)  # (points, param)
        vehicles = vehicle.with_overrides(**{name: pts[:, i] for i, name in enumerate(self.names)}) if n else vehicle
        vp = pack(vehicles, pts.shape[0], torch.float64)
        M11, M15, M55 = _blocks(vp.i_uu, vp.i_uq, vp.i_qq)
        M22, M24, M44 = _blocks(vp.i_vv, vp.i_vp, vp.i_pp)
        mass = torch.stack([M11, M15, M55, M22, M24, M44, 1.0 / vp.i_ww, 1.0 / vp.i_rr], 0)  # (8, points)
        fields = VehicleParams._fields
        P = torch.stack([torch.full_like(vp.i_uu, _IDENTITY[f]) if f in _IDENTITY else getattr(vp, f)
                         for f in fields], 0)  # (fields, points)
        self.linear = _linear_in_forces(P, [(where[(i, K)], where[(i, -K)]) for i in range(n)], up_w, down_w)
        # force points: p0, the upper end of a parameter the forces are linear in, every knot of the others; the
        # knot table T[i, m] (m = 0..2K for δ = m/K − 1) is coeff[i, m] · (F[index[i, m]] − F(p0))
        keep = [0]
        index = torch.zeros(n, 2 * K + 1, dtype=torch.long)
        coeff = torch.zeros(n, 2 * K + 1, dtype=torch.float64)
        for i in range(n):
            if self.linear[i]:
                keep.append(where[(i, K)])
            for k in range(-K, K + 1):
                if not k:
                    continue
                if self.linear[i]:
                    index[i, K + k] = len(keep) - 1
                    coeff[i, K + k] = (k / K) * float((up_w[i] if k > 0 else down_w[i]) / up_w[i])
                else:
                    keep.append(where[(i, k)])
                    index[i, K + k], coeff[i, K + k] = len(keep) - 1, 1.0
        self.n_points = len(keep)
        mass_index = torch.tensor([[0 if not k else where[(i, k)] for k in range(-K, K + 1)] for i in range(n)],
                                  dtype=torch.long).reshape(n, 2 * K + 1)
        self.register_buffer("force_params", P[:, keep].to(dtype))
        self.register_buffer("knot_index", index)
        self.register_buffer("knot_coeff", coeff.to(dtype))
        self.register_buffer("mass_table", (mass[:, mass_index] - mass[:, :1, None]).to(dtype))  # (8, param, 2K+1)
        self.register_buffer("mass_nominal", mass[:, 0].to(dtype))
        self.register_buffer("p_nominal", nom.to(dtype))
        self.register_buffer("p_up", up_w.to(dtype))
        self.register_buffer("p_down", down_w.to(dtype))
        self.force_fn = _Forces(dtype)
        self._init_fold(vehicle, P, keep, where, up_w, down_w, nom, dtype)

    def _init_fold(self, vehicle: Any, P: torch.Tensor, kept: List[int], where: dict, up_w: torch.Tensor,
                   down_w: torch.Tensor, nom: torch.Tensor, dtype: torch.dtype) -> None:
        """The rule-free forces with the linear parameters folded into one point per vehicle (see
        :meth:`folded_forces`): when the parameter vector's fields are jointly affine in the linear parameters and
        so are the forces (both checked at random combinations), F(p0) + Σ_{i linear} δ_i ΔF_i = F(P(p_L)) with
        P(p_L) = P(p0) + Σ_i t_i ΔP_i, t_i = p_i − p0_i (clamped to the support, as the secants are): one
        right-hand side for all of them instead of one each."""
        from neurofuzzy.dynamics.params import pack

        n, K = self.n_params, self.knots
        lin = [i for i in range(n) if self.linear[i]]
        dP = torch.stack([(P[:, where[(i, K)]] - P[:, 0]) / up_w[i] for i in lin], 1) if lin else \
            torch.zeros(P.shape[0], 0, dtype=torch.float64)  # (fields, linear): P per unit of p_i
        ok = bool(lin)
        if ok:
            g = torch.Generator().manual_seed(1)
            t = (torch.rand(8, len(lin), generator=g, dtype=torch.float64) * (up_w + down_w)[lin] - down_w[lin])
            pts = nom.repeat(8, 1)
            pts[:, lin] += t
            veh = vehicle.with_overrides(**{self.names[i]: pts[:, i] for i in range(n)})
            vp = pack(veh, 8, torch.float64)
            got = torch.stack([torch.full_like(vp.i_uu, _IDENTITY[f]) if f in _IDENTITY else getattr(vp, f)
                               for f in type(vp)._fields], 0)  # (fields, 8)
            want = P[:, :1] + dP @ t.t()
            ok = bool(((got - want).abs() <= 1e-12 * (1.0 + want.abs())).all())
            if ok:  # the forces at those points against their secant sum, at random states
                ok = _folds(P, got, t, [where[(i, K)] for i in lin], up_w[lin])
        nl = [i for i in range(n) if not self.linear[i]] if ok else list(range(n))
        # the force points of the folded evaluation: p0 (when a nonlinear parameter needs F(p0)) and the knots of
        # each parameter not folded; knot_index_f maps (param, knot) to them as knot_index does to the full set
        keep = [0]
        index = torch.zeros(n, 2 * K + 1, dtype=torch.long)
        for i in nl:
            for k in range(-K, K + 1):
                if k:
                    col = int(self.knot_index[i, K + k])
                    src = kept[col]  # the knot's column of P
                    if src not in keep:
                        keep.append(src)
                    index[i, K + k] = keep.index(src)
        self.fold = ok
        self.n_fold_points = len(keep) if nl else 0
        mask = torch.zeros(n, dtype=torch.bool)
        mask[nl] = True
        self.register_buffer("fold_dP", dP.to(dtype).t().contiguous() if ok else torch.zeros(0, P.shape[0],
                                                                                            dtype=dtype))
        self.register_buffer("fold_linear", torch.tensor(lin if ok else [], dtype=torch.long))
        self.register_buffer("fold_params", P[:, keep].to(dtype))
        self.register_buffer("fold_knot_index", index)
        self.register_buffer("fold_nonlinear", mask)

    def extra_repr(self) -> str:
        return f"params={self.names}, linear={self.linear}, knots={self.knots}, points={self.n_points}"

    def prepare_script(self) -> None:
        """Replace the Python right-hand side by its trace, so that ``torch.jit.script`` can compile the model."""
        from neurofuzzy.utils.jit import quiet_jit

        n = 3 * self.n_points
        dt = self.force_params.dtype
        ex = (torch.zeros(12, n, dtype=dt) + 0.1, torch.zeros(3, n, dtype=dt) + 0.1,
              self.force_params.repeat(1, 3))
        with quiet_jit():
            self.force_fn = torch.jit.trace(_Forces(dt), ex, check_trace=False)

    def deviation(self, p: torch.Tensor) -> torch.Tensor:
        """δ (batch, param): the deviation of p from p0 as a fraction of the support's half on its side."""
        d = p - self.p_nominal
        return torch.where(d >= 0, d / self.p_up, d / self.p_down)

    def forces(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """[η̇, F] at every secant point: x (batch, 12), u (batch, 3) -> (points, batch, 12)."""
        b, v = x.shape[0], self.n_points
        xr = x.t().unsqueeze(1).expand(12, v, b).reshape(12, v * b)
        ar = u.t().unsqueeze(1).expand(3, v, b).reshape(3, v * b)
        P = self.force_params.unsqueeze(2).expand(self.force_params.shape[0], v, b).reshape(-1, v * b)
        return self.force_fn(xr, ar, P).reshape(12, v, b).permute(1, 2, 0)

    def _knot_weights(self, p: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """The knot segment j (param, batch) of each δ_i and the weight of its right end (param, batch)."""
        K = self.knot_index.shape[1] // 2
        pos = (self.deviation(p).clamp(-1.0, 1.0) + 1.0).t() * K  # (param, batch) in [0, 2K]
        j = pos.floor().clamp(0, 2 * K - 1)
        return j.long(), pos - j

    def _interpolate(self, table: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """Each parameter's force deviation at its δ, linear between the knots of its segment: table (param,
        2K+1, batch, 6) -> (param, batch, 6)."""
        n, b = table.shape[0], table.shape[2]
        j, w = self._knot_weights(p)
        left = table.gather(1, j[:, None, :, None].expand(n, 1, b, 6)).squeeze(1)  # (param, batch, 6)
        right = table.gather(1, (j + 1)[:, None, :, None].expand(n, 1, b, 6)).squeeze(1)
        return left + w.unsqueeze(2) * (right - left)

    def secants(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """(η̇ and F at p0: (batch, 12), each parameter's force deviation ΔF_i(δ_i), piecewise linear between the
        knots: (batch, param, 6))."""
        F = self.forces(x, u)  # (points, batch, 12)
        f0 = F[0]
        n, m = self.knot_index.shape
        b = x.shape[0]
        table = F.index_select(0, self.knot_index.reshape(-1))[:, :, 6:] - f0[:, 6:].unsqueeze(0)
        table = table.reshape(n, m, b, 6) * self.knot_coeff[:, :, None, None]  # (param, 2K+1, batch, 6)
        return f0, self._interpolate(table, p).permute(1, 0, 2)

    def folded_forces(self, x: torch.Tensor, u: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        """[η̇, F̃] with no gains, F̃ = F(p0) + Σ_i δ_i ΔF_i(δ_i) (as :meth:`secants` summed), the linear parameters
        folded into one right-hand side per vehicle when :attr:`fold` (else the plain sum): x (batch, 12),
        u (batch, 3), p (batch, param) -> (batch, 12)."""
        if not self.fold:
            f0, dev = self.secants(x, u, p)
            return torch.cat([f0[:, :6], f0[:, 6:] + dev.sum(1)], 1)
        b = x.shape[0]
        t = (p - self.p_nominal).index_select(1, self.fold_linear)
        lo = -self.p_down.index_select(0, self.fold_linear)
        hi = self.p_up.index_select(0, self.fold_linear)
        t = torch.maximum(torch.minimum(t, hi), lo)  # (batch, linear): the secants are flat beyond the support
        P_rows = self.force_params[:, :1] + torch.mm(t, self.fold_dP).t()  # (fields, batch)
        v = self.n_fold_points
        xr = x.t().unsqueeze(1).expand(12, 1 + v, b).reshape(12, (1 + v) * b)
        ar = u.t().unsqueeze(1).expand(3, 1 + v, b).reshape(3, (1 + v) * b)
        if v:
            fixed = self.fold_params.unsqueeze(2).expand(self.fold_params.shape[0], v, b).reshape(-1, v * b)
            P_rows = torch.cat([P_rows, fixed], 1)
        F = self.force_fn(xr, ar, P_rows).reshape(12, 1 + v, b).permute(1, 2, 0)
        force = F[0]  # (batch, 12): η̇ and F at p_L
        if v:
            f0 = F[1, :, 6:]
            n, m = self.fold_knot_index.shape
            table = F[1:].index_select(0, self.fold_knot_index.reshape(-1))[:, :, 6:] - f0.unsqueeze(0)
            table = table.reshape(n, m, b, 6) * self.knot_coeff[:, :, None, None]
            dev = self._interpolate(table, p) * self.fold_nonlinear.to(table.dtype)[:, None, None]
            force = torch.cat([force[:, :6], force[:, 6:] + dev.sum(0)], 1)
        return force

    def mass(self, p: torch.Tensor) -> torch.Tensor:
        """M̃(p) as [M11, M15, M55, M22, M24, M44, M33, M66], piecewise linear between the knots of each
        parameter: p (batch, param) -> (8, batch)."""
        j, w = self._knot_weights(p)  # (param, batch)
        n, m = self.knot_index.shape
        b = p.shape[0]
        t = self.mass_table.unsqueeze(3).expand(8, n, m, b)  # (8, param, 2K+1, batch)
        left = t.gather(2, j[None, :, None, :].expand(8, n, 1, b)).squeeze(2)  # (8, param, batch)
        right = t.gather(2, (j + 1)[None, :, None, :].expand(8, n, 1, b)).squeeze(2)
        return self.mass_nominal[:, None] + (left + w.unsqueeze(0) * (right - left)).sum(1)

    def accelerations(self, force: torch.Tensor, mass: torch.Tensor) -> torch.Tensor:
        """ν̇ = M̃⁻¹ F: force (batch, 6), mass (8, batch) -> (batch, 6)."""
        X, Y, Z, K, Mo, N = force.unbind(1)
        m11, m15, m55, m22, m24, m44, m33, m66 = mass.unbind(0)
        d1, d2 = m11 * m55 - m15 * m15, m22 * m44 - m24 * m24
        return torch.stack([(m55 * X - m15 * Mo) / d1, (m44 * Y - m24 * K) / d2, Z / m33,
                            (m22 * K - m24 * Y) / d2, (m11 * Mo - m15 * X) / d1, N / m66], 1)

    def times_mass(self, acc: torch.Tensor, mass: torch.Tensor) -> torch.Tensor:
        """M̃ ν̇ (the inverse of :meth:`accelerations`): acc (batch, 6), mass (8, batch) -> (batch, 6)."""
        a, b, c, d, e, f = acc.unbind(1)
        m11, m15, m55, m22, m24, m44, m33, m66 = mass.unbind(0)
        return torch.stack([m11 * a + m15 * e, m22 * b + m24 * d, m33 * c, m24 * b + m44 * d,
                            m15 * a + m55 * e, m66 * f], 1)
