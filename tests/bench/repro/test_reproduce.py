"""``grfbench reproduce`` (bench/repro/reproduce.py): ``--check`` on a copy of the sources, a real rerun, sweeps and
the numba cache of a command. The fingerprint itself: tests/bench/store/test_fingerprint.py; the manifest:
test_manifest.py; what changed: test_changes.py.

The ``--check`` tests hash a temporary copy of the fingerprinted sources (``code_root``) and write the
result's metadata.json themselves, so they run in milliseconds; one test runs a tiny real comparison
through ``reproduce`` (a subprocess, about 2 s) and checks that it is then current and skipped.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from bench.cli import main as cli
from bench.loop.enforcers import EnforcerSpec
from bench.repro import reproduce
from bench.repro.manifest import load_manifest
from bench.runs import lifeline, sweep
from bench.store import files, fingerprint, metadata
from tests.support.cli_fakes import FakeScenario, fake_run, one_error_line
from tests.support.sources import copy_sources

TINY = ("grfbench compare --scenario short --enforcers none --no-timing --no-figures --no-logs --set run.n_steps=1 "
        "--out reports/tiny")


# ------------------------------------------------------------------ helpers
def _manifest(root: Path, entries: list[tuple[str, str]]) -> Path:
    """Write ``root/reports/manifest.toml`` with (name, command) entries."""
    (root / "reports").mkdir(parents=True, exist_ok=True)
    text = "".join(f'[[result]]\nname = "{n}"\ndescription = "test"\ncommand = "{c}"\n\n' for n, c in entries)
    path = root / "reports" / "manifest.toml"
    path.write_text(text)
    return path


def _fake_result(planned: reproduce.Planned, code_root: Path, *, with_fingerprint: bool = True) -> None:
    """Write a result directory for ``planned`` as the CLI would, fingerprinted against ``code_root``."""
    planned.out_dir.mkdir(parents=True)
    meta = {"kind": "comparison", "command": planned.entry.command, **planned.definition}
    if with_fingerprint:
        meta["fingerprint"] = fingerprint.for_definition(planned.definition, root=code_root).to_json()
    (planned.out_dir / files.METADATA_FILE).write_text(json.dumps(meta))
    (planned.out_dir / planned.table_file).write_text("enforcer\nnone\n")


@pytest.fixture
def setup(tmp_path):
    """A copy of the sources and a manifest of one (not yet written) result."""
    code = copy_sources(tmp_path / "src")
    root = tmp_path / "repo"
    path = _manifest(root, [("cmp",
                             "grfbench compare --scenario short --enforcers none,erg --no-timing --out reports/cmp")])
    manifest = load_manifest(path)
    planned = reproduce.resolve_all(manifest)
    return code, path, planned[0]


# -------------------------------------------------------------------- --check
def test_check_is_current_on_the_unedited_copy_and_stale_after_editing_one_source(setup, capsys):
    code, path, planned = setup
    _fake_result(planned, code)
    assert [s.reasons for s in reproduce.check([planned], code)] == [()]
    assert reproduce.reproduce(manifest_path=path, check_only=True, code_root=code) == 0
    assert "cmp  current" in capsys.readouterr().out

    ground = code / "plant" / "ground.py"
    ground.write_text(ground.read_text() + "\n# edited\n")
    (state,) = reproduce.check([planned], code)
    assert state.reasons == ("files changed: plant/ground.py",)
    assert reproduce.reproduce(manifest_path=path, check_only=True, code_root=code) == 1
    assert "cmp  stale: files changed: plant/ground.py" in capsys.readouterr().out


def test_check_names_scenario_options_and_command_changes(setup, tmp_path):
    code, path, planned = setup
    _fake_result(planned, code)
    changed = _manifest(
        path.parent.parent,
        [("cmp", "grfbench compare --scenario short --enforcers none --set ground.mu_s=0.5 --no-timing "
                 "--out reports/cmp")],
    )
    (state,) = reproduce.check(reproduce.resolve_all(load_manifest(changed)), code)
    assert state.reasons[0] == "scenario changed"
    assert state.reasons[1] == "options changed: enforcers removed erg"
    assert state.reasons[2].startswith("command changed "
                                       "(made by: grfbench compare --scenario short --enforcers none,erg")


def test_check_lists_results_without_fingerprint_and_missing_ones(setup, capsys):
    code, path, planned = setup
    assert reproduce.check([planned], code)[0].reasons == ("missing directory",)
    _fake_result(planned, code, with_fingerprint=False)
    assert reproduce.check([planned], code)[0].reasons == ("no fingerprint",)
    (planned.out_dir / planned.table_file).unlink()
    assert reproduce.check([planned], code)[0].reasons == ("no fingerprint", "incomplete (no summary.csv)")
    (planned.out_dir / files.METADATA_FILE).write_text("{not json")
    assert reproduce.check([planned], code)[0].reasons == ("metadata.json unreadable",)


def test_check_of_the_committed_results_is_fast_and_runs_nothing(capsys):
    start = time.perf_counter()
    status = cli.main(["reproduce", "--check"])
    elapsed = time.perf_counter() - start
    out = capsys.readouterr().out
    assert status in (0, 1) and "paper" in out and "sweep_mu_s" in out
    assert (status == 1) == ("stale" in out)
    assert elapsed < 5.0  # ~0.5 s once the enforcers are imported; generous for a loaded machine


def test_unknown_only_name_is_exit_2(tmp_path, capsys):
    path = _manifest(tmp_path, [("tiny", TINY)])
    assert cli.main(["reproduce", "--manifest", str(path), "--only", "nope"]) == 2
    one_error_line(capsys, "--only", "nope", "tiny")


# ---------------------------------------------------------------- a real run
def test_reproduce_only_runs_the_named_result_then_it_is_current_and_skipped(tmp_path, capsys):
    path = _manifest(tmp_path, [("tiny", TINY), ("other", TINY.replace("reports/tiny", "reports/other"))])
    assert cli.main(["reproduce", "--manifest", str(path), "--only", "tiny"]) == 0
    out = capsys.readouterr().out
    assert "to run: tiny (missing directory)" in out and "other" not in out
    assert not (tmp_path / "reports" / "other").exists()
    meta = metadata.read_metadata(tmp_path / "reports" / "tiny")
    assert meta["command"] == TINY
    assert fingerprint.Fingerprint.from_json(meta["fingerprint"]).files == fingerprint.file_hashes()

    assert cli.main(["reproduce", "--manifest", str(path), "--check", "--only", "tiny"]) == 0
    assert "tiny  current" in capsys.readouterr().out
    assert cli.main(["reproduce", "--manifest", str(path), "--check"]) == 1
    assert "other  stale: missing directory" in capsys.readouterr().out

    before = (tmp_path / "reports" / "tiny" / "metadata.json").read_text()
    assert cli.main(["reproduce", "--manifest", str(path), "--only", "tiny"]) == 0
    assert "current, skipped (--force reruns them): tiny" in capsys.readouterr().out
    assert (tmp_path / "reports" / "tiny" / "metadata.json").read_text() == before  # not rerun


# ---------------------------------------------------------------- sweeps
def _sweep(out, runner=fake_run):
    return sweep.run_sweep(
        scenario_arg="fake",
        overrides={},
        key="ground.mu_s",
        values=[0.1, 0.2],
        enforcers=[EnforcerSpec("none", "none")],
        out_dir=out,
        scenario=FakeScenario(),
        runner=runner,
        figures=False,
    )


def test_a_sweep_is_fingerprinted_only_once_complete_and_a_code_change_reruns_its_cases(tmp_path, monkeypatch):
    out = tmp_path / "sw"
    seen = []

    def spying_run(scenario, enforcer, **kw):
        seen.append("fingerprint" in metadata.read_metadata(out))
        return fake_run(scenario, enforcer, **kw)

    assert _sweep(out, spying_run).ran == 2
    assert seen == [False, False]  # while cases run, metadata.json claims nothing
    meta = metadata.read_metadata(out)
    assert fingerprint.Fingerprint.from_json(meta["fingerprint"]) == fingerprint.for_definition(meta)
    assert _sweep(out).ran == 0
    monkeypatch.setattr(sweep, "sources_digest", lambda: "another source tree")
    assert _sweep(out).ran == 2


def test_commands_get_a_numba_cache_of_their_own_source_state(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    code = copy_sources(tmp_path)
    env = reproduce.command_env(code)
    assert env["PYTHONPATH"].split(":")[0] == str(code)
    before = env["NUMBA_CACHE_DIR"]
    assert before == str(reproduce.numba_cache_dir(code))
    fast = code / "plant" / "dynamics_fast.py"
    fast.write_text(fast.read_text() + "\n# edited\n")
    # a cache compiled from other sources is never reused
    assert reproduce.command_env(code)["NUMBA_CACHE_DIR"] != before
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert reproduce.command_env(code)["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")


# ---------------------------------------------------------------- the commands' processes
def _fake_bench(root: Path) -> Path:
    """A stand-in ``bench`` package in ``root`` (``python -m bench`` run there finds it first): it writes to stderr
    the parent pid it was given and whether it leads a session of its own, and leaves a file ``ran``."""
    (root / "bench").mkdir(parents=True)
    (root / "bench" / "__init__.py").write_text("")
    (root / "bench" / "__main__.py").write_text(
        "import os, sys\n"
        "open('ran', 'w').close()\n"
        f"print(os.environ.get({lifeline.PARENT_PID_ENV!r}), os.getsid(0) == os.getpid(), file=sys.stderr)\n")
    return root


def test_a_command_is_tied_to_reproduce_and_has_a_session_of_its_own(tmp_path):
    """So that it dies with reproduce, even on kill -9 (it arms itself: bench/runs/lifeline.py), and a terminal's
    Ctrl-C reaches reproduce alone, which interrupts each command once."""
    root = _fake_bench(tmp_path)
    returncode, stderr = reproduce._run_command(["run"], root, {"PATH": os.environ.get("PATH", "")},
                                                reproduce._Children())
    assert returncode == 0 and stderr.split() == [str(os.getpid()), "True"]


def test_no_command_starts_once_reproduce_is_stopping(tmp_path):
    """A worker thread that was about to start a command (the next entry's, or a ``then`` command) when reproduce was
    interrupted must not start it: nobody would stop it."""
    root = _fake_bench(tmp_path)
    children = reproduce._Children()
    children.interrupt_all()
    returncode, stderr = reproduce._run_command(["run"], root, {"PATH": os.environ.get("PATH", "")}, children)
    assert returncode == 130 and "not started" in stderr
    assert not (root / "ran").exists()
