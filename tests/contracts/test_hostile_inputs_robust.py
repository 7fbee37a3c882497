"""Hostile input to ``grfbench robust`` (issue "Reliability, second pass"): refused before any trial runs, one
line on stderr naming the option, exit 2, and nothing written or changed."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from bench.cli import main as cli
from tests.support.cli_fakes import one_error_line

BASE = ["robust", "--scenario", "short", "--set", "run.n_steps=1", "--enforcers", "none", "--vary",
        "ground.mu_s=0.4,0.5", "--trials", "1", "--no-figures"]


def _tree(directory: Path) -> dict[str, bytes]:
    """Every file under ``directory`` (relative path -> content)."""
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("expression", ["not " * 1000 + "sliding_distance_m < 1",
                                        "not " * 100_000 + "sliding_distance_m < 1",
                                        "not " * 40 + "sliding_distance_m < 1"], ids=["1000", "100000", "40"])
def test_a_nested_success_expression_is_refused_before_any_trial(expression, tmp_path, capsys):
    out = tmp_path / "R"
    status = cli.main(BASE + ["--success", expression, "--out", str(out)])
    assert status == 2
    one_error_line(capsys, "--success", "is not allowed")
    assert not out.exists()


@pytest.mark.parametrize("kind", ["comparison", "sweep", "timing"])
def test_out_holding_a_result_of_another_kind_is_refused_and_kept(kind, tmp_path, capsys):
    out = tmp_path / "R"
    (out / "logs").mkdir(parents=True)
    (out / "metadata.json").write_text(json.dumps({"kind": kind, "marker": "previous"}) + "\n")
    (out / "summary.csv").write_text("enforcer,fell\nnone,False\n")
    (out / "logs" / "none.parquet").write_bytes(b"PAR1")
    before = _tree(out)
    status = cli.main(BASE + ["--out", str(out)])
    assert status == 2
    one_error_line(capsys, "--out", str(out), repr(kind), "robustness map")
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R"]  # no lock or staging left beside it


def test_a_grid_of_a_million_cells_is_refused_at_once(tmp_path, capsys):
    mu = ",".join(f"{0.3 + 0.6 * i / 999:.6f}" for i in range(1000))
    speed = ",".join(f"{0.1 + 0.4 * i / 999:.6f}" for i in range(1000))
    argv = [a for a in BASE if a not in ("--vary", "ground.mu_s=0.4,0.5")]
    out = tmp_path / "R"
    start = time.perf_counter()
    status = cli.main(argv + ["--vary", f"ground.mu_s={mu}", "--vary", f"target.speed_mps={speed}", "--out", str(out)])
    assert status == 2 and time.perf_counter() - start < 2.0
    one_error_line(capsys, "--vary", "at most 100000 cells", "1000000")
    assert not out.exists()
