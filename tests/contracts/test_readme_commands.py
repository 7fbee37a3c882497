"""The README's second command is what CI runs: `.ci/run` installs the project and runs exactly that lint and test
command (the guide's rule), so a change to one that forgets the other fails here."""

from __future__ import annotations

import shlex
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _readme_commands() -> list[list[str]]:
    """The two commands of the README's first code block, each as its ``&&``-separated parts (comments dropped)."""
    text = (ROOT / "README.md").read_text()
    block = text.split("```bash\n", 1)[1].split("```", 1)[0]
    lines = [line.split("#", 1)[0].strip() for line in block.splitlines() if line.strip()]
    return [[" ".join(shlex.split(part)) for part in line.split("&&")] for line in lines]


def _ci_commands() -> list[str]:
    """The commands of ``.ci/run`` up to the wheel check (without ``set``/``cd`` and comments)."""
    out = []
    for line in (ROOT / ".ci" / "run").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or line.startswith(("set ", "cd ")):
            continue
        if "check_wheel" in line:
            break
        out.append(" ".join(shlex.split(line)))
    return out


def test_the_readme_starts_with_the_main_job_and_the_test_command():
    main_job, tests = _readme_commands()
    assert main_job[0] == tests[0] == "python3 -m pip install -e .[test]"
    assert main_job[1].startswith("grfbench compare --scenario paper --out reports/paper")


def test_ci_runs_exactly_the_readme_test_command():
    assert _ci_commands() == _readme_commands()[1]
