"""What every QP backend inherits (governors/qp/backends/base.py): :class:`QpBackend` keeps the run's friction
model and surface, :class:`RowsBackend` turns an observation into the rows ``D`` and the force ``F`` a solver sees
and the solver's forces into the commanded acceleration, reporting what it cannot use.

A recording backend stands in for the solver: it returns a chosen answer and keeps what it was given.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from governors import tip
from governors.qp.backends import QpBackend, RowsBackend
from governors.qp.problem import QpSettings, distribution_rows
from governors.solution import Solution
from plant.params import GRAVITY_MPS2
from tests.support.qp_observations import MIDPOINT_FEET, net_force_obs


class RecordingBackend(RowsBackend):
    """Returns ``answer(D, F)`` from :meth:`solve_rows` and records each call's rows and force."""

    name = "recording"

    def __init__(self, answer) -> None:
        super().__init__(QpSettings())
        self.answer = answer
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def solve_rows(self, D, F) -> Solution:
        self.calls.append((D.copy(), F.copy()))
        return self.answer(D, F)


def halves(D, F) -> Solution:
    """Each foot half the net force (the TIP split of a CoM midway between the feet), 7 iterations, 12.5 us."""
    return Solution(True, np.concatenate((F, F)) / 2.0, "solved", 7, 12.5)


def set_up(backend: QpBackend, obs) -> QpBackend:
    D = np.zeros((3, 6))
    distribution_rows(obs.x_p, obs.stance_feet, D)
    backend.setup(obs.mu_s, obs.u_min, 200.0, D)
    return backend


def test_setup_keeps_the_friction_model_and_the_faces():
    backend = QpBackend(QpSettings(regularization=1e-4))
    assert math.isnan(backend.mu_s) and not backend.tilted
    faces = tip.pyramid_faces(8, "inner")
    backend.setup(0.3, 2.0, 150.0, np.zeros((3, 6)), np.asfortranarray(faces))
    assert (backend.mu_s, backend.u_min, backend.u_max) == (0.3, 2.0, 150.0)
    assert backend.faces.dtype == np.float64 and backend.faces.flags.c_contiguous
    np.testing.assert_array_equal(backend.faces, faces)
    assert backend.settings.regularization == 1e-4


def test_the_base_classes_leave_the_solve_to_a_backend():
    obs = net_force_obs([2.0, 1.0, 40.0])
    with pytest.raises(NotImplementedError):
        QpBackend(QpSettings()).solve(obs)
    with pytest.raises(NotImplementedError):
        RowsBackend(QpSettings()).solve_rows(np.zeros((3, 6)), np.zeros(3))


def test_the_base_hessian_is_the_net_force_objective_plus_the_regulariser():
    S = np.hstack((np.eye(3), np.eye(3)))
    np.testing.assert_array_equal(RowsBackend(QpSettings(regularization=1e-3)).base_hessian(),
                                  S.T @ S + 1e-3 * np.eye(6))


def test_the_solver_sees_the_distribution_rows_and_the_desired_force_and_a_is_force_balance():
    backend = set_up(RecordingBackend(halves), net_force_obs([2.0, 1.0, 40.0]))
    obs = net_force_obs([3.0, -1.0, 30.0], p_com=(0.02, -0.01, 0.5))
    sol = backend.solve(obs)
    (D, F), = backend.calls
    expected_D = np.zeros((3, 6))
    assert distribution_rows(obs.x_p, obs.stance_feet, expected_D)
    np.testing.assert_array_equal(D, expected_D)
    np.testing.assert_allclose(F, [3.0, -1.0, 30.0], atol=1e-12)  # m (K (x_r - x_p) - g)
    assert sol.found and sol.status == "solved" and (sol.iterations, sol.solver_time_us) == (7, 12.5)
    np.testing.assert_allclose(sol.a, F / obs.mass + GRAVITY_MPS2, atol=1e-12)


def test_a_singular_support_or_a_non_finite_input_never_reaches_the_solver():
    backend = set_up(RecordingBackend(halves), net_force_obs([2.0, 1.0, 40.0]))
    singular = backend.solve(net_force_obs([0.0, 0.0, 40.0], feet=[[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]]))
    non_finite = backend.solve(net_force_obs([np.nan, 0.0, 40.0]))
    assert backend.calls == []
    assert (singular.found, singular.x, singular.status) == (False, None, "singular_support")
    assert (non_finite.found, non_finite.x, non_finite.status) == (False, None, "non_finite_input")


def test_a_solver_failure_is_passed_on_with_its_counts_and_without_forces():
    backend = set_up(RecordingBackend(lambda D, F: Solution(False, np.zeros(6), "primal_infeasible", 3, 4.0)),
                     net_force_obs([2.0, 1.0, 40.0]))
    sol = backend.solve(net_force_obs([2.0, 1.0, 40.0]))
    assert (sol.found, sol.x, sol.a, sol.status, sol.iterations, sol.solver_time_us) == (
        False, None, None, "primal_infeasible", 3, 4.0)


@pytest.mark.parametrize("forces", [np.array([1.0, np.nan, 20.0, 1.0, 0.0, 20.0]),
                                    np.array([1.0, 0.0, np.inf, 1.0, 0.0, 20.0])])
def test_non_finite_forces_from_the_solver_are_not_used(forces):
    backend = set_up(RecordingBackend(lambda D, F: Solution(True, forces, "solved", 2, 1.0)),
                     net_force_obs([2.0, 1.0, 40.0]))
    sol = backend.solve(net_force_obs([2.0, 1.0, 40.0]))
    assert (sol.found, sol.x, sol.status, sol.iterations) == (False, None, "non_finite_solution", 2)


def test_an_acceleration_that_overflows_is_not_used():
    backend = set_up(RecordingBackend(lambda D, F: Solution(True, np.full(6, 1e300), "solved", 2, 1.0)),
                     net_force_obs([2.0, 1.0, 40.0]))
    obs = net_force_obs([2.0, 1.0, 40.0])
    with np.errstate(over="ignore"):
        sol = backend.solve(type(obs)(**{**{f: getattr(obs, f) for f in obs.__slots__}, "mass": 1e-10}))
    assert (sol.found, sol.x, sol.status) == (False, None, "non_finite_solution")


def test_on_a_slope_the_solver_works_in_the_surface_frame_and_the_forces_come_back_in_the_world():
    """Variables ``u'_i = T u_i``: rows ``D diag(T', T')``, force ``T F``; the answer rotated back by ``T'``."""
    frame = tip.surface_frame(np.array([np.sin(0.2), 0.0, np.cos(0.2)]))
    in_surface = np.array([1.0, 2.0, 20.0, -1.0, 0.5, 21.0])
    backend = RecordingBackend(lambda D, F: Solution(True, in_surface.copy(), "solved", 1, 1.0))
    backend.set_surface(frame)
    assert backend.tilted
    obs = net_force_obs([3.0, -1.0, 30.0], feet=MIDPOINT_FEET)
    set_up(backend, obs)
    sol = backend.solve(obs)
    (D_s, F_s), = backend.calls
    D = np.zeros((3, 6))
    distribution_rows(obs.x_p, obs.stance_feet, D)
    np.testing.assert_allclose(D_s, D @ np.kron(np.eye(2), frame.T), atol=1e-12)
    np.testing.assert_allclose(F_s, frame @ np.array([3.0, -1.0, 30.0]), atol=1e-12)
    np.testing.assert_allclose(sol.x, np.kron(np.eye(2), frame.T) @ in_surface, atol=1e-12)
    np.testing.assert_allclose(sol.a, (sol.x[0:3] + sol.x[3:6]) / obs.mass + GRAVITY_MPS2, atol=1e-12)
    backend.set_surface(np.eye(3))
    assert not backend.tilted
