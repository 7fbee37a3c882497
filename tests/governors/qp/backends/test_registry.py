"""The QP backend registry (governors/qp/backends/__init__.py): built from guarded imports, a backend whose solver
package is missing is left out with the reason; any other error, or an ImportError about a module of this
project, propagates."""

from __future__ import annotations

import sys

import pytest

from governors.qp import backends as qp_backends
from governors.qp.problem import QpSettings
from tests.support.modules import module_file


def test_a_missing_solver_package_drops_that_backend_only(monkeypatch) -> None:
    if "daqp_direct" not in qp_backends.BACKENDS:
        pytest.skip("daqp is not installed here")
    monkeypatch.setitem(sys.modules, "daqp", None)  # `import daqp` now raises ImportError
    monkeypatch.delitem(sys.modules, "governors.qp.backends.daqp_direct")
    backends, unavailable = qp_backends.discover()
    assert "daqp_direct" not in backends
    assert "daqp" in unavailable["governors.qp.backends.daqp_direct"]
    assert list(backends)[:3] == ["gi_numba", "osqp", "quadprog_direct"]  # the others, in order


def test_a_backend_that_raises_on_import_propagates(tmp_path, monkeypatch) -> None:
    broken = module_file(tmp_path, monkeypatch, "_grfbench_broken_backend", "x = {}['missing key']\n")
    with pytest.raises(KeyError, match="missing key"):
        qp_backends.discover(direct=(("broken", broken, "Backend"),))


def test_a_backend_needing_an_absent_package_is_listed_as_unavailable(tmp_path, monkeypatch) -> None:
    absent = module_file(tmp_path, monkeypatch, "_grfbench_absent_backend", "import _grfbench_absent_pkg\n")
    backends, unavailable = qp_backends.discover(direct=(("absent", absent, "Backend"),))
    assert "absent" not in backends and "_grfbench_absent_pkg" in unavailable[absent]


def test_an_import_error_about_the_project_is_not_a_missing_package(tmp_path, monkeypatch) -> None:
    renamed = module_file(tmp_path, monkeypatch, "_grfbench_renamed", "from governors.qp.problem import N_VARS\n")
    with pytest.raises(ImportError, match="N_VARS"):
        qp_backends.discover(direct=(("renamed", renamed, "Backend"),))


def test_the_registry_is_the_solver_list_and_every_backend_has_setup_and_solve() -> None:
    import governors.qp

    assert governors.qp.available_solvers() == list(qp_backends.BACKENDS)
    for factory in qp_backends.BACKENDS.values():
        cls = getattr(factory, "func", factory)
        assert issubclass(cls, qp_backends.QpBackend)
        assert callable(getattr(cls, "solve", None)) and callable(getattr(cls, "setup", None))


def test_make_backend_builds_a_fresh_backend_with_the_settings() -> None:
    settings = QpSettings(regularization=1e-4)
    one, two = qp_backends.make_backend("gi_numba", settings), qp_backends.make_backend("gi_numba", settings)
    assert one is not two and one.settings is settings and one.name == "gi_numba"
