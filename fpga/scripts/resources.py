"""Summarise the FPGA build reports: `resources.py synth BUILD_DIR` or
`resources.py pnr REPORT_JSON CLOCK_MHZ`.

Prints one line per figure and a machine-readable last line (JSON)."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

UP5K_LCS = 5280


def _cells(stat: str) -> dict[str, int]:
    top = stat[stat.rfind("=== ") :]  # the last module printed is the top
    return {m[1]: int(m[2]) for m in re.finditer(r"^\s+(\S+)\s+(\d+)\s*$", top, re.M)}


def synth(build: Path) -> dict:
    ice = _cells((build / "ice40_stat.txt").read_text())
    xc7 = _cells((build / "xc7_stat.txt").read_text())
    ice_ff = sum(v for k, v in ice.items() if k.startswith("SB_DFF"))
    xc7_lut = sum(v for k, v in xc7.items() if re.match(r"LUT\d", k))
    xc7_ff = sum(v for k, v in xc7.items() if re.match(r"FD[CPRS]E?", k))
    out = {
        "ice40_lut4": ice.get("SB_LUT4", 0),
        "ice40_ff": ice_ff,
        "ice40_carry": ice.get("SB_CARRY", 0),
        "ice40_bram": ice.get("SB_RAM40_4K", 0),
        "xc7_lut": xc7_lut,
        "xc7_ff": xc7_ff,
        "xc7_bram": sum(v for k, v in xc7.items() if k.startswith("RAMB")),
    }
    print(
        f"iCE40 (synth_ice40): {out['ice40_lut4']} LUT4, {ice_ff} FF, "
        f"{out['ice40_carry']} carry, {out['ice40_bram']} BRAM"
    )
    print(f"Xilinx 7-series (synth_xilinx): {xc7_lut} LUT, {xc7_ff} FF, {out['xc7_bram']} BRAM")
    return out


def pnr(report_path: Path, clock_mhz: float) -> dict:
    report = json.loads(report_path.read_text())
    util = report["utilization"]
    lcs = util["ICESTORM_LC"]["used"]
    fmax = max(v["achieved"] for v in report["fmax"].values())
    out = {
        "up5k_lc": lcs,
        "up5k_lc_available": util["ICESTORM_LC"]["available"],
        "up5k_bram": util.get("ICESTORM_RAM", {}).get("used", 0),
        "fmax_mhz": round(fmax, 2),
        "clock_mhz": clock_mhz,
        "meets_timing": fmax >= clock_mhz,
    }
    verdict = "meets timing" if fmax >= clock_mhz else "FAILS timing: do not use this bitstream"
    print(
        f"iCEBreaker UP5K: {lcs} of {out['up5k_lc_available']} logic cells, "
        f"{out['up5k_bram']} BRAM; Fmax {fmax:.1f} MHz at a {clock_mhz:g} MHz clock: {verdict}"
    )
    return out


def main(argv: list[str]) -> int:
    kind = argv[1]
    out = synth(Path(argv[2])) if kind == "synth" else pnr(Path(argv[2]), float(argv[3]))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
