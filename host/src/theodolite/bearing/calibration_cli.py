"""`theodolite bearing simulate-dataset | calibrate | evaluate | layout`.

Design: docs/bearing-calibration.md; the scene model behind simulate-dataset:
docs/ir-scene-model.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing import ga, model, optimize, plans
from theodolite.bearing.layout import fmt_deg, relayout
from theodolite.bearing.report import Progress, mean_error_table, rms_cell_table
from theodolite.bearing.scene import Robot
from theodolite.bearing.weights import FRONT_SENSORS, Weights, load_weights, save_weights
from theodolite.errors import TheodoliteError

GROUP = "bearing"
AGREEMENT_LIMIT_DEG = 0.02  # float model vs firmware kernel, on the dataset
FORMATTER = argparse.ArgumentDefaultsHelpFormatter


def register(subparsers) -> None:
    _register_simulate(subparsers)
    _register_collect(subparsers)
    _register_calibrate(subparsers)
    _register_evaluate(subparsers)
    _register_layout(subparsers)


# -- simulate-dataset ------------------------------------------------------------------------


def _register_simulate(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate-dataset",
        help="measure a plan on a simulated heterogeneous robot (IR scene model) into a CSV",
        description="Place a simulated neighbour at every point of a plan and record the 8 "
        "ambient-corrected intensities as READ_RAW would (docs/ir-scene-model.md). The same "
        "robot seed and noise seed give the same file.",
        formatter_class=FORMATTER,
    )
    p.add_argument(
        "--robot-seed", type=int, required=True, help="which robot (same seed, same robot)"
    )
    p.add_argument("--plan", choices=sorted(plans.PLANS), default="paper", help="measurement plan")
    p.add_argument("--heterogeneity", type=float, default=1.0, help="0 = ideal board, 1 = typical")
    p.add_argument(
        "--samples", type=int, default=8, help="READ_RAW measurement sets averaged per row"
    )
    p.add_argument(
        "--ambient-mv", type=float, default=0.0, help="constant ambient IR at every sensor"
    )
    p.add_argument(
        "--noise-seed", type=int, default=None, help="noise stream (default: the robot seed)"
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="CSV file to write")
    p.set_defaults(handler=cmd_simulate)


def cmd_simulate(args) -> int:
    if args.heterogeneity < 0:
        raise TheodoliteError("--heterogeneity must be >= 0")
    if not 1 <= args.samples <= 16:
        raise TheodoliteError("--samples must be 1..16 (READ_RAW sets)")
    plan = plans.get_plan(args.plan)
    robot = Robot.from_seed(args.robot_seed, args.heterogeneity)
    noise_seed = args.robot_seed if args.noise_seed is None else args.noise_seed
    rng = np.random.default_rng([0x4E4F4953, noise_seed])  # "NOIS", seed
    data = ds_mod.simulate(robot, plan, args.samples, args.ambient_mv, rng)
    comments = (
        f"theodolite simulate-dataset robot_seed={args.robot_seed}"
        f" heterogeneity={args.heterogeneity:g} plan={plan.name} samples={args.samples}"
        f" ambient_mv={args.ambient_mv:g} noise_seed={noise_seed}",
    )
    ds_mod.write_csv(args.output, data, comments)
    print(f"wrote {args.output}: {data.size} rows ({plan.description})")
    return 0


# -- collect ---------------------------------------------------------------------------------


def _register_collect(subparsers) -> None:
    p = subparsers.add_parser(
        "collect",
        help="guided collection of a dataset from a robot, or from the virtual board (--sim)",
        description="Walk through a plan: for every (angle, distance) cell ask you to place the "
        "neighbour (with --sim the virtual board moves its simulated neighbour itself), discard "
        "one READ_RAW taken across the move, then read the 8 ambient-corrected intensities "
        "with READ_RAW once per repeat. The file is "
        "saved after every cell; running the same command again resumes an interrupted file.",
        formatter_class=FORMATTER,
    )
    p.add_argument("--port", help="serial port of the robot (e.g. /dev/ttyACM0)")
    p.add_argument("--sim", action="store_true", help="start the virtual board and use it")
    p.add_argument("--robot-seed", type=int, default=0, help="--sim: which simulated robot")
    p.add_argument("--heterogeneity", type=float, default=1.0, help="--sim: robot spread")
    p.add_argument("--plan", choices=sorted(plans.PLANS), default="paper", help="measurement plan")
    p.add_argument("--sets", type=int, default=8, help="READ_RAW measurement sets per sample")
    p.add_argument("-o", "--output", type=Path, required=True, help="CSV file to write or resume")
    p.set_defaults(handler=cmd_collect)


def _prompt(angle: float, distance: float) -> None:
    sys.stderr.write(f"\nplace the neighbour at {angle:g} deg, {distance:g} cm, then press Enter ")
    sys.stderr.flush()
    if not sys.stdin.readline():
        raise TheodoliteError("no answer on stdin: stopped; run the same command to resume")


def cmd_collect(args) -> int:
    from contextlib import ExitStack

    from theodolite.bearing.client import MonaClient

    if args.sim == bool(args.port):
        raise TheodoliteError("give either --port PORT (a robot) or --sim (the virtual board)")
    if not 1 <= args.sets <= 16:
        raise TheodoliteError("--sets must be 1..16 (READ_RAW)")
    plan = plans.get_plan(args.plan)
    source = f"sim robot_seed={args.robot_seed} heterogeneity={args.heterogeneity:g}"
    comments = (
        f"theodolite bearing collect plan={plan.name} sets={args.sets} "
        f"source={source if args.sim else args.port}",
    )
    if args.output.exists():
        print(f"resuming {args.output}")
    with ExitStack() as stack:
        if args.sim:
            from theodolite.sim.board import VirtualBoard

            board = stack.enter_context(
                VirtualBoard(robot_seed=args.robot_seed, heterogeneity=args.heterogeneity)
            )
            port, place = board.port, board.set_neighbour
        else:
            port, place = args.port, _prompt
        client = stack.enter_context(MonaClient.open(port))
        client.handshake()

        def place_and_settle(angle: float, distance: float) -> None:
            place(angle, distance)
            client.read_raw(args.sets)  # may still hold samples from before the move

        data = ds_mod.collect(
            plan,
            args.output,
            place_and_settle,
            lambda: client.read_raw(args.sets),
            Progress("collect"),
            comments,
        )
    print(f"{args.output}: {data.size} of {plan.size} samples ({plan.description})")
    return 0


# -- calibrate -------------------------------------------------------------------------------


def _register_calibrate(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="fit eta (Eq. 2) or eta and lambda (Eq. 3) to a dataset and write weights.json",
        description="Fit the front-window weights to a dataset. ga is the paper's genetic "
        "algorithm with its Table 2 settings and 100 repetitions; lsq is a linear solve "
        "followed by bounded least squares on the angular error (multi-start for eta-lambda); "
        "de is scipy's differential evolution. Reports J and RMS before and after (scored "
        "with the firmware kernel when its host library is built), the per-angle mean errors "
        "(Tables 4, 6, 10) and, with --holdout, the RMS on held-out (angle, distance) cells.",
        formatter_class=FORMATTER,
    )
    p.add_argument("data", type=Path, help="dataset CSV (simulate-dataset or collect)")
    p.add_argument(
        "--mode", choices=sorted(model.MODES), default="eta", help="which weights to fit"
    )
    p.add_argument(
        "--optimizer",
        choices=("ga", "lsq", "de"),
        default="lsq",
        help="ga: the paper's; lsq: linear start + least squares; de: differential evolution",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="all randomness (GA, DE, lsq starts, holdout)"
    )
    p.add_argument("--repeats", type=int, default=100, help="GA: independent repetitions")
    p.add_argument("--generations", type=int, default=50, help="GA: generations")
    p.add_argument("--population", type=int, default=100, help="GA: population size (even)")
    p.add_argument(
        "--starts", type=int, default=optimize.LSQ_STARTS, help="lsq eta-lambda: random starts"
    )
    p.add_argument(
        "--holdout", type=float, default=None, metavar="F", help="hold out this share of cells"
    )
    p.add_argument(
        "--plots", type=Path, default=None, metavar="DIR", help="write the figures here (PNG)"
    )
    p.add_argument("--robot-id", type=int, default=0, help="robot id stored with the weights")
    p.add_argument(
        "--engine",
        choices=ev_mod.ENGINES,
        default="auto",
        help="scoring engine (auto: kernel if built)",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="weights JSON to write")
    p.set_defaults(handler=cmd_calibrate)


def fit(mode: str, optimizer: str, train: ds_mod.Dataset, args, progress=None):
    """Run one optimiser; returns (params, GAResult or None, seconds)."""
    k = model.MODES[mode]
    start = time.perf_counter()
    if optimizer == "ga":
        try:
            config = ga.GAConfig(
                population=args.population, generations=args.generations, repetitions=args.repeats
            )
        except ValueError as exc:
            raise TheodoliteError(f"GA settings: {exc}") from None
        objective = model.Objective(train.angle_deg, train.intensities, mode)
        result = ga.run(objective, k, config, args.seed, progress)
        return result.best_params, result, time.perf_counter() - start
    if optimizer == "lsq":
        fit_result = optimize.fit_lsq(
            train.angle_deg, train.intensities, mode, args.seed, args.starts
        )
    else:
        fit_result = optimize.fit_de(train.angle_deg, train.intensities, mode, args.seed, progress)
    return fit_result.params, None, time.perf_counter() - start


def weights_from_params(params, mode: str, robot_id: int = 0) -> Weights:
    eta, lam = model.split_params(params, mode)
    return Weights(model.full_weights(eta), model.full_weights(lam), "front", robot_id)


def _before_after(label: str, before, after) -> str:
    return (
        f"{label:9} J {before.j:10.3f} -> {after.j:10.3f} deg^2"
        f"   RMS {before.rms:7.3f} -> {after.rms:7.3f} deg"
    )


def _check_plots_dir(path: Path | None) -> None:
    if path is not None and path.exists() and not path.is_dir():
        raise TheodoliteError(f"--plots {path} exists and is not a directory")


def cmd_calibrate(args) -> int:
    data = ds_mod.read_csv(args.data)
    _check_plots_dir(args.plots)
    engine = ev_mod.resolve_engine(args.engine)
    mask = (
        ds_mod.holdout_mask(data, args.holdout, args.seed)
        if args.holdout is not None
        else np.zeros(data.size, dtype=bool)
    )
    train, held = data.subset(~mask), data.subset(mask)
    split = f", held out {held.size} rows in whole cells" if held.size else ""
    print(f"dataset {args.data}: M = {data.size}, training on {train.size}{split}")
    progress = Progress(f"{args.optimizer} {args.mode}") if args.optimizer != "lsq" else None
    params, ga_result, seconds = fit(args.mode, args.optimizer, train, args, progress)
    weights = weights_from_params(params, args.mode, args.robot_id)
    what = "defaults"
    if args.optimizer == "ga":
        what = f"{args.repeats} repetitions x {args.generations} generations"
        what += f" x population {args.population}"
    print(
        f"optimizer {args.optimizer} ({what}), mode {args.mode}, seed {args.seed}: {seconds:.3f} s"
    )
    if engine == "kernel":
        agree = ev_mod.agreement_deg(data, weights)
        verdict = (
            "ok" if agree <= AGREEMENT_LIMIT_DEG else f"ABOVE the {AGREEMENT_LIMIT_DEG} deg limit"
        )
        print(f"scored with the firmware kernel; float model within {agree:.4f} deg ({verdict})")
    else:
        print(
            "scored with the float model (firmware kernel not built: make -C firmware-avr host-lib)"
        )
    before, after = ev_mod.evaluate(train, None, engine), ev_mod.evaluate(train, weights, engine)
    print(_before_after("training", before, after))
    holdout_rms = None
    if held.size:
        hb, ha = ev_mod.evaluate(held, None, engine), ev_mod.evaluate(held, weights, engine)
        holdout_rms = ha.rms
        print(_before_after("held-out", hb, ha))
    print(f"eta    {' '.join(f'{v:.4f}' for v in weights.eta)}")
    print(f"lambda {' '.join(f'{v:.4f}' for v in weights.lam)}")
    print()
    print(
        mean_error_table(
            [("Eq. 1 (uncalibrated)", before), (f"{args.mode} {args.optimizer}", after)]
        )
    )
    if held.size:
        labelled = [("held-out Eq. 1", hb), (f"held-out {args.mode}", ha)]
        print()
        print(rms_cell_table(labelled, "angle"))
        print()
        print(rms_cell_table(labelled, "distance"))
    save_weights(
        args.output,
        weights,
        mode=args.mode,
        optimizer=args.optimizer,
        seed=args.seed,
        dataset_sha256=data.sha256,
        fitness={"J_deg2": after.j, "rms_deg": after.rms, "holdout_rms_deg": holdout_rms},
        scored_with=engine,
    )
    print(f"\nwrote {args.output}")
    if args.plots is not None:
        for path in _plots(args, data, weights, engine, ga_result):
            print(f"plot {path}")
    return 0


def _plots(args, data, weights, engine, ga_result) -> list[Path]:
    from theodolite.bearing import plots

    out = args.plots
    out.mkdir(parents=True, exist_ok=True)
    tag = args.mode.replace("-", "_")
    before, after = ev_mod.evaluate(data, None, engine), ev_mod.evaluate(data, weights, engine)
    label = "eta" if args.mode == "eta" else "eta and lambda"
    paths = [
        plots.error_vs_distance(
            before, "Eq. 1, uncalibrated (Fig. 7)", out / "error_vs_distance_uncalibrated.png"
        ),
        plots.error_spread(
            before, "Eq. 1, uncalibrated (Fig. 8)", out / "error_spread_uncalibrated.png"
        ),
        plots.error_vs_distance(
            after,
            f"after optimising {label} with {args.optimizer} (Figs. 12, 17)",
            out / f"error_vs_distance_{tag}.png",
        ),
        plots.error_spread(
            after, f"after optimising {label} (Figs. 13, 18)", out / f"error_spread_{tag}.png"
        ),
    ]
    if ga_result is not None:
        sensors = [f"IR{i + 1}" for i in FRONT_SENSORS]
        names = [f"eta{k + 1}\n{ir}" for k, ir in enumerate(sensors)]
        if args.mode != "eta":
            names += [f"lambda{k + 1}\n{ir}" for k, ir in enumerate(sensors)]
        paths.append(
            plots.fitness_history(
                ga_result.history, f"GA fitness, {label} (Figs. 10, 15)", out / f"fitness_{tag}.png"
            )
        )
        paths.append(
            plots.weight_distributions(
                ga_result.rep_params,
                names,
                f"weights over {len(ga_result.rep_params)} repetitions (Figs. 9, 14)",
                out / f"weights_{tag}.png",
            )
        )
    else:
        print(
            "fitness and weight-distribution figures (Figs. 9, 10, 14, 15) need --optimizer ga",
            file=sys.stderr,
        )
    return paths


# -- evaluate --------------------------------------------------------------------------------


def _register_evaluate(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="bearing errors of weights (or Eq. 1) on a dataset",
        description="Score weights on a dataset: J (Eq. 4), RMS = sqrt(J), the average error "
        "per angle (Tables 4, 6, 10), the maximum error and the RMS per distance. Without "
        "--weights it evaluates Eq. 1 (all weights 1, front window).",
        formatter_class=FORMATTER,
    )
    p.add_argument("data", type=Path, help="dataset CSV")
    p.add_argument("--weights", type=Path, default=None, help="weights JSON (default: Eq. 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--engine", choices=ev_mod.ENGINES, default="auto", help="auto: kernel if built")
    p.set_defaults(handler=cmd_evaluate)


def cmd_evaluate(args) -> int:
    data = ds_mod.read_csv(args.data)
    weights = load_weights(args.weights)[0] if args.weights else None
    ev = ev_mod.evaluate(data, weights, args.engine)
    if args.json:
        print(json.dumps(ev.to_json()))
        return 0
    label = str(args.weights) if args.weights else "Eq. 1 (uncalibrated)"
    print(f"dataset {args.data}: M = {ev.m}, engine {ev.engine}")
    worst = ev.to_json()["max_abs_error_deg"]
    print(f"J {ev.j:.3f} deg^2, RMS {ev.rms:.3f} deg, max |e| {worst:.3f} deg")
    if not ev.valid.all():
        print(f"{int((~ev.valid).sum())} samples had no neighbour signal (counted as 0 deg)")
    print()
    print(mean_error_table([(label, ev)]))
    print()
    print(rms_cell_table([(label, ev)], "distance"))
    return 0


# -- layout ----------------------------------------------------------------------------------


def _register_layout(subparsers) -> None:
    p = subparsers.add_parser(
        "layout",
        help="the sensor re-layout implied by lambda weights (Eq. 6-7, Table 9)",
        description="For each sensor of the front window: psi_new = lambda psi (Eq. 6) and "
        "the displacement alpha = |psi_new - psi| (Eq. 7), as the paper's Table 9.",
        formatter_class=FORMATTER,
    )
    p.add_argument("weights", type=Path, help="weights JSON")
    p.add_argument("--all", action="store_true", help="all 8 sensors, not just the front window")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG", help="draw it (Fig. 16)")
    p.set_defaults(handler=cmd_layout)


def cmd_layout(args) -> int:
    weights, _ = load_weights(args.weights)
    sensors = range(8) if args.all else FRONT_SENSORS
    print(
        f"{'sensor':6}  {'psi (deg)':>9}  {'lambda':>7}  {'psi_new (deg)':>13}  {'alpha (deg)':>11}"
    )
    moves = relayout(weights, sensors)
    for m in moves:
        psi, new, alpha = fmt_deg(m.psi_deg), fmt_deg(m.psi_new_deg), fmt_deg(m.alpha_deg)
        print(f"IR{m.sensor + 1:<4}  {psi:>9}  {m.lam:7.4f}  {new:>13}  {alpha:>11}")
    if args.plot is not None:
        from theodolite.bearing import plots

        print(
            f"plot {plots.sensor_layout(moves, f'sensor layout of {args.weights.name}', args.plot)}"
        )
    return 0
