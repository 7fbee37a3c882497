"""The QP and MPC backend registries (governors/qp/backends, governors/mpc/backends) and their guarded
imports (governors/guarded.py): a backend whose solver package is missing is left out with the
reason; any other error, or an ImportError about a module of this project, propagates."""

from __future__ import annotations

import sys

import pytest

from governors import guarded as gi
from governors.mpc import backends as mpc_backends
from governors.qp import backends as qp_backends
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


def test_without_casadi_the_mpc_keeps_its_compiled_backend(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "casadi", None)
    monkeypatch.delitem(sys.modules, "governors.mpc.backends.casadi_plugins", raising=False)
    backends, unavailable = mpc_backends.discover()
    assert list(backends) == ["gi_numba"]
    assert "casadi" in unavailable[mpc_backends.CASADI_MODULE]


def test_a_backend_that_raises_on_import_propagates(tmp_path, monkeypatch) -> None:
    broken = module_file(tmp_path, monkeypatch, "_grfbench_broken_backend", "x = {}['missing key']\n")
    with pytest.raises(KeyError, match="missing key"):
        qp_backends.discover(direct=(("broken", broken, "Backend"),))
    with pytest.raises(KeyError, match="missing key"):
        mpc_backends.discover(gi_numba_module=broken)


def test_a_backend_needing_an_absent_package_is_listed_as_unavailable(tmp_path, monkeypatch) -> None:
    absent = module_file(tmp_path, monkeypatch, "_grfbench_absent_backend", "import _grfbench_absent_pkg\n")
    backends, unavailable = qp_backends.discover(direct=(("absent", absent, "Backend"),))
    assert "absent" not in backends and "_grfbench_absent_pkg" in unavailable[absent]


def test_an_import_error_about_the_project_is_not_a_missing_package(tmp_path, monkeypatch) -> None:
    renamed = module_file(tmp_path, monkeypatch, "_grfbench_renamed", "from governors.qp.problem import N_VARS\n")
    with pytest.raises(ImportError, match="N_VARS"):
        qp_backends.discover(direct=(("renamed", renamed, "Backend"),))
    with pytest.raises(ImportError):
        gi.guarded_import("governors.no_such_module")
    module, why = gi.guarded_import("_grfbench_not_a_module_anywhere")
    assert module is None and "_grfbench_not_a_module_anywhere" in why


def test_the_registries_are_the_solver_lists_and_every_backend_has_setup_and_solve() -> None:
    import governors.mpc
    import governors.qp

    assert governors.qp.available_solvers() == list(qp_backends.BACKENDS)
    assert governors.mpc.available_solvers() == list(mpc_backends.BACKENDS)
    for factory in list(qp_backends.BACKENDS.values()) + list(mpc_backends.BACKENDS.values()):
        cls = getattr(factory, "func", factory)
        assert callable(getattr(cls, "solve", None))
        assert callable(getattr(cls, "setup", None)) or callable(getattr(cls, "build", None))
