"""Guarded imports (governors/guarded.py): only a missing package is "unavailable"; an import error about a module
of this project, or any other error a module raises on import, propagates."""

from __future__ import annotations

import pytest

from governors import guarded as gi
from tests.support.modules import module_file


def test_a_missing_module_is_unavailable_with_the_reason() -> None:
    module, why = gi.guarded_import("_grfbench_not_a_module_anywhere")
    assert module is None and "_grfbench_not_a_module_anywhere" in why


def test_an_import_error_about_the_project_is_not_a_missing_package() -> None:
    with pytest.raises(ImportError):
        gi.guarded_import("governors.no_such_module")


def test_a_module_that_imports_is_returned(tmp_path, monkeypatch) -> None:
    name = module_file(tmp_path, monkeypatch, "_grfbench_fine", "VALUE = 3\n")
    module, why = gi.guarded_import(name)
    assert module.VALUE == 3 and why == ""


def test_any_other_error_on_import_propagates(tmp_path, monkeypatch) -> None:
    name = module_file(tmp_path, monkeypatch, "_grfbench_raises_on_import", "raise ZeroDivisionError('bug')\n")
    with pytest.raises(ZeroDivisionError, match="bug"):
        gi.guarded_import(name)
