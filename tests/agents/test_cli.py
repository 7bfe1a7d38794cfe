"""The commands' shared command line: plain help with defaults, and argparse errors for bad values."""

import argparse

import pytest

from agents.cli import (
    at_least,
    command_parser,
    finite_float,
    non_negative_float,
    non_negative_int,
    plain_text,
    positive_float,
    positive_int,
)


def test_plain_text_unwraps_rest_markup():
    doc = "Runs :func:`agents.rollout.evaluate` on ``n`` robots (:class:`~wrappers.SB3VecEnv`).\n\n.. math::"
    assert plain_text(doc) == "Runs agents.rollout.evaluate on n robots (wrappers.SB3VecEnv).\n\nmath:"


def test_the_parser_names_the_module_and_lists_defaults(capsys):
    parser = command_parser("benchmarks.example", "Does ``x``.")
    parser.add_argument("--episodes", type=positive_int, default=500, help="episodes per cell")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--flag", action="store_true", help="a switch")
    parser.print_help()
    text = capsys.readouterr().out
    assert text.startswith("usage: python -m benchmarks.example")
    assert "Does x." in text and "``" not in text
    assert "episodes per cell (default: 500)" in text
    assert "default: 0" in text  # an option without help text shows its default too
    assert "a switch (default: False)" in text


@pytest.mark.parametrize(
    ("parse", "text", "message"),
    [
        (positive_int, "0", "expected a positive integer, got '0'"),
        (positive_int, "1.5", "expected an integer, got '1.5'"),
        (non_negative_int, "-11", "expected a non-negative integer, got '-11'"),
        (finite_float, "nan", "expected a finite number, got 'nan'"),
        (finite_float, "inf", "expected a finite number, got 'inf'"),
        (positive_float, "0", "expected a positive number, got '0'"),
        (non_negative_float, "-0.1", "expected a non-negative number, got '-0.1'"),
        (at_least(12), "5", "expected an integer >= 12, got '5'"),
    ],
)
def test_bad_values_are_argument_errors(parse, text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        parse(text)


def test_good_values_pass():
    assert positive_int("3") == 3 and non_negative_int("0") == 0 and at_least(12)("12") == 12
    assert finite_float("-2.5") == -2.5 and positive_float("1e-3") == 1e-3 and non_negative_float("0") == 0.0


def test_an_argparse_error_exits_2_with_the_reason(capsys):
    parser = command_parser("benchmarks.example", "")
    parser.add_argument("--levels", type=non_negative_float, nargs="+", default=[0.0])
    with pytest.raises(SystemExit) as exit_info:
        parser.parse_args(["--levels", "nan"])
    assert exit_info.value.code == 2
    assert "argument --levels: expected a finite number, got 'nan'" in capsys.readouterr().err
