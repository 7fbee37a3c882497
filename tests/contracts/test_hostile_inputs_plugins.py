"""Enforcers from outside the project on the command line (issue 24): ``grfbench list`` with plugins (good, broken,
refused), ``check-enforcer`` and its exit statuses (0 all pass, 1 a check failed, 2 bad input: one line), a plugin
and a ``module:Class`` name through ``compare`` (recorded in the metadata) and through a robustness map's worker
processes. The entry points are faked (tests/support/plugin_enforcers.py); nothing is installed."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from bench.cli import main as cli
from bench.loop.enforcers import parse_enforcers
from bench.runs import executors, robust
from bench.scenario import load_scenario
from tests.support import REPO_ROOT
from tests.support.cli_fakes import one_error_line
from tests.support.modules import module_file
from tests.support.plugin_enforcers import EXAMPLE_DIR, drive_briefly, install_fake_plugins

SUPPORT = "tests.support.plugin_enforcers"


@pytest.fixture
def clip_installed(monkeypatch):
    """The example plugin as if pip-installed: its module on sys.path, its entry point declared."""
    monkeypatch.syspath_prepend(str(REPO_ROOT / EXAMPLE_DIR))
    install_fake_plugins(monkeypatch, {"clip": "grfbench_clip:ClipEnforcer"}, distribution="grfbench-clip")


def test_list_shows_plugins_with_their_distribution_broken_ones_and_refused_ones(fake, tmp_path, monkeypatch,
                                                                              capsys):
    monkeypatch.syspath_prepend(str(REPO_ROOT / EXAMPLE_DIR))
    module_file(tmp_path, monkeypatch, "_grfbench_broken_plugin", "raise ValueError('half-installed')\n")
    install_fake_plugins(monkeypatch, {"clip": "grfbench_clip:ClipEnforcer", "broken": "_grfbench_broken_plugin:X",
                                       "erg": f"{SUPPORT}:PassThrough"}, distribution="grfbench-clip")
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "  clip  (plugin: grfbench-clip 1.2.3)" in out and "  none\n" in out
    assert "(broken: unavailable: cannot load _grfbench_broken_plugin:X: ValueError: half-installed)" in out
    plugins = out[out.index("plugins (entry points grfbench.enforcers):"):]
    assert "  clip = grfbench_clip:ClipEnforcer  (grfbench-clip 1.2.3)\n" in plugins
    assert "  erg = tests.support.plugin_enforcers:PassThrough  (grfbench-clip 1.2.3): refused: the name of a " \
           "built-in enforcer (the built-in 'erg' is used)" in plugins


def test_list_without_plugins_says_so(fake, monkeypatch, capsys):
    install_fake_plugins(monkeypatch, {})
    assert cli.main(["list"]) == 0
    assert "plugins (entry points grfbench.enforcers): (none installed; docs/plugins.md)" in capsys.readouterr().out


def test_check_enforcer_passes_the_example_plugin(clip_installed, capsys):
    assert cli.main(["-q", "check-enforcer", "clip"]) == 0
    out = capsys.readouterr().out
    assert "enforcer contract of clip (plugin grfbench_clip:ClipEnforcer of grfbench-clip 1.2.3)" in out
    assert out.rstrip().endswith("7 passed, 0 failed, 1 informational")
    assert "model constraint      info" in out and "coincident feet       pass" in out


@pytest.mark.parametrize("name, failed", [("IgnoresReset", "reset"), ("FailsToBuild", "builds"),
                                          ("UnflaggedHostile", "hostile observations")])
def test_check_enforcer_exits_1_on_a_failed_check(name, failed, capsys):
    assert cli.main(["-q", "check-enforcer", f"{SUPPORT}:{name}"]) == 1
    rows = [line.split()[: len(failed.split()) + 1] for line in capsys.readouterr().out.splitlines()]
    assert failed.split() + ["FAIL"] in rows


@pytest.mark.parametrize("argv, needles", [
    (["check-enforcer", "magic"], ("enforcer", "'magic'", "erg_recover", "module:Class")),
    (["check-enforcer", f"{SUPPORT}:FakeDistribution"], ("enforcer", "FakeDistribution", "not an enforcer class")),
    (["check-enforcer", f"{SUPPORT}:Nope"], ("enforcer", "has no attribute 'Nope'")),
    (["check-enforcer", "none", "--option", "gain=2"], ("option", "gain")),
    (["check-enforcer", "none", "--option", "gain"], ("--option", "KEY=VALUE")),
    (["compare", "--scenario", "fake", "--enforcers", "none,_grfbench_nowhere:Cls", "--out", "{tmp}/o"],
     ("enforcer", "_grfbench_nowhere:Cls", "module:Class")),
])
def test_bad_enforcer_input_is_one_line_and_exit_2(argv, needles, fake, tmp_path, capsys):
    assert cli.main([arg.replace("{tmp}", str(tmp_path)) for arg in argv]) == 2
    one_error_line(capsys, *needles)


def test_compare_runs_a_plugin_and_a_module_class_and_records_where_they_come_from(fake, clip_installed, tmp_path):
    out = tmp_path / "r"
    mine = f"{SUPPORT}:PassThrough"
    assert cli.main(["-q", "compare", "--scenario", "fake", "--enforcers", f"none,clip,{mine}", "--out", str(out),
                     "--repetitions", "1", "--no-figures"]) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["enforcers"]["none"] == {"name": "none", "options": {}}  # a built-in's entry is unchanged
    assert meta["enforcers"]["clip"]["provenance"] == {"source": "plugin", "distribution": "grfbench-clip",
                                                       "version": "1.2.3", "target": "grfbench_clip:ClipEnforcer"}
    assert meta["enforcers"][mine]["provenance"]["distribution"] == "unpackaged module"
    assert set(pd.read_csv(out / "summary.csv")["enforcer"]) == {"none", "clip", mine}


def test_a_module_class_enforcer_runs_in_the_worker_processes_of_a_robustness_map(tmp_path):
    specs = parse_enforcers(f"none,{SUPPORT}:PassThrough")
    overrides = {"randomize.com_offset_m": [0.0, 0.01, 0.0]}
    plan = robust.make_plan(scenario=load_scenario("short").with_overrides(overrides), scenario_arg="short",
                            overrides=overrides, vary=["ground.mu_s=0.3"], enforcers=specs, trials=2, seed=0,
                            success=None, runner=drive_briefly)
    with executors.ProcessExecutor(2) as pool:
        outcome = robust.run_robust(plan, tmp_path / "R", executor=pool, batch=1, figures=False)
    trials = pd.read_parquet(tmp_path / "R" / robust.TRIALS_PARQUET)
    assert outcome.workers == 2 and outcome.failed == 0, trials["error"].tolist()
    assert set(trials["enforcer"]) == {"none", f"{SUPPORT}:PassThrough"} and set(trials["status"]) == {"ok"}
    assert len(set(trials["worker"])) >= 1


@pytest.mark.parametrize("argv", [
    ["run", "--scenario", "fake", "--enforcer", "clip", "--no-figures"],
    ["time", "--scenario", "fake", "--enforcers", f"none,clip,{SUPPORT}:PassThrough", "--repetitions", "1"],
    ["sweep", "--scenario", "fake", "--grid", "mu_s=0.2,0.4", "--enforcers", f"clip,{SUPPORT}:PassThrough",
     "--no-figures"],
], ids=["run", "time", "sweep"])
def test_every_verb_accepts_a_plugin_and_a_module_class(argv, fake, clip_installed, tmp_path, capsys):
    assert cli.main(["-q", *argv, "--out", str(tmp_path / "o")]) == 0, capsys.readouterr().err
    meta = json.loads((tmp_path / "o" / "metadata.json").read_text())
    assert meta["enforcers"]["clip"]["provenance"]["distribution"] == "grfbench-clip"
