"""`theodolite laser ...`: the rotating-laser positioning tools (docs/laser-tools.md).

Geometry: triangulate, error. The setup file and its calibration: setup, calibrate-geometry.
Transmitter placement: plan. Live: track (a CCPU's serial port, or --sim: the live virtual
rig's pty) and replay. The simulated CCPU: simulate (the Verilog in Icarus or Verilator). Both
run from the source checkout, through theodolite.dev.rig and theodolite.dev.ccpu_sim.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys

import numpy as np

from theodolite import progress
from theodolite.cli import add_command, positive, seed
from theodolite.dev.ccpu_sim import DEFAULT_CLOCKS_PER_COUNT, SIMULATORS
from theodolite.errors import TheodoliteError
from theodolite.fileio import check_output_path
from theodolite.laser.session import MODES, TRACK_BAUD

DEFAULT_SIGMA_DEG = 0.0205  # the thesis's measured angle std (Section 6.3, Fig. 6-7)
DEFAULT_MC_SAMPLES = 200_000
POSITION = "X,Y,Z in millimetres"  # what --position takes


def register(subparsers) -> None:
    _register_triangulate(subparsers)
    _register_error(subparsers)
    _register_calibrate(subparsers)
    _register_plan(subparsers)
    _register_setup(subparsers)
    _register_track(subparsers)
    _register_replay(subparsers)
    _register_simulate(subparsers)


# -- parsing helpers -------------------------------------------------------------------------


def parse_floats(text: str, count: int, what: str, form: str | None = None) -> np.ndarray:
    """'1,2,3' -> array of count finite floats, or a TheodoliteError naming the option and
    what it takes (`form`, default "N comma-separated numbers")."""
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        values = np.array([])
    if values.size != count or not np.all(np.isfinite(values)):
        raise TheodoliteError(
            f"{what} must be {form or f'{count} comma-separated numbers'}, got {text!r} "
            f"(write negative first values as {what}=-1,2,3)"
        )
    return values


def parse_position(text: str) -> tuple[float, float, float]:
    """--position X,Y,Z (mm)."""
    x, y, z = parse_floats(text, 3, "--position", POSITION).tolist()
    return x, y, z


def parse_sigma(text: str, allow_zero: bool) -> np.ndarray:
    """--sigma-deg: one std for all three angles or S_A,S_C,S_D; returned in radians."""
    count = len(text.split(","))
    if count not in (1, 3):
        raise TheodoliteError(f"--sigma-deg takes one std or three (S_A,S_C,S_D), got {text!r}")
    values = parse_floats(text, count, "--sigma-deg")
    if np.any(values < 0) or (not allow_zero and not np.all(values > 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise TheodoliteError(f"--sigma-deg values must be {bound}, got {text!r}")
    return np.deg2rad(values)


def _fmt_vec(v) -> str:
    return "  ".join(f"{x:12.4f}" for x in v)


def _add_baseline(p, required: bool = True) -> None:
    p.add_argument(
        "--baseline",
        type=float,
        required=required,
        metavar="MM",
        help="distance l between lasers A and C in mm",
    )


# -- triangulate, error ----------------------------------------------------------------------


def _register_triangulate(subparsers) -> None:
    p = add_command(
        subparsers,
        "triangulate",
        help="geometric angles -> x, y, z (mm) with covariance and GDOP",
        description=(
            "Triangulate one receiver position from the three geometric angles in the GUIDE's "
            "laser frame (phi_A, phi_C in (0, 180) deg; phi_D in (-90, 90) deg or a raw sweep "
            "in (270, 360)). With --sigma-deg, first-order propagation through the full Jacobian "
            "gives the 3x3 covariance, per-axis std and GDOP."
        ),
    )
    _add_baseline(p)
    p.add_argument("--angles", required=True, metavar="A,C,D", help="phi_A,phi_C,phi_D in deg")
    p.add_argument(
        "--sigma-deg", metavar="S", help="angle noise std in deg: one value, or S_A,S_C,S_D"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_triangulate)


def cmd_triangulate(args) -> int:
    from theodolite.laser.geometry import triangulate
    from theodolite.laser.uncertainty import propagate

    phi = np.deg2rad(parse_floats(args.angles, 3, "--angles"))
    if args.sigma_deg is None:
        pos = triangulate(*phi, args.baseline)
        result = {"position_mm": pos.tolist(), "std_mm": None, "cov_mm2": None, "gdop": None}
    else:
        sigma = parse_sigma(args.sigma_deg, allow_zero=True)
        result = propagate(*phi, args.baseline, sigma).as_json()
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"position (mm)  x y z: {_fmt_vec(result['position_mm'])}")
    if result["std_mm"] is not None:
        print(f"std (mm)       x y z: {_fmt_vec(result['std_mm'])}")
        print("covariance (mm^2):")
        for row in result["cov_mm2"]:
            print(f"    {_fmt_vec(row)}")
        print(f"GDOP: {result['gdop']:.3f}  (sqrt(trace C) / (sigma * range))")
    return 0


def _register_error(subparsers) -> None:
    p = add_command(
        subparsers,
        "error",
        help="error analysis at a point: analytic std vs Monte-Carlo, sensitivities",
        description=(
            "The thesis's Section 6.3 error analysis for one point, done with the full Jacobian: "
            "per-axis std from first-order propagation next to a Monte-Carlo estimate, and the "
            "sensitivity of each coordinate to each angle (mm per deg)."
        ),
    )
    p.add_argument("--position", required=True, metavar="X,Y,Z", help="point in mm (x > 0)")
    _add_baseline(p)
    p.add_argument(
        "--sigma-deg",
        default=str(DEFAULT_SIGMA_DEG),
        metavar="S",
        help=f"angle noise std in deg, one value or S_A,S_C,S_D (default {DEFAULT_SIGMA_DEG})",
    )
    p.add_argument("--samples", type=int, default=DEFAULT_MC_SAMPLES, help="Monte-Carlo samples")
    p.add_argument("--seed", type=seed, default=1, help="Monte-Carlo RNG seed")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_error)


def cmd_error(args) -> int:
    from theodolite.laser.geometry import forward_angles, jacobian
    from theodolite.laser.uncertainty import monte_carlo, propagate_point

    point = np.array(parse_position(args.position))
    if args.samples < 1000:
        raise TheodoliteError("--samples must be at least 1000 for a meaningful std")
    sigma = parse_sigma(args.sigma_deg, allow_zero=False)
    analytic = propagate_point(point, args.baseline, sigma)
    mc = monte_carlo(point, args.baseline, sigma, args.samples, np.random.default_rng(args.seed))
    angles = forward_angles(point, args.baseline)
    sens = jacobian(*angles, args.baseline) * np.pi / 180.0  # mm per degree
    ratio = mc.std_mm / analytic.std_mm
    if args.json:
        print(
            json.dumps(
                {
                    "position_mm": point.tolist(),
                    "angles_deg": np.rad2deg(angles).tolist(),
                    "sigma_deg": np.rad2deg(sigma).tolist(),
                    "analytic_std_mm": analytic.std_mm.tolist(),
                    "mc_std_mm": mc.std_mm.tolist(),
                    "mc_bias_mm": (mc.mean_mm - point).tolist(),
                    "mc_over_analytic": ratio.tolist(),
                    "samples": mc.samples,
                    "gdop": float(analytic.gdop),
                    "sensitivity_mm_per_deg": sens.tolist(),
                }
            )
        )
        return 0
    a, c, d = np.rad2deg(angles)
    print(
        f"point (mm): {point.tolist()}  baseline {args.baseline:g} mm  sigma {args.sigma_deg} deg"
    )
    print(f"angles (deg): phi_A {a:.4f}  phi_C {c:.4f}  phi_D {d:.4f}")
    print(f"{'axis':>4}  {'analytic std':>13}  {'Monte-Carlo std':>15}  {'MC/analytic':>11}")
    for name, s_a, s_m, r in zip("xyz", analytic.std_mm, mc.std_mm, ratio, strict=True):
        print(f"{name:>4}  {s_a:10.4f} mm  {s_m:12.4f} mm  {r:11.4f}")
    print(f"Monte-Carlo: {mc.samples} samples, seed {args.seed}; GDOP {float(analytic.gdop):.3f}")
    print("sensitivity (mm per deg):  d/d phi_A   d/d phi_C   d/d phi_D")
    for name, row in zip("xyz", sens, strict=True):
        print(f"    {name}  " + "  ".join(f"{v:10.3f}" for v in row))
    return 0


# -- calibrate-geometry ----------------------------------------------------------------------


def _register_calibrate(subparsers) -> None:
    p = add_command(
        subparsers,
        "calibrate-geometry",
        help="fit per-laser zero offsets (and the baseline) from readings at known points",
        description=(
            "Least-squares fit of the per-laser zero offsets, and with --fit-baseline the "
            "baseline, from raw sweep angles read at >= 3 known points (CSV columns "
            "x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg; points are tool positions, the "
            "setup's tool offset is removed). Prints per-point residuals and writes the "
            "updated setup atomically; refuses when the points do not constrain the unknowns."
        ),
    )
    p.add_argument("points", help="CSV of known points and raw angle readings")
    p.add_argument("--setup", required=True, help="setup TOML to start from (directions, tool)")
    p.add_argument("-o", "--output", required=True, help="where to write the calibrated setup")
    p.add_argument("--fit-baseline", action="store_true", help="also estimate the baseline")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_calibrate_geometry)


def cmd_calibrate_geometry(args) -> int:
    from theodolite.laser.calibration import calibrate, load_points
    from theodolite.laser.setup import load_setup, save_setup

    check_output_path(args.output, args.points, args.setup)
    setup = load_setup(args.setup)
    points = load_points(args.points)
    cal = calibrate(points, setup, fit_baseline=args.fit_baseline)
    save_setup(cal.setup, args.output)
    if args.json:
        print(
            json.dumps(
                {
                    "unknowns": list(cal.unknowns),
                    "values": cal.values.tolist(),
                    "std": cal.std.tolist(),
                    "rms_deg": cal.rms_deg,
                    "residual_deg": cal.residual_deg.tolist(),
                    "residual_mm": cal.residual_mm.tolist(),
                    "output": str(args.output),
                }
            )
        )
        return 0
    print(f"{len(points.known_mm)} points from {args.points}; fitted:")
    for name, value, std in zip(cal.unknowns, cal.values, cal.std, strict=True):
        unit = "mm" if name == "baseline" else "deg"
        print(f"  {name:<14} {value:12.5f} {unit}  +- {std:.5f}")
    print(f"angle residual rms {cal.rms_deg:.5f} deg")
    heads = "".join(f"{h:>10}" for h in ("res A deg", "res C deg", "res D deg", "dx mm", "dy mm"))
    print(f"{'line':>5}{heads}{'dz mm':>10}")
    for line, rd, rm in zip(points.lines, cal.residual_deg, cal.residual_mm, strict=True):
        cells = "".join(f"{v:10.5f}" for v in rd) + "".join(f"{v:10.3f}" for v in rm)
        print(f"{line:>5}{cells}")
    print(f"wrote {args.output}")
    return 0


# -- plan ------------------------------------------------------------------------------------


def _register_plan(subparsers) -> None:
    from theodolite.laser.placement import EXACT_MAX_CANDIDATES

    p = add_command(
        subparsers,
        "plan",
        help="transmitter placement: fewest mount points covering the navigation field",
        description=(
            "Thesis Section 3.2.1 as a set cover: each candidate mount point covers the field "
            "points it sees (line of sight past box obstacles, within max range); the fewest "
            "candidates covering every coverable point are found exactly by integer programming "
            f"(scipy milp) up to --exact-max candidates (default {EXACT_MAX_CANDIDATES}), "
            "greedily beyond. The room file format is in docs/laser-tools.md."
        ),
    )
    p.add_argument("room", help="room JSON (theodolite.laser-room/1)")
    p.add_argument("--png", help="write a coverage plot (top and side views)")
    p.add_argument("-o", "--output", help="write the plan as JSON")
    p.add_argument("--exact-max", type=int, default=EXACT_MAX_CANDIDATES, help=argparse.SUPPRESS)
    p.add_argument("--greedy", action="store_true", help="skip the exact solver")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=cmd_plan)


def cmd_plan(args) -> int:
    from theodolite.fileio import atomic_write_text
    from theodolite.laser.placement import coverage, load_room, plot_plan, solve

    check_output_path(args.output, args.room)
    check_output_path(args.png, args.room, args.output)
    room = load_room(args.room)
    cover = coverage(room, progress=progress.bar("line of sight"))
    plan = solve(cover, exact_max=0 if args.greedy else args.exact_max)
    chosen = room.candidates[plan.chosen]
    seen = cover[:, plan.chosen].sum(axis=1)
    result = {
        "format": "theodolite.laser-plan/1",
        "method": plan.method,
        "transmitters": len(plan.chosen),
        "lower_bound": plan.lower_bound,
        "mount_points_mm": chosen.tolist(),
        "candidates": len(room.candidates),
        "field_points": len(room.field),
        "uncoverable_points": len(plan.uncoverable),
        "min_in_view": int(seen.min()),
    }
    if args.output:
        atomic_write_text(args.output, json.dumps(result, indent=2) + "\n")
    if args.png:
        plot_plan(room, cover, plan, args.png)
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"{len(room.field)} field points, {len(room.candidates)} candidate mount points, "
        f"range {room.max_range_mm:g} mm, {len(room.obstacles)} obstacles"
    )
    print(f"{len(plan.chosen)} transmitters by {plan.method} (LP lower bound {plan.lower_bound:g})")
    for p in chosen:
        print(f"  mount at x {p[0]:8.1f}  y {p[1]:8.1f}  z {p[2]:8.1f} mm")
    if len(plan.uncoverable):
        print(f"warning: {len(plan.uncoverable)} field points are seen by no candidate at all")
    for name in ("output", "png"):
        if getattr(args, name):
            print(f"wrote {getattr(args, name)}")
    return 0


# -- setup -----------------------------------------------------------------------------------


def _register_setup(subparsers) -> None:
    p = add_command(
        subparsers,
        "setup",
        help="write a default setup file, or check one and print it",
        description=(
            "With --init, write a setup TOML with defaults (baseline, per-laser zero offset "
            "and direction, counts per revolution, receiver geometry, tool offset, workspace, "
            "angle noise). Without, validate FILE (errors name the line) and print it."
        ),
    )
    p.add_argument("file", help="setup TOML")
    p.add_argument("--init", action="store_true", help="write a new file with defaults")
    p.add_argument("--baseline", type=float, metavar="MM", help="baseline for --init")
    p.set_defaults(handler=cmd_setup)


def cmd_setup(args) -> int:
    from pathlib import Path

    from theodolite.laser.setup import Setup, dump_setup, load_setup, save_setup

    if args.baseline is not None and not args.init:
        raise TheodoliteError("--baseline goes with --init (edit baseline_mm in the file instead)")
    if args.init:
        if Path(args.file).exists():
            raise TheodoliteError(f"{args.file} exists: choose another name or edit it")
        setup = Setup()
        if args.baseline is not None:
            if not 0 < args.baseline < float("inf"):
                raise TheodoliteError("--baseline must be a positive length in mm")
            setup = setup.with_changes(baseline_mm=args.baseline)
        save_setup(setup, args.file)
        print(f"wrote {args.file}; measure the baseline, then run calibrate-geometry")
        return 0
    print(dump_setup(load_setup(args.file)), end="")
    return 0


# -- track, replay ---------------------------------------------------------------------------


def _add_estimator_options(p, default: str | None = "pose") -> None:
    from theodolite.laser.pipeline import ESTIMATORS
    from theodolite.laser.pose import ORIENTATIONS

    p.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default=default,
        help="pose: every photodiode hit in one solve (default); eq53: the thesis's "
        "pulse-width-weighted angles, triangulated; motion: the pose solver over a sliding "
        "window with a constant velocity (also reports velocity)"
        + ("" if default else "; default: the log's own (pose for older logs)"),
    )
    p.add_argument(
        "--orientation",
        choices=ORIENTATIONS,
        default="known",
        help="known: the setup's receiver orientation (default); estimate: solve it too where "
        "the hits determine it (6-DoF), carried across fixes",
    )


def _estimator(args, name: str | None = None):
    from theodolite.laser.pipeline import EstimatorSettings
    from theodolite.laser.pose import PoseSettings

    return EstimatorSettings(
        name or args.estimator, pose=PoseSettings(orientation=args.orientation)
    )


def _add_view_options(p, plot_help: str, png_help: str) -> None:
    p.add_argument("--plot", action="store_true", help=plot_help)
    p.add_argument("--png", help=png_help)


def _register_track(subparsers) -> None:
    p = add_command(
        subparsers,
        "track",
        help="live fixes from a CCPU as NDJSON, with live view, log and TCP feed",
        description=(
            "Read CCPU frames from a serial port (device, pty or pyserial URL), print one "
            "NDJSON line per fix (t, seq, position_mm, std_mm, status, revs_per_fix). --plot "
            "opens a live 3D view, --log keeps the raw bytes and fixes for `replay`, --serve "
            "streams the NDJSON to TCP clients (bare PORT binds to 127.0.0.1). Frame "
            "statistics (CRC errors, resyncs) are printed on stderr at the end. --sim starts "
            "the live virtual rig (the CCPU Verilog under Verilator, its UART on a pty: "
            "`theodolite sim rig`) and tracks it through that pty, as it would an FPGA board."
        ),
    )
    p.add_argument("--port", help="serial port or pyserial URL of the CCPU")
    p.add_argument("--setup", help="setup TOML (not with --sim)")
    p.add_argument(
        "--sim",
        action="store_true",
        help="the live virtual rig (CCPU Verilog under Verilator, about a revolution per wall "
        "second at full scale) instead of --port",
    )
    p.add_argument(
        "--lines",
        type=int,
        default=5126,
        help="with --sim: encoder lines of the simulated transmitter (default 5126; fewer run "
        "faster)",
    )
    p.add_argument(
        "--position",
        default="1000,0,0",
        help="with --sim: receiver centroid X,Y,Z in mm (default 1000,0,0)",
    )
    p.add_argument("--noise", choices=("none", "typical"), default="none", help="with --sim")
    p.add_argument("--baud", type=int, default=TRACK_BAUD, help=f"default {TRACK_BAUD}")
    p.add_argument(
        "--mode",
        choices=MODES,
        default="acquisition",
        help="CCPU mode to command (tracking aims each laser's window at its last pulse)",
    )
    _add_view_options(
        p, "live 3D view (needs a display)", "save the final 3D view with the path trace"
    )
    p.add_argument("--log", help="session log (NDJSON: raw bytes and fixes); never overwritten")
    p.add_argument("--serve", metavar="[HOST:]PORT", help="stream NDJSON fixes over TCP")
    p.add_argument("--fixes", type=int, help="stop after this many fixes")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this many seconds")
    _add_estimator_options(p)
    p.set_defaults(handler=cmd_track)


def _view(setup, args):
    """The LiveView --plot or --png asks for, else None."""
    if not (args.plot or args.png):
        return None
    from theodolite.laser.live_plot import LiveView

    return LiveView(
        setup.workspace_min_mm, setup.workspace_max_mm, setup.baseline_mm, interactive=args.plot
    )


def _finish_view(view, fixes, args, show: bool) -> None:
    """Draw what is left on the queue, save --png, and with `show` keep the window open."""
    if view is None:
        return
    if fixes is not None:
        view.drain(fixes)
    if args.png:
        view.save_png(args.png)
    if show and args.plot:
        view.show()


def _open_pipeline(args, setup, source: str, stack):
    """track's pipeline: NDJSON on stdout, --serve, --log, and a queue for the view."""
    from theodolite.laser.session import Outputs, open_pipeline

    outputs = Outputs(serve=args.serve, log=args.log, view=bool(args.plot or args.png))
    pipeline = open_pipeline(
        setup, outputs, source, stack, out=sys.stdout, estimator=_estimator(args)
    )
    if pipeline.server is not None:
        server = pipeline.server
        host, number = server.address
        print(f"serving fixes on {host}:{number}", file=sys.stderr)
        stack.callback(lambda: print(server.summary(), file=sys.stderr))  # before it closes
    return pipeline


def _stderr(text: str) -> None:
    print(text, file=sys.stderr)


def cmd_track(args) -> int:
    check_output_path(args.log, args.setup)
    check_output_path(args.png, args.setup, args.log)
    if args.sim:
        return _track_sim(args)
    if not args.port or not args.setup:
        raise TheodoliteError("track needs --port P --setup S (or --sim for the simulated CCPU)")
    return _track_port(args, args.port, args.setup)


def _track_port(args, port_url: str, setup_path: str) -> int:
    from theodolite.laser.reader import open_port
    from theodolite.laser.session import SessionSettings, run_session
    from theodolite.laser.setup import load_setup

    setup = load_setup(setup_path)
    settings = SessionSettings(mode=args.mode, max_fixes=args.fixes, duration_s=args.duration)
    view = _view(setup, args)
    with contextlib.ExitStack() as stack:
        port = stack.enter_context(open_port(port_url, args.baud))
        pipeline = _open_pipeline(args, setup, port_url, stack)
        result = run_session(port, pipeline, settings, view=view, on_stats=_stderr)
        print(result.summary, file=sys.stderr)
        if result.command_warning:
            print(result.command_warning, file=sys.stderr)
        if result.error:
            raise TheodoliteError(result.error)
        _finish_view(view, None, args, show=False)
    return 0


def _track_sim(args) -> int:
    """--sim: start the live virtual rig (theodolite.dev.rig) with the receiver at --position
    and run the same session against its pty, with the scene's setup (a perfect calibration):
    the host's own SET_MODE and SET_WINDOW close the loop through the simulated CCPU."""
    from theodolite.dev.rig import RigRequest, VirtualRig

    if args.port or args.setup:
        raise TheodoliteError("--sim brings its own CCPU and setup: drop --port and --setup")
    req = RigRequest(position_mm=parse_position(args.position), noise=args.noise, lines=args.lines)
    print(
        f"starting the virtual rig ({4 * req.lines} counts/rev, Verilator; a new scale is "
        "built first, a minute or more) ...",
        file=sys.stderr,
    )
    with VirtualRig(req) as rig:
        print(f"virtual rig on {rig.port}", file=sys.stderr)
        return _track_port(args, str(rig.port), str(rig.setup_path))


def _register_replay(subparsers) -> None:
    p = add_command(
        subparsers,
        "replay",
        help="re-run a session log through the tracking pipeline",
        description=(
            "Feed a session log's raw bytes through the same decoder, angles and triangulation "
            "as `track` and print the fixes as NDJSON (none with --quiet: only the summary). "
            "Uses the setup kept in the log unless --setup is given (e.g. a calibrated one). "
            "Reads interrupted .partial logs too."
        ),
        quiet_help="no NDJSON on stdout, only the summary on stderr",
    )
    p.add_argument("log", help="session log written by track --log")
    p.add_argument("--setup", help="setup TOML to use instead of the log's")
    _add_view_options(p, "show the 3D view of the session", "save the 3D view with the path trace")
    _add_estimator_options(p, default=None)
    p.set_defaults(handler=cmd_replay)


def cmd_replay(args) -> int:
    import queue

    from theodolite.laser.session_log import replay_log
    from theodolite.laser.setup import load_setup

    check_output_path(args.png, args.log, args.setup)
    setup = load_setup(args.setup) if args.setup else None
    fixes: queue.Queue | None = queue.Queue() if (args.plot or args.png) else None
    pipeline, logged = replay_log(
        args.log,
        setup=setup,
        out=None if args.quiet else sys.stdout,
        view_queue=fixes,
        estimator=_estimator(args) if args.estimator else None,
        orientation=args.orientation,
    )
    print(
        f"replayed: {pipeline.summary()}; the session logged {len(logged)} fixes", file=sys.stderr
    )
    _finish_view(_view(pipeline.setup, args), fixes, args, show=True)
    return 0


# -- simulate --------------------------------------------------------------------------------


def _register_simulate(subparsers) -> None:
    p = add_command(
        subparsers,
        "simulate",
        help="simulate the CCPU (Verilog in Icarus) with a receiver at a position",
        description=(
            "Run the CCPU's Verilog under Icarus with the laser scene model driving its inputs "
            "and the host pipeline (frame decoder, Eq. 5.1/5.3 angles, triangulation) in the "
            "loop; then the UART bytes go through --estimator (the pose solver by default, "
            "with the scene's orientation as a calibrated mount knows it) and it prints the "
            "estimated positions, their error against the receiver's centroid beside Eq. 5.3's, "
            "revolutions per fix and frame/CRC counts. Under Icarus a tracking fix takes about "
            "10 s of wall time; --simulator verilator is about ten times faster after a one-off "
            "build of about a minute, and gives the same bytes."
        ),
    )
    p.add_argument(
        "--position",
        required=True,
        help="receiver centroid X,Y,Z in mm, x > 0 (write --position=X,Y,Z if X is negative)",
    )
    p.add_argument("--baseline", type=float, default=400.0, help="laser A-C distance, mm")
    p.add_argument("--noise", choices=("none", "typical"), default="none")
    p.add_argument("--mode", choices=MODES, default="tracking")
    p.add_argument("--fixes", type=int, default=3, help="fixes to collect in that mode")
    p.add_argument("--seed", type=seed, default=1, help="scene and simulator seed")
    p.add_argument(
        "--clocks-per-count",
        type=positive,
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
    _add_estimator_options(p)
    p.set_defaults(handler=cmd_simulate)


def cmd_simulate(args) -> int:
    from theodolite.dev.ccpu_sim import SimRequest, simulate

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
    _estimate(r, req, _estimator(args))
    keys = ("truth", "estimates", "mean_error_mm", "max_error_mm", "revs_per_fix", "estimator")
    out = {k: r[k] for k in keys}
    out["eq53_mean_error_mm"] = r["eq53_mean_error_mm"]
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
    print(
        f"mean error {r['mean_error_mm']:.3f} mm, max {r['max_error_mm']:.3f} mm "
        f"({r['estimator']}; Eq. 5.3 in the same run: {r['eq53_mean_error_mm']:.3f} mm mean)"
    )
    print(f"revolutions per fix ({args.mode}): " + (f"{rpf:.3f}" if rpf else "n/a (one fix)"))
    print(
        f"frames {r['frames']}, CRC errors {r['crc_errors']}, resyncs {r['stats']['resyncs']}, "
        f"wall {r['wall_s']:.1f} s for {r['revs_simulated']:.1f} simulated revolutions"
    )
    return 0


def _estimate(r: dict, req, estimator) -> None:
    """Replace the bench's Eq. 5.3 estimates with `estimator`'s fixes from the same UART bytes
    (the scene's setup: a calibrated mount that knows the orientation), errors against the
    receiver's reference point; the Eq. 5.3 figures stay beside them."""
    from theodolite.laser.pipeline import fixes_from_chunks
    from theodolite.laser.scene import Scene

    scene = Scene(req.scene_config())
    r["eq53_mean_error_mm"] = r["mean_error_mm"]
    r["estimator"] = estimator.name
    if estimator.name == "eq53":
        return
    chunks = [(t, bytes.fromhex(data)) for t, data in r["rx"]]
    fixes = [f for f in fixes_from_chunks(scene.setup(), chunks, estimator) if f["position_mm"]]
    fixes = fixes[-len(r["estimates"]) :] if r["estimates"] else []
    truth = scene.reference_point_mm()
    errors = [float(np.linalg.norm(np.asarray(f["position_mm"]) - truth)) for f in fixes]
    r["truth"] = truth.tolist()
    r["estimates"] = [f["position_mm"] for f in fixes]
    r["mean_error_mm"] = float(np.mean(errors)) if errors else None
    r["max_error_mm"] = float(np.max(errors)) if errors else None
