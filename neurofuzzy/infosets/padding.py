"""Virtual padding points for degenerate (single-point or flat) clouds.

At t0 every trajectory starts from the same state, and for the first seconds the clouds are numerically flat
(singular-value ratios 1e-12 to 1e-3). A minimum-volume or minimum-trace ellipsoid of such a cloud is singular, and a
ridge on the moment matrix breaks Khachiyan's stopping test. Instead every cloud is given 2n *virtual* points

    m_t +/- delta_i e_i,    i = 1..n,       m_t = mean of cloud t,

and the ellipsoid of the union is computed exactly. Where the cloud is thicker than delta in every direction the
virtual points lie inside its ellipsoid and change nothing (they get zero weight); where it is thinner they hold the
ellipsoid open by about delta_i along axis i. A single-point cloud gives exactly center = the point,
shape = diag(delta^2) (the ellipsoid of the cross-polytope is its circumscribed ball in delta-scaled coordinates).
Results flag (``Ellipsoids.padded``) the clouds whose answer a virtual point touched.

Choice of delta (``padding_delta``): delta_i = rel * sqrt(eps_add_i), tied to the tube D_add = diag(eps_add) of
eq. (7) -- sqrt(eps_add_i) is the tube's half-width in state i, so with the default rel = 1e-3 the padding is a
thousandth of the tolerance the models are held to and invisible at the tube's resolution. Without eps_add it falls
back to rel * (per-state range of all points), then rel * max|x_i|, then rel (state units) for a state that is
exactly zero everywhere.

Shape:
    points: (time, batch, state) -> padded (time, batch + 2 * state, state)
"""

from __future__ import annotations

import torch

from neurofuzzy.infosets.validation import as_positive_vector

__all__ = ["DEFAULT_PAD_REL", "padding_delta", "pad_points"]

#: padding half-width relative to the tube half-width sqrt(eps_add) (or to the state range)
DEFAULT_PAD_REL = 1e-3


def padding_delta(points: torch.Tensor, *, eps_add=None, delta=None, rel: float = DEFAULT_PAD_REL) -> torch.Tensor:
    """Per-state padding half-width delta (n,): explicit ``delta``, else rel*sqrt(eps_add), else from the data."""
    n = points.shape[-1]
    if delta is not None:
        return as_positive_vector(delta, n, name="delta")
    if not rel > 0:
        raise ValueError(f"rel must be positive; got {rel}")
    if eps_add is not None:
        return rel * as_positive_vector(eps_add, n, name="eps_add").sqrt()
    lo, hi = torch.aminmax(points.reshape(-1, points.shape[-2], n), dim=1)  # per cloud first: a fast reduction
    lo, hi = lo.amin(0), hi.amax(0)
    scale = hi - lo
    scale = torch.where(scale > 0, scale, torch.maximum(hi.abs(), lo.abs()))
    scale = torch.where(scale > 0, scale, torch.ones_like(scale))
    return rel * scale


def pad_points(points: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """Append the 2n virtual points mean +/- delta_i e_i to every cloud: (T, Q, n) -> (T, Q + 2n, n)."""
    T, Q, n = points.shape
    mean = points.mean(1, keepdim=True)  # (time, 1, state)
    offsets = torch.cat([torch.diag(delta), -torch.diag(delta)]).to(points)  # (2 * state, state)
    return torch.cat([points, mean + offsets], dim=1)
