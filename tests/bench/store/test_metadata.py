"""bench/store/metadata.py: what produced a result (versions, CPU, git revision, scenario, date)."""

from __future__ import annotations

import json
import math

from bench.store.metadata import collect_metadata, cpu_name


def test_metadata_has_versions_cpu_revision_scenario_and_utc_date():
    meta = collect_metadata(scenario_name="paper", scenario_text="[ground]\nmu_s = 0.2\n")
    for key in ("date_utc", "grfbench_version", "git_revision", "python", "cpu", "packages", "scenario_toml"):
        assert meta[key]
    assert meta["date_utc"].endswith("+00:00")
    for pkg in ("numpy", "osqp", "casadi", "pandas"):
        assert meta["packages"][pkg] != "not installed"
    assert meta["scenario_toml"].startswith("[ground]")
    json.dumps(meta)  # serialisable
    assert not math.isnan(float(meta["cpu_count"]))


CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 26
model\t\t: 2
model name\t: AMD EPYC
cpu MHz\t\t: 2596.118

processor\t: 1
cpu family\t: 99
model name\t: Other
"""


def test_cpu_name_carries_the_family_model_and_clock_of_the_first_processor():
    assert cpu_name(CPUINFO) == "AMD EPYC (family 26, model 2, 2596 MHz)"
    assert cpu_name("model name\t: Intel Xeon\n") == "Intel Xeon"  # nothing else given: the bare name
    assert cpu_name("model name\t: X\ncpu MHz\t: n/a\n") == "X"  # an unreadable clock is left out
    assert cpu_name("") != ""  # no /proc/cpuinfo: platform's name, never empty


def test_git_revision_ignores_regenerated_reports_but_not_code(tmp_path):
    import subprocess

    from bench.store.metadata import git_revision

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "report.md").write_text("old\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", ".")
    git("-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "init")
    assert not git_revision(tmp_path).endswith("+dirty")
    (tmp_path / "reports" / "report.md").write_text("regenerated\n")
    assert not git_revision(tmp_path).endswith("+dirty")
    (tmp_path / "code.py").write_text("x = 2\n")
    assert git_revision(tmp_path).endswith("+dirty")
