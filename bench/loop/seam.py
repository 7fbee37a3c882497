"""The plant seam: how the closed loop steps and observes a plant, whichever it is (docs/harness.md).

:func:`bench.loop.run.run` asks :func:`make_plant_loop` for the plant of the scenario's ``[plant] backend`` and
sees only the :class:`PlantLoop` it gets: the state, a compiled ``step`` and a compiled ``observe``. A backend
puts itself behind the seam with :func:`register_plant`; the two shipped ones are :mod:`bench.loop.hrom` (the
stick-slip HROM) and :mod:`bench.loop.mujoco` (the same robot on MuJoCo).

The contract of a backend's two kernels (numba ``@njit``, called from Python once per control step):

``observe(x, cs, row, ctx, logf, obs)``
    Fill log row ``row`` of ``logf`` (:data:`bench.loop.buffers.LOG_ROW`) and the observation buffer ``obs``
    (:data:`bench.loop.buffers.OBSERVATION`) for the state ``x``: the plant computes its feet (and, if it knows
    them at the row's state, its contact forces) and calls :func:`bench.loop.kernels_fast.observe_feet` (and
    :func:`bench.loop.kernels_fast.log_contacts`).
``step(x, cs, a, row, ctx, logf, obs_next) -> (physics steps taken, fell)``
    Control step ``row`` after the command ``a`` (3,) [m/s^2]: ``control_period_steps`` physics steps of the
    shared controller (``plant.gait_fast.controller``) and the plant with ``a`` held, ``x`` and ``cs`` updated in
    place; then the fall test (:func:`bench.loop.falls.fall_check`; a fall returns at once), the gait's phase
    switch (:func:`bench.loop.kernels_fast.start_phase_if_due` for ``row + 1``) and, while the run goes on,
    ``observe`` of row ``row + 1`` into ``obs_next``.

``x`` is the state in the HROM layout (:mod:`plant.state`), ``cs`` the gait's state (:data:`plant.gait_fast.N_CS`),
``ctx`` the run context (:data:`bench.loop.buffers.CONTEXT`), from which every constant of the run is read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from bench.scenario import Scenario
from plant.exceptions import InputError, UnknownNameError
from plant.hrom import HROM
from plant.state import POSITION, Q_LEGS


@dataclass(frozen=True)
class PlantLoop:
    """One run's plant as the closed loop sees it.

    Attributes
    ----------
    backend : str
        The ``[plant] backend`` it was made for (``"hrom"``, ``"mujoco"``).
    x : ndarray (STATE_SIZE,)
        The state in the HROM layout at the run's start, updated in place by ``step``.
    step : callable
        ``step(x, cs, a, row, ctx, logf, obs_next) -> (physics steps taken, fell)`` (the module's contract).
    observe : callable
        ``observe(x, cs, row, ctx, logf, obs)``: log row ``row``'s plant part and the observation.
    plant : object
        The plant object (:class:`plant.hrom.HROM`, :class:`plant.mujoco.MujocoPlant`).
    kernel : str
        Which shipped step kernel ``step`` is, for the compiled episode (:data:`bench.loop.episode_fast.PLANT_KERNELS`:
        ``"hrom"``, ``"hrom_limited"``, ``"mujoco"``, ``"mujoco_limited"``); ``""`` for a plant the episode does not
        know (the Python loop runs it).
    kernel_args : tuple
        The leading arguments ``step`` binds (MuJoCo's handles and buffers), which the episode passes itself.
    """

    backend: str
    x: np.ndarray
    step: Callable
    observe: Callable
    plant: object
    kernel: str = ""
    kernel_args: tuple = ()


PlantFactory = Callable[[Scenario], PlantLoop]
"""Makes the :class:`PlantLoop` of a scenario, at the scenario's initial state (:func:`initial_state`)."""

_FACTORIES: dict[str, PlantFactory] = {}


def register_plant(backend: str, factory: PlantFactory) -> None:
    """Put the plant ``backend`` (a ``[plant] backend`` value) behind the seam: runs of it use ``factory``.

    Raises
    ------
    InputError
        If ``backend`` is already registered with another factory.
    """
    known = _FACTORIES.get(backend)
    if known is not None and known is not factory:
        raise InputError("plant backend", backend, f"a name not yet registered (it is, by {known.__module__})")
    _FACTORIES[backend] = factory


def plant_backends() -> tuple[str, ...]:
    """The registered backends, sorted."""
    return tuple(sorted(_FACTORIES))


def make_plant_loop(sc: Scenario) -> PlantLoop:
    """The plant of scenario ``sc`` (``sc.plant_backend``), at the scenario's initial state.

    Raises
    ------
    UnknownNameError
        If no backend of that name is registered.
    """
    factory = _FACTORIES.get(sc.plant_backend)
    if factory is None:
        raise UnknownNameError("plant.backend", sc.plant_backend, list(plant_backends()))
    return factory(sc)


def initial_state(plant: HROM, sc: Scenario) -> np.ndarray:
    """The run's initial state (HROM layout), every backend's: the standing pose
    (:meth:`plant.hrom.HROM.standing_state`) and, with ``initial.com_offset_m``, the body displaced by that offset
    while the feet (and their stick-slip anchors) stay where they stand, the legs re-solved by inverse kinematics.
    The reference starts at the undisplaced CoM (:mod:`bench.loop.plan`), so the controller starts with the offset
    as its error. A zero offset leaves the standing state untouched (bit for bit)."""
    x = plant.standing_state(sc.initial_height_m, preload=sc.preload)
    offset = np.asarray(sc.initial_com_offset_m, dtype=float)
    if np.any(offset != 0.0):
        feet = plant.foot_positions(x)
        x[POSITION] = x[POSITION] + offset
        q_legs, _ = plant.leg_ik(feet - x[POSITION])  # R_B = I at the standing pose: world offsets = body frame
        x[Q_LEGS] = q_legs
    return x
