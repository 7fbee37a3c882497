"""The report's text (bench/report/text.py): the sections in order, the notes it takes from the scenario and the
results, and no scenario or parameter value written into the report's code."""

from __future__ import annotations

from bench import report
from bench.store.metadata import collect_metadata
from tests.support.logs import report_inputs


def test_build_markdown_has_the_qpbenchmark_sections_in_order():
    logs, summary, timing, meta = report_inputs()
    text = report.build_markdown(metadata=meta, summary=summary, timing=timing.table(),
                                 figures=[("A", "a.png", "cap")], mu_s=0.2)
    order = ["# grfbench comparison", "| grfbench version |", "| Date (UTC) |", "| CPU |", "| numpy |", "## Summary",
             "## Fair timing", "## Figures", "## Known limitations", "## Scenario file"]
    positions = [text.index(s) for s in order]
    assert positions == sorted(positions)
    assert "![cap](figures/a.png)" in text
    assert "`mpc`: SolverError: infeasible at step 3" in text
    assert "mu_s = 0.2" in text and "```toml" in text


def _meta_with(scenario_toml: str):
    return collect_metadata(scenario_name="mine", scenario_text=scenario_toml, extra={"mu_s": 0.2})


def test_scenario_notes_come_from_the_scenario_and_the_results():
    logs, summary, timing, _ = report_inputs()
    toml = '[report]\nnotes = ["First note.", "Second note."]\nunbound_note = "Try the icy one."\n'
    binding = summary.copy()
    binding.loc[binding["enforcer"] == "none", "model_violation_steps"] = 7
    unbound = summary.copy()
    unbound.loc[unbound["enforcer"] == "none", "model_violation_steps"] = 0
    text = report.build_markdown(metadata=_meta_with(toml), summary=unbound, timing=None, figures=None, mu_s=0.2)
    assert "never binds here" in text and "only their cost differs. Try the icy one." in text
    positions = [text.index(s) for s in ("Try the icy one.", "First note.", "Second note.", "## Figures")]
    assert positions == sorted(positions)
    text = report.build_markdown(metadata=_meta_with(toml), summary=binding, timing=None, figures=None, mu_s=0.2)
    summary_part = text[:text.index("## Figures")]
    assert "on 7 control steps" in summary_part and "Second note." in summary_part
    assert "Try the icy one." not in summary_part
    plain = report.build_markdown(metadata=_meta_with(""), summary=unbound, timing=None, figures=None, mu_s=0.2)
    assert "only their cost differs.\n" in plain and "Try" not in plain


def test_the_contact_note_states_the_scenarios_own_values():
    stick = report.build_markdown(metadata=_meta_with("[ground]\nk_t = 40000.0\n"), summary=report_inputs()[1],
                                  timing=None, figures=None, mu_s=0.2)
    assert "`k_t` = 40000 N/m, `d_t` = 126.5 N s/m" in stick  # d_t = 2 sqrt(k_t 0.1 kg)
    regularised = '[ground]\nmodel = "regularised"\nv_eps = 0.02\nmu_s = 0.5\nmu_c = 0.4\n'
    reg = report.build_markdown(metadata=_meta_with(regularised), summary=report_inputs()[1], timing=None,
                                figures=None, mu_s=0.5)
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
