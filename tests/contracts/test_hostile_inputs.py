"""Hostile observations after a valid ``reset``: every enforcer and backend returns a finite, flagged fallback.

``command`` is documented never to raise; the compiled kernels read their arrays without bounds checks.
So wrongly shaped or typed arrays, NaN/inf, and ``mass``/``mu_s``/``dt`` out of range must give a finite
acceleration with ``fallback=True`` and a status naming the problem: never an out-of-bounds read, an
exception, or NaN reported as ``ok``/``solved``. And the enforcer carries on normally afterwards.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import governors
from bench.contract import checks
from bench.contract.hostile import hostile_observations
from tests.support import REPO_ROOT as ROOT


def _labels() -> list[tuple[str, dict]]:
    out: list[tuple[str, dict]] = [("none", {})]
    for name in ("erg", "erg_recover"):
        out += [(name, {}), (f"{name}(fast=False)", {"fast": False})]
    for name in ("qp", "mpc"):
        if name in governors.available():
            out += [(f"{name}:{solver}", {"solver": solver}) for solver in governors.solvers(name)]
    return out


LABELS = _labels()


def make(label: str, options: dict):
    name = label.split(":")[0].split("(")[0]
    return governors.make(name, **options)


@pytest.fixture(scope="module")
def sequence():
    return checks.hostile_sequence()


def _with(obs, **changes):
    return dataclasses.replace(obs, **changes)


hostile = hostile_observations
"""(case, bad observation, field the status must name): the library's cases (bench/contract/hostile.py)."""

CASES = [case for case, _, _ in hostile(checks.hostile_sequence()[1])]


def test_the_cases_are_the_fifteen_hostile_observations():
    assert len(CASES) == 15 and len(set(CASES)) == 15
    assert {field for _, _, field in hostile(checks.hostile_sequence()[1])} == {"x_p", "x_r", "K", "mass", "mu_s",
                                                                                "stance_feet"}


@pytest.mark.parametrize("label,options", LABELS, ids=[label for label, _ in LABELS])
def test_hostile_observation_gives_a_finite_flagged_fallback(label, options, sequence):
    """Reset, a good command, every hostile case (finite, flagged, the status naming the field, grf None or (2, 3),
    never raising), then a good command again: :func:`bench.contract.checks.hostile_failures`."""
    failures = checks.hostile_failures(lambda: make(label, options), sequence)
    assert not failures, f"{label}:\n" + "\n".join(failures)


@pytest.mark.parametrize("name", ["erg", "erg_recover"])
def test_erg_overflowing_result_is_flagged_not_ok(name, sequence):
    """Finite inputs whose result overflows: the ERG keeps x_w and falls back instead of returning inf as ok."""
    enforcer = governors.make(name)
    enforcer.reset(sequence[0])
    enforcer.command(sequence[1])
    x_w = enforcer.x_w
    huge = _with(sequence[2], K=np.array(sequence[2].K) * 1e306, x_r=sequence[2].x_r + 1e10)
    command = enforcer.command(huge)
    assert np.all(np.isfinite(command.a))
    assert command.fallback and command.status != "ok"
    assert np.array_equal(enforcer.x_w, x_w)


def test_array_at_the_end_of_a_page_is_never_read_past(tmp_path):
    """A (1, 3) ``stance_feet`` placed just before a PROT_NONE page: reading feet[1] would SIGSEGV."""
    script = textwrap.dedent(
        """
        import ctypes, dataclasses, mmap, sys
        import numpy as np
        import governors
        from bench.timing.replay import synthetic_observations
        seq = synthetic_observations(3, dt_s=1e-3, mu_s=0.5, seed=3)
        page = mmap.PAGESIZE
        buf = mmap.mmap(-1, 2 * page, prot=mmap.PROT_READ | mmap.PROT_WRITE)
        addr = ctypes.addressof(ctypes.c_char.from_buffer(buf))
        libc = ctypes.CDLL(None)
        libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        feet = np.frombuffer(buf, dtype=np.float64, count=3, offset=page - 24).reshape(1, 3)
        feet[:] = seq[2].stance_feet[:1]
        assert libc.mprotect(addr + page, page, 0) == 0
        x_p = np.frombuffer(buf, dtype=np.float64, count=3, offset=page - 24)
        for name in ("erg", "erg_recover"):
            e = governors.make(name)
            e.reset(seq[0])
            e.command(seq[1])
            for bad in (dataclasses.replace(seq[2], stance_feet=feet), dataclasses.replace(seq[2], x_p=x_p)):
                c = e.command(bad)
                assert c.fallback and np.isfinite(c.a).all(), c
        print("survived")
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "survived" in proc.stdout, (proc.returncode, proc.stderr[-2000:])


def test_nan_constraint_values_count_as_unknown_not_satisfied():
    """Every hip at zero: the support is singular on every step, every h_w is NaN: reported as unknown."""
    from bench.loop.run import run

    result = run("short", "none", **{"robot.hip_offsets": [[0.0, 0.0, 0.0]] * 4, "run.n_steps": 1})
    walking = result.log[result.log["stance_pair"] >= 0]
    assert walking["h_w_min"].isna().all()
    assert result.summary["model_unknown_steps"] == len(walking) > 0
    assert result.summary["model_violation_steps"] == 0
