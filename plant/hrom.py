"""The Husky Reduced Order Model as one object: :class:`HROM`.

``HROM(husky, ground, backend)`` bundles the parameters with the equations of
motion, the RK4 step, the foot kinematics, the ground model and inverse
kinematics. Two backends compute the same thing:

* ``"fast"`` (default): the numba kernels of :mod:`plant.kinematics_fast`, :mod:`plant.dynamics_fast` and
  :mod:`plant.integrate_fast` on the parameters packed by :mod:`plant.params_fast`;
* ``"reference"``: the readable NumPy modules (:mod:`plant.kinematics`,
  :mod:`plant.ground`, :mod:`plant.dynamics`, :mod:`plant.integrate`).

The tests hold them equal to 1e-12. Every public method validates its input
and raises :class:`~plant.exceptions.InputError` (or :class:`ShapeError`)
naming the argument; :meth:`HROM.step_into` is the documented unchecked
in-place variant for inner loops.
"""

from __future__ import annotations

import math

import numpy as np

from . import actuators as act_model
from . import dynamics, integrate
from . import kinematics as kin
from . import state as S
from . import validation as check
from .exceptions import InputError, UnknownNameError
from .params import ActuatorParams, GroundParams, HuskyParams

BACKENDS = ("fast", "reference")

_F64 = np.dtype(np.float64)


class HROM:
    """Husky Reduced Order Model plant.

    Parameters
    ----------
    husky : HuskyParams, optional
        Body and leg geometry (default ``HuskyParams()``).
    ground : GroundParams, optional
        Ground model (default ``GroundParams()``).
    backend : {"fast", "reference"}
        ``"fast"``: numba kernels (first use compiles or loads them from the cache);
        ``"reference"``: plain NumPy.
    actuators : ActuatorParams, optional
        Actuator limits (docs/plant.md 2d; :mod:`plant.actuators`). None, or limits all infinite: none, and the
        step is the unlimited one bit for bit. With limits, :attr:`limits_hit` holds the last step's limit bits.

    Notes
    -----
    State layout: :mod:`plant.state` (``STATE_SIZE`` = 54 entries: the paper's 42, ``R_B`` row-major,
    ``w_B`` in the body frame, then the contact state: stick-slip anchors and sliding odometers).
    Input ``u_L`` (12,): joint accelerations ``[phidd(4), gammadd(4), rdd(4)]``.
    A state built by hand gets a fresh contact state (anchors under the feet) from
    :meth:`with_contact_at_feet`.
    """

    def __init__(self, husky: HuskyParams | None = None, ground: GroundParams | None = None,
                 backend: str = "fast", actuators: ActuatorParams | None = None) -> None:
        if husky is None:
            husky = HuskyParams()
        if ground is None:
            ground = GroundParams()
        if not isinstance(husky, HuskyParams):
            raise InputError("husky", husky, "a HuskyParams instance")
        if not isinstance(ground, GroundParams):
            raise InputError("ground", ground, "a GroundParams instance")
        if backend not in BACKENDS:
            raise UnknownNameError("backend", backend, BACKENDS)
        if actuators is not None and not isinstance(actuators, ActuatorParams):
            raise InputError("actuators", actuators, "an ActuatorParams instance or None")
        self.actuators = actuators
        self._limited = actuators is not None and actuators.enabled
        self._limits_hit = np.zeros(S.N_LEGS, dtype=np.int64)
        self.husky = husky
        self.nominal_husky = husky
        self.ground = ground
        self.backend = backend
        self._external_force: np.ndarray | None = None
        self._fast = backend == "fast"
        if self._fast:  # imported here: the reference backend does not load numba
            from plant import actuators_fast, dynamics_fast, integrate_fast, kinematics_fast, params_fast

            self._kinematics_fast = kinematics_fast
            self._dynamics_fast = dynamics_fast
            self._integrate_fast = integrate_fast
            self._params_fast = params_fast
            self._actuators_fast = actuators_fast
            self.body_array, self.ground_array = params_fast.pack_params(husky, ground, actuators)
            # the step kernel for this ground, chosen once (integrate_fast.rk4_step_into's two branches)
            self._step_kernel = (integrate_fast.rk4_step_level_into if ground.level and ground.uniform
                                 else integrate_fast.rk4_step_surface_into)
            if self._limited:
                self._step_kernel = actuators_fast.rk4_step_limited_into
            self._work = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE))  # RK4 scratch: one HROM per thread
            self._u_zero = np.zeros(S.INPUT_SIZE)

    def __repr__(self) -> str:
        return (f"HROM(husky={self.husky!r}, ground={self.ground!r}, backend={self.backend!r}, "
                f"actuators={self.actuators!r})")

    @property
    def limits_hit(self) -> np.ndarray:
        """The limit bits per leg of the last step (4,) int (:data:`plant.actuators.LIMIT_YIELD` = 1, ``_STOP`` = 2,
        ``_RATE`` = 4, ``_ACCEL`` = 8; zeros without limits); a copy."""
        if self._fast and self._limited:
            return self.body_array[self._params_fast.B_LIMITS:self._params_fast.B_LIMITS + 4].astype(np.int64)
        return self._limits_hit.copy()

    # ------------------------------------------------------------------ disturbances (the plant's truth only)
    @property
    def external_force_N(self) -> np.ndarray:
        """The external force on the body CoM, world frame (3,) [N] (a copy; zero unless set)."""
        return np.zeros(3) if self._external_force is None else self._external_force.copy()

    def set_external_force(self, force_N) -> None:
        """Apply a force on the body CoM, world frame [N], from the next step on until set again (a push).

        The force has no moment about the CoM. ``set_external_force([0, 0, 0])`` (or ``None``) removes it.
        """
        force = np.zeros(3) if force_N is None else np.array(check.array("force_N", force_N, (3,)), dtype=float)
        self._external_force = None if not np.any(force) else force
        if self._fast:
            self._params_fast.set_external_force(self.body_array, force)

    def set_body_mass(self, mass_kg: float) -> None:
        """Change the body mass to ``mass_kg`` [kg] from the next step on, the inertia scaled with it.

        ``husky`` becomes ``nominal_husky.with_mass(mass_kg)`` (:meth:`plant.params.HuskyParams.with_mass`:
        a payload spread like the body's mass, the CoM and hips unchanged); ``nominal_husky`` keeps the
        constructor's parameters.
        """
        self.husky = self.nominal_husky.with_mass(mass_kg)
        if self._fast:
            self._params_fast.set_body_mass(self.body_array, self.nominal_husky, mass_kg)

    # ------------------------------------------------------------------ input checks
    @staticmethod
    def _vector(field: str, value, size: int) -> np.ndarray:
        # Cheap path for the common case (a float64 ndarray of the right shape); finiteness is
        # checked by the caller (inside the kernel for the fast backend).
        if type(value) is np.ndarray and value.dtype == _F64 and value.shape == (size,):
            return value
        return check.array(field, value, (size,))

    @staticmethod
    def _raise_non_finite(field: str, arr: np.ndarray) -> None:
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise InputError(f"{field}[{bad}]", float(arr[bad]), "a finite real number")

    @staticmethod
    def _dt(dt) -> float:
        if type(dt) is float and dt > 0.0 and dt < math.inf:
            return dt
        return check.positive("dt", dt, "s")

    def _state(self, x) -> np.ndarray:
        x = self._vector("x", x, S.STATE_SIZE)
        if not np.isfinite(x).all():
            self._raise_non_finite("x", x)
        return x

    def _input(self, u_L) -> np.ndarray:
        if u_L is None:
            return np.zeros(S.INPUT_SIZE)
        u_L = self._vector("u_L", u_L, S.INPUT_SIZE)
        if not np.isfinite(u_L).all():
            self._raise_non_finite("u_L", u_L)
        return u_L

    # ------------------------------------------------------------------ dynamics
    def derivative(self, x, u_L=None) -> np.ndarray:
        """``xdot = f(x, u_L, u_g(x))`` (STATE_SIZE,), with the ground forces of the ground model.

        Parameters
        ----------
        x : array_like (STATE_SIZE,)
            State.
        u_L : array_like (12,), optional
            Joint accelerations [rad/s^2, m/s^2]; zero if omitted.
        """
        x = self._state(x)
        u_L = self._input(u_L)
        if not self._fast:
            if self._limited:  # the yield rule (plant.actuators.derivative; u_L as given, not clipped)
                return act_model.derivative(x, u_L, self.husky, self.ground, self.actuators, self._external_force)[0]
            return dynamics.derivative(x, u_L, self.husky, self.ground, self._external_force)
        out = np.empty(S.STATE_SIZE)
        if self._limited:
            self._actuators_fast.derivative_limited_into(x, u_L, self.body_array, self.ground_array, out)
        else:
            self._dynamics_fast.derivative_into(x, u_L, self.body_array, self.ground_array, out)
        return out

    def step(self, x, u_L, dt: float) -> np.ndarray:
        """Contact update, one RK4 step (``u_L`` held) and re-orthonormalisation of ``R_B``; returns a new state.

        The contact state (anchors, odometers) is updated once for ``x`` and held over the step
        (:func:`plant.ground.update_contact_state`).

        Parameters
        ----------
        x : array_like (STATE_SIZE,)
            State at the start of the step; must be finite.
        u_L : array_like (12,) or None
            Joint accelerations over the step [rad/s^2, m/s^2]; None means zero.
        dt : float
            Step [s], finite and > 0.

        Raises
        ------
        InputError, ShapeError
            On a wrong shape, a non-finite entry (the message names it) or ``dt <= 0``.
        """
        dt = self._dt(dt)
        if self._limited:
            out = np.empty(S.STATE_SIZE)
            self.step_into(self._state(x), np.ascontiguousarray(self._input(u_L)), dt, out)
            return out
        if not self._fast:
            return integrate.rk4_step(self._state(x), self._input(u_L), dt, self.husky, self.ground,
                                      self._external_force)
        x = self._vector("x", x, S.STATE_SIZE)
        u_L = self._u_zero if u_L is None else self._vector("u_L", u_L, S.INPUT_SIZE)
        out = np.empty(S.STATE_SIZE)
        status = self._integrate_fast.checked_rk4_step_into(x, u_L, dt, self.body_array, self.ground_array, self._work,
                                                            out)
        if status != 0:
            self._raise_non_finite("x" if status == 1 else "u_L", x if status == 1 else u_L)
        return out

    def step_into(self, x: np.ndarray, u_L: np.ndarray, dt: float, out: np.ndarray) -> None:
        """Unchecked in-place step: writes the next state into ``out`` (may be ``x`` itself).

        For inner loops that have validated their data once. ``x``, ``out`` must be C-contiguous
        float64 arrays of shape (STATE_SIZE,), ``u_L`` of shape (12,), ``dt`` > 0. Nothing is checked;
        bad input gives garbage (or a numba error), not a project exception.
        """
        if self._limited and not self._fast:
            out[:], self._limits_hit = act_model.rk4_step(x, u_L, dt, self.husky, self.ground, self.actuators,
                                                          self._external_force)
        elif not self._fast:
            out[:] = integrate.rk4_step(x, u_L, dt, self.husky, self.ground, self._external_force)
        else:
            if self._limited:
                self.body_array[self._params_fast.B_LIMITS:self._params_fast.B_LIMITS + 4] = 0.0
            self._step_kernel(x, u_L, dt, self.body_array, self.ground_array, self._work, out)

    def simulate(self, x0, u_L, dt: float, n_steps: int) -> np.ndarray:
        """Integrate ``n_steps`` steps from ``x0`` with constant ``u_L``; returns (n_steps + 1, STATE_SIZE)."""
        x = np.array(self._state(x0), dtype=float)
        u_L = np.ascontiguousarray(self._input(u_L))
        dt = self._dt(dt)
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise InputError("n_steps", n_steps, "an integer >= 0")
        traj = np.empty((int(n_steps) + 1, S.STATE_SIZE))
        traj[0] = x
        for k in range(int(n_steps)):
            self.step_into(traj[k], u_L, dt, traj[k + 1])
        return traj

    # ------------------------------------------------------------------ kinematics and ground
    def foot_positions(self, x) -> np.ndarray:
        """Foot positions, world frame (4, 3) [m]."""
        x = self._state(x)
        if not self._fast:
            return kin.foot_positions(x, self.husky)
        out = np.empty((4, 3))
        self._kinematics_fast.foot_positions(x, self.body_array, out)
        return out

    def foot_velocities(self, x) -> np.ndarray:
        """Foot velocities, world frame (4, 3) [m/s]."""
        x = self._state(x)
        if not self._fast:
            return kin.foot_velocities(x, self.husky)
        out = np.empty((4, 3))
        self._kinematics_fast.foot_velocities(x, self.body_array, out)
        return out

    def ground_forces(self, x) -> np.ndarray:
        """Ground reaction force on each foot, world frame (4, 3) [N] (with actuator limits: at the yield rates of
        the legs that yield, :func:`plant.actuators.yield_forces`)."""
        x = self._state(x)
        out = np.empty((4, 3))
        if self._limited and not self._fast:
            return act_model.yield_forces(x, self.husky, self.ground, self.actuators)[0]
        if self._limited:
            self._actuators_fast.ground_forces_limited(x, self.body_array, self.ground_array, out)
            return out
        if not self._fast:
            return dynamics.ground_forces(x, self.husky, self.ground)
        self._dynamics_fast.ground_forces(x, self.body_array, self.ground_array, out)
        return out

    def leg_forces(self, x) -> np.ndarray:
        """Axial compressive force of each leg at ``x`` (4,) [N]: the ground force (:meth:`ground_forces`) along the
        foot-to-hip direction; 0 for a foot in the air."""
        forces = self.ground_forces(x)
        return act_model.axial_forces(forces, act_model.leg_axes(self._state(x)))

    def sliding_feet(self, x) -> np.ndarray:
        """Which feet slide at ``x`` (4,) bool: at the friction limit on either horizontal axis.

        Under ``"stick_slip"``: the stick force would exceed ``mu_s u_z`` and the anchor is being
        dragged (the deflection is at the elastic limit). Under ``"regularised"`` (no stick): the
        foot's speed along an axis exceeds ``v_eps``. Feet in the air do not slide.
        """
        x = self._state(x)
        if not self._fast:
            return dynamics.sliding_feet(x, self.husky, self.ground)
        out = np.empty(4)
        self._dynamics_fast.sliding_feet(x, self.body_array, self.ground_array, out)
        return out > 0.0

    def surface_forces(self, x) -> np.ndarray:
        """Ground reaction force on each foot in the surface frame ``(u_1, u_2, u_n)`` (4, 3) [N]: along
        the uphill in-plane axis, along world y and along the surface normal (world components on level
        ground; :attr:`plant.params.GroundParams.surface_frame`)."""
        return self.ground_forces(x) @ self.ground.surface_frame.T

    def anchors(self, x) -> np.ndarray:
        """Stick-slip anchors stored in ``x``, in-plane coordinates per foot (4, 2) [m] (a copy; world (x, y)
        on level ground, ``(t_1 . p, y)`` on a slope)."""
        return self._state(x)[S.ANCHORS].reshape(S.N_LEGS, 2).copy()

    def slid_m(self, x) -> np.ndarray:
        """Sliding odometers stored in ``x``: distance each anchor was dragged in contact (4,) [m] (a copy)."""
        return self._state(x)[S.SLID].copy()

    def with_contact_at_feet(self, x) -> np.ndarray:
        """A copy of ``x`` with a fresh contact state: anchors at the feet, odometers at zero."""
        return dynamics.contact_state_at_feet(self._state(x), self.husky, self.ground)

    def standing_state(self, height: float | None = None, *, preload: bool = False) -> np.ndarray:
        """A state at rest, level (``R_B = I``), with the feet straight (vertically) under the hips.

        The CoM is above the world origin, where the ground plane passes: ``height`` is also its height
        above the surface, on a slope too. On a slope the feet stand on the tilted plane (the uphill legs
        shorter), the body stays level.

        Parameters
        ----------
        height : float, optional
            Body CoM height above the ground [m]; default ``husky.leg_length``.
        preload : bool
            False: feet exactly on the surface (zero ground force; the body then sinks to the
            static penetration). True: the legs are longer by ``weight / (4 k_gz)`` so each foot
            already carries a quarter of the weight along the surface normal, ``W cos(slope) / 4``
            (an equilibrium on level ground when the hips are symmetric about the CoM, as in the
            defaults); on a slope, under ``"stick_slip"``, the anchors are also set uphill of the feet
            so that each pad already holds ``W sin(slope) / 4`` up the slope (near the equilibrium: the
            moment of the friction about the CoM still shifts load to the downhill feet).

        Returns
        -------
        ndarray (STATE_SIZE,)
            With a fresh contact state (anchors at the feet or preloaded, odometers at zero).
        """
        height = self.husky.leg_length if height is None else check.positive("height", height, "m")
        hips = self.husky.hip_offsets
        depth = self.husky.weight_N / (4.0 * self.ground.k_gz) if preload else 0.0
        leg = height + hips[:, 2] + depth
        if not self.ground.level:
            leg = leg - self.ground.surface_height_m(hips[:, 0])
        if np.any(leg <= kin.MIN_LEG_LENGTH_M):
            raise InputError("height", height, f"a height above every hip (hip z offsets {hips[:, 2].tolist()} m)")
        x = np.zeros(S.STATE_SIZE)
        x[S.LENGTH] = leg
        x[S.ROTATION] = np.eye(3).ravel()
        x[S.POSITION] = [0.0, 0.0, height]
        if self.ground.level:
            return dynamics.contact_state_at_feet(x, self.husky)
        x = dynamics.contact_state_at_feet(x, self.husky, self.ground)
        if preload and self.ground.stick_slip:
            uphill_N = self.husky.weight_N * math.sin(self.ground.slope_rad) / 4.0
            x[S.ANCHORS.start:S.ANCHORS.stop:2] += uphill_N / self.ground.k_t
        return x

    def max_stable_dt(self, load_N: float | None = None, height: float | None = None) -> float:
        """Largest RK4 step [s] for which the stick-phase friction mode is stable (docs/plant.md 2, 2b).

        ``"regularised"``: ``dt_max = 2.785 v_eps / (mu_s u_z lambda_max(G_xy))`` for one foot
        carrying ``load_N`` (default: the full weight), worst leg. ``"stick_slip"``: the largest dt
        with every eigenvalue of the body held by four sticking feet
        (:func:`plant.dynamics.stick_mode_eigenvalues`) inside RK4's stability region (independent
        of the load). Both at the standing pose of body height ``height`` (default
        ``husky.leg_length``). ``step`` does not enforce it: check a scenario's dt once.
        """
        load = self.husky.weight_N if load_N is None else check.positive("load_N", load_N, "N")
        x = self.standing_state(height)
        if self.ground.stick_slip:
            return dynamics.max_stable_dt_for(dynamics.stick_mode_eigenvalues(x, self.husky, self.ground))
        v_eps_at_unit_dt = dynamics.min_stable_v_eps(x, self.husky, self.ground.mu_s, load, 1.0)
        return self.ground.v_eps / v_eps_at_unit_dt

    # ------------------------------------------------------------------ inverse kinematics
    def leg_ik(self, feet_body, feet_body_rate=None) -> tuple[np.ndarray, np.ndarray]:
        """Joint values and rates placing the feet at body-frame positions.

        Parameters
        ----------
        feet_body : array_like (4, 3)
            Foot positions relative to the CoM in the body frame (``l_h + l_f``) [m].
        feet_body_rate : array_like (4, 3), optional
            Their rates relative to the body, in the body frame [m/s]; zero if omitted.

        Returns
        -------
        q_L : ndarray (12,)
            ``[phi(4), gamma(4), r(4)]`` [rad, rad, m] (the state's first 12 entries).
        qd_L : ndarray (12,)
            ``[phid(4), gammad(4), rd(4)]`` [rad/s, rad/s, m/s] (the next 12).
        """
        return kin.joints_from_feet_body(feet_body, self.husky, feet_body_rate)

    def feet_body(self, x) -> np.ndarray:
        """Feet relative to the CoM in the body frame, ``l_h + l_f`` (4, 3) [m]."""
        return kin.foot_vectors_body(self._state(x), self.husky)

    def rotation(self, x) -> np.ndarray:
        """``R_B`` (3, 3), body to world."""
        return kin.rotation(self._state(x)).copy()
