"""The robot on MuJoCo: a second, independent plant for the same controller and enforcers (docs/mujoco.md).

* :class:`MujocoParams` -- what MuJoCo needs beyond the HROM's parameters (leg links, armature, foot
  radius, contact and solver options), each default documented;
* :func:`build_mjcf` -- the MJCF text generated from :class:`plant.params.HuskyParams`;
* :class:`MujocoPlant` -- the plant: leg input in, HROM-layout state, feet and contact forces out;
* :mod:`plant.mujoco.convert` / :mod:`plant.mujoco.fast` -- the state mapping and the compiled step.

The package is named after the simulator; ``import mujoco`` inside it is the simulator (absolute import).
"""

from .model import build_mjcf, servo_inertias, trunk_inertial
from .params import CONES, MujocoParams
from .plant import MujocoPlant

__all__ = ["CONES", "MujocoParams", "MujocoPlant", "build_mjcf", "servo_inertias", "trunk_inertial"]
