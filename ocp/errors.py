"""The one exception type the user is meant to see.

Every piece of bad input (a vehicle file with a missing key, an impossible value, an unknown event,
a malformed track or log file, an option out of range) raises :class:`InputError` with one message
that names what is wrong and how to fix it.  The command line turns it into that message and exit
code 2, never a traceback.  A solve that did not converge raises :class:`SolveError` (exit code 3).
"""


class MintimeError(Exception):
    """Base class of the errors mintime reports to the user without a traceback."""

    exit_code = 1


class InputError(MintimeError, ValueError):
    """Bad input: the message names the file/key/option, the value and what is allowed."""

    exit_code = 2


class SolveError(MintimeError, RuntimeError):
    """The optimiser did not converge: the message carries IPOPT's status and a hint."""

    exit_code = 3


class ModelError(MintimeError):
    """The vehicle model cannot be assembled from its effects: an effect reads a quantity no
    earlier effect provides, or does not do what its ``READS``/``PROVIDES`` declare.  A
    programming error in an effect module (a shipped or a user's one), not bad vehicle input;
    the message names the effect, the quantity and the close matches among provided names."""
