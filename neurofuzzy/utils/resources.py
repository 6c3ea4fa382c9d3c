r"""Memory checked before work: a simulation that cannot fit is refused in a second, not after minutes of work.

:func:`estimate_simulation_bytes` counts what the batched simulator (``neurofuzzy.dynamics.simulate``) and the
stored result hold at their peak, for Q trajectories (parameter vectors) of N integration steps of which every
``record_every``-th is kept (R = N / record_every + 1 time points), M maneuvers of which M_c are simulated in one
call:

.. math::

    B = b \cdot Q \cdot \Big[ M_c \big( R\,(n_x + n_u + c\, n_u) + 8 (n_x + n_u) \big)
        + [M_c < M] \; M R\,(n_x + 2 n_u) \Big]

with b the bytes of the dtype (8 for float64, 4 for float32), n_x = 12 states and n_u = 3 controls. One call
keeps, per trajectory and kept time point, the states and actuator positions (n_x + n_u) and the commands (c n_u:
c = 1 for a shared control schedule, c = 2 for a control law, whose commands are recorded and then copied out per
trajectory), and an integration step holds about eight state-sized temporaries. Results gathered from several
calls (M_c < M) are a separate copy. Tensors of a size independent of Q (the time axis, a shared schedule, the
ellipsoids) are left out. For one call with a shared schedule this is 18 numbers per trajectory and kept time point:
B ≈ 18 b Q R (measured: 277 MB at Q = 961, R = 2001, float64, ``tests/utils/test_resources.py -m slow``).

:func:`available_memory_bytes` reads what the machine can give now: ``MemAvailable`` of ``/proc/meminfo`` (else
``os.sysconf``), capped by a cgroup memory limit (containers), or the free memory of a CUDA device.

:func:`check_simulation_memory` refuses (:class:`ResourceError`, a ``ValueError``: one line at the CLI, exit code 2)
an estimate above ``fraction`` of the available memory, with the estimate and how to shrink it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ResourceError", "SimulationSize", "estimate_simulation_bytes", "available_memory_bytes",
           "check_simulation_memory", "format_bytes"]

_ITEMSIZE = {"float64": 8, "double": 8, "float32": 4, "float": 4, "float16": 2, "half": 2, "bfloat16": 2}
_RK_TEMPORARIES = 8  # state-sized tensors alive during one integration step (RK4 stages and their sums)


class ResourceError(ValueError):
    """A job that needs more memory than the machine has."""


@dataclass(frozen=True)
class SimulationSize:
    """The numbers the estimate needs (see the module docstring); validated on construction."""

    q: int  # trajectories (parameter vectors) per maneuver
    steps: int  # integration steps N per trajectory
    maneuvers: int = 1  # M, stored together
    per_call: int | None = None  # M_c, maneuvers simulated at once (None: all M)
    record_every: int = 1  # one stored time step per this many integration steps
    dtype: str = "float64"
    states: int = 12
    controls: int = 3
    control_law: bool = False  # commands from a control law (recorded, then copied out): counted twice

    def __post_init__(self):
        for name in ("q", "steps", "maneuvers", "record_every", "states", "controls"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if name == "steps" else 1):
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.per_call is not None and (isinstance(self.per_call, bool) or not isinstance(self.per_call, int)
                                          or not 1 <= self.per_call <= self.maneuvers):
            raise ValueError(f"per_call must be an integer in [1, maneuvers = {self.maneuvers}], got {self.per_call!r}")
        if self.steps % self.record_every:
            raise ValueError(f"record_every must divide the number of steps N = {self.steps}, got {self.record_every}")
        object.__setattr__(self, "dtype", _dtype_name(self.dtype))

    @property
    def stored_steps(self) -> int:
        return self.steps // self.record_every + 1

    @property
    def itemsize(self) -> int:
        return _ITEMSIZE[self.dtype]

    def parts(self) -> dict[str, int]:
        """Bytes by purpose: the memory of one simulation call and the separately gathered result (0 for a single
        call, whose output is the result)."""
        mc = self.per_call or self.maneuvers
        nx, nu, c = self.states, self.controls, 2 if self.control_law else 1
        work = mc * (self.stored_steps * (nx + nu + c * nu) + _RK_TEMPORARIES * (nx + nu))
        stored = self.maneuvers * self.stored_steps * (nx + 2 * nu) if mc < self.maneuvers else 0
        return {"working": self.itemsize * self.q * work, "stored": self.itemsize * self.q * stored}

    @property
    def bytes(self) -> int:
        return sum(self.parts().values())


def _dtype_name(dtype) -> str:
    name = str(dtype).removeprefix("torch.")
    if name not in _ITEMSIZE:
        raise ValueError(f"dtype must be one of {sorted(_ITEMSIZE)}, got {dtype!r}")
    return name


def estimate_simulation_bytes(q: int, steps: int, *, maneuvers: int = 1, per_call: int | None = None,
                              record_every: int = 1, dtype="float64", control_law: bool = False, states: int = 12,
                              controls: int = 3) -> int:
    """Peak bytes of simulating ``q`` trajectories of ``steps`` integration steps for ``maneuvers`` maneuvers
    (``per_call`` at once), storing one step in ``record_every`` (formula in the module docstring).

    ``dtype``: a ``torch.dtype`` or its name. Example: Q = 729, N = 10⁷ steps (a step of 1e-7 s over 1 s), all
    kept, float64, one maneuver: 729 · 8 · 18 · (10⁷ + 1) ≈ 1.05 TB.
    """
    return SimulationSize(q=q, steps=steps, maneuvers=maneuvers, per_call=per_call, record_every=record_every,
                          dtype=dtype, control_law=control_law, states=states, controls=controls).bytes


def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None  # "max" (no limit) is not a number


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # kB
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_available() -> int | None:
    """What a cgroup memory limit leaves (v2, then v1); None without a limit."""
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        limit, usage = _read_int(limit_file), _read_int(usage_file)
        if limit is not None and limit < 1 << 60 and usage is not None:  # v1 writes ~2^63 for "no limit"
            return max(limit - usage, 0)
    return None


def available_memory_bytes(device=None) -> int | None:
    """Bytes that can be allocated now on ``device`` (None or "cpu": main memory; a CUDA device: its free memory);
    None when the system does not say."""
    if device is not None and str(device).startswith("cuda"):
        import torch

        free, _total = torch.cuda.mem_get_info(torch.device(device))
        return int(free)
    values = [v for v in (_meminfo_available(), _cgroup_available()) if v is not None]
    return min(values) if values else None


def format_bytes(n: float) -> str:
    """``12.96 GB`` (decimal units, as ``df -H`` and the allocator's messages)."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= size:
            return f"{n / size:.3g} {unit}" if n / size < 100 else f"{n / size:.0f} {unit}"
    return f"{int(n)} B"


def check_simulation_memory(size: SimulationSize, *, fraction: float = 0.8, available: int | None = None,
                            device=None, what: str = "the simulation") -> int:
    """Refuse ``size`` when its estimate exceeds ``fraction`` of the available memory (``available`` bytes, or
    :func:`available_memory_bytes` of ``device``); returns the estimate in bytes. Nothing is refused when the
    system does not say how much is available.

    The message states the estimate, its terms and how to shrink it: fewer parameter points, a larger step,
    ``record_every``, fewer maneuvers per call.
    """
    if not isinstance(size, SimulationSize):
        raise TypeError(f"check_simulation_memory expects a SimulationSize, got {type(size).__name__}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    need = size.bytes
    have = available_memory_bytes(device) if available is None else int(available)
    if have is None or need <= fraction * have:
        return need
    parts = size.parts()
    per_call = size.per_call or size.maneuvers
    shrink = [f"fewer parameter points (Q = {size.q})", f"a larger simulation step (N = {size.steps} steps)"]
    if per_call > 1:
        shrink.append(f"fewer maneuvers per call ({per_call})")
    if size.stored_steps > 2:
        shrink.append(f"a larger record_every (keeping {size.stored_steps} of {size.steps + 1} time points)")
    if size.dtype == "float64":
        shrink.append("float32 (half the memory)")
    calls = f", {per_call} per call" if per_call < size.maneuvers else ""
    stored = f", {format_bytes(parts['stored'])} of it the stored result" if parts["stored"] else ""
    raise ResourceError(
        f"{what} needs about {format_bytes(need)} of memory (Q = {size.q} trajectories × {size.maneuvers} "
        f"maneuver(s){calls} × {size.steps} steps, {size.dtype}{stored}) but {format_bytes(have)} is available"
        f"{'' if device is None else f' on {device}'}; shrink it: " + ", ".join(shrink))
