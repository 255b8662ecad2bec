"""What a file is read into before the checks: channels in SI with NaN where a value is
missing, and the warnings recorded on the way."""

from __future__ import annotations

import os
import sys
import warnings
from dataclasses import dataclass, field

import numpy as np

from mintime.logs.channels import LogWarning, _shown


PACKAGE_DIR = os.path.dirname(__file__)   # mintime/logs/: the frames a warning skips


class _Report:
    """Warnings of one file: emitted once, kept for every Log made from it."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    def warn(self, message: str) -> None:
        warnings.warn(LogWarning(message), stacklevel=_outside_level())
        self.messages.append(message)


def _outside_level() -> int:
    """The ``stacklevel`` of the first frame outside this package: a warning points at the code
    that called :func:`read_log` (a fixed level pointed at a line of this module, which the
    command line printed with its source, at whatever depth the warning was made)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.dirname(frame.f_code.co_filename) == PACKAGE_DIR:
        frame, level = frame.f_back, level + 1
    return level


@dataclass
class _Series:
    """A log's channels in SI before the time checks: NaN where a value is missing."""

    where: str
    fmt: str
    values: dict[str, np.ndarray]  # 'time' included
    columns: dict[str, str]
    units_given: dict[str, str]
    lines: np.ndarray | None  # file line of each sample (CSV); None: sample numbers (MDF)
    comments: list[str] = field(default_factory=list)
    meta: dict[str, str] = field(default_factory=dict)

    def row(self, i: int) -> str:
        return f"line {self.lines[i]}" if self.lines is not None else f"sample {i + 1}"

    def keep(self, mask: np.ndarray) -> None:
        self.values = {k: v[mask] for k, v in self.values.items()}
        if self.lines is not None:
            self.lines = self.lines[mask]

    def label(self, channel: str) -> str:
        return f"{channel} (column {_shown(self.columns[channel])})"
