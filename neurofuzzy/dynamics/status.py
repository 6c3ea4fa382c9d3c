"""Per-trajectory status codes of a simulation (failure in a batch is data, as torchode's status codes).

- ``STATUS_OK`` (0): integrated over the whole time grid.
- ``STATUS_NONFINITE`` (1): a step produced inf/NaN (blow-up, overflow, a non-finite command).
- ``STATUS_PITCH_SINGULAR`` (2): |theta| reached the pitch limit (default 85 deg), where the Euler-angle
  kinematics T_zyx (1/cos theta) becomes singular.

After a failure the trajectory is frozen: its later states and actuator values repeat the last valid ones, so the
arrays hold no NaN; ``Trajectory.fail_index`` is the first time index that could not be computed.

Shape:
    ``Trajectory.status`` is ``(batch,)`` int8 holding these codes; ``Trajectory.fail_index`` ``(batch,)``
    int64 (-1 where the status is ``STATUS_OK``).
"""

from __future__ import annotations

__all__ = ["STATUS_OK", "STATUS_NONFINITE", "STATUS_PITCH_SINGULAR", "STATUS_NAMES", "SimulationError"]

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_PITCH_SINGULAR = 2
STATUS_NAMES: dict[int, str] = {STATUS_OK: "ok", STATUS_NONFINITE: "non-finite",
                                STATUS_PITCH_SINGULAR: "pitch singular"}


class SimulationError(RuntimeError):
    """Raised by ``simulate(..., strict=True)`` when a trajectory fails; the message names its index and time."""
