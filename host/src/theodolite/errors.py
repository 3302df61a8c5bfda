"""The package's errors: the CLI prints them as one line and exits with their exit_code.

Two kinds, because a script (and the user) must tell them apart: what the user gave was wrong
(a file, an option, a path: exit 2, like argparse's own usage errors), or the device or its link
failed (no answer, vanished, wrong firmware, a reply that makes no sense: exit 1).
"""


class TheodoliteError(Exception):
    """An error with a message fit for a user: what went wrong and what to do about it.

    By default the input was at fault (a usage or input error)."""

    exit_code = 2


class DeviceFailure(TheodoliteError):
    """A board, a CCPU or a simulator standing in for one failed, or its link did."""

    exit_code = 1
