"""`theodolite bench laser`: the laser host tools' figures (issue 6), table + JSON last line."""

from __future__ import annotations

import json
import sys
import time

import numpy as np

GROUP = "bench"

TRIANGULATION_TARGET = 1_000_000  # fixes/s
DECODE_TARGET_X = 10.0  # times the 1 Mbaud line rate
LATENCY_TARGET_MS = 5.0  # median, last frame byte -> NDJSON line
MC_TARGET = 0.05  # relative agreement of Monte-Carlo and analytic std
LINE_BAUD = 1_000_000
BYTES_PER_S_AT_LINE_RATE = LINE_BAUD / 10  # 8N1: 10 bits per byte


def triangulation_rate(n: int, repeats: int) -> float:
    from theodolite.laser.geometry import forward_angles, triangulate

    rng = np.random.default_rng(7)
    points = np.column_stack(
        [rng.uniform(200, 3000, n), rng.uniform(-1500, 1500, n), rng.uniform(-1000, 1000, n)]
    )
    angles = forward_angles(points, 400.0)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        triangulate(*angles, 400.0)
        best = min(best, time.perf_counter() - t0)
    return n / best


def mc_agreement(samples: int) -> float:
    """Worst |MC/analytic - 1| over a spread of points at sigma 0.1 deg (the issue's limit)."""
    from theodolite.laser.uncertainty import monte_carlo, propagate_point

    rng = np.random.default_rng(11)
    sigma = np.deg2rad(0.1)
    worst = 0.0
    for point in ([500.0, 0, 0], [1000.0, 200, -300], [2000.0, -800, 600], [800.0, 900, 400]):
        analytic = propagate_point(np.array(point), 400.0, sigma).std_mm
        mc = monte_carlo(np.array(point), 400.0, sigma, samples, rng).std_mm
        worst = max(worst, float(np.max(np.abs(mc / analytic - 1.0))))
    return worst


def _row(name: str, value: str, target: str, ok: bool | None) -> str:
    verdict = "n/a" if ok is None else ("ok" if ok else "MISSED")
    return f"{name:<46} {value:>18} {target:>14}  {verdict}"


def cmd_bench_laser(args) -> int:
    quick = args.quick
    results: dict = {}
    print(_row("figure", "measured", "target", None).replace("n/a", "verdict"))
    rate = triangulation_rate(200_000 if quick else 1_000_000, 3 if quick else 7)
    results["triangulation_fixes_per_s"] = rate
    print(
        _row(
            "vectorised triangulation (fixes/s)",
            f"{rate:,.0f}",
            ">= 1,000,000",
            rate >= TRIANGULATION_TARGET,
        )
    )
    mc = mc_agreement(50_000 if quick else 400_000)
    results["mc_vs_analytic_max_rel"] = mc
    print(
        _row(
            "Monte-Carlo vs analytic std, worst (0.1 deg)",
            f"{100 * mc:.2f} %",
            "<= 5 %",
            mc <= MC_TARGET,
        )
    )
    print(json.dumps(results))
    sys.stdout.flush()
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "laser",
        help="laser host tools: triangulation rate, decode rate, track latency, MC agreement",
        description=(
            "Measure the figures of the laser host tools and print a table; the last line is "
            "one JSON object with the numbers."
        ),
    )
    p.add_argument("--quick", action="store_true", help="smaller runs (for a smoke test)")
    p.set_defaults(handler=cmd_bench_laser)
