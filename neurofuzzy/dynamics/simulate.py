"""``simulate``: Q vehicles, one batched call (eq. 3 with actuator lags, zero-order-held controls).

    traj = simulate(vehicle, x0, controls, t, method="rk4")

Q is broadcast from the vehicle's tensor coefficients, ``x0`` and ``controls`` (all that are batched must agree).
The augmented state [x (12), actuators (3)] is integrated by the chosen integrator over each interval of ``t``;
after every interval each trajectory is checked (finite, |theta| < pitch_limit) and a failed one is frozen and given
a status code (see :mod:`neurofuzzy.dynamics.status`). ``strict=True`` raises :class:`SimulationError` instead.

Controls are zero-order held: the command at t_k acts over [t_k, t_k+1) (a law is evaluated at t_k with the state
and actual actuator values there). Commands are saturated before the lag. The actuators start at ``actuator0``
(saturated) if given, else at the first saturated command (for a law: its value at t_0 with actuators at zero).

What is kept: ``record_every=k`` keeps the time points t_0, t_k, t_2k, ..., t_N (k must divide N), so a long run of
many vehicles stores only the samples that are used; the trajectory's ``t`` is that subgrid.

Speed (``compile``, see ``benchmarks/simulate.py``):

- ``"auto"`` (default): fixed-step ``rk4`` in float64 runs in the C kernel of :mod:`neurofuzzy.dynamics.kernel`
  (built once per machine, about a second; whole trajectories per vehicle, threads over slices of the batch);
  everything else, or a machine without a C compiler, runs the tensor path;
- ``False``: the tensor path: the right-hand side is elementwise (Q,) algebra (:mod:`neurofuzzy.dynamics.rhs`),
  one batched operation after another; any integrator, float32 or float64;
- ``True``: the tensor path's step through ``torch.compile`` (fixed-step methods, uniform t; the first call of a
  process compiles, tens of seconds);
- ``"kernel"``: the C kernel, or a ``ValueError`` saying why it cannot run.

Threads: the call picks its intra-op threads from Q (:mod:`neurofuzzy.utils.threads`); ``threads=`` overrides.

Shape:
    ``x0`` ``(batch, 12)`` or ``(12,)``; ``t`` ``(time,)``; ``controls`` ``(time, 3)``, ``(batch, time, 3)``, a
    :class:`ControlSchedule` or a law ``(t, x (batch, 12), actuators (batch, 3)) -> (batch, 3)``;
    ``actuator0`` ``(batch, 3)`` or ``(3,)``. Internally the state is ``(state, batch)`` (state-major).
"""

from __future__ import annotations

import contextlib
import functools
import math
from typing import Callable

import torch

from neurofuzzy.dynamics.actuators import actuator_limits, saturate
from neurofuzzy.dynamics.controls import ControlSchedule
from neurofuzzy.dynamics.forces import strip_positions
from neurofuzzy.dynamics.integrators import FixedStep, Integrator, get_integrator
from neurofuzzy.dynamics.kernel import kernel_flags, load_kernel, run_kernel
from neurofuzzy.dynamics.params import VehicleParams, pack
from neurofuzzy.dynamics.rhs import rhs, rhs_rows
from neurofuzzy.dynamics.status import (STATUS_NAMES, STATUS_NONFINITE, STATUS_OK, STATUS_PITCH_SINGULAR,
                                        SimulationError)
from neurofuzzy.dynamics.terms import Terms
from neurofuzzy.dynamics.trajectory import Trajectory
from neurofuzzy.dynamics.vehicle import Vehicle
from neurofuzzy.utils import Progress
from neurofuzzy.utils.threads import intra_op_threads, threads_for

__all__ = ["simulate", "DEFAULT_PITCH_LIMIT", "KERNEL_THREAD_CROSSOVER", "TENSOR_THREAD_CROSSOVER"]

#: |theta| at which a trajectory is stopped as pitch-singular (T_zyx has 1/cos theta)
DEFAULT_PITCH_LIMIT = math.radians(85.0)

#: Q from which the C kernel integrates slices of the batch on every core by default (below it one thread); its
#: threads take small blocks of vehicles in turn, so a thread on a busy core takes fewer of them (measured with
#: benchmarks/threads.py: two threads pay from Q = 256 on an idle 2-core machine)
KERNEL_THREAD_CROSSOVER = 256
#: vehicle-steps per kernel call below which that call runs on one thread whatever the crossover says
KERNEL_CALL_MIN_WORK = 256 * 100
#: Q from which the tensor path uses torch's intra-op threads on every core (below it one). Measured: two threads
#: never paid up to Q = 10^4 (0.99-1.26x the time idle) and cost up to 90x with a busy core (Q = 729)
TENSOR_THREAD_CROSSOVER = 10**6

ControlLaw = Callable[[float, torch.Tensor, torch.Tensor], torch.Tensor]


# --- input checks
# -----------------------------------------------------------------------------------------------
def _as_time(t) -> torch.Tensor:
    t = torch.as_tensor(t, dtype=torch.float64)
    if t.ndim != 1 or t.numel() < 2:
        raise ValueError(f"t must have shape (N+1,) with N >= 1, got shape {tuple(t.shape)}")
    if not bool(torch.isfinite(t).all()):
        raise ValueError("t contains NaN or inf")
    if not bool((t[1:] > t[:-1]).all()):
        raise ValueError("t must be strictly increasing")
    return t


def _as_tensor(name: str, x, dtype: torch.dtype) -> torch.Tensor:
    """A float tensor of ``dtype``; a torch tensor of another float dtype is refused (no silent mixing)."""
    if isinstance(x, torch.Tensor) and x.is_floating_point() and x.dtype != dtype:
        raise ValueError(f"{name} is {x.dtype} but the simulation dtype is {dtype}; convert it explicitly "
                         f"(e.g. {name}.to({dtype})) or pass dtype={x.dtype}")
    try:
        out = torch.as_tensor(x, dtype=dtype)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"{name}: cannot read as a {dtype} tensor ({exc})") from None
    if not bool(torch.isfinite(out).all()):
        raise ValueError(f"{name} contains NaN or inf")
    return out


def _as_x0(x0, dtype) -> torch.Tensor:
    x0 = _as_tensor("x0", x0, dtype)
    if x0.ndim not in (1, 2) or x0.shape[-1] != 12:
        raise ValueError(f"x0 must have shape (12,) or (Q, 12) [x, y, z, phi, theta, psi, u, v, w, p, q, r], "
                         f"got {tuple(x0.shape)}")
    return x0


def _as_schedule(controls, t: torch.Tensor, dtype) -> torch.Tensor:
    """Commands on the grid ``t``.  Shape: (time, 3) or (Q, time, 3)."""
    if isinstance(controls, ControlSchedule):
        # a schedule is data of no fixed precision: it is cast to the simulation dtype
        return _as_tensor("controls", controls.sample(t).to(dtype), dtype)
    cmd = _as_tensor("controls", controls, dtype)
    if cmd.ndim not in (2, 3) or cmd.shape[-1] != 3:
        raise ValueError(f"controls must have shape (N+1, 3) or (Q, N+1, 3) [delta_r, delta_s, n], a "
                         f"ControlSchedule or a control law, got shape {tuple(cmd.shape)}")
    if cmd.shape[-2] != t.numel():
        raise ValueError(f"controls have {cmd.shape[-2]} time points but t has {t.numel()}; "
                         f"they must match (one command per time point)")
    return cmd


def _batch_size(**sizes: int | None) -> int:
    given = {k: v for k, v in sizes.items() if v is not None}
    if len(set(given.values())) > 1:
        raise ValueError(f"batch sizes disagree: {given}; the vehicle's tensor coefficients, x0, controls and "
                         f"actuator0 must share one Q (or be unbatched)")
    return next(iter(given.values()), 1)


# --- the step
# ---------------------------------------------------------------------------------------------------
def _check(y, y1, ok, status, n_ok, pitch_limit: float, finite=None):
    """Accept ``y1`` where finite and |theta| < limit; freeze and mark the others.  Shapes: (15, Q), (Q,)."""
    finite = torch.isfinite(y1).all(0) if finite is None else finite
    good = finite & (y1[4].abs() < pitch_limit)
    new_fail = ok & ~good
    code = torch.where(finite, STATUS_PITCH_SINGULAR, STATUS_NONFINITE).to(status.dtype)
    status = torch.where(new_fail, code, status)
    ok = ok & good
    return torch.where(ok, y1, y), ok, status, n_ok + ok.to(n_ok.dtype)


def _make_step(integrator: Integrator, terms: Terms, pitch_limit: float):
    def step(y, cmd, p: VehicleParams, xi, h, ok, status, n_ok):
        y1 = integrator.advance(lambda z: rhs(z, cmd, p, xi, terms), y, h)
        return _check(y, y1, ok, status, n_ok, pitch_limit)

    return step


@functools.lru_cache(maxsize=32)
def _compiled_step(integrator: Integrator, terms: Terms, pitch_limit: float):
    """The step on tuples of (Q,) rows, every operation pointwise over the batch, so inductor emits one fused loop
    (no (15, Q) intermediates between stages)."""
    tableau = integrator.tableau

    def step(y, cmd, P, h: float, ok, status, n_ok):
        p, c = VehicleParams.from_stacked(P), cmd.unbind(0)
        rows = tableau.step_rows(lambda z: rhs_rows(z, c, p, None, terms), y.unbind(0), h)
        finite = functools.reduce(torch.logical_and, [torch.isfinite(r) for r in rows])
        return _check(y, torch.stack(rows, 0), ok, status, n_ok, pitch_limit, finite)

    return torch.compile(step, dynamic=False, fullgraph=True)


def _law_commands(law: ControlLaw, t: float, y: torch.Tensor, Q: int, dtype) -> torch.Tensor:
    """Evaluate the law and return its commands.  Shape: (3, Q)."""
    out = law(t, y[:12].T, y[12:].T)
    if not isinstance(out, torch.Tensor) or out.dtype != dtype:
        raise ValueError(f"control law must return a {dtype} tensor of shape (Q, 3), got "
                         f"{getattr(out, 'dtype', type(out).__name__)}")
    if out.shape not in ((Q, 3), (3,)):
        raise ValueError(f"control law must return shape ({Q}, 3) or (3,), got {tuple(out.shape)}")
    return out.T.expand(3, Q) if out.ndim == 2 else out.unsqueeze(1).expand(3, Q)


# --- simulate
# ---------------------------------------------------------------------------------------------------
def simulate(vehicle: Vehicle, x0, controls, t, *, method: str | Integrator = "rk4", actuator0=None,
             strict: bool = False, dtype: torch.dtype = torch.float64, progress: bool = False,
             terms: Terms = Terms(), pitch_limit: float = DEFAULT_PITCH_LIMIT, compile: bool | str = "auto",
             record_every: int = 1, threads: int | None = None) -> Trajectory:
    """Integrate Q vehicles over the time grid ``t``; see the module docstring.

    ``terms`` switches model terms off (``Terms.conservative()``: D = g = tau = 0); ``compile`` picks the engine
    (``"auto"``, ``False``, ``True``, ``"kernel"``); ``record_every=k`` keeps every k-th time point;
    ``threads`` fixes the thread count; ``strict=True`` raises :class:`SimulationError` naming the first failed
    trajectory and time."""
    if dtype not in (torch.float32, torch.float64):
        raise ValueError(f"dtype must be torch.float64 or torch.float32, got {dtype}")
    if not isinstance(vehicle, Vehicle):
        raise TypeError(f"vehicle must be a Vehicle (e.g. remus100()), got {type(vehicle).__name__}")
    if not isinstance(terms, Terms):
        raise TypeError(f"terms must be a Terms, got {type(terms).__name__}")
    if not 0 < pitch_limit < math.pi / 2:
        raise ValueError(f"pitch_limit must be in (0, pi/2) rad, got {pitch_limit}")
    if compile not in (True, False, "auto", "kernel"):
        raise ValueError(f"compile must be 'auto', False, True or 'kernel', got {compile!r}")
    integrator = get_integrator(method)
    t = _as_time(t)
    N = t.numel() - 1
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1 or N % record_every:
        raise ValueError(f"record_every must be a positive integer that divides the number of steps N = {N}, "
                         f"got {record_every!r}")
    x0 = _as_x0(x0, dtype)
    law = controls if callable(controls) and not isinstance(controls, (torch.Tensor, ControlSchedule)) else None
    cmd_sched = None if law is not None else _as_schedule(controls, t, dtype)
    a0 = None if actuator0 is None else _as_tensor("actuator0", actuator0, dtype)
    if a0 is not None and (a0.ndim not in (1, 2) or a0.shape[-1] != 3):
        raise ValueError(f"actuator0 must have shape (3,) or (Q, 3) [delta_r, delta_s, n], got {tuple(a0.shape)}")
    Q = _batch_size(vehicle=vehicle.batch_size, x0=x0.shape[0] if x0.ndim == 2 else None,
                    controls=cmd_sched.shape[0] if cmd_sched is not None and cmd_sched.ndim == 3 else None,
                    actuator0=a0.shape[0] if a0 is not None and a0.ndim == 2 else None)
    kernel = _kernel_for(compile, integrator, dtype)
    n_threads = threads_for(Q, threads, crossover=KERNEL_THREAD_CROSSOVER) if kernel is not None else 1
    with intra_op_threads(Q, threads, crossover=TENSOR_THREAD_CROSSOVER):
        run = _Run(vehicle, Q, dtype, t, record_every, pitch_limit)
        run.start(x0, a0, law, cmd_sched)
        bar = Progress(N, f"simulate Q={Q} {integrator.name}{' (kernel)' if kernel else ''}", enabled=progress)
        if kernel is not None:
            run.integrate_kernel(kernel, terms, law, cmd_sched, bar, strict, n_threads)
        else:
            run.integrate_tensor(integrator, terms, law, cmd_sched, bar, strict, compile is True)
        bar.update(N - bar.n)
        bar.close()
        return run.finish(law, cmd_sched, strict, integrator.name)


def _kernel_for(compile, integrator: Integrator, dtype: torch.dtype):
    """The C kernel when ``compile`` asks for it and it applies (rk4, float64, a compiler), else ``None``."""
    if compile not in ("auto", "kernel"):
        return None
    why = None
    if not (isinstance(integrator, FixedStep) and integrator.tableau == get_integrator("rk4").tableau):
        why = f"it integrates with rk4 only (method is {integrator.name!r})"
    elif dtype != torch.float64:
        why = f"it computes in float64 only (dtype is {dtype})"
    fn = None if why else load_kernel()
    if fn is None and why is None:
        why = "no C compiler could build it on this machine (set CC, or NEUROFUZZY_NO_KERNEL=0)"
    if why and compile == "kernel":
        raise ValueError(f"compile='kernel' cannot run: {why}; use compile='auto' or False")
    return fn


class _Run:
    """The state of one ``simulate`` call: inputs, the integration loop of either engine, the records."""

    def __init__(self, vehicle: Vehicle, Q: int, dtype: torch.dtype, t: torch.Tensor, every: int, pitch_limit: float):
        self.Q, self.dtype, self.t, self.every, self.pitch_limit = Q, dtype, t, every, float(pitch_limit)
        self.N = t.numel() - 1
        self.p = pack(vehicle, Q, dtype)
        self.limits = actuator_limits(self.p)  # (3, Q)
        R = self.N // every + 1
        self.states = torch.empty(Q, R, 12, dtype=dtype)
        self.actuators = torch.empty(Q, R, 3, dtype=dtype)
        self.law_cmds = None  # a law's commands at the recorded times, (R, 3, Q)
        self.first_raw = None  # a law's first commands, when they had to be evaluated to start the actuators

    def start(self, x0, a0, law, cmd_sched) -> None:
        Q, dtype, limits = self.Q, self.dtype, self.limits
        y = torch.empty(15, Q, dtype=dtype)
        y[:12] = x0.T if x0.ndim == 2 else x0.unsqueeze(1)
        if a0 is not None:
            y[12:] = saturate((a0.T if a0.ndim == 2 else a0.unsqueeze(1)).expand(3, Q), limits)
        elif law is None:
            y[12:] = saturate(self._commands(cmd_sched, 0), limits)
        else:  # actuators start at the law's first (saturated) command, evaluated with actuators at zero
            y[12:] = 0.0
            self.first_raw = _law_commands(law, float(self.t[0]), y, Q, dtype)
            y[12:] = saturate(self.first_raw, limits)
        if law is not None:
            self.law_cmds = torch.empty(self.states.shape[1], 3, Q, dtype=dtype)
        self.status = torch.zeros(Q, dtype=torch.int8)
        self.bad0 = y[4].abs() >= self.pitch_limit
        self.status[self.bad0] = STATUS_PITCH_SINGULAR
        self.n_ok = torch.zeros(Q, dtype=torch.int64)
        self.y = y
        self.states[:, 0], self.actuators[:, 0] = y[:12].T, y[12:].T

    def _commands(self, cmd_sched: torch.Tensor, k: int) -> torch.Tensor:
        """Raw commands at time index k.  Shape: (3, Q) (a shared schedule broadcast)."""
        c = cmd_sched[:, k].T if cmd_sched.ndim == 3 else cmd_sched[k].unsqueeze(1)
        return c.expand(3, self.Q)

    def _law_step(self, law, k: int) -> torch.Tensor:
        raw = self.first_raw if (k == 0 and self.first_raw is not None) else \
            _law_commands(law, float(self.t[k]), self.y, self.Q, self.dtype)
        if k % self.every == 0:
            self.law_cmds[k // self.every] = raw
        return raw

    def integrate_kernel(self, fn, terms: Terms, law, cmd_sched, bar, strict: bool, n_threads: int) -> None:
        P = self.p.stacked().contiguous()
        xi = strip_positions(torch.float64).flatten().contiguous()
        hs = (self.t[1:] - self.t[:-1]).contiguous()
        y, flags, N, r = self.y.contiguous(), kernel_flags(terms), self.N, 1
        # one call for the whole run unless a progress bar or a strict stop needs the steps in 1 % chunks (each
        # call ends with the threads waiting for each other)
        step = 1 if law is not None else (max(1, N // 100) if (bar.enabled or strict) else N)
        # threads are started for every call: worth it only for a call of many vehicle-steps (a closed-loop law
        # calls once per step, where starting two threads costs more than the step)
        n_threads = n_threads if self.Q * step >= KERNEL_CALL_MIN_WORK else 1
        for s in range(0, N, step):
            e = min(N, s + step)
            if law is not None:
                cmds = self._law_step(law, s).unsqueeze(0).contiguous()  # (1, 3, Q)
            elif cmd_sched.ndim == 3:
                cmds = cmd_sched[:, s:e].permute(1, 2, 0).contiguous()  # (steps, 3, Q)
            else:
                cmds = cmd_sched[s:e].unsqueeze(-1).contiguous()  # (steps, 3, 1)
            r += run_kernel(fn, y, cmds, P, xi, hs[s:e], self.status, self.n_ok, self.pitch_limit, flags,
                            self.every, s, self.states, self.actuators, r, n_threads)
            if e % max(1, N // 100) == 0 or e == N:
                bar.update(e - bar.n)
                if strict and bool((self.status != STATUS_OK).any()):
                    break
        self.y, self.recorded = y, r

    def integrate_tensor(self, integrator: Integrator, terms: Terms, law, cmd_sched, bar, strict: bool,
                         compile: bool) -> None:
        xi = strip_positions(self.dtype)
        h_all = (self.t[1:] - self.t[:-1]).tolist()
        step = _stepper(integrator, terms, self.pitch_limit, self.p, xi, self.t, compile)
        y, ok, status, n_ok = self.y, ~self.bad0, self.status, self.n_ok
        out = _Recorder(self.states, self.actuators, self.every)
        chunk = max(1, self.N // 100)
        with contextlib.ExitStack() as stack:
            for k in range(self.N):
                if k == 1 and compile and law is None and not integrator.adaptive:
                    # compiled and guard-checked on the first call; later calls have inputs of the same shapes,
                    # dtypes and strides, so dynamo's per-call guard evaluation is skipped (about 15 % of a step
                    # at Q = 729)
                    stack.enter_context(torch.compiler.set_stance("default", skip_guard_eval_unsafe=True))
                self.y = y
                raw = self._law_step(law, k) if law is not None else self._commands(cmd_sched, k)
                c = saturate(raw, self.limits).contiguous()
                y, ok, status, n_ok = step(y, c, h_all[k], ok, status, n_ok)
                out.record(k + 1, y)
                if (k + 1) % chunk == 0:
                    bar.update(chunk)
                    if strict and not bool(ok.all()):
                        break
        self.y, self.status, self.n_ok = y, status, n_ok
        self.recorded = out.finish()

    def finish(self, law, cmd_sched, strict: bool, method: str) -> Trajectory:
        Q, N, every = self.Q, self.N, self.every
        R = self.states.shape[1]
        if self.recorded < R:  # a strict early stop: the unrecorded rows repeat the last recorded one
            self.states[:, self.recorded:] = self.states[:, self.recorded - 1: self.recorded]
            self.actuators[:, self.recorded:] = self.actuators[:, self.recorded - 1: self.recorded]
        if law is not None:
            self.law_cmds[R - 1] = _law_commands(law, float(self.t[N]), self.y, Q, self.dtype)
        status = self.status
        grid_fail = torch.where(status == STATUS_OK, -1, torch.where(self.bad0, 0, self.n_ok + 1))
        if strict and bool((status != STATUS_OK).any()):
            _raise_first_failure(status, grid_fail, self.t)
        # on the recorded grid: the first recorded index at or after the first state that could not be computed
        fail_index = torch.where(grid_fail < 0, -1, torch.div(grid_fail + every - 1, every, rounding_mode="floor"))
        if law is not None:
            commands = self.law_cmds.permute(2, 0, 1).contiguous()
        else:
            commands = cmd_sched[..., ::every, :].expand(Q, R, 3).contiguous()
        return Trajectory(t=self.t[::every].contiguous(), states=self.states, commands=commands,
                          actuators=self.actuators, status=status, fail_index=fail_index, method=method)


def _stepper(integrator, terms, pitch_limit, p, xi, t, compile):
    """``step(y, cmd, h, ok, status, n_ok) -> (y, ok, status, n_ok)`` for one interval."""
    if integrator.adaptive:
        h_sub = [float((t[1:] - t[:-1]).min())]

        def adaptive_step(y, c, h, ok, status, n_ok):
            y1, h_sub[0], _ = integrator.advance(lambda z: rhs(z, c, p, xi, terms), y, h, h_sub[0], ok)
            return _check(y, y1, ok, status, n_ok, pitch_limit)

        return adaptive_step
    if compile:
        dt = t[1:] - t[:-1]
        if float(dt.max() - dt.min()) > 1e-9 * float(dt.max()):
            raise ValueError("compile=True needs a uniformly spaced t (one compiled step size)")
        h_const, P = float(t[-1] - t[0]) / (t.numel() - 1), p.stacked()
        compiled = _compiled_step(integrator, terms, pitch_limit)
        return lambda y, c, h, ok, s, n: compiled(y, c, P, h_const, ok, s, n)
    fixed = _make_step(integrator, terms, pitch_limit)
    return lambda y, c, h, ok, s, n: fixed(y, c, p, xi, h, ok, s, n)


class _Recorder:
    """Collects every ``every``-th augmented state into the output layout (batch, time, ...), a chunk of records at
    a time (a per-step strided write, or one transpose at the end, is several times slower)."""

    CHUNK = 64

    def __init__(self, states: torch.Tensor, actuators: torch.Tensor, every: int):
        self.states, self.actuators, self.every = states, actuators, every
        Q = states.shape[0]
        self.buf = torch.empty(self.CHUNK, 15, Q, dtype=states.dtype)
        self.start, self.n = 1, 0  # record index of buf[0] (index 0, the initial state, is written already)

    def record(self, k: int, y: torch.Tensor) -> None:
        if k % self.every:
            return
        self.buf[self.n] = y
        self.n += 1
        if self.n == self.CHUNK:
            self.flush()

    def flush(self) -> None:
        if self.n:
            sl, blk = slice(self.start, self.start + self.n), self.buf[: self.n]
            self.states[:, sl] = blk[:, :12].permute(2, 0, 1)
            self.actuators[:, sl] = blk[:, 12:].permute(2, 0, 1)
            self.start, self.n = self.start + self.n, 0

    def finish(self) -> int:
        """Flush; the number of records written (index 0 included)."""
        self.flush()
        return self.start


def _raise_first_failure(status: torch.Tensor, fail_index: torch.Tensor, t: torch.Tensor) -> None:
    failed = torch.nonzero(status != STATUS_OK).flatten()
    j = int(failed[torch.argmin(fail_index[failed])])
    k = int(fail_index[j])
    raise SimulationError(f"trajectory {j} became {STATUS_NAMES[int(status[j])]} at t = {float(t[k]):.6g} s "
                          f"(time index {k}); {failed.numel()} of {status.numel()} trajectories failed")
