"""grfbench robust under interrupts and kills, on the local pool and on Dask (slow: real processes, ~2-4 min).

Each test runs the same map as a subprocess, disturbs it (Ctrl-C to the process group, kill -9 of a worker
or of the command), checks what is left, reruns it and compares with an uninterrupted serial run (timing
columns aside). One more runs it on a scheduler and two workers started with the `dask` command, as on a
cluster.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

psutil = pytest.importorskip("psutil")

from bench.runs import robust  # noqa: E402
from tests.support import REPO_ROOT as ROOT  # noqa: E402

MAP = ["robust", "--scenario", "short", "--set", "randomize.com_offset_m=[0.0,0.03,0.0]",
       "--vary", "ground.mu_s=0.1:0.3:0.1", "--trials", "6", "--enforcers", "none,erg",
       "--success", "sliding_distance_m < 0.02", "--batch", "1", "--no-figures"]
TOTAL = 36

pytestmark = pytest.mark.slow


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def _start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bench", "-q", *MAP, *extra, "--out", str(out)], cwd=ROOT,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _run(out: Path, *extra: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench", "-q", *MAP, *extra, "--out", str(out)], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=timeout)


def _journalled(out: Path) -> int:
    where = out / "journal"
    return len(list(where.glob("*.json"))) if where.is_dir() else 0


def _wait_for(predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def _tables(out: Path) -> tuple[pd.DataFrame, str]:
    trials = pd.read_parquet(out / robust.TRIALS_PARQUET).drop(columns=list(robust.TIMING_COLUMNS))
    return trials, (out / robust.CELLS_CSV).read_text()


def _same(a: Path, b: Path) -> None:
    ta, ca = _tables(a)
    tb, cb = _tables(b)
    pd.testing.assert_frame_equal(ta, tb)
    assert ca == cb


def _workers(proc: subprocess.Popen) -> list:
    """The worker processes of a command (pool workers or Dask workers), not multiprocessing's resource tracker."""
    kids = psutil.Process(proc.pid).children(recursive=True)
    return [k for k in kids if "resource_tracker" not in " ".join(k.cmdline())]


def _gone(processes) -> bool:
    return all(not p.is_running() or p.status() == psutil.STATUS_ZOMBIE for p in processes)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference") / "R"
    done = _run(out)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize("executor", [["--jobs", "2"], ["--dask", "local", "--jobs", "2"]], ids=["pool", "dask"])
def test_ctrl_c_keeps_finished_trials_and_a_rerun_gives_the_uninterrupted_result(executor, reference, tmp_path):
    out = tmp_path / "R"
    proc = _start(out, *executor)
    try:
        assert _wait_for(lambda: _journalled(out) >= 3, 300)
        workers = _workers(proc)
        assert len(workers) >= 2
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole process group
        signalled = time.monotonic()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert time.monotonic() - signalled < 30
    assert "Traceback" not in err and err.strip().endswith("grfbench: interrupted")
    assert _wait_for(lambda: _gone(workers), 15)
    kept = _journalled(out)
    assert 3 <= kept < TOTAL and not (out / robust.CELLS_CSV).exists()
    rerun = _run(out, *executor)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{TOTAL - kept} trials run, {kept} already done" in rerun.stdout
    _same(reference, out)


def test_a_killed_dask_worker_is_replaced_and_its_trials_rerun(reference, tmp_path):
    out = tmp_path / "R"
    proc = _start(out, "--dask", "local", "--jobs", "2")
    try:
        assert _wait_for(lambda: _journalled(out) >= 3, 300)
        victim = _workers(proc)[0]
        victim.kill()  # kill -9 of one worker mid-run: its nanny starts another, the scheduler reruns its task
        out_text, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, err
    assert f"{TOTAL} trials run" in out_text
    workers = set(pd.read_parquet(out / robust.TRIALS_PARQUET)["worker"])
    assert len(workers) == 3  # the two first workers and the replacement
    _same(reference, out)


def test_a_killed_dask_command_takes_its_workers_along_and_a_rerun_finishes(reference, tmp_path):
    out = tmp_path / "R"
    proc = _start(out, "--dask", "local", "--jobs", "2")
    try:
        assert _wait_for(lambda: _journalled(out) >= 3, 300)
        workers = _workers(proc)
        proc.kill()
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert _wait_for(lambda: _gone(workers), 30), [w.pid for w in workers if w.is_running()]
    kept = _journalled(out)
    rerun = _run(out, "--dask", "local", "--jobs", "2")
    assert rerun.returncode == 0, rerun.stderr
    assert f"{TOTAL - kept} trials run, {kept} already done" in rerun.stdout
    _same(reference, out)


def test_a_killed_pool_worker_stops_the_map_with_exit_1_and_a_rerun_finishes(reference, tmp_path):
    out = tmp_path / "R"
    proc = _start(out, "--jobs", "2")
    try:
        assert _wait_for(lambda: _journalled(out) >= 3, 300)
        _workers(proc)[0].kill()
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 1, err
    assert "a worker process died" in err and "rerun the command" in err and "Traceback" not in err
    rerun = _run(out, "--jobs", "2")
    assert rerun.returncode == 0, rerun.stderr
    _same(reference, out)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_running_scheduler_with_two_workers_gives_the_same_result(reference, tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    started = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], cwd=tmp_path,
                                env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)]
    try:
        for _ in range(2):
            started.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                             "--nthreads", "1", "--no-dashboard"],
                                            cwd=tmp_path, env=_env(), stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL, start_new_session=True))
        out = tmp_path / "R"
        done = _run(out, "--dask", address)
        assert done.returncode == 0, done.stderr
        assert f"Dask scheduler {address}" in done.stdout
        _same(reference, out)
    finally:
        for proc in started:
            try:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
