"""Child commands that die with their parent (bench/runs/lifeline.py), with real processes: a parent killed with
``kill -9`` takes its tied child with it (by the kernel's ``PR_SET_PDEATHSIG`` on Linux, and by the watchdog
alone as on other systems), a child that ignores the signal is ended after the grace, a child whose parent is
already gone stops at once, and :func:`stop_tied` interrupts once then kills the child's whole group.

The processes are tiny Python programs that load ``bench/runs/lifeline.py`` by its path (``import bench`` would
import the closed loop and numba: seconds), so each test takes about a second.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from bench.runs import lifeline
from plant.exceptions import InputError
from tests.support import REPO_ROOT as ROOT

LOAD = textwrap.dedent(f"""
    import importlib.util, os, signal, sys, time
    sys.path.insert(0, {str(ROOT)!r})
    spec = importlib.util.spec_from_file_location("lifeline", {str(ROOT / "bench" / "runs" / "lifeline.py")!r})
    lifeline = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(lifeline)
""")

CHILD = LOAD + textwrap.dedent("""
    if sys.argv[1] == "watchdog-only":  # as on a system without PR_SET_PDEATHSIG
        lifeline._set_parent_death_signal = lambda signum: False
    if sys.argv[1] == "ignores-sigterm":
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        lifeline.STOP_GRACE_S = 0.3
    lifeline.arm_from_environment()
    print("armed", os.getpid(), flush=True)
    time.sleep(60)
""")

PARENT = LOAD + textwrap.dedent("""
    child = lifeline.start_tied([sys.executable, "-c", sys.argv[1], sys.argv[2]])
    time.sleep(60)
""")


def _gone(pid: int, timeout_s: float) -> bool:
    """Whether process ``pid`` has ended (or is a zombie nobody reaped yet) within ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        except OSError:  # no /proc: ask the process
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return True
            state = "R"
        if state in ("Z", "X"):
            return True
        time.sleep(0.05)
    return False


def _armed_child_of_killed_parent(mode: str) -> int:
    """Start PARENT (which starts CHILD in ``mode``), wait until the child is armed, ``kill -9`` the parent;
    returns the child's pid."""
    parent = subprocess.Popen([sys.executable, "-c", PARENT, CHILD, mode], stdout=subprocess.PIPE, text=True)
    try:
        line = parent.stdout.readline().split()
        assert line[:1] == ["armed"], line
        parent.kill()
        parent.wait(timeout=10)
    finally:
        parent.kill()
        parent.stdout.close()
    return int(line[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_tied_child_ends_at_once_when_its_parent_is_killed_with_sigkill():
    child = _armed_child_of_killed_parent("kernel")
    assert _gone(child, timeout_s=2.0)


def test_without_the_kernel_signal_the_watchdog_ends_the_child_within_its_period():
    child = _armed_child_of_killed_parent("watchdog-only")
    assert _gone(child, timeout_s=lifeline.WATCHDOG_PERIOD_S + 2.0)


def test_a_child_that_ignores_the_signal_is_ended_after_the_grace():
    child = _armed_child_of_killed_parent("ignores-sigterm")
    assert _gone(child, timeout_s=0.3 + lifeline.WATCHDOG_PERIOD_S + 2.0)


def test_a_child_whose_parent_is_already_gone_stops_as_it_arms():
    env = {**os.environ, lifeline.PARENT_PID_ENV: str(os.getpid() + 1_000_000)}  # not the child's parent
    done = subprocess.run([sys.executable, "-c", CHILD, "kernel"], env=env, capture_output=True, text=True, timeout=30)
    assert done.returncode == -signal.SIGTERM and "armed" not in done.stdout


def test_arm_from_environment_takes_the_variable_away_and_refuses_a_non_pid():
    environ = {"OTHER": "1"}
    assert lifeline.arm_from_environment(environ) is False and environ == {"OTHER": "1"}
    for bad in ("abc", "-3", "0", ""):
        environ = {lifeline.PARENT_PID_ENV: bad}
        with pytest.raises(InputError, match=lifeline.PARENT_PID_ENV):
            lifeline.arm_from_environment(environ)
        assert environ == {}  # never inherited by the command's own children


def test_start_tied_gives_the_child_this_pid_and_a_session_of_its_own():
    code = f"import os; print(os.environ[{lifeline.PARENT_PID_ENV!r}], os.getsid(0) == os.getpid())"
    child = lifeline.start_tied([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    out, _ = child.communicate(timeout=30)
    assert out.split() == [str(os.getpid()), "True"]


def test_stop_tied_interrupts_once_then_kills_the_whole_group_after_the_grace():
    code = ("import signal, subprocess, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "kid = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); "
            "print(kid.pid, flush=True); time.sleep(60)")
    child = lifeline.start_tied([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    grandchild = int(child.stdout.readline())
    start = time.monotonic()
    lifeline.stop_tied([child], grace_s=0.3)
    assert child.returncode == -signal.SIGKILL and time.monotonic() - start < 5
    assert _gone(grandchild, timeout_s=2.0)
    child.stdout.close()
