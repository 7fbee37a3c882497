"""Writing a report (bench/report/writer.py): every file and figure, an existing directory, the previous figures
kept when drawing fails, a report on the short scenario."""

from __future__ import annotations

import pandas as pd
import pytest

from bench import report
from bench.store.metadata import collect_metadata
from bench.store.summary import ResultsTable
from bench.timing.replay import replay_timing
from plant.exceptions import InputError
from tests.support.logs import report_inputs


def test_write_report_writes_every_file_and_every_figure(tmp_path):
    logs, summary, timing, meta = report_inputs()
    protocol = {"observations": 60, "repetitions": 1, "block_size": 20, "recorded_with": "erg"}
    path = report.write_report(tmp_path, summary=summary, logs=logs, metadata=meta, timing=timing.table(),
                               timing_samples=timing.samples_frame(), timing_protocol=protocol)
    text = path.read_text()
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == sorted(["states_erg.png", "grf_erg.png", "constraints_erg.png", "reference_erg.png",
                              "compare_grf.png", "pyramid.png", "compute_times.png"])
    for name in figures:
        assert f"figures/{name}" in text
        assert (tmp_path / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tex = (tmp_path / "summary.tex").read_text()
    assert tex.count(r"\begin{table}") == 2 and "tab:grfbench-timing" in tex
    assert "60 observations" in text and "blocks of 20" in text
    back = pd.read_csv(tmp_path / report.TIMING_CSV)
    assert back["enforcer"].tolist() == ["erg", "none"]


def test_write_report_needs_an_existing_directory(tmp_path):
    logs, summary, timing, meta = report_inputs()
    with pytest.raises(InputError, match="out_dir"):
        report.write_report(tmp_path / "missing", summary=summary, logs=logs, metadata=meta)


def test_a_failure_while_drawing_keeps_the_previous_figures(tmp_path, monkeypatch):
    logs, summary, timing, meta = report_inputs()
    samples = timing.samples_frame()
    report.write_report(tmp_path, summary=summary, logs={}, metadata=meta, timing_samples=samples)  # one figure
    before = {p.name: p.read_bytes() for p in (tmp_path / "figures").iterdir()}
    assert list(before) == ["compute_times.png"]

    def broken(*args, **kwargs):
        raise RuntimeError("matplotlib fell over (injected)")

    monkeypatch.setattr(report.figures, "figure_compute_times", broken)
    with pytest.raises(RuntimeError, match="injected"):
        report.write_report(tmp_path, summary=summary, logs={}, metadata=meta, timing_samples=samples)
    assert {p.name: p.read_bytes() for p in (tmp_path / "figures").iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_report_on_the_short_scenario(tmp_path):
    """End to end on the real harness: two enforcers, the short scenario, a report with figures."""
    import bench

    if not hasattr(bench, "run"):
        pytest.skip("bench.run (the harness) is not available yet")
    import governors
    from bench.timing.replay import subsample

    logs = {}
    table = ResultsTable()
    obs = None
    for name in ("none", "erg"):
        result = bench.run("short", name, record_observations=name == "erg")
        logs[name] = result.log
        table.update(name, result.summary, wall_time_s=result.wall_time_s)
        if name == "erg":
            obs = subsample(result.observations, 150)
    timing = replay_timing(obs, {n: (lambda n=n: governors.make(n)) for n in logs}, repetitions=1)
    scenario = bench.load_scenario("short")
    meta = collect_metadata(scenario_name="short", scenario_text=scenario.to_toml_text(),
                            extra={"mu_s": scenario.ground.mu_s})
    path = report.write_report(tmp_path, summary=table.to_frame(), logs=logs, metadata=meta, timing=timing.table(),
                               timing_samples=timing.samples_frame())
    text = path.read_text()
    assert "| none | ok |" in text and "| erg | ok |" in text
    assert "mu_s = 0.6" in text
    assert len(list((tmp_path / "figures").glob("*.png"))) == 7  # the six time-series figures and the friction pyramid
