"""Place and route one synthesised netlist over several nextpnr seeds, a few at a time, and
print each seed's Fmax and logic cells, the worst seed, and whether the targets hold.

    timing_sweep.py JSON PCF OUT_DIR [--seeds 1-7] [--jobs 2] [--freq 48]
                    [--min-mhz 53] [--max-lcs 3500]

Exit status 1 when a seed misses --min-mhz or seed 1 uses more than --max-lcs cells. The last
line printed is the figures as JSON (`theodolite bench ccpu` reads it)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def seeds(text: str) -> list[int]:
    """'1-7' or '1,3,5'."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            out = list(range(lo, hi + 1))
        else:
            out = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"seeds must look like 1-7 or 1,3,5, not {text!r}"
        ) from None
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"no positive seeds in {text!r}")
    return out


def place_and_route(seed: int, json_path: Path, pcf: Path, out: Path, freq: float) -> dict:
    report = out / f"seed{seed}_report.json"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [
            "nextpnr-ice40",
            "-q",
            "--up5k",
            "--package",
            "sg48",
            "--freq",
            f"{freq:g}",
            "--seed",
            str(seed),
            "--timing-allow-fail",
            "--pcf",
            str(pcf),
            "--json",
            str(json_path),
            "--report",
            str(report),
            "-l",
            str(out / f"seed{seed}_pnr.log"),
        ],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise SystemExit(f"error: nextpnr seed {seed} failed: {proc.stderr.strip()[-500:]}")
    data = json.loads(report.read_text())
    return {
        "seed": seed,
        "fmax_mhz": round(max(v["achieved"] for v in data["fmax"].values()), 2),
        "lcs": data["utilization"]["ICESTORM_LC"]["used"],
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("json", type=Path, help="yosys's synthesised netlist (synth_ice40 -json)")
    ap.add_argument("pcf", type=Path)
    ap.add_argument("out", type=Path, help="folder for the reports and logs")
    ap.add_argument("--seeds", type=seeds, default=seeds("1-7"))
    ap.add_argument("--jobs", type=int, default=2, help="runs at once (one per core)")
    ap.add_argument("--freq", type=float, default=48.0, help="the clock constraint, MHz")
    ap.add_argument("--min-mhz", type=float, default=53.0, help="every seed's Fmax target")
    ap.add_argument("--max-lcs", type=int, default=3500, help="logic cells target at seed 1")
    args = ap.parse_args(argv)
    for path in (args.json, args.pcf):
        if not path.exists():
            ap.error(f"{path} does not exist (run make -C fpga from the fpga folder)")
    args.out.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = list(
            pool.map(
                lambda s: place_and_route(s, args.json, args.pcf, args.out, args.freq), args.seeds
            )
        )
    for r in runs:
        print(
            f"seed {r['seed']}: Fmax {r['fmax_mhz']:6.2f} MHz, {r['lcs']} logic cells "
            f"({r['wall_s']:.0f} s)"
        )
    worst = min(runs, key=lambda r: r["fmax_mhz"])
    first = next((r for r in runs if r["seed"] == 1), runs[0])
    fmax_ok = worst["fmax_mhz"] >= args.min_mhz
    lcs_ok = first["lcs"] <= args.max_lcs
    print(
        f"worst: seed {worst['seed']}, {worst['fmax_mhz']:.2f} MHz "
        f"({'meets' if fmax_ok else 'MISSES'} >= {args.min_mhz:g} MHz on every seed); "
        f"seed {first['seed']}: {first['lcs']} logic cells "
        f"({'meets' if lcs_ok else 'MISSES'} <= {args.max_lcs})"
    )
    print(
        json.dumps(
            {
                "fmax_by_seed_mhz": {str(r["seed"]): r["fmax_mhz"] for r in runs},
                "fmax_worst_mhz": worst["fmax_mhz"],
                "fmax_worst_seed": worst["seed"],
                "up5k_lc_seed1": first["lcs"],
                "sweep_meets_targets": fmax_ok and lcs_ok,
            }
        )
    )
    return 0 if fmax_ok and lcs_ok else 1


if __name__ == "__main__":
    sys.exit(main())
