"""The demo's order of work, its options and its summary (demo-out/summary.md, .json)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from theodolite.bearing.plans import Plan
from theodolite.bearing.weights import Weights
from theodolite.cli import seed
from theodolite.dev.demo import bearing, laser
from theodolite.dev.demo.steps import Steps
from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_text, check_output_dir

DEFAULT_OUT = Path("demo-out")
BEARING_STEPS = (
    "build firmware and virtual board",
    "start the virtual Mona board",
    "collect the paper's plan over the serial protocol",
    "calibrate: GA and lsq, eta and eta-lambda",
    "upload the chosen weights, reset, verify",
    "on-board bearings on the held-out plan",
    "range plan: correction fitted, uploaded, on-board range and corrected bearing",
    "bearing tables and plots",
)
LASER_STEPS = ("CCPU Verilog along the arm path", "CCPU tracking: revolutions per fix")
LASER_CHECK_STEP = "Icarus cross-check: the same UART bytes"
LASER_SETUP_STEPS = ("build the CCPU simulator", "start the runs beside the path")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")
    p.add_argument(
        "--quick",
        action="store_true",
        help="a small version (few samples, short GA, 3 laser points) for tests",
    )
    p.add_argument("--no-laser", action="store_true", help="skip the CCPU steps")
    p.add_argument("--no-bearing", action="store_true", help="skip the Mona steps")
    p.add_argument("--robot-seed", type=seed, default=1, help="the simulated robot")
    p.add_argument(
        "--heterogeneity", type=float, default=1.0, help="robot spread (1: the paper's scale)"
    )
    p.add_argument(
        "--laser-points", type=int, default=laser.PATH_POINTS, help="points on the arm path"
    )
    p.add_argument(
        "--jobs", type=int, default=2, help="CCPU simulations run at once (one per core)"
    )


def configs(args) -> tuple[bearing.BearingConfig, laser.LaserConfig]:
    if args.heterogeneity < 0:
        raise TheodoliteError("--heterogeneity must be >= 0")
    if args.laser_points < 1:
        raise TheodoliteError("--laser-points must be at least 1")
    if args.jobs < 1:
        raise TheodoliteError("--jobs must be at least 1")
    bcfg = bearing.BearingConfig(robot_seed=args.robot_seed, heterogeneity=args.heterogeneity)
    lcfg = laser.LaserConfig(points=args.laser_points, jobs=args.jobs)
    if args.quick:
        bcfg.plan = Plan("quick", (-30.0, 0.0, 30.0), (5.0, 10.0, 15.0, 20.0), 2, "quick plan")
        bcfg.heldout = Plan("quick held-out", (-30.0, 0.0, 30.0), (7.5, 17.5), 1, "quick")
        bcfg.range_plan = Plan(
            "quick range",
            tuple(-30.0 + 7.5 * i for i in range(9)),  # every bearing node of the correction
            (5.0, 8.0, 11.0, 14.0, 17.0, 20.0),
            2,  # 12 readings per node: the fit judges a node on at least 10
            "quick range plan",
        )
        bcfg.range_heldout = Plan("quick between", (-22.5, 7.5), (6.5, 12.5), 1, "quick")
        bcfg.sets, bcfg.ga_repeats, bcfg.ga_generations, bcfg.ga_population = 2, 3, 5, 10
        bcfg.lsq_starts = 2
        lcfg.points = min(lcfg.points, 3)
        lcfg.tracking_fixes = 2
        # a scaled-down revolution in Icarus alone: no Verilator build in the quick version
        lcfg.lines, lcfg.tracking_lines, lcfg.clocks_per_count = 256, 1024, 8
        lcfg.simulator, lcfg.check_simulator = "icarus", None
    return bcfg, lcfg


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m theodolite.dev.demo",
        description="The whole mission on the simulators (make demo); outputs in --out.",
    )
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        return run(args)
    except TheodoliteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


def run(args) -> int:
    bcfg, lcfg = configs(args)
    out: Path = args.out
    check_output_dir(out)
    (out / "bearing").mkdir(parents=True, exist_ok=True)
    (out / "laser").mkdir(parents=True, exist_ok=True)
    laser_steps = LASER_STEPS + ((LASER_CHECK_STEP,) if lcfg.check_simulator else ())
    names = (() if args.no_bearing else BEARING_STEPS) + (() if args.no_laser else laser_steps)
    steps = Steps(len(names) + (0 if args.no_laser else len(LASER_SETUP_STEPS)))
    headline: dict = {}
    start = time.perf_counter()
    if not args.no_bearing:
        _bearing(steps, bcfg, out / "bearing", headline)
    if not args.no_laser:
        _laser(steps, lcfg, out / "laser", headline)
    wall = time.perf_counter() - start
    summary = _summary(steps, out, headline, wall, args)
    steps.log("")
    print(summary)
    # The main job: the bearing pipeline (collect, calibrate, upload, measure) and the CCPU
    # path. A plot or table failing is reported but is not the main job failing.
    main_steps = [n for n in names if "tables" not in n]
    return 0 if all(steps.ok(n) for n in main_steps) else 1


def _bearing(steps: Steps, cfg: bearing.BearingConfig, out: Path, headline: dict) -> None:
    s = BEARING_STEPS
    built = steps.run(s[0], bearing.build_firmware)
    if built:
        steps.log(f"  {built}")
    session = bearing.BoardSession(cfg, out, steps.log)
    try:
        info = steps.run(s[1], session.start, needs=(s[0],))
        if info:
            steps.log(f"  {info}")
        data = steps.run(s[2], session.collect, needs=(s[1],))
        if data is not None:
            headline["collected_samples"] = data.size
        fits = steps.run(s[3], lambda: bearing.calibrate(cfg, data, out, steps.log), needs=(s[2],))
        chosen = bearing.choose(fits) if fits else None

        def upload():
            r = session.upload_reset_verify(fits[chosen]["weights"])
            steps.log(
                f"  {chosen} weights in EEPROM {r['slot']} sequence {r['seq']}; after reset "
                "the board reports the same slot, sequence and weights"
            )
            return r

        persisted = steps.run(s[4], upload, needs=(s[3],))
        if persisted:
            headline["chosen_weights"] = chosen
            headline["persisted_after_reset"] = True

        def measure():
            sets = [("uncalibrated", Weights.defaults())]
            sets += [(n, fits[n]["weights"]) for n in fits if not n.startswith("_") and n != chosen]
            sets.append((chosen, fits[chosen]["weights"]))  # last: it stays in EEPROM
            return {name: session.measure_heldout(w, name) for name, w in sets}

        results = steps.run(s[5], measure, needs=(s[4],))
        ranged = steps.run(s[6], lambda: session.range_step(steps.log), needs=(s[1],))
    finally:
        session.close()
    if results:
        order = ["uncalibrated"] + [n for n in fits if not n.startswith("_")]
        results = {n: results[n] for n in order}
        headline["heldout_rms_deg"] = {n: ev.rms for n, (ev, _) in results.items()}
        headline["host_vs_board_max_deg"] = max(
            e["host_vs_board_max_deg"] for _, e in results.values()
        )

    def tables():
        steps.log(bearing.heldout_tables(cfg, results, fits, out))
        for path in bearing.plots(results, fits, out):
            steps.log(f"  plot {path}")
        if ranged:
            text, figures = bearing.range_tables(cfg, ranged, out)
            headline.update(figures)
            steps.log(text)
            for path in bearing.range_plots(ranged, out):
                steps.log(f"  plot {path}")

    steps.run(s[7], tables, needs=(s[5],))


def _laser(steps: Steps, cfg: laser.LaserConfig, out: Path, headline: dict) -> None:
    from concurrent.futures import ProcessPoolExecutor

    s = LASER_STEPS
    logs = out / "simulator-logs"
    logs.mkdir(parents=True, exist_ok=True)
    headline["laser_scale"] = cfg.scale
    lines = cfg.tracking_lines or cfg.lines
    headline["tracking_scale"] = f"{4 * lines} counts/rev x {cfg.clocks_per_count} clocks"
    headline["laser_simulator"] = cfg.simulator
    built = steps.run(LASER_SETUP_STEPS[0], lambda: laser.build(cfg, logs))
    if built:
        steps.log(f"  {built}")
    with ProcessPoolExecutor(max_workers=cfg.jobs) as pool:
        side = steps.run(
            LASER_SETUP_STEPS[1],
            lambda: laser.start_side_runs(cfg, pool, logs),
            needs=(LASER_SETUP_STEPS[0],),
        )

        def path():
            result = laser.run_path(cfg, steps.log, pool, logs)
            steps.log(laser.path_table(cfg, result, out))
            laser.path_plot(result, out / "arm_path_3d.png", cfg.baseline_mm)
            steps.log(f"  plot {out / 'arm_path_3d.png'}")
            return result

        result = steps.run(s[0], path, needs=(LASER_SETUP_STEPS[0],))
        if result:
            headline["laser_fixes"] = f"{result['fixes']} of {cfg.points}"
            headline["laser_mean_error_mm"] = result["mean_error_mm"]
            headline["laser_max_error_mm"] = result["max_error_mm"]
            headline["laser_ccpu_mean_error_mm"] = result["ccpu_mean_error_mm"]
            headline["laser_eq53_mean_error_mm"] = result["eq53_mean_error_mm"]
            headline["laser_eq53_max_error_mm"] = result["eq53_max_error_mm"]

        def tracking():
            r = laser.tracking_result(side["tracking"], cfg)
            atomic_write_text(out / "tracking.json", json.dumps(r, indent=2) + "\n")
            if r["revs_per_fix"] is None:
                raise bearing.DemoError(
                    f"fewer than two tracking fixes came back: {r['fix_modes']}"
                )
            steps.log(f"  revolutions per fix in tracking: {r['revs_per_fix']:.3f} (target <= 1.2)")
            return r

        r = steps.run(s[1], tracking, needs=(LASER_SETUP_STEPS[1],))
        if r:
            headline["revs_per_fix_tracking"] = r["revs_per_fix"]

        def check():
            c = laser.check_result(side["check"], cfg, result)
            atomic_write_text(out / "cross_check.json", json.dumps(c, indent=2) + "\n")
            walls = ", ".join(f"{k} {v:.1f} s" for k, v in c["wall_s"].items())
            steps.log(f"  point 1: {c['bytes']} UART bytes, identical; wall {walls}")
            return c

        if cfg.check_simulator:
            c = steps.run(LASER_CHECK_STEP, check, needs=(LASER_SETUP_STEPS[1], s[0]))
            if c:
                headline["cross_check"] = c


def _summary(steps: Steps, out: Path, headline: dict, wall: float, args) -> str:
    lines = ["## theodolite demo summary", ""]
    if args.quick:
        lines += ["**Quick version** (--quick): small plans and a short GA, not the paper's.", ""]
    lines += ["| step | result | time (s) | note |", "|---|---|---|---|"]
    for r in steps.records:
        lines.append(f"| {r.name} | {r.status} | {r.seconds:.1f} | {r.detail} |")
    lines += ["", f"Total {wall:.0f} s. Outputs under `{out}`:", ""]
    if not args.no_bearing:
        lines.append(
            "- `bearing/`: dataset_paper.csv, weights_*.json, calibration.md, tables_4_6_10.md, "
            "table_9.md (+ .json), error_vs_distance_*.png, error_spread_*.png, fitness_*.png, "
            "weights_*.png, eeprom.bin (the board's EEPROM)"
        )
    if not args.no_laser:
        lines.append(
            "- `laser/`: arm_path.md/.json, arm_path_3d.png, tracking.json, cross_check.json, "
            "simulator-logs/"
        )
    lines += ["", "Headline figures:", ""]
    rms = headline.get("heldout_rms_deg", {})
    if rms:
        lines.append(
            "- held-out RMS on board (deg): "
            + ", ".join(f"{n} {v:.2f}" for n, v in rms.items())
            + " (paper: 18.1 uncalibrated, 9.05 eta, 2.8 eta-lambda, on its training data)"
        )
        lines.append(
            f"- chosen weights: {headline.get('chosen_weights')}, persisted across reset; "
            f"host kernel = board within {headline['host_vs_board_max_deg']:.4f} deg"
        )
    if headline.get("corrected_ratio") is not None:
        rel = headline["range_rel_rms"]
        lines.append(
            f"- range-aware correction on board, angles and distances between the trained ones:"
            f" bearing RMS {headline['corrected_heldout_rms_deg']:.2f} deg against eta-lambda "
            f"{headline['eta_lambda_heldout_rms_deg']:.2f} ({headline['corrected_ratio']:.2f}x);"
            f" range relative RMS {'-' if rel is None else f'{rel:.1%}'} on unflagged readings"
            f" ({headline['range_flagged_share']:.0%} flagged nearer/farther than, or no range"
            " in an unresolved sector)"
        )
    if headline.get("laser_mean_error_mm") is not None:
        lines.append(
            f"- arm path: {headline['laser_fixes']} fixes, pose solver error mean "
            f"{headline['laser_mean_error_mm']:.3f} mm, max {headline['laser_max_error_mm']:.3f} "
            f"mm (target <= 0.10 / 0.20); Eq. 5.3 from the same bytes: mean "
            f"{headline['laser_eq53_mean_error_mm']:.2f} mm, max "
            f"{headline['laser_eq53_max_error_mm']:.2f} mm (CCPU alone vs ideal Eq. 5.3: "
            f"{headline['laser_ccpu_mean_error_mm']:.2f} mm mean; the rest is the tetrahedral "
            "receiver's own Eq. 5.3 bias, docs/laser-scene-model.md)."
            f" Simulated in {headline['laser_simulator']} at {headline['laser_scale']}"
        )
    if headline.get("revs_per_fix_tracking") is not None:
        lines.append(
            f"- revolutions per fix in tracking: {headline['revs_per_fix_tracking']:.3f} "
            f"at {headline['tracking_scale']} (target <= 1.2; thesis machine about 4.5)"
        )
    check = headline.get("cross_check")
    if check:
        lines.append(
            f"- {' and '.join(check['simulators'])} sent the same {check['bytes']} UART bytes "
            "at the same simulated times at point 1"
        )
    failed = [r for r in steps.records if r.status != "ok"]
    if failed:
        lines += ["", "**Not everything ran:**", ""]
        lines += [f"- {r.name}: {r.status}: {r.detail}" for r in failed]
    text = "\n".join(lines) + "\n"
    atomic_write_text(out / "summary.md", text)
    data = {
        "steps": [vars(r) for r in steps.records],
        "headline": headline,
        "wall_s": wall,
        "quick": bool(args.quick),
    }
    atomic_write_text(out / "summary.json", json.dumps(data, indent=2, default=str) + "\n")
    return text
