"""The command-line options that several commands share: range-checked argparse types and the
options of every command that solves an event for a car (``solve``, ``compare``, ``sweep``,
``sensitivities``).  One spelling and one help text for all of them; the commands' own modules
add their subparsers with these."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any, Callable

from mintime.events import run as runner

INTERVALS_MIN, INTERVALS_MAX = 10, 5000


def ranged_arg(kind: type, lo: float, hi: float | None, what: str, *, low_open: bool = False,
               noun: str | None = None) -> Callable[[str], Any]:
    """An argparse type: a ``kind`` (``int`` or ``float``) inside a range.

    Parameters
    ----------
    kind : type
        ``int`` or ``float``: how the text is read.
    lo, hi : float
        The allowed range, both ends included (``hi`` None: no upper end).
    what : str
        What the value is, shown in brackets in the message (e.g. ``"mesh intervals"``).
    low_open : bool
        ``lo`` itself excluded: the range (lo, hi].
    noun : str, optional
        What it must be in the message; default "an integer" or "a number".

    Returns
    -------
    callable
        ``parse(text)``: the value, or :class:`argparse.ArgumentTypeError` with
        ``must be <noun> from <lo> to <hi> (<what>), got '<text>'`` (argparse names the option).
    """
    noun = noun or ("an integer" if kind is int else "a number")
    if hi is None:
        allowed = f"{'above' if low_open else 'of at least'} {lo:g}"
    else:
        allowed = f"in ({lo:g}, {hi:g}]" if low_open else f"from {lo:g} to {hi:g}"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        inside = value is not None and (lo < value if low_open else lo <= value) and \
            (hi is None or value <= hi)
        if not inside:
            raise argparse.ArgumentTypeError(f"must be {noun} {allowed} ({what}), got {text!r}")
        return value
    return parse


# The options shared by several commands (sweep, sensitivities import them).
intervals_arg = ranged_arg(int, INTERVALS_MIN, INTERVALS_MAX, "mesh intervals")
untimed_weight_arg = ranged_arg(float, 0.0, 1.0, "1: the whole run; about 0.02: the timed laps "
                                "alone", low_open=True)
max_time_arg = ranged_arg(float, 1.0, 86400.0, "wall-clock limit of a solve",
                          noun="a number of seconds")

MAX_TIME_HELP = (f"wall-clock limit of each IPOPT solve in seconds (default {runner.MAX_TIME_S:g}); "
                 "past it the solve stops with a message")


UNTIMED_HELP = ("weight of the time outside the timed segments in the objective, (0, 1]: 1 "
                "(default) minimises the whole run; a small value such as 0.02 minimises the "
                "event's score itself, the untimed laps becoming a run-up (slower to solve)")


def add_car_options(parser: argparse.ArgumentParser, *, compliant: bool = True) -> None:
    """The options of every command that solves an event for a car: ``--vehicle``,
    ``--intervals``, ``--compliant`` (unless ``compliant`` is False), ``--untimed-weight`` and
    ``--quiet``; one spelling and one help text for all of them."""
    parser.add_argument("--vehicle", metavar="FILE", type=Path, default=None,
                        help="vehicle TOML file (default: the shipped default car)")
    parser.add_argument("--intervals", metavar="N", type=intervals_arg, default=None,
                        help=f"mesh intervals, {INTERVALS_MIN}..{INTERVALS_MAX} (default: "
                             f"{', '.join(f'{k} {v}' for k, v in runner.DEFAULT_INTERVALS.items())}"
                             f", tracks 1 per {runner.DEFAULT_SPACING:g} m)")
    if compliant:
        parser.add_argument("--compliant", action="store_true",
                            help="elastic suspension links and steering shaft "
                                 "([effects] compliance)")
    parser.add_argument("--untimed-weight", metavar="W", type=untimed_weight_arg, default=1.0,
                        help=UNTIMED_HELP)
    parser.add_argument("--quiet", action="store_true", help="no progress display on stderr")


def positive_arg(lo: float, hi: float, what: str) -> Callable[[str], Any]:
    """argparse type: a number in [lo, hi] (``what`` names it in the message)."""
    return ranged_arg(float, lo, hi, what)
