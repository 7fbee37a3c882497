"""bench/report/ (tables, figures, text, writer): Markdown structure, tables, LaTeX, figures, scenario notes; report generation on the short scenario."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bench import report
from bench.store.metadata import collect_metadata
from bench.store.summary import ResultsTable
from bench.timing.replay import replay_timing, synthetic_observations
from governors.none import NoEnforcer
from plant.exceptions import InputError
from tests.bench.store.test_summary import synthetic_log, synthetic_summary


def _inputs():
    logs = {name: synthetic_log(300, seed=k) for k, name in enumerate(("none", "erg", "qp"))}
    table = ResultsTable()
    for k, name in enumerate(logs):
        table.update(name, synthetic_summary(k))
    table.update("mpc", None, status="failed", error="SolverError: infeasible at step 3")
    timing = replay_timing(synthetic_observations(60), {"erg": NoEnforcer, "none": NoEnforcer}, repetitions=1, block_size=20)
    meta = collect_metadata(scenario_name="fake", scenario_text="[ground]\nmu_s = 0.2\n", extra={"mu_s": 0.2, "command": "grfbench compare --scenario fake"})
    return logs, table.to_frame(), timing, meta


def test_markdown_table_formats_numbers_and_missing_values():
    frame = pd.DataFrame({"enforcer": ["erg", "qp"], "x": [1.23456, np.nan], "fell": pd.array([True, pd.NA], dtype="boolean"), "n": [3, 4]})
    text = report.markdown_table(frame, {"x": "x [N]"})
    lines = text.splitlines()
    assert lines[0] == "| enforcer | x [N] | fell | n |"
    assert lines[1] == "|:--|--:|--:|--:|"
    assert lines[2] == "| erg | 1.23 | yes | 3 |"
    assert lines[3] == "| qp | – | – | 4 |"


def test_latex_table_escapes_and_uses_booktabs():
    frame = pd.DataFrame({"enforcer": ["erg_recover"], "distance_m": [0.95]})
    tex = report.latex_table(frame, {"enforcer": "Enforcer", "distance_m": "Distance [m]"}, "A 5% caption", "tab:x")
    assert r"erg\_recover & 0.95 \\" in tex and r"\toprule" in tex and r"A 5\% caption" in tex
    assert r"\begin{tabular}{lr}" in tex


def test_build_markdown_has_the_qpbenchmark_sections_in_order():
    logs, summary, timing, meta = _inputs()
    text = report.build_markdown(metadata=meta, summary=summary, timing=timing.table(), figures=[("A", "a.png", "cap")], mu_s=0.2)
    order = ["# grfbench comparison", "| grfbench version |", "| Date (UTC) |", "| CPU |", "| numpy |", "## Summary", "## Fair timing", "## Figures", "## Known limitations", "## Scenario file"]
    positions = [text.index(s) for s in order]
    assert positions == sorted(positions)
    assert "![cap](figures/a.png)" in text
    assert "`mpc`: SolverError: infeasible at step 3" in text
    assert "mu_s = 0.2" in text and "```toml" in text


def test_write_report_writes_every_file_and_every_figure(tmp_path):
    logs, summary, timing, meta = _inputs()
    path = report.write_report(tmp_path, summary=summary, logs=logs, metadata=meta, timing=timing.table(), timing_samples=timing.samples_frame(), timing_protocol={"observations": 60, "repetitions": 1, "block_size": 20, "recorded_with": "erg"})
    text = path.read_text()
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == sorted(["states_erg.png", "grf_erg.png", "constraints_erg.png", "reference_erg.png", "compare_grf.png", "pyramid.png", "compute_times.png"])
    for name in figures:
        assert f"figures/{name}" in text
        assert (tmp_path / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tex = (tmp_path / "summary.tex").read_text()
    assert tex.count(r"\begin{table}") == 2 and "tab:grfbench-timing" in tex
    assert "60 observations" in text and "blocks of 20" in text
    back = pd.read_csv(tmp_path / report.TIMING_CSV)
    assert back["enforcer"].tolist() == ["erg", "none"]


def test_figure_grf_draws_the_friction_bounds_at_mu_times_normal_force():
    log = synthetic_log(200)
    fig = report.figure_grf(log, 0.3, "t")
    ax = fig.axes[0]  # FR, x
    lines = ax.get_lines()
    bound = lines[1].get_ydata()
    uz = log["grf_FR_z"].to_numpy()
    contact = uz > 1e-9
    assert np.allclose(bound[contact], 0.3 * uz[contact])
    assert np.all(np.isnan(bound[~contact]))
    assert np.allclose(lines[2].get_ydata()[contact], -0.3 * uz[contact])
    assert lines[1].get_linestyle() == "--"
    report.figures._pyplot().close(fig)


def test_figure_compare_has_one_column_per_enforcer():
    logs = {name: synthetic_log(100, seed=k) for k, name in enumerate(("none", "erg", "qp", "mpc"))}
    fig = report.figure_compare(logs, 0.2, "t")
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == ["none", "erg", "qp", "mpc"] and len(fig.axes) == 12
    report.figures._pyplot().close(fig)


def test_compute_time_axis_is_logarithmic():
    fig = report.figure_compute_times(None, {"erg": synthetic_log(100)}, "t")
    assert fig.axes[0].get_xscale() == "log"
    report.figures._pyplot().close(fig)


def test_write_report_needs_an_existing_directory(tmp_path):
    logs, summary, timing, meta = _inputs()
    with pytest.raises(InputError, match="out_dir"):
        report.write_report(tmp_path / "missing", summary=summary, logs=logs, metadata=meta)


def test_a_failure_while_drawing_keeps_the_previous_figures(tmp_path, monkeypatch):
    logs, summary, timing, meta = _inputs()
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
    meta = collect_metadata(scenario_name="short", scenario_text=scenario.to_toml_text(), extra={"mu_s": scenario.ground.mu_s})
    path = report.write_report(tmp_path, summary=table.to_frame(), logs=logs, metadata=meta, timing=timing.table(), timing_samples=timing.samples_frame())
    text = path.read_text()
    assert "| none | ok |" in text and "| erg | ok |" in text
    assert "mu_s = 0.6" in text
    assert len(list((tmp_path / "figures").glob("*.png"))) == 7  # the six time-series figures and the friction pyramid


# ------------------------------------------------------------- what the report says about its scenario
def _meta_with(scenario_toml: str):
    return collect_metadata(scenario_name="mine", scenario_text=scenario_toml, extra={"mu_s": 0.2})


def test_scenario_notes_come_from_the_scenario_and_the_results():
    logs, summary, timing, _ = _inputs()
    toml = '[report]\nnotes = ["First note.", "Second note."]\nunbound_note = "Try the icy one."\n'
    binding = summary.copy()
    binding.loc[binding["enforcer"] == "none", "model_violation_steps"] = 7
    unbound = summary.copy()
    unbound.loc[unbound["enforcer"] == "none", "model_violation_steps"] = 0
    text = report.build_markdown(metadata=_meta_with(toml), summary=unbound, timing=None, figures=None, mu_s=0.2)
    assert "never binds here" in text and "only their cost differs. Try the icy one." in text
    assert text.index("Try the icy one.") < text.index("First note.") < text.index("Second note.") < text.index("## Figures")
    text = report.build_markdown(metadata=_meta_with(toml), summary=binding, timing=None, figures=None, mu_s=0.2)
    summary_part = text[:text.index("## Figures")]
    assert "on 7 control steps" in summary_part and "Try the icy one." not in summary_part and "Second note." in summary_part
    plain = report.build_markdown(metadata=_meta_with(""), summary=unbound, timing=None, figures=None, mu_s=0.2)
    assert "only their cost differs.\n" in plain and "Try" not in plain


def test_the_contact_note_states_the_scenarios_own_values():
    stick = report.build_markdown(metadata=_meta_with("[ground]\nk_t = 40000.0\n"), summary=_inputs()[1], timing=None,
                                  figures=None, mu_s=0.2)
    assert "`k_t` = 40000 N/m, `d_t` = 126.5 N s/m" in stick  # d_t = 2 sqrt(k_t 0.1 kg)
    reg = report.build_markdown(metadata=_meta_with('[ground]\nmodel = "regularised"\nv_eps = 0.02\nmu_s = 0.5\nmu_c = 0.4\n'),
                                summary=_inputs()[1], timing=None, figures=None, mu_s=0.5)
    assert "`v_eps` = 0.02 m/s" in reg and "(20 % below `mu_s u_z`)" in reg and "stick-slip" not in reg


def test_the_report_code_names_no_scenario_and_no_parameter_value():
    from pathlib import Path

    from bench.scenario import list_scenarios

    # the comparison report's code (the animation and the scene draw named event types, and are not the report's text)
    own = ("__init__", "figures", "kernel", "pyramid", "robust", "scaling", "tables", "text", "writer")
    source = "\n".join((Path(report.__file__).parent / f"{name}.py").read_text() for name in own)
    for name in list_scenarios():
        assert f"`{name}`" not in source and f'"{name}"' not in source and f"'{name}'" not in source, name
    assert "0.012" not in source and "slippery" not in source


def test_the_report_tables_show_declared_columns():
    from bench.analysis import metrics
    from bench.repro import changes
    from bench.store import results

    declared = set(results.SUMMARY_NAMES)
    for headers in (report.SUMMARY_HEADERS, report.LATEX_SUMMARY_HEADERS, report.SWEEP_METRICS):
        assert set(headers) <= declared
    assert results.METRIC_NAMES == tuple(m.name for m in metrics.METRICS if m.tabulated)
    assert set(metrics.SUMMARY_KEYS) - set(results.METRIC_NAMES) == {"fell_time_s", "fell_reason"}
    assert set(changes.TIMING_COLUMNS) <= declared
