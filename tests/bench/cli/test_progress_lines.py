"""The long commands say their phases on stderr (bench/runs/progress.py), one line each with the elapsed seconds,
whether or not stderr is a terminal; ``-q`` (before or after the verb) silences them; stdout is unchanged."""

from __future__ import annotations

import re

import pytest

from bench.cli import main as cli
from bench.runs import progress

PHASE = re.compile(r"^\[ *\d+\.\d s\] \S")


def _phases(err: str) -> list[str]:
    """The phase lines of ``err`` (each checked for the elapsed-seconds prefix), without the prefix."""
    lines = [line for line in err.splitlines() if not line.startswith("grfbench: ")]
    assert lines and all(PHASE.match(line) for line in lines), err
    return [line.split("] ", 1)[1] for line in lines]


def _compare(tmp_path, *after_verb: str) -> list[str]:
    return ["compare", *after_verb, "--scenario", "fake", "--enforcers", "none,erg", "--no-timing", "--no-figures",
            "--out", str(tmp_path / "cmp")]


def test_compare_says_its_phases_on_stderr_when_it_is_not_a_terminal(fake, tmp_path, capfd):
    assert cli.main(_compare(tmp_path)) == 0
    captured = capfd.readouterr()
    phases = _phases(captured.err)
    assert phases[0] == "compare fake: 2 enforcers (none, erg)"
    assert re.fullmatch(r"run none: \d+\.\d s, ok", phases[1]) and phases[2].startswith("run erg: ")
    assert phases[-2:] == ["report ...", f"report written to {tmp_path / 'cmp'}"]
    assert "[" not in captured.out  # the table and the "wrote" line only


@pytest.mark.parametrize("where", ["global", "verb"])
def test_quiet_silences_the_phase_lines_and_leaves_stdout_as_it_was(fake, tmp_path, capsys, where):
    assert cli.main(_compare(tmp_path)) == 0
    loud = capsys.readouterr()
    argv = ["-q", *_compare(tmp_path)] if where == "global" else _compare(tmp_path, "-q")
    assert cli.main(argv) == 0
    quiet = capsys.readouterr()
    assert quiet.err == "" and loud.err != ""
    assert quiet.out == loud.out


def test_quiet_still_shows_errors_and_warnings(fake, tmp_path, capsys):
    from tests.support.cli_fakes import FAILING

    FAILING.add("erg")
    assert cli.main(["-q", *_compare(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert err.startswith("grfbench: warning: erg failed")
    assert all(line.startswith("grfbench: ") for line in err.splitlines()), err


def test_a_failed_run_is_said_as_failed(fake, tmp_path, capsys):
    from tests.support.cli_fakes import FAILING

    FAILING.add("erg")
    assert cli.main(_compare(tmp_path)) == 0
    phases = _phases(capsys.readouterr().err)
    assert any(re.fullmatch(r"run erg: \d+\.\d s, failed", p) for p in phases), phases


def test_a_first_run_announces_the_compilation_with_an_estimate(fake, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(progress, "first_run", lambda *a, **k: True)
    assert cli.main(_compare(tmp_path)) == 0
    phases = _phases(capsys.readouterr().err)
    estimate = progress.COMPILE_ESTIMATES["compare"]
    assert phases[0] == f"compare fake: compiling kernels (first run on this machine: {estimate}) ..."
    assert phases[1] == "compare fake: 2 enforcers (none, erg)"  # said before the enforcers are built


class _StopBeforeTheTimingLoops(Exception):
    """Raised in place of the embedded timing: compiling its loops takes minutes on a fresh clone, and this test is
    about the lines said before them (tests/bench/cli/test_main.py runs the whole command, marked slow)."""


def _no_embedded_timing(*args, **kwargs):
    raise _StopBeforeTheTimingLoops


def test_time_kernel_has_its_own_estimate(fake, tmp_path, capsys, monkeypatch):
    from bench.runs import kernel

    monkeypatch.setattr(progress, "first_run", lambda *a, **k: True)
    monkeypatch.setattr(kernel, "embedded_timing", _no_embedded_timing)
    argv = ["time", "--kernel", "--scenario", "fake", "--enforcers", "erg", "--repetitions", "1", "--observations",
            "30", "--run-observations", "30"]
    with pytest.raises(_StopBeforeTheTimingLoops):
        cli.main(argv)
    phases = _phases(capsys.readouterr().err)
    assert phases[0].endswith("compiling kernels (first run on this machine: "
                              f"{progress.COMPILE_ESTIMATES['time --kernel']}) ...")
    assert "kernel timing:" in " ".join(phases)


def test_compare_with_timing_says_the_replay(fake, tmp_path, capsys):
    argv = ["compare", "--scenario", "fake", "--enforcers", "none,erg", "--no-figures", "--repetitions", "1",
            "--observations", "50", "--out", str(tmp_path / "cmp")]
    assert cli.main(argv) == 0
    phases = _phases(capsys.readouterr().err)
    assert phases[0] == "compare fake: 2 enforcers (none, erg), replay timing"
    assert "replay timing: 50 observations of the erg run, 1 repetitions, 2 enforcers ..." in phases


def test_time_says_the_recording_and_the_replay(fake, tmp_path, capsys):
    argv = ["time", "--scenario", "fake", "--enforcers", "erg,qp", "--repetitions", "1", "--observations", "40",
            "--out", str(tmp_path / "t")]
    assert cli.main(argv) == 0
    captured = capsys.readouterr()
    phases = _phases(captured.err)
    assert phases[0] == "time fake: recording the erg run ..."
    assert phases[1] == "replay timing: 40 observations, 1 repetitions, 2 enforcers ..."
    assert phases[-1] == f"timing written to {tmp_path / 't'}"
    assert "replayed 40 observations" in captured.out


def test_sweep_says_every_case(fake, tmp_path, capsys):
    argv = ["sweep", "--scenario", "fake", "--enforcers", "none,erg", "--grid", "ground.mu_s=0.2,0.3", "--no-figures",
            "--out", str(tmp_path / "s")]
    assert cli.main(argv) == 0
    phases = _phases(capsys.readouterr().err)
    assert phases[0].startswith("sweep fake: 4 cases (2 enforcers x 2 values of ground.mu_s), 0 already done, 4 to run")
    cases = [p for p in phases if p.startswith("case ")]
    assert len(cases) == 4 and cases[-1].endswith("ok (4 of 4)")
    assert re.fullmatch(r"case none, mu_s = 0\.2: \d+\.\d s, ok \(1 of 4\)", cases[0]), cases
    assert phases[-1] == f"report written to {tmp_path / 's'}"
    assert cli.main(["-q", *argv]) == 0  # all done: nothing to run, nothing said
    assert capsys.readouterr().err == ""


def test_the_long_verbs_take_quiet_after_the_verb_too():
    from bench.cli.arguments import build_parser, is_quiet

    parser = build_parser()
    for verb in ("run", "compare", "time", "scale", "sweep", "robust", "animate", "reproduce"):
        sub = parser._subparsers._group_actions[0].choices[verb]
        assert any("-q" in a.option_strings for a in sub._actions), verb
    assert is_quiet(parser.parse_args(["-q", "report", "x"]))
    assert not is_quiet(parser.parse_args(["report", "x"]))
    assert is_quiet(parser.parse_args(["reproduce", "-q", "--check"]))
    assert is_quiet(parser.parse_args(["-q", "reproduce", "--check"]))  # the verb's parser does not reset it
