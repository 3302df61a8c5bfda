"""`theodolite bench calibration | ccpu | laser`: the benchmarks, each printing a table whose
last line is machine-readable. The measurements live in theodolite.dev.bench; `ccpu` runs the
checkout's Verilog and FPGA tools, the others need only the host package (and DEAP for
calibration, from the dev extra)."""

from __future__ import annotations

import argparse

from theodolite.bearing.evaluate import ENGINES
from theodolite.cli import add_command, positive, seed
from theodolite.dev.ccpu_sim import DEFAULT_CLOCKS_PER_COUNT, SIMULATORS
from theodolite.errors import TheodoliteError


def calibration_doc() -> str:
    from theodolite.dev.bench import calibration

    return calibration.__doc__ or ""


def _calibration(args) -> int:
    from theodolite.dev.bench import calibration

    if args.robots < 1 or not 1 <= args.deap_repeats <= 100:
        raise TheodoliteError("--robots must be >= 1 and --deap-repeats 1..100")
    return calibration.run(
        calibration.CalibrationBench(args.robots, args.deap_repeats, args.seed, args.engine)
    )


def _ccpu(args) -> int:
    from theodolite.dev.bench import ccpu

    return ccpu.run(
        ccpu.CcpuBench(
            fixes=args.fixes,
            fpga=not args.no_fpga,
            simulator=args.simulator,
            icarus_speed=not args.no_icarus_speed,
            clocks_per_count=args.clocks_per_count,
        )
    )


def _laser(args) -> int:
    from theodolite.dev.bench import laser

    return laser.run(args.quick)


def _rig(args) -> int:
    from theodolite.cli.laser import parse_position
    from theodolite.dev.bench import rig

    if args.fixes < 2 or args.lines < 64:
        raise TheodoliteError("--fixes must be >= 2 and --lines >= 64")
    return rig.run(
        rig.RigBench(
            fixes=args.fixes,
            lines=args.lines,
            position_mm=parse_position(args.position),
            noise=args.noise,
        )
    )


def register(subparsers) -> None:
    p = add_command(
        subparsers,
        "calibration",
        help="GA vs DEAP timing, lsq timing and calibration quality on simulated robots",
        description=calibration_doc(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--robots", type=int, default=5, help="simulated robots for the quality table")
    p.add_argument(
        "--deap-repeats",
        type=int,
        default=100,
        help="DEAP repetitions actually run (fewer: its time is scaled to 100 and marked so)",
    )
    p.add_argument("--seed", type=seed, default=0, help="seed of every optimiser")
    p.add_argument("--engine", choices=ENGINES, default="auto", help="scoring engine")
    p.set_defaults(handler=_calibration)

    p = add_command(
        subparsers,
        "ccpu",
        help="CCPU benchmark: revolutions per fix, accuracy, FPGA resources and Fmax",
        description=(
            "Run the CCPU Verilog with the laser scene model (20504 counts per revolution) in "
            "acquisition and tracking, and the FPGA flows (yosys, nextpnr), and print "
            "revolutions per fix, angle quantisation, noise-free position error at 1 m, logic "
            "cells, Fmax and wall seconds per simulated fix. The accuracy runs use --simulator "
            "(Verilator by default: the same bytes as Icarus, ten times faster); one tracking "
            "run under Icarus measures its speed too. Takes several minutes."
        ),
    )
    p.add_argument("--fixes", type=int, default=3, help="fixes per simulated run")
    p.add_argument("--no-fpga", action="store_true", help="skip synthesis and place-and-route")
    p.add_argument(
        "--simulator",
        choices=SIMULATORS,
        default="verilator",
        help="simulator of the accuracy runs (default verilator)",
    )
    p.add_argument(
        "--no-icarus-speed",
        action="store_true",
        help="skip the Icarus tracking run that measures Icarus's wall seconds per fix",
    )
    p.add_argument(
        "--clocks-per-count",
        type=positive,
        default=DEFAULT_CLOCKS_PER_COUNT,
        help="simulation scale",
    )
    p.set_defaults(handler=_ccpu)

    p = add_command(
        subparsers,
        "laser",
        help="laser host tools: triangulation rate, decode rate, track latency, MC agreement",
        description=(
            "Measure the figures of the laser host tools and print a table; the last line is "
            "one JSON object with the numbers."
        ),
    )
    p.add_argument("--quick", action="store_true", help="smaller runs (for a smoke test)")
    p.set_defaults(handler=_laser)

    p = add_command(
        subparsers,
        "rig",
        help="laser track --port against the live virtual rig: tracking fixes, sim/wall ratio",
        description=(
            "Start the live virtual rig (theodolite sim rig) and run `theodolite laser track "
            "--port PTY --mode tracking` against it as against an FPGA board; print the run of "
            "consecutive fixes made while the CCPU tracked, revolutions per fix in simulated "
            "time, the SET_WINDOW commands the host sent, CRC errors and the simulated-to-wall "
            "time ratio. The last line is one JSON object with the numbers."
        ),
    )
    p.add_argument("--fixes", type=int, default=50, help="consecutive tracking fixes wanted")
    p.add_argument(
        "--lines", type=int, default=1024, help="encoder lines of the rig (4 x lines counts/rev)"
    )
    p.add_argument("--position", default="1000,100,-50", help="receiver X,Y,Z in mm")
    p.add_argument("--noise", choices=("none", "typical"), default="typical")
    p.set_defaults(handler=_rig)
