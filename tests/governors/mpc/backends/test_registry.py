"""The MPC backend registry (governors/mpc/backends/__init__.py): built from guarded imports, a backend whose
solver package is missing is left out with the reason; any other error propagates."""

from __future__ import annotations

import sys

import pytest

from governors.mpc import backends as mpc_backends
from tests.support.modules import module_file


def test_without_casadi_the_mpc_keeps_its_compiled_backend(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "casadi", None)
    monkeypatch.delitem(sys.modules, "governors.mpc.backends.casadi_plugins", raising=False)
    backends, unavailable = mpc_backends.discover()
    assert list(backends) == ["gi_numba"]
    assert "casadi" in unavailable[mpc_backends.CASADI_MODULE]


def test_a_backend_that_raises_on_import_propagates(tmp_path, monkeypatch) -> None:
    broken = module_file(tmp_path, monkeypatch, "_grfbench_broken_backend", "x = {}['missing key']\n")
    with pytest.raises(KeyError, match="missing key"):
        mpc_backends.discover(gi_numba_module=broken)


def test_the_registry_is_the_solver_list_and_every_backend_has_build_and_solve() -> None:
    import governors.mpc

    assert governors.mpc.available_solvers() == list(mpc_backends.BACKENDS)
    assert list(mpc_backends.BACKENDS)[-1] == "gi_numba"  # after every CasADi plugin
    for factory in mpc_backends.BACKENDS.values():
        cls = getattr(factory, "func", factory)
        assert issubclass(cls, mpc_backends.MpcBackend)
        assert callable(getattr(cls, "solve", None)) and callable(getattr(cls, "build", None))


def test_make_backend_builds_a_fresh_backend_for_the_horizon() -> None:
    one = mpc_backends.make_backend("gi_numba", 7, {}, "buffer")
    assert one is not mpc_backends.make_backend("gi_numba", 7, {}, "buffer")
    assert one.horizon == 7 and one.name == "gi_numba"
