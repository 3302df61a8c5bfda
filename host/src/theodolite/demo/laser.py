"""The laser half of the demo: the CCPU Verilog in Icarus along an arm path.

The thesis (Section 6.4) stops an unfolding arm at 27 points spread uniformly along its path
and records one fix at each. Here the receiver takes the same kind of path through the
workspace: out from the folded position near the lasers to the extended one, swinging
sideways and sagging as it extends (the tip drop the thesis measures). Each point is one run
of `theodolite.laser.ccpu_sim.simulate` (the bench behind `theodolite laser simulate`).
"""

from __future__ import annotations

from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theodolite.demo.tables import write_table
from theodolite.laser.ccpu_sim import SimRequest, check_request, simulate

PATH_POINTS = 27  # Section 6.4


@dataclass
class LaserConfig:
    points: int = PATH_POINTS
    baseline_mm: float = 400.0
    # Simulation scale of the path runs: 256 lines (1024 counts/rev) x 8 clocks per count keeps
    # 27 fixes inside the demo's time budget; `theodolite bench ccpu` runs 20504 x 18.
    lines: int = 256
    clocks_per_count: int = 8
    # The tracking run that measures revolutions per fix (two fixes needed for a rate).
    tracking_lines: int = 1024
    tracking_fixes: int = 3
    seed: int = 1
    jobs: int = 2  # simulator processes at once (the demo's budget is for 2 cores)


def arm_path(n: int) -> np.ndarray:
    """n points (mm) uniformly spread in arc length along the unfolding arm's tip path."""
    s = np.linspace(0.0, 1.0, 400)
    x = 600.0 + 800.0 * s  # folded, near the lasers -> extended
    y = 250.0 * np.sin(np.pi * s) - 100.0 * s  # swings out sideways and back
    z = 60.0 - 180.0 * s**2  # sags as it extends
    pts = np.stack([x, y, z], axis=1)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    at = np.linspace(0.0, arc[-1], n)
    return np.stack([np.interp(at, arc, pts[:, k]) for k in range(3)], axis=1)


def _request(cfg: LaserConfig, point, **kw) -> SimRequest:
    return SimRequest(
        position_mm=tuple(float(v) for v in point),
        baseline_mm=cfg.baseline_mm,
        seed=cfg.seed,
        **kw,
    )


def start_tracking(cfg: LaserConfig, pool: Executor, logs: Path) -> Future:
    """The tracking run, started first: it is the longest, and runs beside the path."""
    mid = arm_path(cfg.points)[cfg.points // 2]
    req = _request(
        cfg,
        mid,
        mode="tracking",
        fixes=cfg.tracking_fixes,
        lines=cfg.tracking_lines,
        clocks_per_count=cfg.clocks_per_count,
    )
    check_request(req)
    return pool.submit(simulate, req, logs / "tracking.log")


def tracking_result(future: Future, cfg: LaserConfig) -> dict:
    r = future.result()
    return {
        "truth_mm": r["truth"],
        "revs_per_fix": r["revs_per_fix"],
        "fix_modes": r["fix_modes"],
        "mean_error_mm": r["mean_error_mm"],
        "counts_per_rev": 4 * cfg.tracking_lines,
        "clocks_per_count": cfg.clocks_per_count,
        "simulator_log": r["log"],
    }


def run_path(cfg: LaserConfig, log, pool: Executor, logs: Path) -> dict:
    """One acquisition fix at every point. The first run builds the simulator for this
    parameter set alone; the others then share the build, as many at once as the pool has
    workers (each run has its own directory, sim-hdl/ccpu_run.py)."""
    requests = [
        _request(
            cfg,
            p,
            mode="acquisition",
            fixes=1,
            lines=cfg.lines,
            clocks_per_count=cfg.clocks_per_count,
        )
        for p in arm_path(cfg.points)
    ]
    for req in requests:
        check_request(req)  # every point inside the lasers' coverage before the first run
    results: dict[int, dict] = {}

    def record(k: int, r: dict) -> None:
        results[k] = r
        err = "no fix" if not r["estimates"] else f"error {r['mean_error_mm']:.2f} mm"
        pos = _fmt(requests[k].position_mm)
        log(f"  point {k + 1:2}/{len(requests)} at {pos}: {err} ({len(results)} done)")

    record(0, pool.submit(simulate, requests[0], logs / "point-01.log").result())
    futures = {
        pool.submit(simulate, req, logs / f"point-{k + 1:02}.log"): k
        for k, req in enumerate(requests)
        if k > 0
    }
    for fut in as_completed(futures):
        record(futures[fut], fut.result())
    points = []
    for k, req in enumerate(requests):
        r = results[k]
        points.append(
            {
                "point": k + 1,
                "truth_mm": list(req.position_mm),
                "measured_mm": r["estimates"][0] if r["estimates"] else None,
                "error_mm": r["mean_error_mm"],
                "ccpu_error_mm": r["ccpu_mean_error_mm"],
                "frames": r["frames"],
                "crc_errors": r["crc_errors"],
                "wall_s": r["wall_s"],
            }
        )
    return {"points": points, "quantisation_deg": 360.0 / (4 * cfg.lines * cfg.clocks_per_count)}


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:7.1f}" for v in p) + ")"


def path_table(cfg: LaserConfig, result: dict, out) -> str:
    rows = []
    for p in result["points"]:
        m = p["measured_mm"]
        rows.append(
            [
                str(p["point"]),
                _fmt(p["truth_mm"]),
                _fmt(m) if m else "no fix",
                f"{p['error_mm']:.2f}" if p["error_mm"] is not None else "",
                f"{p['ccpu_error_mm']:.2f}" if p["ccpu_error_mm"] is not None else "",
                str(p["crc_errors"]),
            ]
        )
    errs = [p["error_mm"] for p in result["points"] if p["error_mm"] is not None]
    result["fixes"] = len(errs)
    result["mean_error_mm"] = float(np.mean(errs)) if errs else None
    result["max_error_mm"] = float(np.max(errs)) if errs else None
    ccpu = [p["ccpu_error_mm"] for p in result["points"] if p["ccpu_error_mm"] is not None]
    result["ccpu_mean_error_mm"] = float(np.mean(ccpu)) if ccpu else None
    return write_table(
        out,
        "arm_path",
        f"CCPU Verilog along a {cfg.points}-point arm path (thesis Section 6.4), one "
        f"acquisition fix per point, {4 * cfg.lines} counts/rev x {cfg.clocks_per_count} clocks "
        "(error: against the receiver centroid; CCPU error: against the ideal Eq. 5.3 point of "
        "the same tetrahedral receiver)",
        ["point", "true (mm)", "measured (mm)", "error (mm)", "CCPU error (mm)", "CRC errors"],
        rows,
        result,
    )


def path_plot(result: dict, path, baseline_mm: float) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from theodolite.fileio import atomic_write_bytes

    truth = np.array([p["truth_mm"] for p in result["points"]])
    meas = np.array([p["measured_mm"] for p in result["points"] if p["measured_mm"]])
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(truth[:, 0], truth[:, 1], truth[:, 2], "-o", ms=3, label="true path")
    if len(meas):
        ax.plot(meas[:, 0], meas[:, 1], meas[:, 2], "x--", ms=5, label="measured (CCPU)")
    half = baseline_mm / 2
    ax.scatter([0, 0, 0], [-half, 0, half], [0, 0, 0], marker="^", c="r", label="lasers A, D, C")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title("arm path: true vs measured (thesis Fig. 6-11)")
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
