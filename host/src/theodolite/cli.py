"""The `theodolite` command.

Subcommands live beside the code they drive: every module named `*_cli.py` in the package
declares GROUP (one of GROUP_HELP) and register(subparsers), which adds its commands with
`subparsers.add_parser(...)` and sets `handler=` through set_defaults. A handler returns the
exit code; a TheodoliteError it raises becomes a one-line error and exit code 1.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

import theodolite
from theodolite import __version__
from theodolite.errors import TheodoliteError

DESCRIPTION = """\
Host tools for two low-cost localisation systems: the Mona robot's IR bearing board
(ATmega2560 firmware, weight calibration and upload) and the rotating-laser 3D positioning
system (CCPU on an FPGA). Every command talks to real hardware through a serial port, or to
the simulators (simavr, Icarus) through the same code path.
"""

GROUP_HELP = {
    "bearing": "Mona IR bearing board: talk to it, collect data, calibrate and upload weights",
    "laser": "rotating-laser positioning: CCPU frames, triangulation, tracking, planning",
    "sim": "start the simulators that stand in for hardware",
    "bench": "benchmarks: measure and print the figures the issues name",
}


def _command_modules() -> list:
    names = sorted(
        m.name
        for m in pkgutil.walk_packages(theodolite.__path__, "theodolite.")
        if m.name.endswith("_cli")
    )
    return [importlib.import_module(name) for name in names]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="theodolite",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"theodolite {__version__}")
    by_group: dict[str, list] = {}
    for module in _command_modules():
        by_group.setdefault(module.GROUP, []).append(module)
    if by_group:
        groups = parser.add_subparsers(dest="group", metavar="GROUP")
        for name in GROUP_HELP:
            if name not in by_group:
                continue
            sub = groups.add_parser(name, help=GROUP_HELP[name], description=GROUP_HELP[name])
            commands = sub.add_subparsers(dest="command", metavar="COMMAND")
            for module in by_group[name]:
                module.register(commands)
            sub.set_defaults(handler=None, group_parser=sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        (getattr(args, "group_parser", None) or parser).print_help()
        return 0 if getattr(args, "group", None) is None else 2
    try:
        code = int(handler(args) or 0)
        sys.stdout.flush()  # a closed pipe shows up here, inside the handler below
        return code
    except TheodoliteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `theodolite ... | head`: the reader left, which is no error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
