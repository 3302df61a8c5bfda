"""`theodolite sim demo`: the same run as `make demo` (theodolite.demo.runner)."""

from __future__ import annotations

from theodolite.demo import runner

GROUP = "sim"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo",
        help="the whole mission on the simulators, step by step (what make demo runs)",
        description="Build the firmware, start the virtual Mona board, collect the paper's "
        "plan over the serial protocol, calibrate (GA, lsq), upload and verify, measure "
        "on-board bearings on a held-out plan (Tables 4, 6, 9, 10), then run the CCPU Verilog "
        "along a 27-point arm path. Outputs in --out; a summary at the end.",
    )
    runner.add_arguments(p)
    p.set_defaults(handler=runner.run)
