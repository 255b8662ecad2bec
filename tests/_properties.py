"""What the property-test modules share: the profile, the hang guard and hypothesis' settings.

``tests/test_inputs_properties.py``, ``test_tracks_properties.py``, ``test_logs_properties.py``
and ``test_cli_properties.py`` each keep their own table of examples per profile and their
deadlines; the rest is here, once:

- :data:`PROFILE`: ``HYPOTHESIS_PROFILE`` (``ci`` by default, ``fuzz`` for the large runs);
- :class:`Hang` and :func:`time_limit`: a SIGALRM guard that turns an example running too long
  (a loop, a blocking read) into an exception no ``except Exception`` swallows;
- :func:`property_settings` / :func:`profile_settings`: hypothesis' settings of one property
  (no example database, the reproduction blob printed, the health checks that only say "slow"
  or "large" suppressed);
- :func:`skip_unless_fuzz`: the fuzz-profile tests run only when asked for.

``bench/fuzz_*.py`` draw their cases from the property modules and use :class:`Hang` from here.
"""

from __future__ import annotations

import contextlib
import os
import signal
from typing import Any, Iterable, Iterator, Mapping

import pytest
from hypothesis import HealthCheck, settings

PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
TIME_LIMIT = 30.0  # s; an example running longer is a hang
# Health checks that only say an example is slow to draw, large or often filtered: the
# strategies here build whole files on purpose.  They change no drawn example.
SUPPRESSED = (HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much)


class Hang(BaseException):
    """An example ran past its time limit (BaseException: ``except Exception`` misses it)."""


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread after ``seconds`` (SIGALRM; interrupts reads).

    Without SIGALRM (Windows) only hypothesis' deadline, after the fact, remains.
    """
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def on_alarm(signum: int, frame: Any) -> None:
        raise Hang(f"still running after {seconds:g} s")
    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def property_settings(max_examples: int, deadline_ms: int,
                      suppress: Iterable[HealthCheck] = ()) -> settings:
    """Hypothesis' settings of a property: ``max_examples``, a deadline per example in ms, no
    example database, the blob printed, :data:`SUPPRESSED` and ``suppress`` health checks off."""
    return settings(max_examples=max_examples, deadline=deadline_ms, database=None,
                    print_blob=True, suppress_health_check=[*SUPPRESSED, *suppress])


def profile_settings(examples: Mapping[str, Any], test: str | None = None,
                     profile: str | None = None, *, deadline_ms: int,
                     suppress: Iterable[HealthCheck] = ()) -> settings:
    """The settings of one property in a profile (default: :data:`PROFILE`).

    Parameters
    ----------
    examples : mapping
        Examples per profile: ``{"ci": {test: n, ...}, "fuzz": {...}}``, or ``{"ci": n, ...}``
        for a module of one property (then ``test`` is None).
    test : str, optional
        The property's key in the profile's table.
    profile : str, optional
        ``"ci"`` or ``"fuzz"``; default :data:`PROFILE`.
    deadline_ms : int
        Hypothesis' deadline per example.
    suppress : iterable of HealthCheck
        Health checks to suppress besides :data:`SUPPRESSED`.
    """
    count = examples[profile or PROFILE]
    return property_settings(count if test is None else count[test], deadline_ms, suppress)


def skip_unless_fuzz(request: pytest.FixtureRequest) -> None:
    """Skip a fuzz-profile test unless ``-m fuzz`` or ``HYPOTHESIS_PROFILE=fuzz`` selects it."""
    if "fuzz" not in (request.config.option.markexpr or "") and PROFILE != "fuzz":
        pytest.skip("a large run: select it with -m fuzz or HYPOTHESIS_PROFILE=fuzz")
