"""`theodolite sim board | demo`: the virtual Mona board until Ctrl-C, and the whole mission on
the simulators (what `make demo` runs). Both run the checkout's builds (theodolite.dev)."""

from __future__ import annotations

import contextlib
import signal
import sys
import tempfile
import threading
from pathlib import Path

from theodolite.cli import add_command
from theodolite.errors import TheodoliteError


def _board(args) -> int:
    from theodolite.dev.board import VirtualBoard

    if args.flash and not args.bootloader:
        raise TheodoliteError("--flash keeps the bootloader mode's flash: add --bootloader")
    with contextlib.ExitStack() as stack:
        flash = None
        if args.bootloader and args.flash:
            flash = Path(args.flash)
        elif args.bootloader:
            flash = Path(stack.enter_context(tempfile.TemporaryDirectory())) / "flash.bin"
        board = stack.enter_context(
            VirtualBoard(robot_seed=args.robot_seed, eeprom=args.eeprom, flash=flash)
        )
        return _serve(board, args, flash)


def _serve(board, args, flash) -> int:
    """Run `board` until Ctrl-C or SIGTERM, telling the user where it is."""
    if args.bearing is not None:
        board.set_neighbour(args.bearing, args.distance)
    if args.ambient:
        board.set_ambient(args.ambient)
    print(f"port: {board.port}", flush=True)
    print(f"control: {board.control_path}", flush=True)
    print(
        f"robot seed {args.robot_seed}, EEPROM {board.eeprom}; Ctrl-C stops",
        file=sys.stderr,
        flush=True,
    )
    if flash is not None:
        print(
            f"bootloader mode, flash {flash}: make -C firmware-avr flash PORT={board.port} "
            f"SIM_CONTROL={board.control_path}",
            file=sys.stderr,
            flush=True,
        )
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        while board.alive() and not done.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    if not board.alive():
        print(f"error: the virtual board stopped: {board.log().strip()}", file=sys.stderr)
        return 1
    return 0


def register(subparsers) -> None:
    p = add_command(
        subparsers,
        "board",
        help="the virtual Mona board: firmware ELF (or the bootloader) in simavr, UART0 on a pty",
        description="Start the virtual Mona board and print 'port: /dev/pts/N' first; point "
        "any theodolite bearing command at that port. The second line names the control "
        "socket (docs/firmware-avr.md). Runs until Ctrl-C.",
    )
    p.add_argument(
        "--eeprom",
        help="file holding the 4 KiB EEPROM across runs (created if missing; default: a "
        "temporary file)",
    )
    p.add_argument(
        "--bootloader",
        action="store_true",
        help="run as a new Arduino Mega: the STK500v2 bootloader (arduino-core-avr) starts at "
        "every reset, and flash is what avrdude writes (make -C firmware-avr flash)",
    )
    p.add_argument(
        "--flash",
        help="with --bootloader: file holding the 256 KiB flash across runs (created holding "
        "only the bootloader; default: a temporary file)",
    )
    p.add_argument("--robot-seed", type=int, default=0, help="the simulated robot (%(default)s)")
    p.add_argument("--bearing", type=float, help="start with a neighbour at this bearing, deg")
    p.add_argument("--distance", type=float, default=10.0, help="neighbour distance, cm")
    p.add_argument("--ambient", type=float, default=0.0, help="ambient IR offset, mV")
    p.set_defaults(handler=_board)

    from theodolite.dev.demo import runner

    p = add_command(
        subparsers,
        "demo",
        help="the whole mission on the simulators, step by step (what make demo runs)",
        description="Build the firmware, start the virtual Mona board, collect the paper's "
        "plan over the serial protocol, calibrate (GA, lsq), upload and verify, measure "
        "on-board bearings on a held-out plan (Tables 4, 6, 9, 10), then run the CCPU Verilog "
        "along a 27-point arm path. Outputs in --out; a summary at the end.",
    )
    runner.add_arguments(p)
    p.set_defaults(handler=runner.run)
