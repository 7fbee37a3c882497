"""The shared plant of grfbench: the Husky Reduced Order Model (HROM).

Public names:

* :class:`HROM` - the plant (``derivative``, ``step``, ``step_into``, ``simulate``,
  ``foot_positions``, ``foot_velocities``, ``ground_forces``, ``leg_forces``, ``standing_state``, ``leg_ik``);
* :class:`HuskyParams`, :class:`GroundParams`, :class:`ActuatorParams`, :data:`GRAVITY_MPS2` - parameters (SI units);
* :mod:`plant.actuators` - the actuator limits (leg yield, joint stops, input clipping; docs/plant.md 2d);
* :mod:`plant.state` - the state layout (the paper's 42 entries and the contact state);
* :mod:`plant.kinematics` - leg forward/inverse kinematics, leg Jacobian (NumPy);
* :mod:`plant.layout` - :class:`~plant.layout.Layout`, the one way a flat buffer is declared;
* the numba kernels, each the compiled twin ``name_fast.py`` of the reference ``name.py`` (imported on first
  use of the fast backend): :mod:`plant.params_fast` (the packed parameters), :mod:`plant.kinematics_fast`,
  :mod:`plant.ground_fast`, :mod:`plant.dynamics_fast`, :mod:`plant.integrate_fast`, :mod:`plant.actuators_fast`,
  :mod:`plant.gait_fast`.
"""

from . import (
    numba_cache,  # noqa: F401 (first: on import it points numba at a cache per state of the sources)
    state,
)
from .exceptions import (
    GrfbenchError,
    InputError,
    ScenarioError,
    ShapeError,
    SingularSupportError,
    SolverError,
    UnknownNameError,
)
from .hrom import BACKENDS, HROM
from .kinematics import (
    leg_ik,
    leg_ik_accelerations,
    leg_ik_rates,
    leg_jacobian,
    leg_jacobian_rate_term,
    leg_vector,
    leg_velocity,
)
from .params import GRAVITY_MPS2, ActuatorParams, GroundParams, HuskyParams

__all__ = [
    "ActuatorParams",
    "BACKENDS",
    "GRAVITY_MPS2",
    "GroundParams",
    "GrfbenchError",
    "HROM",
    "HuskyParams",
    "InputError",
    "ScenarioError",
    "ShapeError",
    "SingularSupportError",
    "SolverError",
    "UnknownNameError",
    "leg_ik",
    "leg_ik_accelerations",
    "leg_ik_rates",
    "leg_jacobian",
    "leg_jacobian_rate_term",
    "leg_vector",
    "leg_velocity",
    "state",
]
