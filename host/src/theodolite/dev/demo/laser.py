"""The laser half of the demo: the CCPU Verilog along an arm path, at the full 20504 counts per
revolution.

The thesis (Section 6.4) stops an unfolding arm at 27 points spread uniformly along its path
and records one fix at each. Here the receiver takes the same kind of path through the
workspace: out from the folded position near the lasers to the extended one, swinging
sideways and sagging as it extends (the tip drop the thesis measures). Each point is one run
of `theodolite.dev.ccpu_sim.simulate` (the bench behind `theodolite laser simulate`).

The path runs under Verilator, which fits 27 full-scale fixes in the demo's budget; one point
runs again under Icarus, the simulator of record, and must send the same UART bytes at the
same times (docs/hdl-simulators.md). Each point's UART bytes go through the host pipeline
twice: the pose solver (every photodiode hit, the scene's orientation known as a calibrated
mount knows it) and Eq. 5.3, side by side. Runs are cached by their request and the sources
that make them (`cached_simulate`), so `theodolite bench laser` reuses the demo's.
"""

from __future__ import annotations

import time
from concurrent.futures import Executor, Future, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theodolite.dev.ccpu_sim import (
    DEFAULT_CLOCKS_PER_COUNT,
    SimRequest,
    check_request,
    simulate,
)
from theodolite.dev.ccpu_sim import build as sim_build
from theodolite.dev.demo.tables import write_table
from theodolite.errors import TheodoliteError

PATH_POINTS = 27  # Section 6.4


@dataclass
class LaserConfig:
    points: int = PATH_POINTS
    baseline_mm: float = 400.0
    # Simulation scale: 5126 lines (20504 counts/rev) x 18 clocks per count, 0.00098 deg per
    # clock, as `theodolite bench ccpu`; --quick runs a scaled-down revolution in Icarus alone.
    lines: int = 5126
    clocks_per_count: int = DEFAULT_CLOCKS_PER_COUNT
    simulator: str = "verilator"
    check_simulator: str | None = "icarus"  # runs point 1 again; None: no cross-check
    # The tracking run that measures revolutions per fix (two fixes needed for a rate);
    # tracking_lines None: the path's scale (one build). Below 1024 lines the 1 deg window
    # margin is too few counts to track.
    tracking_fixes: int = 3
    tracking_lines: int | None = None
    seed: int = 1
    jobs: int = 2  # simulator processes at once (the demo's budget is for 2 cores)
    reuse_runs: bool = False  # take a path point's stored run (same request and sources)

    @property
    def scale(self) -> str:
        return f"{4 * self.lines} counts/rev x {self.clocks_per_count} clocks"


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
    opts = {
        "lines": cfg.lines,
        "clocks_per_count": cfg.clocks_per_count,
        "simulator": cfg.simulator,
        **kw,
    }
    return SimRequest(
        position_mm=tuple(float(v) for v in point),
        baseline_mm=cfg.baseline_mm,
        seed=cfg.seed,
        **opts,
    )


def _path_request(cfg: LaserConfig, point, **kw) -> SimRequest:
    return _request(cfg, point, mode="acquisition", fixes=1, **kw)


def _tracking_request(cfg: LaserConfig) -> SimRequest:
    mid = arm_path(cfg.points)[cfg.points // 2]
    req = _request(cfg, mid, mode="tracking", fixes=cfg.tracking_fixes)
    req.lines = cfg.tracking_lines or cfg.lines
    return req


def _check_request(cfg: LaserConfig) -> SimRequest:
    return _path_request(cfg, arm_path(cfg.points)[0], simulator=cfg.check_simulator)


def build(cfg: LaserConfig, logs: Path) -> str:
    """Build every simulator the runs need, once: the runs then go in parallel on prebuilt
    simulators and never rebuild one directory at the same time."""
    requests = [_path_request(cfg, arm_path(cfg.points)[0]), _tracking_request(cfg)]
    if cfg.check_simulator:
        requests.append(_check_request(cfg))
    done = []
    builds = {(r.simulator, r.lines, r.clocks_per_count): r for r in requests}  # one per build
    for k, req in enumerate(builds.values()):
        start = time.perf_counter()
        sim_build(req, logs / f"build-{k + 1}-{req.simulator}.log")
        seconds = time.perf_counter() - start
        done.append(f"{req.simulator} at {4 * req.lines} counts/rev {seconds:.0f} s")
    return "built: " + ", ".join(done)


def _sources_digest() -> str:
    """What a run's bytes depend on besides its request: the RTL, the bench and the scene."""
    import hashlib
    import inspect

    from theodolite.dev import checkout
    from theodolite.laser import scene

    tree = checkout.find("the CCPU simulator")
    h = hashlib.sha256(inspect.getsource(scene).encode())
    files = sorted((tree.fpga_dir / "rtl").glob("*.v")) + sorted((tree.sim_hdl / "hdl").glob("*.v"))
    files += sorted((tree.sim_hdl / "theodolite_hdl").glob("*.py"))
    for path in files:
        h.update(path.name.encode() + path.read_bytes())
    return h.hexdigest()


def _cache_path(req: SimRequest) -> Path:
    import hashlib
    import json
    from dataclasses import asdict

    from theodolite.dev import checkout

    key = json.dumps(asdict(req), sort_keys=True) + _sources_digest()
    name = hashlib.sha256(key.encode()).hexdigest()[:24]
    return checkout.find("the CCPU simulator").sim_hdl / "sim_build" / "ccpu-run-cache" / name


def cached_simulate(
    req: SimRequest, log: Path | None = None, prebuilt: bool = False, reuse: bool = False
) -> dict:
    """simulate(), storing the result; reuse: the stored result of the same request on the
    same sources instead, when there is one (the bench; the demo always runs the Verilog)."""
    import json

    from theodolite.fileio import atomic_write_text

    path = _cache_path(req).with_suffix(".json")
    if reuse and path.exists():
        result = json.loads(path.read_text())
        result["cached"] = True
        return result
    result = simulate(req, log, prebuilt)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(result))
    result["cached"] = False
    return result


def _submit(pool: Executor, req: SimRequest, log: Path, reuse: bool = False) -> Future:
    return pool.submit(cached_simulate, req, log, True, reuse)  # prebuilt by build()


def pose_estimate(req: SimRequest, r: dict) -> dict:
    """The pose solver on a run's UART bytes (the scene's setup: orientation known), its last
    fix against the receiver's reference point."""
    from theodolite.laser.pipeline import EstimatorSettings, fixes_from_chunks
    from theodolite.laser.scene import Scene

    scene = Scene(req.scene_config())
    chunks = [(t, bytes.fromhex(data)) for t, data in r["rx"]]
    fixes = [
        f
        for f in fixes_from_chunks(scene.setup(), chunks, EstimatorSettings("pose"))
        if f["position_mm"]
    ]
    if not fixes:
        return {"pose_mm": None, "pose_error_mm": None, "pose_std_mm": None, "pose_hits": 0}
    fix = fixes[-1]
    truth = scene.reference_point_mm()
    return {
        "pose_mm": fix["position_mm"],
        "pose_error_mm": float(np.linalg.norm(np.asarray(fix["position_mm"]) - truth)),
        "pose_std_mm": fix["std_mm"],
        "pose_hits": fix["hits"],
    }


def start_side_runs(cfg: LaserConfig, pool: Executor, logs: Path) -> dict[str, Future]:
    """The tracking run and the cross-check, queued first: they are the longest, and run
    beside the path."""
    req = _tracking_request(cfg)
    check_request(req)
    runs = {}
    if cfg.check_simulator:
        runs["check"] = start_check(cfg, pool, logs)
    runs["tracking"] = _submit(pool, req, logs / "tracking.log")
    return runs


def tracking_result(future: Future, cfg: LaserConfig) -> dict:
    r = future.result()
    return {
        "truth_mm": r["truth"],
        "revs_per_fix": r["revs_per_fix"],
        "fix_modes": r["fix_modes"],
        "mean_error_mm": r["mean_error_mm"],
        "counts_per_rev": 4 * (cfg.tracking_lines or cfg.lines),
        "clocks_per_count": cfg.clocks_per_count,
        "simulator": r["simulator"],
        "wall_s": r["wall_s"],
        "revs_simulated": r["revs_simulated"],
        "simulator_log": r["log"],
    }


def run_path(cfg: LaserConfig, log, pool: Executor, logs: Path) -> dict:
    """One acquisition fix at every point, as many at once as the pool has workers (each run
    has its own directory, sim-hdl/ccpu_run.py; `build` made the simulator first)."""
    requests = [_path_request(cfg, p) for p in arm_path(cfg.points)]
    for req in requests:
        check_request(req)  # every point inside the lasers' coverage before the first run
    results: dict[int, dict] = {}

    def record(k: int, r: dict) -> None:
        r.update(pose_estimate(requests[k], r))
        results[k] = r
        err = "no fix" if r["pose_error_mm"] is None else f"error {r['pose_error_mm']:.3f} mm"
        if r["estimates"]:
            err += f" (Eq. 5.3 {r['mean_error_mm']:.2f} mm)"
        pos = _fmt(requests[k].position_mm)
        cached = ", cached" if r.get("cached") else ""
        log(f"  point {k + 1:2}/{len(requests)} at {pos}: {err} ({len(results)} done{cached})")

    futures = {
        _submit(pool, req, logs / f"point-{k + 1:02}.log", cfg.reuse_runs): k
        for k, req in enumerate(requests)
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
                "pose_mm": r["pose_mm"],
                "pose_error_mm": r["pose_error_mm"],
                "pose_std_mm": r["pose_std_mm"],
                "pose_hits": r["pose_hits"],
                "eq53_mm": r["estimates"][0] if r["estimates"] else None,
                "eq53_error_mm": r["mean_error_mm"],
                "ccpu_error_mm": r["ccpu_mean_error_mm"],
                "frames": r["frames"],
                "crc_errors": r["crc_errors"],
                "wall_s": r["wall_s"],
            }
        )
    return {
        "points": points,
        "first_point_rx": results[0]["rx"],  # for the cross-check; not written out
        "simulator": cfg.simulator,
        "scale": cfg.scale,
        "quantisation_deg": 360.0 / (4 * cfg.lines * cfg.clocks_per_count),
    }


def start_check(cfg: LaserConfig, pool: Executor, logs: Path) -> Future:
    """Point 1 of the path again, under the other simulator (started early: it is slow)."""
    req = _check_request(cfg)
    check_request(req)
    return _submit(pool, req, logs / f"check-{cfg.check_simulator}.log")


def check_result(future: Future, cfg: LaserConfig, path: dict) -> dict:
    """Both simulators must have sent the same bytes at the same simulated times."""
    other = future.result()
    rx = path["first_point_rx"]
    same = other["rx"] == rx
    result = {
        "point": 1,
        "simulators": [cfg.simulator, cfg.check_simulator],
        "same_bytes": same,
        "bytes": sum(len(data) // 2 for _, data in rx),
        "wall_s": {
            cfg.simulator: path["points"][0]["wall_s"],
            cfg.check_simulator: other["wall_s"],
        },
    }
    if not same:
        raise TheodoliteError(
            f"{cfg.check_simulator} and {cfg.simulator} sent different UART bytes at point 1: "
            "the design behaves differently under the two simulators"
        )
    return result


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:7.1f}" for v in p) + ")"


def _mean_max(values) -> tuple[float | None, float | None]:
    v = [x for x in values if x is not None]
    return (float(np.mean(v)), float(np.max(v))) if v else (None, None)


def _mm(value, digits: int) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def path_table(cfg: LaserConfig, result: dict, out) -> str:
    rows = []
    for p in result["points"]:
        rows.append(
            [
                str(p["point"]),
                _fmt(p["truth_mm"]),
                _fmt(p["pose_mm"]) if p["pose_mm"] else "no fix",
                _mm(p["pose_error_mm"], 3),
                _fmt(p["eq53_mm"]) if p["eq53_mm"] else "no fix",
                _mm(p["eq53_error_mm"], 2),
                _mm(p["ccpu_error_mm"], 3),
                str(p["crc_errors"]),
            ]
        )
    points = result["points"]
    result["fixes"] = sum(p["pose_error_mm"] is not None for p in points)
    result["mean_error_mm"], result["max_error_mm"] = _mean_max(p["pose_error_mm"] for p in points)
    result["eq53_fixes"] = sum(p["eq53_error_mm"] is not None for p in points)
    eq53 = _mean_max(p["eq53_error_mm"] for p in points)
    result["eq53_mean_error_mm"], result["eq53_max_error_mm"] = eq53
    result["ccpu_mean_error_mm"], _ = _mean_max(p["ccpu_error_mm"] for p in points)
    data = {k: v for k, v in result.items() if k != "first_point_rx"}
    return write_table(
        out,
        "arm_path",
        f"CCPU Verilog ({cfg.simulator}) along a {cfg.points}-point arm path (thesis Section "
        f"6.4), one acquisition fix per point, {cfg.scale}; errors against the receiver's "
        "reference point (its centroid). Pose: every photodiode hit in one solve, orientation "
        "known. Eq. 5.3: the thesis's weighted angles from the same bytes. CCPU error: Eq. 5.3 "
        "against the ideal Eq. 5.3 point of the same receiver (the CCPU's own share)",
        [
            "point",
            "true (mm)",
            "pose (mm)",
            "pose error (mm)",
            "Eq. 5.3 (mm)",
            "Eq. 5.3 error (mm)",
            "CCPU error (mm)",
            "CRC errors",
        ],
        rows,
        data,
    )


def path_plot(result: dict, path, baseline_mm: float) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from theodolite.fileio import atomic_write_bytes

    truth = np.array([p["truth_mm"] for p in result["points"]])
    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(truth[:, 0], truth[:, 1], truth[:, 2], "-o", ms=3, label="true path")
    for key, style, label in (
        ("pose_mm", "+:", "pose solver"),
        ("eq53_mm", "x--", "Eq. 5.3"),
    ):
        meas = np.array([p[key] for p in result["points"] if p[key]])
        if len(meas):
            ax.plot(meas[:, 0], meas[:, 1], meas[:, 2], style, ms=5, label=f"{label} (CCPU)")
    half = baseline_mm / 2
    ax.scatter([0, 0, 0], [-half, 0, half], [0, 0, 0], marker="^", c="r", label="lasers A, D, C")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title("arm path: true, pose solver and Eq. 5.3 (thesis Fig. 6-11)")
    ax.legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
