"""`theodolite bench ccpu`: the CCPU's figures, measured by running the Verilog and the FPGA tools.

Prints a table and, as its last line, one JSON object with every figure and its target.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass

from theodolite.dev import checkout
from theodolite.dev.ccpu_sim import DEFAULT_CLOCKS_PER_COUNT, SimRequest, simulate

CLK_HZ = 48_000_000
REAL_REV_HZ = 10.0  # the scene's motors; the thesis's ran near 3.6 rev/s
FPGA_TIMEOUT_S = 900
TARGETS = {  # figure: (limit, "max" or "min")
    "revs_per_fix_acquisition": (3.0, "max"),
    "revs_per_fix_tracking": (1.2, "max"),
    "quantisation_deg": (0.001, "max"),
    "position_error_mm_1m": (0.05, "max"),
    "up5k_lc": (3500, "max"),
    "fmax_worst_mhz": (53.0, "min"),
    "up5k_lc_seed1": (3500, "max"),
    "wall_s_per_fix": (2.0, "max"),
    "wall_s_per_fix_icarus": (2.0, "max"),
}


@dataclass(frozen=True)
class CcpuBench:
    fixes: int = 3  # per simulated run
    fpga: bool = True  # synthesis and place-and-route too
    simulator: str = "verilator"  # of the accuracy runs
    icarus_speed: bool = True  # one Icarus tracking run for its wall seconds per fix
    clocks_per_count: int = DEFAULT_CLOCKS_PER_COUNT  # simulation scale


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _fpga() -> dict:
    out: dict = {}
    # timing-sweep exits 1 when a target is missed: its figures are reported all the same
    for target in ("synth", "bitstream", "timing-sweep"):
        _log(f"make -C fpga {target} ...")
        proc = subprocess.run(
            ["make", "-C", str(checkout.find("the FPGA builds").fpga_dir), target],
            capture_output=True,
            text=True,
            timeout=FPGA_TIMEOUT_S,
        )
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
        if not lines or (proc.returncode != 0 and target != "timing-sweep"):
            _log(f"make -C fpga {target} failed:\n{proc.stderr[-2000:]}")
            continue
        out.update(json.loads(lines[-1]))
    return out


def _verdict(name: str, value) -> str:
    if value is None or name not in TARGETS:
        return ""
    limit, kind = TARGETS[name]
    ok = value <= limit if kind == "max" else value >= limit
    return f"{'<=' if kind == 'max' else '>='} {limit:g}  {'ok' if ok else 'MISSED'}"


def run(args: CcpuBench) -> int:
    cpc = args.clocks_per_count
    runs = {}
    plan = [
        (
            "acquisition",
            SimRequest(mode="acquisition", fixes=args.fixes, scene={"receiver_scale": 0.0}),
        ),
        (
            "tracking",
            SimRequest(mode="tracking", fixes=args.fixes + 1, scene={"receiver_scale": 0.0}),
        ),
        (
            "typical",
            SimRequest(
                position_mm=(1000.0, 100.0, -50.0),
                mode="tracking",
                fixes=args.fixes,
                noise="typical",
            ),
        ),
    ]
    if args.simulator != "icarus" and args.icarus_speed:
        icarus = SimRequest(
            mode="tracking", fixes=2, simulator="icarus", scene={"receiver_scale": 0.0}
        )
        plan.append(("icarus", icarus))
    for name, req in plan:
        req.clocks_per_count = cpc
        if name != "icarus":
            req.simulator = args.simulator
        _log(f"simulating {name} in {req.simulator} ({req.fixes} fixes) ...")
        t0 = time.perf_counter()
        runs[name] = simulate(req)
        _log(f"  {time.perf_counter() - t0:.0f} s")
    acq, trk, typ = runs["acquisition"], runs["tracking"], runs["typical"]
    wall_per_rev = trk["wall_s"] / trk["revs_simulated"]
    icarus = runs.get("icarus", trk if args.simulator == "icarus" else None)
    figures = {
        "revs_per_fix_acquisition": acq["revs_per_fix"],
        "revs_per_fix_tracking": trk["revs_per_fix"],
        "quantisation_deg": trk["quantisation_deg"],
        "quantisation_deg_hardware": 360.0 * REAL_REV_HZ / CLK_HZ,
        "quantisation_deg_no_interpolation": 360.0 / 20504,
        "position_error_mm_1m": max(acq["max_error_mm"], trk["max_error_mm"]),
        "position_error_mm_typical": typ["max_error_mm"],
        "ccpu_error_mm_typical": typ["ccpu_max_error_mm"],
        "receiver_bias_mm_typical": _distance(typ["ideal_mm"], typ["truth"]),
        "wall_s_per_fix": wall_per_rev * trk["revs_per_fix"],
        "wall_s_per_fix_acquisition": acq["wall_s"] / acq["revs_simulated"] * acq["revs_per_fix"],
        "wall_s_per_revolution": wall_per_rev,
        "wall_s_per_fix_icarus": (
            icarus["wall_s"] / icarus["revs_simulated"] * icarus["revs_per_fix"]
            if icarus and icarus["revs_per_fix"]
            else None
        ),
        "simulator": args.simulator,
        "crc_errors": acq["crc_errors"] + trk["crc_errors"] + typ["crc_errors"],
        "clocks_per_count": cpc,
    }
    if args.fpga:
        figures.update(_fpga())
    rows = [
        ("revolutions per fix, acquisition", "revs_per_fix_acquisition", "{:.3f}"),
        ("revolutions per fix, tracking", "revs_per_fix_tracking", "{:.3f}"),
        ("angle quantisation (simulated clock), deg", "quantisation_deg", "{:.6f}"),
        ("angle quantisation at 48 MHz, 10 rev/s, deg", "quantisation_deg_hardware", "{:.6f}"),
        (
            "  without interpolation (20504 counts), deg",
            "quantisation_deg_no_interpolation",
            "{:.4f}",
        ),
        ("position error at 1 m, noise-free, mm", "position_error_mm_1m", "{:.4f}"),
        ("position error, typical noise, tetrahedron, mm", "position_error_mm_typical", "{:.3f}"),
        ("  of which CCPU (vs ideal Eq. 5.3), mm", "ccpu_error_mm_typical", "{:.3f}"),
        ("  receiver's Eq. 5.3 bias, mm", "receiver_bias_mm_typical", "{:.3f}"),
        ("UP5K logic cells (of 5280)", "up5k_lc", "{}"),
        ("Fmax, iCEBreaker build (seed 1), MHz", "fmax_mhz", "{:.1f}"),
        ("Fmax, worst of nextpnr seeds 1-7, MHz", "fmax_worst_mhz", "{:.1f}"),
        ("  worst seed", "fmax_worst_seed", "{}"),
        ("UP5K logic cells, seed 1 of the sweep", "up5k_lc_seed1", "{}"),
        ("iCE40 LUT4 / FF (synth_ice40)", None, None),
        ("7-series LUT / FF (synth_xilinx)", None, None),
        (f"wall s per simulated fix, tracking, {args.simulator}", "wall_s_per_fix", "{:.2f}"),
        (
            f"wall s per simulated fix, acquisition, {args.simulator}",
            "wall_s_per_fix_acquisition",
            "{:.2f}",
        ),
        ("wall s per simulated fix, tracking, icarus", "wall_s_per_fix_icarus", "{:.2f}"),
        ("CRC errors", "crc_errors", "{}"),
    ]
    for label, key, fmt in rows:
        if key is None:
            a, b = ("ice40_lut4", "ice40_ff") if "iCE40" in label else ("xc7_lut", "xc7_ff")
            value = f"{figures.get(a, 'n/a')} / {figures.get(b, 'n/a')}"
            print(f"{label:50s} {value:>12s}")
            continue
        v = figures.get(key)
        text = fmt.format(v) if v is not None else "n/a"
        print(f"{label:50s} {text:>12s}  {_verdict(key, v)}")
    print(json.dumps(figures))
    return 0


def _distance(a, b) -> float:
    return sum((x - y) ** 2 for x, y in zip(a, b, strict=True)) ** 0.5
