"""The range-checked argparse types of the command line (``mintime.arguments.ranged_arg`` and the
option types made from it): accepted exactly inside their ranges, refused with a message that
names the range, what the value is and the text given.  No solve (milliseconds)."""

from __future__ import annotations

import argparse
import re

import pytest

from mintime.arguments import (intervals_arg, max_time_arg, positive_arg, ranged_arg,
                               untimed_weight_arg)
from mintime.studies.envelope import directions_arg

TEXTS = ["-3", "0", "0.5", "1", "2", "2.5", "4", "9", "10", "20", "360", "361", "5000", "5001",
         "86400", "86401", "1e3", "nan", "inf", "-inf", "ten", "", " 12 ", "1" * 400]


def _number(kind: type, text: str) -> float | None:
    """The text read as ``kind``, None where Python cannot read it (the independent side)."""
    try:
        return kind(text)
    except ValueError:
        return None


@pytest.mark.parametrize("parse, kind, inside, message", [
    (intervals_arg, int, lambda v: 10 <= v <= 5000,
     "must be an integer from 10 to 5000 (mesh intervals), got {!r}"),
    (directions_arg, int, lambda v: 4 <= v <= 360,
     "must be an integer from 4 to 360 (directions in the ax-ay plane), got {!r}"),
    (untimed_weight_arg, float, lambda v: 0 < v <= 1,
     "must be a number in (0, 1] (1: the whole run; about 0.02: the timed laps alone), got {!r}"),
    (max_time_arg, float, lambda v: 1 <= v <= 86400,
     "must be a number of seconds from 1 to 86400 (wall-clock limit of a solve), got {!r}"),
    (positive_arg(2, 200, "Hz"), float, lambda v: 2 <= v <= 200,
     "must be a number from 2 to 200 (Hz), got {!r}"),
    (ranged_arg(int, 1, None, "rows to print"), int, lambda v: v >= 1,
     "must be an integer of at least 1 (rows to print), got {!r}"),
    (ranged_arg(float, 0, None, "m", low_open=True), float, lambda v: v > 0,
     "must be a number above 0 (m), got {!r}"),
])
def test_accepted_exactly_inside_the_range(parse, kind, inside, message):
    """Each text is accepted iff Python reads it as ``kind`` and the value satisfies the range
    written out here (NaN satisfies none), with that value; else the exact message."""
    for text in TEXTS:
        value = _number(kind, text)
        if value is not None and value == value and inside(value):   # value != value: NaN
            assert parse(text) == value, text
        else:
            with pytest.raises(argparse.ArgumentTypeError,
                               match=f"^{re.escape(message.format(text))}$"):
                parse(text)
