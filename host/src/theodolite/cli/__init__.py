"""The `theodolite` command: thin adapters over the core library and the dev layer.

One module per command group (GROUPS). Each declares register(subparsers), which adds its
commands with `add_command(...)` and sets `handler=`; a handler parses nothing itself, calls
the core (or the dev layer for the simulators), prints, and returns the exit code. Errors reach
the user through one mapping in main(): one line on stderr, no traceback, and the error's
exit_code (EXIT_USAGE for what the user gave, EXIT_DEVICE for a device or link that failed).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys

from theodolite import __version__, progress
from theodolite.errors import TheodoliteError

DESCRIPTION = """\
Host tools for two low-cost localisation systems: the Mona robot's IR bearing board
(ATmega2560 firmware, weight calibration and upload) and the rotating-laser 3D positioning
system (CCPU on an FPGA). Every command talks to real hardware through a serial port, or to
the simulators (simavr, Icarus) through the same code path. `sim` and `bench` commands, and
`--sim` options, run from a source checkout (--checkout or THEODOLITE_CHECKOUT).
"""

GROUPS = {  # group: (help, the module that registers its commands)
    "bearing": (
        "Mona IR bearing board: talk to it, collect data, calibrate and upload weights",
        "theodolite.cli.bearing",
    ),
    "laser": (
        "rotating-laser positioning: CCPU frames, triangulation, tracking, planning",
        "theodolite.cli.laser",
    ),
    "sim": (
        "start the simulators that stand in for hardware (needs the checkout)",
        "theodolite.cli.sim",
    ),
    "bench": (
        "benchmarks: measure the project's figures and print them beside their targets",
        "theodolite.cli.bench",
    ),
    "examples": ("the example files that ship with the package", "theodolite.cli.examples"),
}
EXIT_DEVICE = 1  # errors.DeviceFailure: a device, its link or a simulator failed
EXIT_USAGE = 2  # argparse's own code for a bad command line, and any other TheodoliteError
EXIT_INTERRUPTED = 130  # Ctrl-C, as the shell reports SIGINT


def add_command(
    subparsers, name: str, quiet_help: str = "no progress bars", **kwargs
) -> argparse.ArgumentParser:
    """A command parser with the options every command has (--quiet; quiet_help says what
    it also silences, where it does more than hide the bars)."""
    p = subparsers.add_parser(name, **kwargs)
    p.add_argument("-q", "--quiet", action="store_true", help=quiet_help)
    return p


def seed(text: str) -> int:
    """argparse type of every seed option: a non-negative integer, as numpy's generators take."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a whole number >= 0, got {text!r}")
    return value


def positive(text: str) -> int:
    """argparse type of a count that must be at least one (a time scale, lines, repeats)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def finite(text: str) -> float:
    """argparse type of every float option: NaN and infinities are never a setting."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


class Parser(argparse.ArgumentParser):
    """The parser of theodolite and (through add_subparsers) of every command: type=float
    options take finite numbers only, whoever declares them."""

    def add_argument(self, *args, **kwargs):  # type: ignore[override]
        if kwargs.get("type") is float:
            kwargs["type"] = finite
        return super().add_argument(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="theodolite",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"theodolite {__version__}")
    parser.add_argument(
        "--checkout",
        metavar="DIR",
        help="the theodolite source checkout that sim, bench and --sim run from (default: "
        "$THEODOLITE_CHECKOUT, else the checkout of an editable install)",
    )
    groups = parser.add_subparsers(dest="group", metavar="GROUP")
    for name, (text, module) in GROUPS.items():
        sub = groups.add_parser(name, help=text, description=text)
        commands = sub.add_subparsers(dest="command", metavar="COMMAND")
        importlib.import_module(module).register(commands)
        sub.set_defaults(handler=None, group_parser=sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        (getattr(args, "group_parser", None) or parser).print_help()
        return 0 if getattr(args, "group", None) is None else EXIT_USAGE
    progress.set_quiet(getattr(args, "quiet", False))
    if args.checkout:
        from theodolite.dev import checkout

        checkout.use(args.checkout)
    try:
        code = int(handler(args) or 0)
        sys.stdout.flush()  # a closed pipe shows up here, inside the handler below
        return code
    except TheodoliteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:  # its text, where given, says what state it left behind
        print(f"interrupted: {exc}" if str(exc) else "interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `theodolite ... | head`: the reader left, which is no error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
