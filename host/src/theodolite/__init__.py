"""theodolite: host tools for the Mona IR bearing system and the rotating-laser CCPU."""

from theodolite._version import __version__

__all__ = ["__version__"]
