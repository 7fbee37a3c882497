"""``clip``: a naive enforcer plugin for grfbench -- clip each stance foot's TIP force into its friction pyramid.

The body PD's target acceleration ``a = K (x_r - x_p)`` [m/s^2] is split into the two stance feet's forces by the
TIP model (:func:`governors.tip.grf_from_acceleration`); each foot's force is clipped into its pyramid (the normal
component up to ``u_min``, the tangential one scaled down until every face ``mu_s u_n - (c_k u_t1 + s_k u_t2) >= 0``
holds) and the clipped forces are mapped back to the acceleration they produce, ``a = (u_1 + u_2) / m + g``.

A hostile or invalid observation (NaN, wrong shapes, ``mass`` <= 0, ...) gives ``a = 0`` flagged as a fallback with
a status naming the field (:func:`governors.validate.problem`), coincident stance feet a flagged
``singular_support`` fallback: the enforcer contract (``grfbench check-enforcer clip``).
"""

from __future__ import annotations

import numpy as np

from governors import tip, validate
from governors.base import Command, Observation
from plant.exceptions import SingularSupportError
from plant.params import GRAVITY_MPS2

__version__ = "0.1.0"


class ClipEnforcer:
    """Clip the target's per-foot TIP forces into the friction pyramids; stateless, deterministic."""

    name = "clip"
    enforces_model_constraint = False
    """The TIP split of the clipped acceleration is not the clipped forces: the model rows may still be violated."""
    reads_support = True
    """It splits the force over the stance feet, so a degenerate support falls back (flagged)."""

    def reset(self, obs: Observation) -> None:
        """Nothing to forget: the enforcer keeps no state."""

    def command(self, obs: Observation) -> Command:
        """The clipped command; never raises (a bad observation gives a flagged zero-acceleration fallback)."""
        problem = validate.problem(obs, dt=False)
        if problem:
            return _fallback(problem)
        target = obs.K @ (obs.x_r - obs.x_p)
        try:
            forces = tip.grf_from_acceleration(obs.x_p[0:3], obs.stance_feet, target, obs.mass)
            frame = tip.surface_frame(obs.surface_normal)
        except (SingularSupportError, ValueError) as exc:
            return _fallback(f"singular_support: {exc}" if isinstance(exc, SingularSupportError) else str(exc))
        clipped = np.array([clip_force(u, frame, obs.mu_s, obs.u_min, obs.friction_faces) for u in forces])
        if np.array_equal(clipped, forces):
            return Command(a=target, grf=forces)
        a = clipped.sum(axis=0) / obs.mass + GRAVITY_MPS2
        if not np.all(np.isfinite(a)):
            return _fallback("non_finite_result")
        return Command(a=a, grf=clipped, status="clipped")


def clip_force(u: np.ndarray, frame: np.ndarray, mu_s: float, u_min: float, faces: np.ndarray) -> np.ndarray:
    """One foot's force (3,) [N] clipped into its pyramid: the normal component raised to ``u_min`` [N], the
    tangential component scaled down (direction kept) onto the faces ``[c_k, s_k]`` of coefficient ``mu_s``.

    ``frame`` holds the surface's tangents and normal as rows (:func:`governors.tip.surface_frame`).
    """
    t1, t2, normal = frame @ u
    normal = max(normal, u_min)
    reach = faces[:, 0] * t1 + faces[:, 1] * t2  # each face's tangential load per unit of scale
    limits = [mu_s * normal / r for r in reach if r > 0.0]
    scale = min([1.0, *limits])
    if scale == 1.0 and normal == (frame @ u)[2]:
        return u
    return frame.T @ np.array([scale * t1, scale * t2, normal])


def _fallback(status: str) -> Command:
    return Command(a=np.zeros(3), status=f"{status}; fallback: zero acceleration", fallback=True)
