"""The command grammar (bench/cli/arguments.py): negative numbers are values, never taken for options."""

from __future__ import annotations

import pytest

from bench.cli import main as cli
from bench.cli.arguments import build_parser, parse_horizons
from plant.exceptions import InputError
from tests.support.cli_fakes import one_error_line


@pytest.mark.parametrize("text, expected", [
    ("-1e300", -1e300), ("-2.5E-3", -2.5e-3), ("-1", -1.0), ("-.5", -0.5), ("-1e+2", -100.0)])
def test_a_negative_number_in_any_notation_is_the_value_of_the_option_before_it(text, expected):
    args = build_parser().parse_args(["animate", "DIR", "--t0", text, "--t1", text])
    assert (args.t0, args.t1) == (expected, expected)


def test_a_negative_count_and_a_negative_list_are_values_too():
    args = build_parser().parse_args(["scale", "--scenario", "short", "--out", "D", "--horizons", "-5,10",
                                      "--repetitions", "-3"])
    assert (args.horizons, args.repetitions) == ("-5,10", -3)


def test_an_option_after_an_option_still_is_a_missing_value(capsys):
    assert cli.main(["animate", "DIR", "--t0", "--t1", "1"]) == 2
    one_error_line(capsys, "--t0", "expected one argument")


def test_horizons_are_distinct_integers_of_at_least_one_in_the_order_given():
    assert parse_horizons("20,5,10") == [20, 5, 10]
    for text, needle in (("5,5", "5 repeats"), ("5,x", "distinct comma-separated integers"), ("0,5", ">= 1"),
                         ("", "integers")):
        with pytest.raises(InputError, match="^--horizons") as raised:
            parse_horizons(text)
        assert needle in str(raised.value)
