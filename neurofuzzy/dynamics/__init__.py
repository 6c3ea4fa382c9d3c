"""Batched 6-DOF vehicle dynamics (eq. 3, Fossen's vector form): vehicles, controls, integrators,
``simulate``.

The default vehicle is REMUS 100 as in ``shared/reference/remus100.md``. Every coefficient may be a float or a
(Q,) tensor, so one :func:`simulate` call integrates Q vehicles.

Naming: SNAME names are used throughout (roll phi, pitch theta, yaw psi); the paper calls yaw phi, pitch psi and
roll theta.

Shape:
    states ``(batch, time, state)`` with state order :data:`STATE_NAMES`; controls ``(batch, time, control)`` with
    control order :data:`CONTROL_NAMES`.
"""

from neurofuzzy.dynamics.coefficients import COEFFICIENTS, DERIVED, PRIMARY, Coefficient
from neurofuzzy.dynamics.controls import ControlSchedule, DepthHeadingAutopilot
from neurofuzzy.dynamics.integrators import (INTEGRATORS, Adaptive, ButcherTableau, FixedStep, get_integrator,
                                             register_integrator)
from neurofuzzy.dynamics.library import (KINDS, Envelope, ManeuverBatch, ManeuverKind, draw_maneuvers,
                                         register_maneuver_kind)
from neurofuzzy.dynamics.maneuvers import MANEUVERS, make_maneuver, register_maneuver
from neurofuzzy.dynamics.simulate import DEFAULT_PITCH_LIMIT, simulate
from neurofuzzy.dynamics.status import (STATUS_NAMES, STATUS_NONFINITE, STATUS_OK, STATUS_PITCH_SINGULAR,
                                        SimulationError)
from neurofuzzy.dynamics.terms import Terms
from neurofuzzy.dynamics.trajectory import CONTROL_NAMES, STATE_NAMES, Trajectory
from neurofuzzy.dynamics.vehicle import Vehicle, load_vehicle, remus100

__all__ = [
    "STATE_NAMES", "CONTROL_NAMES", "Vehicle", "remus100", "load_vehicle", "COEFFICIENTS", "Coefficient",
    "simulate", "Trajectory", "SimulationError", "Terms", "STATUS_NAMES", "ControlSchedule", "DepthHeadingAutopilot",
    "MANEUVERS", "make_maneuver", "register_maneuver", "Envelope", "ManeuverBatch", "ManeuverKind", "KINDS",
    "draw_maneuvers", "register_maneuver_kind", "INTEGRATORS", "register_integrator", "ButcherTableau", "FixedStep", "Adaptive",
]
