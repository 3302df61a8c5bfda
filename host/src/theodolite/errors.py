"""The package's error base: the CLI prints these as one line and exits non-zero."""


class TheodoliteError(Exception):
    """An error with a message fit for a user: what went wrong and what to do about it."""
