"""``grfbench reproduce`` killed or interrupted while a command runs (slow: real processes, about 15 s each).

``reproduce --force`` of a manifest of one comparison runs as a subprocess; once its command has staged its output
(the comparison is running), reproduce gets ``kill -9``, SIGTERM, or a terminal's Ctrl-C (SIGINT to its process
group). Its command must end with it (bench/runs/lifeline.py), the previous result must be left as it was, no
staging directory left behind, and the output lock free, so that the next ``reproduce`` is not refused as busy.
The mechanism itself, with tiny processes, is tested fast in tests/bench/runs/test_lifeline.py and
tests/bench/repro/test_reproduce.py.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.store.atomic import output_lock
from tests.support import REPO_ROOT as ROOT

psutil = pytest.importorskip("psutil")

pytestmark = pytest.mark.slow

LONG = ("grfbench compare --scenario short --enforcers erg --no-timing --no-figures --set run.n_steps=400 "
        "--out reports/long")
"""One closed-loop run of about 27 s on this machine once compiled, which prints nothing while it runs: an orphan
of a killed reproduce would run it to the end and then replace the result (seen before the fix)."""

UNWIND_S = 10.0
"""How long the command may take to end after reproduce [s]: it gets SIGTERM at once and unwinds in about 2.5 s
here (its run stops at the next control step, its staging directory is removed); an orphan runs on for ~25 s."""


def _repo(root: Path) -> Path:
    """A manifest of LONG in ``root`` and a previous result of it (``metadata.json`` that names itself); returns
    the result directory."""
    (root / "reports").mkdir(parents=True)
    (root / "reports" / "manifest.toml").write_text(f'[[result]]\nname = "long"\ncommand = "{LONG}"\n')
    out = root / "reports" / "long"
    out.mkdir()
    (out / "metadata.json").write_text(json.dumps({"kind": "comparison", "command": "the previous result"}))
    (out / "summary.csv").write_text("enforcer\nprevious\n")
    return out


def _start(root: Path) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return subprocess.Popen([sys.executable, "-m", "bench", "-q", "reproduce", "--force", "--manifest",
                             str(root / "reports" / "manifest.toml")], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _running_command(proc: subprocess.Popen, out: Path, timeout_s: float) -> "psutil.Process":
    """The command process of ``proc`` once it has staged its output (a compile on a first run included)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        staged = list(out.parent.glob(f".{out.name}.staging-*"))
        kids = [k for k in psutil.Process(proc.pid).children() if "compare" in " ".join(k.cmdline())]
        if staged and kids:
            return kids[0]
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    pytest.fail(f"the command did not stage its output within {timeout_s:.0f} s")


def _ended(process: "psutil.Process", timeout_s: float) -> float | None:
    """Seconds until ``process`` ended (a zombie counts: its new parent may not reap it), None if it did not."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        try:
            if process.status() == psutil.STATUS_ZOMBIE:
                return time.monotonic() - start
        except psutil.NoSuchProcess:
            return time.monotonic() - start
        time.sleep(0.05)
    return None


def _stop(proc: subprocess.Popen, how: str) -> None:
    if how == "kill -9":
        os.kill(proc.pid, signal.SIGKILL)
    elif how == "SIGTERM":
        os.kill(proc.pid, signal.SIGTERM)
    else:  # a terminal's Ctrl-C reaches the whole foreground process group
        os.killpg(proc.pid, signal.SIGINT)


EXIT = {"kill -9": -signal.SIGKILL, "SIGTERM": 143, "Ctrl-C": 130}


@pytest.mark.parametrize("how", list(EXIT))
def test_reproduce_stopped_mid_command_takes_its_command_with_it_and_keeps_the_previous_result(how, tmp_path):
    out = _repo(tmp_path)
    before = (out / "metadata.json").read_bytes()
    proc = _start(tmp_path)
    command = None
    try:
        command = _running_command(proc, out, timeout_s=300)
        _stop(proc, how)
        assert proc.wait(timeout=60) == EXIT[how], proc.communicate()
        took = _ended(command, timeout_s=UNWIND_S)
        assert took is not None, f"the command {command.pid} outlived reproduce ({how})"
        print(f"{how}: the command ended {took:.2f} s after reproduce")
    finally:  # never leave a process behind, whatever failed
        if command is not None and _ended(command, timeout_s=0.1) is None:
            command.kill()
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert (out / "metadata.json").read_bytes() == before
    assert sorted(p.name for p in out.parent.iterdir() if p.name.startswith(".long.")) in ([], [".long.lock"])
    with output_lock(out):  # free: the next reproduce is not refused as busy
        pass
