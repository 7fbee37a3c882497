"""bench/runs/progress.py: phase lines with the elapsed seconds, silent by default, first-run detection."""

from __future__ import annotations

import io
import re

from bench.runs import progress

LINE = re.compile(r"^\[ *\d+\.\d s\] ")
FIRST_RUN = progress.first_run
"""The real function (tests/conftest.py replaces it in every test)."""


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_outside_reporting_phase_lines_print_nothing(capfd):
    progress.phase("compare paper: something")
    assert not progress.bars()
    assert capfd.readouterr() == ("", "")


def test_inside_reporting_each_phase_is_one_line_with_the_elapsed_seconds():
    stream = io.StringIO()
    with progress.reporting(True, stream) as reporter:
        reporter.start_s -= 41.04  # as if the command had started 41 s ago
        progress.phase("run erg: 12.3 s, ok")
        progress.phase("report written to reports/paper")
    lines = stream.getvalue().splitlines()
    assert lines[0] == "[ 41.0 s] run erg: 12.3 s, ok"
    assert LINE.match(lines[1]) and lines[1].endswith("report written to reports/paper")
    progress.phase("after the command")  # the previous (silent) reporter is back
    assert len(stream.getvalue().splitlines()) == 2


def test_disabled_reporting_is_silent_and_draws_no_bars():
    stream = Terminal()
    with progress.reporting(False, stream):
        progress.phase("nothing")
        assert not progress.bars()
    assert stream.getvalue() == ""


def test_bars_only_on_a_terminal_and_phase_lines_either_way():
    with progress.reporting(True, io.StringIO()):
        assert not progress.bars()
    terminal = Terminal()
    with progress.reporting(True, terminal):
        assert progress.bars()
        progress.phase("figures ...")
    assert terminal.getvalue().rstrip("\n").endswith("] figures ...")


def _tree(tmp_path, *indexed):
    """A source tree with the sentinel kernels; ``indexed`` of them have a numba index in ``__pycache__``."""
    for kernel in progress.SENTINEL_KERNELS:
        source = tmp_path / kernel
        source.parent.mkdir(parents=True, exist_ok=True)
        source.write_text("")
        if kernel in indexed:
            cache = source.parent / "__pycache__"
            cache.mkdir(exist_ok=True)
            (cache / f"{source.stem}.step-12.py311.nbi").write_bytes(b"")
    return tmp_path


def test_first_run_is_told_by_the_numba_index_files_beside_the_kernels(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    kernels = progress.SENTINEL_KERNELS
    assert FIRST_RUN(_tree(tmp_path / "fresh"))
    assert FIRST_RUN(_tree(tmp_path / "half", *kernels[:-1]))
    assert not FIRST_RUN(_tree(tmp_path / "warm", *kernels))


def test_first_run_looks_under_numba_cache_dir_when_set(tmp_path, monkeypatch):
    root = _tree(tmp_path / "src", *progress.SENTINEL_KERNELS)
    cache = tmp_path / "cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    assert FIRST_RUN(root)  # the checkout's __pycache__ is not where numba looks then
    for kernel in progress.SENTINEL_KERNELS:
        stem = kernel.rsplit("/", 1)[-1].removesuffix(".py")
        where = cache / f"{kernel.split('/')[-2]}_0123abcd"
        where.mkdir(parents=True, exist_ok=True)
        (where / f"{stem}.step-12.py311.nbi").write_bytes(b"")
    assert not FIRST_RUN(root)


def test_say_compiling_announces_the_estimate_only_on_a_first_run(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(progress, "first_run", FIRST_RUN)
    stream = io.StringIO()
    with progress.reporting(True, stream):
        progress.say_compiling("compare paper", "compare", root=_tree(tmp_path / "fresh"))
        progress.say_compiling("compare paper", "compare", root=_tree(tmp_path / "warm", *progress.SENTINEL_KERNELS))
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1
    assert lines[0].endswith("compare paper: compiling kernels (first run on this machine: "
                             f"{progress.COMPILE_ESTIMATES['compare']}) ...")


def test_the_process_start_is_before_now_and_not_in_the_future():
    import time

    start = progress.process_start_s()
    assert start <= time.perf_counter()
