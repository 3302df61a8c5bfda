"""The `theodolite` command. Subcommand groups register themselves in COMMAND_GROUPS."""

from __future__ import annotations

import argparse
import importlib
import sys

from theodolite import __version__
from theodolite.errors import TheodoliteError

DESCRIPTION = """\
Host tools for two low-cost localisation systems: the Mona robot's IR bearing board
(ATmega2560 firmware, weight calibration and upload) and the rotating-laser 3D positioning
system (CCPU on an FPGA). Every command talks to real hardware through a serial port, or to
the simulators (simavr, Icarus) through the same code path.
"""

# (name, help, module with add_arguments(parser)) per group; filled by later issues.
COMMAND_GROUPS: list[tuple[str, str, str]] = []


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="theodolite",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"theodolite {__version__}")
    if COMMAND_GROUPS:
        groups = parser.add_subparsers(dest="group", metavar="GROUP", required=True)
        for name, help_text, module in COMMAND_GROUPS:
            sub = groups.add_parser(name, help=help_text, description=help_text)
            importlib.import_module(module).add_arguments(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        return int(handler(args) or 0)
    except TheodoliteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
