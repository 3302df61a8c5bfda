"""`theodolite bench laser`: the laser host tools' figures, a table and a JSON last line."""

from __future__ import annotations

import json
import sys
import time

import numpy as np

TRIANGULATION_TARGET = 1_000_000  # fixes/s
DECODE_TARGET_X = 10.0  # times the 1 Mbaud line rate
LATENCY_TARGET_MS = 5.0  # median, last frame byte -> NDJSON line
MC_TARGET = 0.05  # relative agreement of Monte-Carlo and analytic std
LINE_BAUD = 1_000_000
BYTES_PER_S_AT_LINE_RATE = LINE_BAUD / 10  # 8N1: 10 bits per byte


IDEAL_SPAN_CLOCKS = 1000  # clocks per encoder step in ideal frames: 1/1000-count timing
IDEAL_CLK_HZ = 48_000_000
IDEAL_HALF_WIDTH_COUNTS = 2.5  # half the photodiode pulse, in encoder counts


def ideal_ccpu_frames(setup, points_mm, seq0: int = 0) -> list[bytes]:
    """ideal_frames_for_angles for a receiver whose reference point is at each of `points_mm`
    (setup's orientation) and whose photodiode 0 alone is lit: the angles are photodiode 0's."""
    from theodolite.laser.geometry import forward_angles

    arm = setup.rotation @ (np.asarray(setup.photodiodes_mm[0]) - setup.reference_point_mm)
    photo = np.atleast_2d(points_mm) + arm
    phis = np.stack(forward_angles(photo, setup.baseline_mm), axis=1)
    return ideal_frames_for_angles(setup, phis, seq0)


def ideal_frames_for_angles(setup, phis_rad, seq0: int = 0) -> list[bytes]:
    """Wire bytes an ideal CCPU would send: a STATUS, then per row of geometric angles
    (phi_a, phi_c, phi_d) one acquisition CAPTURE per laser with one photodiode hit.

    It runs the measurement chain backwards (geometric -> raw angle -> counts + dt/span), so
    the host's frames -> angles -> triangulate path can be driven and timed without the HDL;
    encoded through the generated protocol tables, so no message id is typed here."""
    from theodolite.laser.setup import LASERS
    from theodolite.protocol import messages
    from theodolite.protocol.ccpu_spec import PROTOCOL
    from theodolite.protocol.slip import encode_frame

    n = setup.counts_per_rev
    frames = [
        encode_frame(
            messages.encode(
                PROTOCOL,
                "STATUS",
                "to_host",
                seq0 & 0xFF,
                mode=PROTOCOL.enums["mode"]["ACQUISITION"],
                faults=0,
                laser_mask=7,
                rev_counts=[n] * 3,
                clk_hz=IDEAL_CLK_HZ,
                schema_hash=PROTOCOL.schema_hash,
                commands_ok=0,
                command_errors=0,
                frames_dropped=0,
                last_command_seq=0,
            )
        )
    ]
    seq = seq0 + 1
    for phi in np.atleast_2d(phis_rad):
        for laser, (name, angle) in enumerate(zip(LASERS, phi, strict=True)):
            centre = setup.lasers[name].raw_rad(angle) / (2 * np.pi) * n
            edges = []
            for edge in (centre - IDEAL_HALF_WIDTH_COUNTS, centre + IDEAL_HALF_WIDTH_COUNTS):
                count = np.floor(edge)
                dt = int(round((edge - count) * IDEAL_SPAN_CLOCKS))
                edges.append((int(count), dt))
            width = edges[1][0] - edges[0][0]  # steps from the rise's count to the fall's
            zeros = [0, 0, 0]
            payload = messages.encode(
                PROTOCOL,
                "CAPTURE",
                "to_host",
                seq & 0xFF,
                laser=laser,
                flags=0,
                rev_count=n,
                start_count=0,
                fall_count=[edges[1][0] % n, *zeros],
                width=[width, *zeros],
                rise_dt=[edges[0][1], *zeros],
                rise_span=[IDEAL_SPAN_CLOCKS, *zeros],
                fall_dt=[edges[1][1], *zeros],
                fall_span=[IDEAL_SPAN_CLOCKS, *zeros],
                pulses=[1, *zeros],
            )
            frames.append(encode_frame(payload))
            seq += 1
    return frames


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


def _bench_setup():
    from theodolite.laser.setup import LaserMapping, Setup

    return Setup().with_changes(
        lasers={"A": LaserMapping(30, 1), "C": LaserMapping(200, -1), "D": LaserMapping(10, 1)}
    )


def _path(n: int) -> np.ndarray:
    s = np.linspace(0, 2 * np.pi, n)
    return np.column_stack([1000 + 300 * np.cos(s), 400 * np.sin(s), 200 * np.sin(2 * s)])


def decode_rates(fixes: int) -> tuple[float, float]:
    """Bytes/s through the frame reader alone, and through track's whole pipeline (reader,
    angles, fix with covariance, NDJSON encoding), best of 3, in 4 KiB chunks as a port
    hands them over."""
    from theodolite.laser.frames import CcpuFrameReader
    from theodolite.laser.pipeline import Pipeline

    setup = _bench_setup()
    stream = b"".join(ideal_ccpu_frames(setup, _path(fixes)))
    chunks = [stream[i : i + 4096] for i in range(0, len(stream), 4096)]
    best_reader = best_pipeline = np.inf
    for _ in range(3):
        reader = CcpuFrameReader()
        t0 = time.perf_counter()
        for chunk in chunks:
            reader.feed(chunk)
        best_reader = min(best_reader, time.perf_counter() - t0)
        pipeline = Pipeline(setup)
        t0 = time.perf_counter()
        for chunk in chunks:
            pipeline.feed(0.0, chunk)
        best_pipeline = min(best_pipeline, time.perf_counter() - t0)
        if reader.stats.captures != 3 * fixes or pipeline.fixes != fixes:
            raise RuntimeError("the decode benchmark lost frames: the figures would be wrong")
    return len(stream) / best_reader, len(stream) / best_pipeline


class _Stamp:
    """An output stream that notes when each NDJSON line is written."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def write(self, line: str) -> None:
        self.times.append(time.perf_counter())

    def flush(self) -> None:
        pass


def track_latency(fixes: int, gap_s: float = 0.005) -> np.ndarray:
    """Seconds from the last byte of a fix's last frame entering a pty to its NDJSON line,
    through track's own reader loop (pyserial on the pty) and pipeline."""
    import os

    from theodolite.laser.pipeline import Pipeline
    from theodolite.laser.reader import PortReader, open_port
    from theodolite.laser.session import TRACK_BAUD

    setup = _bench_setup()
    master, slave = os.openpty()
    port = open_port(os.ttyname(slave), TRACK_BAUD)
    out = _Stamp()
    pipeline = Pipeline(setup, out=out)
    reader = PortReader(port, pipeline, fixes)
    reader.start()
    sent = []
    try:
        for i, point in enumerate(_path(fixes)):
            frames = ideal_ccpu_frames(setup, [point], seq0=4 * i)
            os.write(master, b"".join(frames))
            sent.append(time.perf_counter())
            deadline = time.perf_counter() + 1.0
            while len(out.times) <= i and time.perf_counter() < deadline:
                time.sleep(gap_s / 10)
            time.sleep(gap_s)
    finally:
        reader.stop()
        reader.join(timeout=2.0)
        port.close()
        os.close(master)
        os.close(slave)
    n = min(len(sent), len(out.times))
    if n < fixes:
        raise RuntimeError(f"only {n} of {fixes} fixes came back through the pty")
    return np.array(out.times[:n]) - np.array(sent[:n])


def mc_agreement(samples: int) -> float:
    """Worst |MC/analytic - 1| over a spread of points at sigma 0.1 deg (the target's noise)."""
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


def run(quick: bool = False) -> int:
    """Print the table; quick: smaller runs (a smoke test, not the figures)."""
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
    reader_bps, pipeline_bps = decode_rates(300 if quick else 3000)
    results["decode_x_line_rate_1mbaud"] = reader_bps / BYTES_PER_S_AT_LINE_RATE
    results["pipeline_x_line_rate_1mbaud"] = pipeline_bps / BYTES_PER_S_AT_LINE_RATE
    ratio = results["decode_x_line_rate_1mbaud"]
    print(
        _row(
            "frame decoding vs 1 Mbaud line rate",
            f"{ratio:.1f} x",
            ">= 10 x",
            ratio >= DECODE_TARGET_X,
        )
    )
    ratio = results["pipeline_x_line_rate_1mbaud"]
    print(
        _row("decode + angles + fix + NDJSON vs line rate", f"{ratio:.1f} x", "> 1 x", ratio > 1.0)
    )
    lat = track_latency(50 if quick else 400) * 1e3
    results["track_latency_ms_median"] = float(np.median(lat))
    results["track_latency_ms_p95"] = float(np.percentile(lat, 95))
    print(
        _row(
            "track latency, last byte -> NDJSON (median)",
            f"{np.median(lat):.3f} ms",
            "<= 5 ms",
            np.median(lat) <= LATENCY_TARGET_MS,
        )
    )
    print(_row("track latency (95th percentile)", f"{np.percentile(lat, 95):.3f} ms", "", None))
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
    pose_figures(quick, results)
    print(json.dumps(results))
    sys.stdout.flush()
    return 0


def _pair(pose: dict, eq53: dict) -> str:
    def f(v):
        return "-" if v is None else f"{v:.3f}"

    return f"{f(pose['mean_mm'])}/{f(pose['max_mm'])} ({f(eq53['mean_mm'])}/{f(eq53['max_mm'])})"


def _share(v) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


def _repeatability_rows(label: str, std, enough: bool, ratio_label: str, ratio) -> None:
    """A repeatability row against the thesis's std and its predicted / measured row."""
    from theodolite.dev.bench.laser_pose import THESIS_STD_MM

    within = all(a <= b for a, b in zip(std, THESIS_STD_MM, strict=True))
    print(_row(label, "/".join(f"{v:.3f}" for v in std), "0.185/0.112/0.335", enough and within))
    ratios = "/".join(f"{v:.2f}" for v in ratio)
    print(_row(ratio_label, ratios, "0.80-1.20", all(0.8 <= r <= 1.2 for r in ratio)))


def pose_figures(quick: bool, results: dict) -> None:
    """The pose solver's figures (dev.bench.laser_pose), each with Eq. 5.3's in brackets."""
    from theodolite.dev.bench import laser_pose as lp
    from theodolite.dev.demo.laser import arm_path
    from theodolite.progress import bar

    rng = np.random.default_rng(17)
    print(_row("pose solver (Eq. 5.3 in brackets)", "mean/max mm", "", None))
    if quick:
        print(_row("arm path, CCPU Verilog (27 points)", "skipped (--quick)", "", None))
    else:
        arm = lp.arm_path_verilog(bar("arm path (Verilator)"))
        results["arm_path"] = arm
        ok = arm["pose"]["n"] == arm["points"] and arm["pose"]["mean_mm"] <= 0.10
        ok = ok and arm["pose"]["max_mm"] <= 0.20
        print(
            _row(
                "arm path, CCPU Verilog, noise-free, known R",
                _pair(arm["pose"], arm["eq53"]),
                "<= 0.10/0.20",
                ok,
            )
        )
    scenes = lp.coverage_scenes(20 if quick else 300, rng)
    free = lp.noise_free(scenes, rng, bar("coverage points"))
    results["coverage_noise_free"] = free
    print(
        _row(
            f"{len(scenes)} points in coverage, noise-free, known R",
            _pair(free["pose"], free["eq53"]),
            "<= 0.10/0.20",
            free["pose"]["n"] == len(scenes)
            and free["pose"]["mean_mm"] <= 0.10
            and free["pose"]["max_mm"] <= 0.20,
        )
    )
    sens = lp.orientation_sensitivity(scenes[:100], rng)
    results["orientation_sensitivity"] = sens
    for key, v in sens.items():
        label = f"R off by {key.replace('_deg', '')} deg (no outlier screen)"
        print(_row(label, f"{v['mean_mm']:.3f}/{v['max_mm']:.3f}", "", None))
    obs = []
    typical = lp.typical_hit_sigma_rad()
    for sigma in (typical, np.deg2rad(lp.SIGMA_DEG)):
        for edge in (30.0, 60.0, 100.0):
            o = lp.orientation_observability(
                edge, 20 if quick else 600, rng, sigma, bar(f"{edge:g} mm")
            )
            obs.append(o)
            med = o["orientation_error_deg_median"]
            text = f"{_share(o['observable_share'])}, " + ("-" if med is None else f"{med:.3f} deg")
            label = f"{edge:g} mm, {o['sigma_deg']:.4f} deg/hit: R observable, error"
            print(_row(label, text, "", None))
            within = o["within_3_sigma_share"]
            print(
                _row(
                    f"  within 3 sigma, chi2 ({o['pose_fixes']} fixes, per axis)",
                    f"{_share(within)} ({_share(o['within_3_sigma_per_axis_share'])})",
                    ">= 99 %",
                    None if within is None else within >= 0.99,
                )
            )
            print(_row("  noisy fixes that declined R", str(o["declined"]), "", None))
            est, known = (
                o["position_mean_mm_estimated_orientation"],
                o["position_mean_mm_known_orientation"],
            )
            if est is not None:
                text = f"{est:.3f} ({known:.3f})"
                print(_row("  position mm, estimated R (known R)", text, "", None))
    results["orientation_observability"] = obs
    reps = {}
    fixes = 50 if quick else 400
    rep = lp.repeatability(fixes, rng, typical)
    reps["typical"] = rep
    std, ratio = rep["measured_std_mm"], rep["predicted_over_measured"]
    _repeatability_rows(
        f"thesis geometry, typical {rep['sigma_deg']:.4f} deg/hit, std",
        std,
        True,
        f"  predicted / measured std ({rep['fixes']} fixes)",
        ratio,
    )
    print(_row("  Eq. 5.3 std x/y/z", "/".join(f"{v:.3f}" for v in rep["eq53_std_mm"]), "", None))
    if quick:
        print(_row("thesis geometry, CCPU Verilog, typical noise", "skipped (--quick)", "", None))
    else:
        ver = lp.repeatability_verilog()
        reps["typical_verilog"] = ver
        std, ratio = ver["pose"]["measured_std_mm"], ver["pose"]["predicted_over_measured"]
        _repeatability_rows(
            f"thesis geometry, CCPU Verilog, typical, std ({ver['pose']['fixes']})",
            std,
            ver["pose"]["fixes"] >= 200,
            f"  predicted ({ver['sigma_deg']:.4f} deg/hit) / measured std",
            ratio,
        )
        eq53_std = "/".join(f"{v:.3f}" for v in ver["eq53"]["measured_std_mm"])
        print(_row("  Eq. 5.3 std x/y/z", eq53_std, "", None))
    rep = lp.repeatability(fixes, rng, per_laser_rad=tuple(np.deg2rad(lp.THESIS_ANGLE_STD_DEG)))
    reps["thesis_angle_noise"] = rep
    print(
        _row(
            "thesis geometry, its 0.0205 deg per angle, std",
            "/".join(f"{v:.3f}" for v in rep["measured_std_mm"]),
            "(reported)",
            None,
        )
    )
    for label, key in (
        ("  Eq. 5.3 std x/y/z", "eq53_std_mm"),
        ("  those angle noises propagated", "propagated_std_mm"),
        ("  thesis Eq. 6.1-6.4 (measured 0.185/0.112/0.335)", "thesis_theory_std_mm"),
    ):
        print(_row(label, "/".join(f"{v:.3f}" for v in rep[key]), "", None))
    results["repeatability_thesis_geometry"] = reps
    refl = lp.reflections(scenes, rng)
    results["reflections"] = refl
    print(
        _row(
            f"reflections in 10 % of windows ({refl['reflections']})",
            f"{refl['flagged']} flagged",
            "all",
            refl["flagged"] == refl["reflections"],
        )
    )
    print(
        _row(
            "  largest move of a fix (Eq. 5.3)",
            f"{refl['max_move_sigma']:.2f} ({refl['eq53_max_move_sigma']:.0f}) sigma",
            "<= 3 sigma",
            refl["max_move_sigma"] <= 3.0,
        )
    )
    print(_row("  refused (the only hit of a laser)", str(refl["refused"]), "", None))
    occ = lp.occlusion(scenes[:100], rng)
    results["occlusion"] = occ
    print(
        _row(
            f"one photodiode blocked ({occ['cases']} cases): produced",
            _share(occ["produced_share"]),
            "",
            None,
        )
    )
    print(
        _row(
            "  produced within 3 sigma",
            _share(occ["within_3_sigma_share_of_produced"]),
            "",
            None,
        )
    )
    print(
        _row(
            "  refused with a reason",
            f"{_share(occ['refused_share'])} ({occ['refused_with_reason']})",
            "",
            None,
        )
    )
    at, length = lp.path_function(arm_path(400))
    mot = lp.motion(at, length if not quick else 100.0, 100.0, rng)
    results["motion_100mm_s"] = mot
    print(
        _row(
            "100 mm/s along the arm path: motion-aware",
            _pair(mot["motion"], mot["eq53"]),
            "mean <= 1 mm",
            mot["motion"]["mean_mm"] <= 1.0,
        )
    )
    per_fix = mot["per_fix"]
    print(_row("  per-fix solver", f"{per_fix['mean_mm']:.3f}/{per_fix['max_mm']:.3f}", "", None))
