"""Gate-level simulation of the CCPU beside its RTL: ccpu_top synthesised by yosys synth_ice40
for a bench's parameters (write_verilog), run through the same end-to-end bench as the RTL
under Icarus with yosys's iCE40 cell models, and every UART byte and the simulated time of its
start bit compared with the RTL's run on the same scene and seed.

    python -m theodolite_hdl.gatesim [--lines N] [--fixes N] [--seed N]   (make -C fpga gatesim)

A difference is a defect in the RTL (a synthesis/simulation mismatch), not in the netlist.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

from theodolite_hdl.ccpu_bench import BenchConfig
from theodolite_hdl.ccpu_run import CCPU_RTL, run
from theodolite_hdl.hdl_runner import BUILD_ROOT, RTL_DIR

NETLIST_DIR = BUILD_ROOT / "gates"
# ccpu_top's ports on UP5K SG48 pins for the placed-and-routed netlist (the iCEBreaker's
# where it has them; the clock on a global buffer input)
PINS = {
    "clk": 35, "rst": 10, "rxd": 6, "txd": 9,
    "enc_a[0]": 4, "enc_a[1]": 47, "enc_a[2]": 3, "enc_b[0]": 2, "enc_b[1]": 45, "enc_b[2]": 48,
    "beam[0]": 46, "beam[1]": 44, "beam[2]": 43,
    "photo[0]": 38, "photo[1]": 34, "photo[2]": 31, "photo[3]": 42,
    "laser_en[0]": 36, "laser_en[1]": 32, "laser_en[2]": 28,
    "motor_ok[0]": 11, "motor_ok[1]": 37, "motor_ok[2]": 26,
}  # fmt: skip


def _stem(parameters: dict[str, int]) -> Path:
    """Where the builds for `parameters` go, named by the RTL's and the parameters' hash."""
    sources = sorted(RTL_DIR.glob("*.v*"))
    key = json.dumps(parameters, sort_keys=True).encode()
    key += b"".join(p.name.encode() + p.read_bytes() for p in sources)
    NETLIST_DIR.mkdir(parents=True, exist_ok=True)
    return NETLIST_DIR / f"ccpu_top-{hashlib.sha1(key).hexdigest()[:10]}"


def netlist_for(parameters: dict[str, int]) -> Path:
    """ccpu_top synthesised for `parameters` (write_verilog, and the JSON for nextpnr)."""
    stem = _stem(parameters)
    out = stem.with_suffix(".v")
    if out.exists():
        return out
    chparam = " ".join(f"-set {k} {v}" for k, v in sorted(parameters.items()))
    tmp = stem.with_suffix(".tmp")
    script = (
        f"read_verilog -I{RTL_DIR} {' '.join(str(RTL_DIR / f) for f in CCPU_RTL)}; "
        f"chparam {chparam} ccpu_top; synth_ice40 -top ccpu_top -json {stem}.json; "
        f"write_verilog -noattr {tmp}"
    )
    subprocess.run(["yosys", "-q", "-p", script], check=True)
    tmp.replace(out)
    return out


def routed_netlist_for(parameters: dict[str, int]) -> Path:
    """The synthesised netlist placed and routed (nextpnr-ice40, seed 1) and turned back into
    Verilog from the bitstream's .asc by icebox_vlog."""
    stem = _stem(parameters)
    out = stem.with_name(stem.name + "-routed.v")
    if out.exists():
        return out
    netlist_for(parameters)
    pcf = stem.with_suffix(".pcf")
    pcf.write_text("".join(f"set_io {port} {pin}\n" for port, pin in PINS.items()))
    asc = stem.with_suffix(".asc")
    subprocess.run(
        ["nextpnr-ice40", "-q", "--up5k", "--package", "sg48", "--freq", "48", "--seed", "1",
         "--timing-allow-fail", "--pcf", str(pcf), "--json", f"{stem}.json", "--asc", str(asc),
         "-l", f"{stem}_pnr.log"],
        check=True,
    )  # fmt: skip
    tmp = out.with_suffix(".tmp")
    with tmp.open("w") as fh:
        subprocess.run(
            ["icebox_vlog", "-s", "-c", "-n", "ccpu_top", "-p", str(pcf), str(asc)],
            stdout=fh,
            check=True,
        )
    tmp.replace(out)
    return out


def rx_bytes(result: dict) -> bytes:
    return b"".join(bytes.fromhex(chunk) for _, chunk in result["rx"])


def cross_check(bench: BenchConfig, seed: int, routed: bool = False) -> dict:
    """Run the bench on the RTL and on the netlist (routed: the placed-and-routed one); the
    comparison and its figures."""
    t0 = time.perf_counter()
    build = routed_netlist_for if routed else netlist_for
    netlist = build(bench.hdl_parameters())
    t1 = time.perf_counter()
    rtl = run(bench, seed=seed)
    t2 = time.perf_counter()
    gates = run(bench, seed=seed, netlist=netlist)
    t3 = time.perf_counter()
    a, b = rx_bytes(rtl), rx_bytes(gates)
    ta, tb = rtl["rx_start_ns"][: len(a)], gates["rx_start_ns"][: len(b)]
    first = next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), None)
    late = next((i for i, (x, y) in enumerate(zip(ta, tb, strict=False)) if x != y), None)
    return {
        "bytes_rtl": len(a),
        "bytes_netlist": len(b),
        "identical": a == b and ta == tb,
        "first_byte_mismatch": first,
        "first_time_mismatch": late,
        "frames": rtl["frames"],
        "sim_s": rtl["sim_s"],
        "clocks": round(rtl["sim_s"] * bench.clk_hz),
        "fixes": len(rtl["estimates"]),
        "wall_synth_s": t1 - t0,
        "wall_rtl_s": t2 - t1,
        "wall_netlist_s": t3 - t2,
        "netlist": str(netlist),
    }


def short_bench(lines: int, fixes: int) -> BenchConfig:
    """An acquisition run at reduced counts per revolution (4 * lines), 8 clocks a count."""
    return BenchConfig(
        scene={"lines": lines, "typical": True},
        mode="acquisition",
        fixes=fixes,
        clocks_per_count=8,
        baud=12_000_000,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m theodolite_hdl.gatesim",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--lines", type=int, default=128, help="encoder lines (counts/rev = 4x)")
    ap.add_argument("--fixes", type=int, default=1, help="acquisition fixes to collect")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--routed",
        action="store_true",
        help="the placed-and-routed netlist (nextpnr, then icebox_vlog on the .asc) instead",
    )
    args = ap.parse_args(argv)
    if args.lines < 64 or args.fixes < 1:
        ap.error("--lines must be at least 64 and --fixes at least 1")
    r = cross_check(short_bench(args.lines, args.fixes), args.seed, routed=args.routed)
    verdict = (
        "identical, at the same simulated times"
        if r["identical"]
        else (
            f"DIFFERENT (first byte {r['first_byte_mismatch']}, first time "
            f"{r['first_time_mismatch']})"
        )
    )
    print(
        f"gate-level netlist vs RTL: {r['bytes_rtl']} UART bytes compared "
        f"({r['frames']} frames, {r['fixes']} fixes): {verdict}"
    )
    print(f"simulated: {r['sim_s'] * 1e3:.3f} ms ({r['clocks']} clocks at 48 MHz)")
    print(
        f"wall: synthesis {r['wall_synth_s']:.1f} s, RTL {r['wall_rtl_s']:.1f} s, "
        f"netlist {r['wall_netlist_s']:.1f} s"
    )
    print(json.dumps(r))
    return 0 if r["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
