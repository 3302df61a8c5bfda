"""`theodolite sim board | demo`: the virtual Mona board until Ctrl-C, and the whole mission on
the simulators (what `make demo` runs). Both run the checkout's builds (theodolite.dev)."""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

from theodolite.cli import add_command, positive, seed
from theodolite.cli.laser import parse_floats, parse_position
from theodolite.errors import TheodoliteError


def _board(args) -> int:
    from theodolite.dev.board import VirtualBoard

    if args.flash and not args.bootloader:
        raise TheodoliteError("--flash keeps the bootloader mode's flash: add --bootloader")
    # True: the flash file lives, and goes, with the board's own temporary folder (removed
    # at the next board's start even when this process is killed).
    flash = Path(args.flash) if args.flash else (True if args.bootloader else None)
    with VirtualBoard(robot_seed=args.robot_seed, eeprom=args.eeprom, flash=flash) as board:
        return _serve(board, args, board.flash)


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


RIG_REPORT_EVERY_S = 10.0  # how often `sim rig` prints its simulated-to-wall time ratio


def _rig(args) -> int:
    from theodolite.dev.rig import RigRequest, VirtualRig, load_path

    orientation = parse_floats(args.orientation, 3, "--orientation")
    req = RigRequest(
        position_mm=parse_position(args.position),
        orientation_deg=tuple(orientation.tolist()),
        baseline_mm=args.baseline,
        noise=args.noise,
        lines=args.lines,
        clocks_per_count=args.clocks_per_count,
        seed=args.seed,
        path=load_path(args.path) if args.path else [],
        loop=args.loop,
    )
    print(
        f"starting the virtual rig: {4 * args.lines} counts/rev x {args.clocks_per_count} "
        "clocks under Verilator (a new scale is built first, a minute or more) ...",
        file=sys.stderr,
        flush=True,
    )
    with VirtualRig(req) as rig:
        print(f"port: {rig.port}", flush=True)
        print(f"control: {rig.control_path}", flush=True)
        print(f"setup: {rig.setup_path}", flush=True)
        print(
            f"theodolite laser track --port {rig.port} --setup {rig.setup_path} --mode tracking; "
            "Ctrl-C stops",
            file=sys.stderr,
            flush=True,
        )
        done = threading.Event()
        signal.signal(signal.SIGTERM, lambda *_: done.set())
        try:
            while rig.alive() and not done.wait(RIG_REPORT_EVERY_S):
                t = rig.times()
                print(
                    f"simulated {t['revs']:.1f} revolutions in {t['wall_s']:.0f} s: "
                    f"sim/wall {t['ratio']:.3g}, {t['ratio'] / t['rev_sim_s']:.2f} rev/s "
                    f"(sim/CPU {t['cpu_ratio']:.3g})",
                    file=sys.stderr,
                    flush=True,
                )
        except KeyboardInterrupt:
            pass
        if not rig.alive():
            print(f"error: the virtual rig stopped: {rig.log().strip()[-500:]}", file=sys.stderr)
            return 1
    return 0


def _register_rig(subparsers) -> None:
    from theodolite.dev.ccpu_sim import DEFAULT_CLOCKS_PER_COUNT

    p = add_command(
        subparsers,
        "rig",
        help="the live virtual laser rig: CCPU Verilog under Verilator, its UART on a pty",
        description="Run the CCPU Verilog under Verilator with the laser scene model, "
        "continuously, and print 'port: /dev/pts/N', 'control: SOCKET' and 'setup: FILE' "
        "first. The pty stands in for the FPGA board's USB serial: point `theodolite laser "
        "track --port` at it with that setup (the scene's perfect calibration). The receiver "
        "stays at --position, follows --path, or goes where the control socket's `move X Y Z "
        "[YAW PITCH ROLL]` puts it (docs/laser-tools.md, live rig). Fewer --lines run faster. "
        "Prints the simulated-to-wall time ratio every 10 s; runs until Ctrl-C.",
    )
    p.add_argument(
        "--position",
        default="1000,0,0",
        help="receiver centroid X,Y,Z in mm (default 1000,0,0; write --position=X,Y,Z if X < 0)",
    )
    p.add_argument(
        "--orientation", default="0,0,0", help="receiver yaw,pitch,roll in deg (default 0,0,0)"
    )
    p.add_argument("--baseline", type=float, default=400.0, help="laser A-C distance, mm")
    p.add_argument("--noise", choices=("none", "typical"), default="none")
    p.add_argument(
        "--lines",
        type=int,
        default=5126,
        help="encoder lines (4 x lines counts per revolution; default 5126 as the thesis's "
        "encoders; 1024 runs about five times faster)",
    )
    p.add_argument(
        "--clocks-per-count",
        type=positive,
        default=DEFAULT_CLOCKS_PER_COUNT,
        help="CCPU clocks per encoder count in the simulation (time scale)",
    )
    p.add_argument("--seed", type=seed, default=1, help="scene seed (motor phases, noise)")
    p.add_argument(
        "--path",
        help="CSV t_s,x_mm,y_mm,z_mm[,yaw_deg,pitch_deg,roll_deg]: the receiver moves along it "
        "(scene seconds, motors near 10 rev/s)",
    )
    p.add_argument("--loop", action="store_true", help="repeat --path")
    p.set_defaults(handler=_rig)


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
    p.add_argument("--robot-seed", type=seed, default=0, help="the simulated robot (%(default)s)")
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

    _register_rig(subparsers)
