"""Shared validators: messages say what was allowed in words, never "(0, inf]"."""

from __future__ import annotations

import argparse

import pytest

from pipeline.errors import DataError
from pipeline.validation import check_range, range_option


def test_one_sided_range_says_finite_and_the_bound():
    with pytest.raises(DataError) as err:
        check_range(float("inf"), name="energy_hat", low=0.0, low_inclusive=False)
    assert "must be a finite number > 0; got inf" in str(err.value)
    assert "inf]" not in str(err.value)


def test_two_sided_range_keeps_interval_notation():
    with pytest.raises(DataError, match=r"must be in \[0, 1\]; got 2"):
        check_range(2, name="h", low=0.0, high=1.0)


@pytest.mark.parametrize("text", ["-5", "0", "inf", "nan", "x"])
def test_range_option_refuses_values_outside_or_not_numbers(text):
    with pytest.raises(argparse.ArgumentTypeError):
        range_option(low=0.0, low_inclusive=False)(text)


def test_range_option_integer_refuses_a_fraction():
    parse = range_option(low=1, integer=True)
    assert parse("3") == 3
    with pytest.raises(argparse.ArgumentTypeError, match="must be an integer"):
        parse("2.5")
