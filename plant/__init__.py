"""The shared plant of grfbench: the Husky Reduced Order Model (HROM).

Public names:

* :class:`HROM` - the plant (``derivative``, ``step``, ``step_into``, ``simulate``,
  ``foot_positions``, ``foot_velocities``, ``ground_forces``, ``standing_state``, ``leg_ik``);
* :class:`HuskyParams`, :class:`GroundParams`, :data:`GRAVITY_MPS2` - parameters (SI units);
* :mod:`plant.state` - the 42-entry state layout;
* :mod:`plant.kinematics` - leg forward/inverse kinematics, leg Jacobian (NumPy);
* :mod:`plant.fast` - the numba kernels (imported on first use of the fast backend).
"""

from . import state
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
from .params import GRAVITY_MPS2, GroundParams, HuskyParams

__all__ = [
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
