"""The ``--success`` expression: bounded in length and depth at plan time, evaluated without recursion."""

from __future__ import annotations

import sys

import pytest

from bench.runs.robust import success
from bench.runs.robust.success import MAX_SUCCESS_CHARS, MAX_SUCCESS_DEPTH, SuccessRule
from plant.exceptions import InputError

GOOD = {"fell": False, "sliding_distance_m": 0.5, "friction_limit_steps": 3}


@pytest.mark.parametrize("text, reason", [
    # the probe (1000 "not"s: crashed after every trial had run), lengthened past the bound, which grows with the
    # number of metrics (MAX_SUCCESS_CHARS)
    ("not " * max(1000, MAX_SUCCESS_CHARS // 4) + "sliding_distance_m < 1", "characters"),
    ("not " * 100_000 + "sliding_distance_m < 1", "characters"),  # MemoryError / RecursionError in ast.parse
    ("(" * 1000 + "sliding_distance_m < 1" + ")" * 1000, "not allowed"),  # the parser's own limit: 200
    ("not " * MAX_SUCCESS_DEPTH + "sliding_distance_m < 1", "deep"),  # short enough, too deep
    ("-" * 400 + "1 < sliding_distance_m", "deep"),
], ids=["not-1000", "not-100000", "parentheses-1000", "not-depth", "minus-400"])
def test_a_too_long_or_too_deep_expression_is_refused_when_the_rule_is_made(text, reason):
    with pytest.raises(InputError, match=rf"^--success = .*{reason}"):
        SuccessRule(text)


def test_the_longest_and_deepest_expressions_allowed_evaluate_within_a_small_stack():
    deep = SuccessRule("not " * (MAX_SUCCESS_DEPTH - 2) + "sliding_distance_m < 1")  # even count: not ... not True
    clause = "0 <= sliding_distance_m <= 1 and friction_limit_steps < 10"
    long = SuccessRule(" and ".join([clause] * (MAX_SUCCESS_CHARS // (len(clause) + 5))))
    assert len(long.extra) <= MAX_SUCCESS_CHARS
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(60)  # far less than the depth allowed plus pytest's own frames
    try:
        results = (deep(GOOD), long(GOOD), long({**GOOD, "friction_limit_steps": 30}))
    finally:
        sys.setrecursionlimit(limit)
    assert results == (True, True, False)


def test_chained_comparisons_and_boolean_operators_evaluate_as_python_does():
    summary = {"fell": False, "sliding_distance_m": 0.2, "friction_limit_steps": 5.0, "speed_rmse_mps": 0.1}
    for text in ("0.1 < sliding_distance_m <= 0.2 < 1", "0.3 < sliding_distance_m or friction_limit_steps == 5",
                 "not (sliding_distance_m > 0.1 and speed_rmse_mps < 0.2) or -speed_rmse_mps < -0.5",
                 "sliding_distance_m < 0.1 < speed_rmse_mps", "+sliding_distance_m >= - -0.2"):
        expected = eval(text, {}, dict(summary))  # noqa: S307 -- the reference, on our own constant texts
        assert SuccessRule(text)(summary) is bool(expected), text
    assert success._depth(success._parse("sliding_distance_m < 1").body) == 2  # the comparison, the name
