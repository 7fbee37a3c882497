"""The plant seam (bench.loop.seam): the registry of plant backends, and the HROM and MuJoCo backends going through
the same public interface (the same kernels' signatures, the same shared building blocks, no private names)."""

from __future__ import annotations

import ast
import inspect

import numpy as np
import pytest

import bench.loop.run  # noqa: F401 - registers the shipped backends
from bench.loop import hrom, mujoco, seam
from bench.loop.buffers import LOG_ROW, N_OBS, O_XP, O_XR
from bench.loop.plan import plan_run
from bench.scenario import PLANT_BACKENDS, load_scenario
from plant.exceptions import InputError, UnknownNameError

BACKENDS = {"hrom": (hrom, hrom.make_hrom_loop), "mujoco": (mujoco, mujoco.make_mujoco_loop)}


def test_the_registry_holds_the_scenarios_backends():
    assert seam.plant_backends() == tuple(sorted(PLANT_BACKENDS)) == tuple(sorted(BACKENDS))
    seam.register_plant("hrom", hrom.make_hrom_loop)  # the same factory again: nothing changes
    with pytest.raises(InputError, match="plant backend"):
        seam.register_plant("hrom", mujoco.make_mujoco_loop)
    with pytest.raises(UnknownNameError, match="plant.backend"):
        seam.make_plant_loop(type("Sc", (), {"plant_backend": "bullet"})())


def _first_step(backend: str):
    """Scenario ``short`` on ``backend``, set up (:func:`bench.loop.plan.plan_run`, through the seam): its PlantLoop,
    log row 0 and observation as its ``observe`` writes them, and what one ``step`` returns."""
    plan = plan_run(load_scenario("short").with_overrides({"plant.backend": backend}))
    loop = plan.plant
    obs = np.empty(N_OBS)
    loop.observe(loop.x, plan.cs, 0, plan.ctx, plan.buffers.rows, obs)
    row_0 = plan.buffers.rows[0].copy()
    taken_fell = loop.step(loop.x, plan.cs, np.zeros(3), 0, plan.ctx, plan.buffers.rows, np.empty(N_OBS))
    return plan, row_0, obs, taken_fell


def test_both_backends_implement_the_same_seam():
    """From the same scenario, each backend's PlantLoop starts at the same state, observes row 0 into the same
    shared columns with the shared kernels and steps one control period through the seam's signature."""
    rows = {}
    for backend, (module, factory) in BACKENDS.items():
        plan, row_0, obs, (taken, fell) = _first_step(backend)
        loop = plan.plant
        assert isinstance(loop, seam.PlantLoop) and loop.backend == backend
        assert (loop.step.func if backend == "mujoco" else loop.step) is getattr(module, f"step_{backend}")
        assert loop.observe is getattr(module, f"observe_{backend}")
        assert (taken, fell) == (plan.scenario.control_period_steps, False)
        np.testing.assert_array_equal(obs[O_XP:O_XP + 6], row_0[LOG_ROW.slice("obs")])
        np.testing.assert_allclose(obs[O_XR:O_XR + 3], row_0[LOG_ROW.slice("xr")][:3])
        rows[backend] = row_0
    for group in ("time", "p", "v", "attitude", "w", "xr", "foot", "plant_mass", "push"):
        np.testing.assert_allclose(rows["mujoco"][LOG_ROW.slice(group)], rows["hrom"][LOG_ROW.slice(group)],
                                   rtol=0, atol=1e-12, err_msg=group)


@pytest.mark.parametrize("module", [hrom, mujoco], ids=["hrom", "mujoco"])
def test_a_backend_uses_only_public_names_and_registers_through_the_seam(module):
    """No ``module._name`` of another module, no ``from m import _name``, no assignment into another module."""
    tree = ast.parse(inspect.getsource(module))
    imported = {alias.asname or alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom)) for alias in node.names}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert not [a.name for a in node.names if a.name.startswith("_")], ast.unparse(node)
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in imported:
            assert not node.attr.startswith("_"), ast.unparse(node)
        if isinstance(node, (ast.Assign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                base = target.value if isinstance(target, (ast.Subscript, ast.Attribute)) else target
                assert not (isinstance(base, ast.Attribute) and isinstance(base.value, ast.Name)
                            and base.value.id in imported), ast.unparse(node)
                assert not (isinstance(base, ast.Name) and base.id in imported), ast.unparse(node)
    registrations = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
                     and isinstance(node.func, ast.Name) and node.func.id == "register_plant"]
    assert len(registrations) == 1
