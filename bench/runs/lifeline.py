"""Child commands that die with the command that started them, even on ``kill -9`` of it.

A command started by another one (``grfbench reproduce`` runs every manifest command as ``python -m bench ...``)
must not outlive it: an orphan keeps computing unwatched, writes a result nobody checks and holds its output lock,
so that the next ``reproduce`` is refused as busy. The parent starts the child with :func:`start_tied`, which
puts its pid in :data:`PARENT_PID_ENV` and the child in a session (process group) of its own; the child calls
:func:`arm_from_environment` as it starts (``bench.cli.main`` does), which hands the pid to
:func:`die_with_parent`:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGTERM)``: the kernel sends SIGTERM to the child the moment its parent
  ends, whatever way (``kill -9`` included). It is tied to the parent *thread* that started the child, so start
  children from a thread that waits for them (``reproduce`` does: each worker thread waits for its command);
* everywhere (on other systems, e.g. macOS, the only mechanism), a watchdog thread polls the parent pid every
  :data:`WATCHDOG_PERIOD_S` and, when the child has been handed to another parent, sends the signal itself;
* a parent that ended before the child could arm is seen at once (the parent pid is already another one).

SIGTERM, not SIGKILL: the command unwinds as on ``kill PID`` (its staging directory removed, its lock released,
its own workers stopped, exit status 143), so it leaves no half-written result. If it has not ended
:data:`STOP_GRACE_S` after the signal, the watchdog ends it with ``os._exit``; its leftovers (a staging directory,
never a result) are removed by the next writer of that directory (:func:`bench.store.atomic.output_lock`).

Its own session keeps a terminal's Ctrl-C to the parent alone, which forwards exactly one SIGINT to each child
(a second one would interrupt the child's cleanup) and, after :data:`STOP_GRACE_S`, kills the child's whole
process group (:func:`stop_tied`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
import time
from typing import Any, Mapping, MutableMapping, Sequence

from plant.exceptions import InputError

#: The environment variable that tells a command the pid of the process it must die with (set by
#: :func:`start_tied`, removed from the environment by :func:`arm_from_environment` so that the command's own
#: children do not inherit it).
PARENT_PID_ENV = "GRFBENCH_PARENT_PID"

#: How often the watchdog thread compares the parent pid [s]: a child of a killed parent on a system without
#: ``PR_SET_PDEATHSIG`` notices within this time. A ``getppid`` call costs 0.2 us here, so polling costs nothing
#: measurable, and half a second more of an orphan's run writes nothing (a result is swapped in whole).
WATCHDOG_PERIOD_S = 0.5

#: How long a signalled command may take to unwind before it is ended outright [s]. A command answers SIGINT or
#: SIGTERM at its next Python bytecode, so what counts is its longest call without one (a numba compilation of one
#: kernel, a solver call of one control step), then removing its staging directory and stopping its own workers.
#: Measured here (tests/contracts/test_interrupts_repro.py): a comparison in the middle of its run ends 1.3-2.5 s
#: after the SIGTERM of ``kill -9`` of its reproduce. 30 s leaves ten times that for a loaded machine or a longer
#: compilation; a command still running after it is stuck, not unwinding.
STOP_GRACE_S = 30.0

_PR_SET_PDEATHSIG = 1
"""``prctl`` option of ``<linux/prctl.h>``: the signal the calling process gets when its parent ends."""


def _set_parent_death_signal(signum: int) -> bool:
    """Ask the Linux kernel to send ``signum`` to this process when its parent ends; False where it cannot."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):  # no libc.prctl: not Linux
        return False


def die_with_parent(parent_pid: int, signum: int = signal.SIGTERM, grace_s: float = STOP_GRACE_S) -> bool:
    """Make this process get ``signum`` when its parent ``parent_pid`` ends, and end it ``grace_s`` later.

    Parameters
    ----------
    parent_pid : int
        The pid of the parent this process must not outlive.
    signum : int
        The signal sent on the parent's death (default SIGTERM: the command unwinds and exits 143).
    grace_s : float
        Time [s] left to the process after the signal before the watchdog ends it with ``os._exit``.

    Returns
    -------
    bool
        True when the kernel sends the signal (Linux), False when only the watchdog thread does (within
        :data:`WATCHDOG_PERIOD_S`).
    """
    by_kernel = _set_parent_death_signal(signum)
    if os.getppid() != parent_pid:  # the parent ended before the kernel was asked
        os.kill(os.getpid(), signum)

    def watchdog() -> None:
        tick = threading.Event()
        while os.getppid() == parent_pid:
            tick.wait(WATCHDOG_PERIOD_S)
        if not by_kernel:
            os.kill(os.getpid(), signum)
        tick.wait(grace_s)
        os._exit(128 + int(signum))

    threading.Thread(target=watchdog, name="grfbench-parent-watchdog", daemon=True).start()
    return by_kernel


def arm_from_environment(environ: MutableMapping[str, str] | None = None) -> bool:
    """:func:`die_with_parent` of the pid in :data:`PARENT_PID_ENV`, if set (and remove it from ``environ``).

    Returns
    -------
    bool
        True when a parent pid was given (and the process is now tied to it).

    Raises
    ------
    InputError
        Naming :data:`PARENT_PID_ENV` if it is not a process id.
    """
    environ = os.environ if environ is None else environ
    text = environ.pop(PARENT_PID_ENV, None)
    if text is None:
        return False
    try:
        parent_pid = int(text)
    except ValueError:
        parent_pid = 0
    if parent_pid <= 0:
        raise InputError(PARENT_PID_ENV, text, "the pid of the grfbench command that started this one (an "
                         "integer > 0; set by grfbench reproduce, not by hand)")
    die_with_parent(parent_pid, signal.SIGTERM, STOP_GRACE_S)
    return True


def start_tied(args: Sequence[str], *, env: Mapping[str, str] | None = None, **popen: Any) -> subprocess.Popen:
    """Start ``args`` as a child that dies with this process (when it calls :func:`arm_from_environment`), in a
    session of its own (the extra keywords go to :class:`subprocess.Popen`)."""
    child_env = dict(os.environ if env is None else env)
    child_env[PARENT_PID_ENV] = str(os.getpid())
    return subprocess.Popen(list(args), env=child_env, start_new_session=True, **popen)


def stop_tied(procs: Sequence[subprocess.Popen], grace_s: float = STOP_GRACE_S) -> None:
    """SIGINT each of ``procs`` (started by :func:`start_tied`) once, and SIGKILL the process group of each one
    still running ``grace_s`` [s] later (the child and whatever it started)."""
    for proc in procs:
        with contextlib.suppress(OSError):
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in procs:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
