"""``grfbench reproduce``: fingerprints, the manifest, ``--check`` on a copy of the sources, a real rerun.

The ``--check`` tests hash a temporary copy of the fingerprinted sources (``code_root``) and write the
result's metadata.json themselves, so they run in milliseconds; one test runs a tiny real comparison
through ``reproduce`` (a subprocess, about 2 s) and checks that it is then current and skipped.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest

import tests.bench.cli.test_cli as test_cli
from bench.cli import main as cli
from bench.loop.enforcers import EnforcerSpec
from bench.repro import changes, reproduce
from bench.repro.manifest import ManifestError, load_manifest
from bench.runs import sweep
from bench.store import fingerprint
from bench.store.files import METADATA_FILE
from bench.store.metadata import collect_metadata, read_metadata
from bench.store.summary import SUMMARY_NAMES
from tests.bench.cli.test_cli import FakeScenario, fake_run

TINY = "grfbench compare --scenario short --enforcers none --no-timing --no-figures --no-logs --set run.n_steps=1 --out reports/tiny"


# ------------------------------------------------------------------ helpers
def _copy_sources(dest: Path) -> Path:
    """Copy every fingerprinted file of this source tree to ``dest`` (same relative paths)."""
    for name in fingerprint.source_files():
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(fingerprint.SOURCE_ROOT / name, target)
    return dest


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
    (planned.out_dir / METADATA_FILE).write_text(json.dumps(meta))
    (planned.out_dir / planned.table_file).write_text("enforcer\nnone\n")


@pytest.fixture
def setup(tmp_path):
    """A copy of the sources and a manifest of one (not yet written) result."""
    code = _copy_sources(tmp_path / "src")
    root = tmp_path / "repo"
    path = _manifest(root, [("cmp", "grfbench compare --scenario short --enforcers none,erg --no-timing --out reports/cmp")])
    manifest = load_manifest(path)
    planned = reproduce.resolve_all(manifest)
    return code, path, planned[0]


# ----------------------------------------------------------------- fingerprint
def test_fingerprint_covers_every_module_of_plant_and_governors_and_not_the_cli():
    files = fingerprint.source_files()
    for package in ("plant", "governors"):
        on_disk = sorted(p.relative_to(fingerprint.SOURCE_ROOT).as_posix() for p in (fingerprint.SOURCE_ROOT / package).glob("*.py"))
        assert on_disk and set(on_disk) <= set(files)
    for name in ("bench/loop/run.py", "plant/layout.py", "bench/analysis/metrics.py", "bench/scenario/__init__.py", "bench/analysis/schema.py"):
        assert name in files
    for name in ("bench/cli/main.py", "bench/runs/compare.py", "bench/report/writer.py", "bench/store/summary.py", "bench/store/metadata.py", "bench/repro/reproduce.py", "bench/store/fingerprint.py"):
        assert name not in files


def test_a_new_module_is_fingerprinted_without_editing_the_list(tmp_path):
    code = _copy_sources(tmp_path)
    before = fingerprint.file_hashes(code)
    (code / "governors" / "brand_new.py").write_text("X = 1\n")
    after = fingerprint.file_hashes(code)
    assert set(after) - set(before) == {"governors/brand_new.py"}
    stored = fingerprint.for_definition({}, files=before)
    assert fingerprint.differences(stored, fingerprint.for_definition({}, files=after)) == ["files added: governors/brand_new.py"]


def test_fingerprint_round_trips_through_json_and_separates_its_parts():
    base = {"scenario_toml": "[run]\nn_steps = 2\n", "enforcers": {"erg": {"name": "erg", "options": {}}}}
    fp = fingerprint.for_definition(base)
    again = fingerprint.Fingerprint.from_json(json.loads(json.dumps(fp.to_json())))
    assert again == fp and fingerprint.differences(again, fp) == []
    other_scenario = fingerprint.for_definition({**base, "scenario_toml": "[run]\nn_steps = 3\n"})
    assert fingerprint.differences(fp, other_scenario) == ["scenario changed"]
    other_options = fingerprint.for_definition({**base, "enforcers": {"erg": {"name": "erg", "options": {"alpha_r": 5}}}})
    assert fingerprint.differences(fp, other_options) == ["options changed"]
    swept = fingerprint.for_definition({**base, "sweep_key": "ground.mu_s", "sweep_values": [0.1, 0.2]})
    assert fingerprint.differences(fp, swept) == ["scenario changed"]


def test_every_kind_of_metadata_holds_the_fingerprint():
    meta = collect_metadata(scenario_name="x", scenario_text="[run]\n", extra={"enforcers": {"none": {"name": "none", "options": {}}}})
    stored = fingerprint.Fingerprint.from_json(meta["fingerprint"])
    assert stored == fingerprint.for_definition(meta)
    assert "plant/ground.py" in stored.files and "bench/cli/main.py" not in stored.files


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
        [("cmp", "grfbench compare --scenario short --enforcers none --set ground.mu_s=0.5 --no-timing --out reports/cmp")],
    )
    (state,) = reproduce.check(reproduce.resolve_all(load_manifest(changed)), code)
    assert state.reasons[0] == "scenario changed"
    assert state.reasons[1] == "options changed: enforcers removed erg"
    assert state.reasons[2].startswith("command changed (made by: grfbench compare --scenario short --enforcers none,erg")


def test_check_lists_results_without_fingerprint_and_missing_ones(setup, capsys):
    code, path, planned = setup
    assert reproduce.check([planned], code)[0].reasons == ("missing directory",)
    _fake_result(planned, code, with_fingerprint=False)
    assert reproduce.check([planned], code)[0].reasons == ("no fingerprint",)
    (planned.out_dir / planned.table_file).unlink()
    assert reproduce.check([planned], code)[0].reasons == ("no fingerprint", "incomplete (no summary.csv)")
    (planned.out_dir / METADATA_FILE).write_text("{not json")
    assert reproduce.check([planned], code)[0].reasons == ("metadata.json unreadable",)


def test_the_committed_manifest_names_every_committed_result_with_its_recorded_command():
    manifest = load_manifest(reproduce.DEFAULT_MANIFEST)
    planned = {p.out_dir.resolve(): p for p in reproduce.resolve_all(manifest)}
    # every result directory at any depth (reports/mujoco/<scenario> too)
    committed = [p.parent for p in (fingerprint.SOURCE_ROOT / "reports").rglob(METADATA_FILE)]
    assert committed and set(d.resolve() for d in committed) <= set(planned)
    # an entry whose directory does not exist yet is a result still to generate (`grfbench reproduce` makes it,
    # `--check` reports it missing); it must not be a directory that holds something else
    for missing in set(planned) - set(d.resolve() for d in committed):
        assert not missing.exists(), missing
    for directory in committed:
        recorded = json.loads((directory / METADATA_FILE).read_text())["command"]
        assert planned[directory.resolve()].entry.command == recorded


def test_check_of_the_committed_results_is_fast_and_runs_nothing(capsys):
    start = time.perf_counter()
    status = cli.main(["reproduce", "--check"])
    elapsed = time.perf_counter() - start
    out = capsys.readouterr().out
    assert status in (0, 1) and "paper" in out and "sweep_mu_s" in out
    assert (status == 1) == ("stale" in out)
    assert elapsed < 5.0  # ~0.5 s once the enforcers are imported; generous for a loaded machine


# ------------------------------------------------------------- bad manifests
BAD_MANIFESTS = {
    "unparseable": ("[[result]\nname = 1\n", "valid TOML"),
    "missing name": ('[[result]]\ncommand = "grfbench list"\n', "name"),
    "duplicate name": (
        '[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --out o1"\n'
        '[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --out o2"\n',
        "a name not used by another result",
    ),
    "unknown verb": ('[[result]]\nname = "a"\ncommand = "grfbench frobnicate --out o"\n', "invalid choice"),
    "verb without a result": ('[[result]]\nname = "a"\ncommand = "grfbench time --scenario short"\n', "time only with --kernel and --out"),
    "a verb that writes nothing": ('[[result]]\nname = "a"\ncommand = "grfbench list"\n', "one of the verbs run, compare, sweep, time"),
    "refused command": ('[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --enforcers magic --out o"\n', "magic"),
    "refused option": ('[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --jobs 2 --out o"\n', "unrecognized arguments"),
    "not grfbench": ('[[result]]\nname = "a"\ncommand = "python -m bench compare"\n', "grfbench VERB"),
    "unknown key": ('[[result]]\nname = "a"\ncommand = "grfbench list"\nowner = "me"\n', "owner"),
    "same output twice": (
        '[[result]]\nname = "a"\ncommand = "grfbench compare --scenario short --out o"\n'
        '[[result]]\nname = "b"\ncommand = "grfbench run --scenario short --enforcer erg --out o"\n',
        "an --out not already written by 'a'",
    ),
    "no results": ("# nothing\n", "at least one [[result]]"),
}


@pytest.mark.parametrize("case", sorted(BAD_MANIFESTS))
def test_a_bad_manifest_entry_is_one_line_and_exit_2(case, tmp_path, capsys):
    text, needle = BAD_MANIFESTS[case]
    path = tmp_path / "reports" / "manifest.toml"
    path.parent.mkdir()
    path.write_text(text)
    for extra in ([], ["--check"]):
        assert cli.main(["reproduce", "--manifest", str(path), *extra]) == 2
        test_cli._one_error_line(capsys, str(path), needle)
    with pytest.raises(ManifestError):
        reproduce.resolve_all(load_manifest(path))


def test_unknown_only_name_is_exit_2(tmp_path, capsys):
    path = _manifest(tmp_path, [("tiny", TINY)])
    assert cli.main(["reproduce", "--manifest", str(path), "--only", "nope"]) == 2
    test_cli._one_error_line(capsys, "--only", "nope", "tiny")


# ---------------------------------------------------------------- a real run
def test_reproduce_only_runs_the_named_result_then_it_is_current_and_skipped(tmp_path, capsys):
    path = _manifest(tmp_path, [("tiny", TINY), ("other", TINY.replace("reports/tiny", "reports/other"))])
    assert cli.main(["reproduce", "--manifest", str(path), "--only", "tiny"]) == 0
    out = capsys.readouterr().out
    assert "to run: tiny (missing directory)" in out and "other" not in out
    assert not (tmp_path / "reports" / "other").exists()
    meta = read_metadata(tmp_path / "reports" / "tiny")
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


# --------------------------------------------------------------- what changed
def _table(**metrics):
    rows = [{"enforcer": "none", "status": "ok", "error": "", "wall_time_s": 1.0, "fell": False, "slip_distance_m": 0.01,
             "compute_median_us": 2.0, "model_violation_max_N": float("nan")},
            {"enforcer": "erg", "status": "ok", "error": "", "wall_time_s": 1.0, "fell": False, "slip_distance_m": 0.02,
             "compute_median_us": 2.5, "model_violation_max_N": float("nan")}]
    for key, value in metrics.items():
        label, column = key.split("__")
        next(r for r in rows if r["enforcer"] == label)[column] = value
    return pd.DataFrame(rows)


def test_changes_ignore_timing_and_list_each_changed_metric(tmp_path):
    old = _table()
    assert changes.table_changes("r", old, _table(none__wall_time_s=9.0, erg__compute_median_us=7.0), ["enforcer"]) == []
    found = changes.table_changes("r", old, _table(erg__slip_distance_m=0.03, none__fell=True), ["enforcer"])
    assert [(c.row, c.metric, c.old, c.new) for c in found] == [("none", "fell", "False", "True"), ("erg", "slip_distance_m", "0.02", "0.03")]
    fewer = _table().iloc[:1]
    assert [(c.row, c.metric, c.new) for c in changes.table_changes("r", old, fewer, ["enforcer"])] == [("erg", "(row)", "removed")]
    old.to_csv(tmp_path / "s.csv", index=False)  # as read back from disk: NaN stays equal to NaN
    assert changes.table_changes("r", changes.read_table(tmp_path / "s.csv"), old, ["enforcer"]) == []
    text = changes.format_changes(found, ["r", "quiet"])
    assert "slip_distance_m" in text and "quiet: no change beyond the timing columns" in text


def test_timing_columns_are_summary_columns():
    assert set(changes.TIMING_COLUMNS) <= set(SUMMARY_NAMES)
    assert not any(changes.is_timing_column(name) for name in ("fell", "slip_distance_m", "model_violation_steps", "actual_violation_max_N"))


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
        seen.append("fingerprint" in read_metadata(out))
        return fake_run(scenario, enforcer, **kw)

    assert _sweep(out, spying_run).ran == 2
    assert seen == [False, False]  # while cases run, metadata.json claims nothing
    meta = read_metadata(out)
    assert fingerprint.Fingerprint.from_json(meta["fingerprint"]) == fingerprint.for_definition(meta)
    assert _sweep(out).ran == 0
    monkeypatch.setattr(sweep, "sources_digest", lambda: "another source tree")
    assert _sweep(out).ran == 2


def test_commands_get_a_numba_cache_of_their_own_source_state(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    code = _copy_sources(tmp_path)
    env = reproduce.command_env(code)
    assert env["PYTHONPATH"].split(":")[0] == str(code)
    before = env["NUMBA_CACHE_DIR"]
    assert before == str(reproduce.numba_cache_dir(code))
    fast = code / "plant" / "fast.py"
    fast.write_text(fast.read_text() + "\n# edited\n")
    assert reproduce.command_env(code)["NUMBA_CACHE_DIR"] != before  # a cache compiled from other sources is never reused
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert reproduce.command_env(code)["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")
