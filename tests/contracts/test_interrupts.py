"""Ctrl-C, killed processes and concurrent writers never produce a wrong result.

The signal and kill tests run real subprocesses (``python -m bench`` in the repository root) and are
marked ``slow``; each is bounded by timeouts. The others are fast, in-process.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import governors
from bench.cli import main as cli
from bench.store.atomic import output_lock
from bench.timing.replay import synthetic_observations
from tests.support import REPO_ROOT as ROOT

# ------------------------------------------------------------ solvers that trap SIGINT
ENDLESS_OSQP = {
    "qp:osqp": ("qp", {"solver": "osqp", "eps_abs": 1e-300, "eps_rel": 1e-300, "max_iter": 200_000_000}),
    "mpc:osqp": ("mpc", {"solver": "osqp", "solver_options": {"osqp": {"eps_abs": 1e-300, "eps_rel": 1e-300,
                                                                        "max_iter": 50_000_000}}}),
}


@pytest.mark.parametrize("label", list(ENDLESS_OSQP))
def test_ctrl_c_caught_by_osqp_stops_the_run_instead_of_falling_back(label):
    """OSQP installs its own SIGINT handler during a solve and returns "interrupted" (directly, or through
    CasADi, which then raises "Problem in osqp_solve"): that must raise KeyboardInterrupt."""
    name, options = ENDLESS_OSQP[label]
    if name not in governors.available() or "osqp" not in governors.solvers(name):
        pytest.skip(f"{label} not available")
    seq = synthetic_observations(3, dt_s=1e-3, mu_s=0.5, seed=3)
    enforcer = governors.make(name, **options)
    enforcer.reset(seq[0])
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    start = time.monotonic()
    try:
        with pytest.raises(KeyboardInterrupt):
            command = enforcer.command(seq[1])  # unreachable tolerance: the solve runs until interrupted
            pytest.fail(f"returned {command.status!r} after {time.monotonic() - start:.1f} s")
    finally:
        timer.cancel()
    assert time.monotonic() - start < 30


def test_interrupted_status_is_never_a_fallback():
    from governors.base import raise_if_interrupted

    for status in ("interrupted", "Solver interrupted", "User_Requested_Stop: interrupted by the user"):
        with pytest.raises(KeyboardInterrupt):
            raise_if_interrupted(status)
    raise_if_interrupted("primal_infeasible")  # a solver failure is not an interrupt


# ------------------------------------------------------------ concurrent writers, leftovers, umask
def test_a_second_writer_of_the_same_out_fails_clearly(fake, tmp_path, capsys):
    out = tmp_path / "X"
    with output_lock(out):
        status = cli.main(["compare", "--scenario", "fake", "--enforcers", "none", "--no-timing", "--no-figures",
                           "--out", str(out)])
        assert status == 2
        err = capsys.readouterr().err
        assert "another" in err or "no other grfbench" in err
        assert str(os.getpid()) in err
    assert cli.main(["compare", "--scenario", "fake", "--enforcers", "none", "--no-timing", "--no-figures",
                     "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X"]


def test_concurrent_compares_never_lose_a_result_silently(tmp_path):
    """Four processes write the same --out at once: each either succeeds or fails with one clear line."""
    out = tmp_path / "X"
    code = (
        "import sys; from bench.cli import main as cli; from tests.support.cli_fakes import fake_load, fake_run; "
        "from bench.runs import compare; compare.harness = lambda: (fake_load, lambda: ['fake'], fake_run); "
        "sys.exit(cli.main(['compare', '--scenario', 'fake', '--enforcers', 'none', '--no-timing', '--no-figures', "
        f"'--out', {str(out)!r}]))"
    )
    procs = [subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(4)]
    outcomes = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    assert any(code == 0 for code, _ in outcomes), outcomes
    for code, err in outcomes:
        assert code in (0, 2), err
        assert "Traceback" not in err, err
        if code == 2:
            assert "grfbench process" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X"]  # no .staging / .old / .lock left
    assert (out / "summary.csv").is_file()


def test_stale_staging_directories_are_removed_by_the_next_run(fake, tmp_path):
    out = tmp_path / "X"
    for name in (".X.staging-abc123", ".X.old-def456"):
        (tmp_path / name / "logs").mkdir(parents=True)
        (tmp_path / name / "logs" / "big.parquet").write_bytes(b"0" * 1000)
    (tmp_path / ".Y.staging-keep").mkdir()  # another output's: not ours to remove
    assert cli.main(["compare", "--scenario", "fake", "--enforcers", "none", "--no-timing", "--no-figures",
                     "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [".Y.staging-keep", "X"]


def test_outputs_respect_the_umask(fake, tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "X"
        assert cli.main(["compare", "--scenario", "fake", "--enforcers", "none", "--no-timing", "--no-figures",
                         "--out", str(out)]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    for path in (out / "summary.csv", out / "metadata.json", out / "logs" / "none.parquet"):
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path


# ------------------------------------------------------------ sweep definition changes
def test_a_changed_sweep_definition_never_shows_old_results_under_new_metadata(fake, tmp_path, capsys, monkeypatch):
    out = tmp_path / "S"
    base = ["sweep", "--scenario", "fake", "--grid", "mu_s=0.2,0.3", "--enforcers", "none", "--no-figures",
            "--out", str(out)]
    assert cli.main(base) == 0
    assert (out / "sweep.csv").is_file()
    # the rerun with another definition is interrupted before it finishes
    from bench.runs import sweep

    def interrupted(case):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run_case", interrupted)
    assert cli.main(base[:4] + ["mu_s=0.2,0.4"] + base[5:]) == 130
    monkeypatch.undo()
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["sweep_values"] == [0.2, 0.4]
    assert not (out / "sweep.csv").exists()  # the old table is gone, not relabelled
    capsys.readouterr()
    assert cli.main(["report", str(out)]) == 2
    assert "sweep.csv" in capsys.readouterr().err


# ------------------------------------------------------------ real signals (slow)
def _wait_for(predicate, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _bench(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bench", "-q", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.mark.slow
@pytest.mark.parametrize(
    "signum,status,enforcer",
    # SIGINT inside endless OSQP solves (OSQP traps it); SIGTERM is handled by Python between C calls, so
    # it is sent to an ERG run (an endless OSQP solve would defer it until the solve returns)
    [(signal.SIGINT, 130, "qp"), (signal.SIGTERM, 143, "erg")],
    ids=["SIGINT-qp", "SIGTERM-erg"],
)
def test_ctrl_c_during_a_qp_compare_exits_130_and_keeps_the_previous_output(signum, status, enforcer, tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    (out / "metadata.json").write_text('{"kind": "comparison", "marker": "previous"}\n')
    before = (out / "metadata.json").read_bytes()
    endless = ["--option", "qp.eps_abs=1e-300", "--option", "qp.eps_rel=1e-300", "--option", "qp.max_iter=200000000"]
    proc = _bench("compare", "--scenario", "short", "--enforcers", enforcer, "--no-timing", "--no-figures",
                  *(endless if enforcer == "qp" else []), "--set", "run.n_steps=400", "--out", str(out))
    try:
        assert _wait_for(lambda: any(p.name.startswith(".D.staging-") for p in tmp_path.iterdir()), 120)
        time.sleep(2.0)  # inside the (endless) OSQP solves by now
        proc.send_signal(signum)
        code = proc.wait(timeout=60)
    finally:
        proc.kill()
        proc.communicate()
    assert code == status
    assert (out / "metadata.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]


def _sweep_cmd(out: Path, jobs: int) -> list[str]:
    return ["sweep", "--scenario", "short", "--grid", "mu_s=0.2:0.7:0.1", "--enforcers", "none,erg",
            "--set", "run.n_steps=6", "--jobs", str(jobs), "--no-figures", "--out", str(out)]


def _pids_with(marker: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if marker in (entry / "cmdline").read_bytes().decode(errors="replace"):
                    found.append(int(entry.name))
            except OSError:
                pass
    return found


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the workers")
def test_sweep_workers_die_with_a_killed_parent_and_ctrl_c_cancels_queued_cases(tmp_path):
    out = tmp_path / "S"
    # SIGINT: stops at once (queued cases cancelled), exit 130, no sweep.csv, workers gone
    proc = _bench(*_sweep_cmd(out, 2))
    try:
        assert _wait_for(lambda: (out / "cases").is_dir() and any((out / "cases").glob("*.json")), 180)
        started = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.communicate()
    assert code == 130
    assert time.monotonic() - started < 20
    done_after_sigint = len(list((out / "cases").glob("*.json")))
    assert done_after_sigint < 12
    assert not (out / "sweep.csv").exists()
    assert _wait_for(lambda: not _pids_with(str(out)), 10)
    # kill -9 of the parent: the workers die too and stop writing case files
    proc = _bench(*_sweep_cmd(out, 2))
    try:
        assert _wait_for(lambda: len(_pids_with(str(out))) >= 3, 120)  # parent + 2 workers
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.communicate()
    assert _wait_for(lambda: not _pids_with(str(out)), 15), _pids_with(str(out))
    # resume: exactly the uninterrupted result
    ref = tmp_path / "R"
    assert subprocess.run([sys.executable, "-m", "bench", "-q", *_sweep_cmd(ref, 2)], cwd=ROOT, capture_output=True,
                          timeout=600).returncode == 0
    resumed = subprocess.run([sys.executable, "-m", "bench", "-q", *_sweep_cmd(out, 2)], cwd=ROOT, capture_output=True,
                             text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    import pandas as pd

    drop = ["wall_time_s", "compute_median_us", "compute_p95_us", "compute_p99_us", "compute_max_us",
            "solver_internal_median_us", "loop_steps_per_s", "realtime_factor"]
    a = pd.read_csv(ref / "sweep.csv").drop(columns=drop)
    b = pd.read_csv(out / "sweep.csv").drop(columns=drop)
    pd.testing.assert_frame_equal(a, b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R", "S"]
