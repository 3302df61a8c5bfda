"""`theodolite laser simulate`: the real CCPU Verilog in Icarus (or Verilator), fed by the laser
scene model, decoded and triangulated by the host pipeline."""

from __future__ import annotations

import json
import sys

from theodolite.dev.ccpu_sim import (
    DEFAULT_CLOCKS_PER_COUNT,
    SIMULATORS,
    SimRequest,
    simulate,
)
from theodolite.errors import TheodoliteError


def parse_position(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3:
        raise TheodoliteError(
            f"--position must be X,Y,Z in millimetres (for example 1000,0,0), got {text!r}"
        )
    return values  # type: ignore[return-value]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate the CCPU (Verilog in Icarus) with a receiver at a position",
        description=(
            "Run the CCPU's Verilog under Icarus with the laser scene model driving its inputs "
            "and the host pipeline (frame decoder, Eq. 5.1/5.3 angles, triangulation) in the "
            "loop; print the estimated positions, their error against the truth, revolutions "
            "per fix and frame/CRC counts. Under Icarus a tracking fix takes about 10 s of wall "
            "time; --simulator verilator is about ten times faster after a one-off build of "
            "about a minute, and gives the same bytes."
        ),
    )
    p.add_argument(
        "--position",
        required=True,
        help="receiver centroid X,Y,Z in mm, x > 0 (write --position=X,Y,Z if X is negative)",
    )
    p.add_argument("--baseline", type=float, default=400.0, help="laser A-C distance, mm")
    p.add_argument("--noise", choices=("none", "typical"), default="none")
    p.add_argument("--mode", choices=("acquisition", "tracking"), default="tracking")
    p.add_argument("--fixes", type=int, default=3, help="fixes to collect in that mode")
    p.add_argument("--seed", type=int, default=1, help="scene and simulator seed")
    p.add_argument(
        "--clocks-per-count",
        type=int,
        default=DEFAULT_CLOCKS_PER_COUNT,
        help="CCPU clocks per encoder count in the simulation (time scale)",
    )
    p.add_argument(
        "--point-receiver",
        action="store_true",
        help="all photodiodes at the centroid (no Eq. 5.3 receiver bias)",
    )
    p.add_argument(
        "--simulator",
        choices=SIMULATORS,
        default="icarus",
        help="icarus (default, the simulator of record) or verilator (fast)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=_simulate)


def _simulate(args) -> int:
    req = SimRequest(
        position_mm=parse_position(args.position),
        baseline_mm=args.baseline,
        noise=args.noise,
        mode=args.mode,
        fixes=args.fixes,
        seed=args.seed,
        clocks_per_count=args.clocks_per_count,
        simulator=args.simulator,
        scene={"receiver_scale": 0.0} if args.point_receiver else {},
    )
    print(
        f"simulating the CCPU in {args.simulator}: {args.mode}, {args.fixes} fix(es), "
        f"noise {args.noise} ...",
        file=sys.stderr,
    )
    r = simulate(req)
    keys = ("truth", "estimates", "mean_error_mm", "max_error_mm", "revs_per_fix")
    out = {k: r[k] for k in keys}
    out["frames"] = r["frames"]
    out["crc_errors"] = r["crc_errors"]
    if args.json:
        print(json.dumps(out))
        return 0 if r["estimates"] else 1
    t = r["truth"]
    print(f"truth            {t[0]:10.3f} {t[1]:10.3f} {t[2]:10.3f} mm")
    for i, e in enumerate(r["estimates"], start=1):
        err = sum((a - b) ** 2 for a, b in zip(e, t, strict=True)) ** 0.5
        print(
            f"fix {i:<3d}          {e[0]:10.3f} {e[1]:10.3f} {e[2]:10.3f} mm   error {err:.3f} mm"
        )
    if not r["estimates"]:
        print("no fix: every laser must hit the receiver (see the capture flags below)")
        print("capture flags:", sorted({f for fl in r["capture_flags"] for f in fl}))
        return 1
    rpf = r["revs_per_fix"]
    print(f"mean error {r['mean_error_mm']:.3f} mm, max {r['max_error_mm']:.3f} mm")
    print(f"revolutions per fix ({args.mode}): " + (f"{rpf:.3f}" if rpf else "n/a (one fix)"))
    print(
        f"frames {r['frames']}, CRC errors {r['crc_errors']}, resyncs {r['stats']['resyncs']}, "
        f"wall {r['wall_s']:.1f} s for {r['revs_simulated']:.1f} simulated revolutions"
    )
    return 0
