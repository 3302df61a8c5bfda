"""`theodolite bearing ...`: the Mona IR bearing board and its weights.

Datasets and calibration: simulate-dataset, collect, calibrate, evaluate, layout
(docs/bearing-calibration.md; the scene model: docs/ir-scene-model.md). The board: info, read,
watch, upload, download, emit, export-eeprom. Every command that talks to a board takes --port
(a device such as /dev/ttyACM0, a pty from `theodolite sim board`, or any pyserial URL),
checks the protocol version first, and refuses a firmware built from another definition.
"""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import ExitStack
from pathlib import Path

from theodolite import progress
from theodolite.bearing import correction, eeprom_image, model, optimize, plans
from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing.calibration import (
    AGREEMENT_LIMIT_DEG,
    CORRECTIONS,
    OPTIMIZERS,
    Calibration,
    FitSettings,
    calibrate,
)
from theodolite.bearing.client import EMIT_MODES, MonaClient, rate_to_sets
from theodolite.bearing.layout import fmt_deg, relayout
from theodolite.bearing.report import mean_error_table, range_table, rms_cell_table
from theodolite.bearing.weights import FRONT_SENSORS, load_weights, save_weights
from theodolite.cli import add_command, seed
from theodolite.errors import DeviceFailure, TheodoliteError
from theodolite.fileio import check_output_dir, check_output_path
from theodolite.transport import DEFAULT_BAUD, NoReply, hexdump_trace

DEFAULT_WATCH_HZ = 10.0
FORMATTER = argparse.ArgumentDefaultsHelpFormatter


def register(subparsers) -> None:
    _register_simulate(subparsers)
    _register_collect(subparsers)
    _register_calibrate(subparsers)
    _register_evaluate(subparsers)
    _register_layout(subparsers)
    _register_device(subparsers)


# -- simulate-dataset ------------------------------------------------------------------------


def _register_simulate(subparsers) -> None:
    p = add_command(
        subparsers,
        "simulate-dataset",
        help="measure a plan on a simulated heterogeneous robot (IR scene model) into a CSV",
        description="Place a simulated neighbour at every point of a plan and record the 8 "
        "ambient-corrected intensities as READ_RAW would (docs/ir-scene-model.md). The same "
        "robot seed and noise seed give the same file.",
        formatter_class=FORMATTER,
    )
    p.add_argument(
        "--robot-seed", type=seed, required=True, help="which robot (same seed, same robot)"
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
        "--noise-seed", type=seed, default=None, help="noise stream (default: the robot seed)"
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="CSV file to write")
    p.set_defaults(handler=cmd_simulate)


def cmd_simulate(args) -> int:
    check_output_path(args.output)
    plan = plans.get_plan(args.plan)
    data, comments = ds_mod.simulate_plan(
        args.robot_seed, plan, args.heterogeneity, args.samples, args.ambient_mv, args.noise_seed
    )
    ds_mod.write_csv(args.output, data, comments)
    print(f"wrote {args.output}: {data.size} rows ({plan.description})")
    return 0


# -- collect ---------------------------------------------------------------------------------


def _register_collect(subparsers) -> None:
    p = add_command(
        subparsers,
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
    p.add_argument("--robot-seed", type=seed, default=0, help="--sim: which simulated robot")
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
    if args.sim == bool(args.port):
        raise TheodoliteError("give either --port PORT (a robot) or --sim (the virtual board)")
    if not 1 <= args.sets <= ds_mod.READ_RAW_SETS_MAX:
        raise TheodoliteError(f"--sets must be 1..{ds_mod.READ_RAW_SETS_MAX} (READ_RAW)")
    check_output_path(args.output)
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
            from theodolite.dev.board import VirtualBoard

            board = stack.enter_context(
                VirtualBoard(robot_seed=args.robot_seed, heterogeneity=args.heterogeneity)
            )
            port, place = board.port, board.set_neighbour
        else:
            port, place = args.port, _prompt
        client = stack.enter_context(MonaClient.connect(port))

        def place_and_settle(angle: float, distance: float) -> None:
            place(angle, distance)
            client.read_raw(args.sets)  # may still hold samples from before the move

        data = ds_mod.collect(
            plan,
            args.output,
            place_and_settle,
            lambda: client.read_raw(args.sets),
            progress.bar("collect"),
            comments,
        )
    print(f"{args.output}: {data.size} of {plan.size} samples ({plan.description})")
    return 0


# -- calibrate -------------------------------------------------------------------------------


def _register_calibrate(subparsers) -> None:
    p = add_command(
        subparsers,
        "calibrate",
        help="fit eta (Eq. 2) or eta and lambda (Eq. 3) to a dataset and write weights.json",
        description="Fit the front-window weights to a dataset. ga is the paper's genetic "
        "algorithm with its Table 2 settings and 100 repetitions; lsq is a linear solve "
        "followed by bounded least squares on the angular error (multi-start for eta-lambda); "
        "de is scipy's differential evolution. Reports J and RMS before and after (scored "
        "with the firmware's bit-exact kernel), the per-angle mean errors "
        "(Tables 4, 6, 10) and, with --holdout, the RMS on held-out (angle, distance) cells.",
        formatter_class=FORMATTER,
    )
    p.add_argument("data", type=Path, help="dataset CSV (simulate-dataset or collect)")
    p.add_argument(
        "--mode", choices=sorted(model.MODES), default="eta", help="which weights to fit"
    )
    p.add_argument(
        "--optimizer",
        choices=OPTIMIZERS,
        default="lsq",
        help="ga: the paper's; lsq: linear start + least squares; de: differential evolution",
    )
    p.add_argument(
        "--seed", type=seed, default=0, help="all randomness (GA, DE, lsq starts, holdout)"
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
        help="scoring engine (auto: the firmware's bit-exact kernel)",
    )
    p.add_argument(
        "--correction",
        choices=CORRECTIONS,
        default="none",
        help="range: also fit the range model and the range-aware bearing correction "
        "(front window; collect with --plan range); none: the paper's Eq. 1-3 only",
    )
    p.add_argument(
        "--emitter-gain",
        type=float,
        default=1.0,
        metavar="G",
        help="this robot's own emitter gain against the rig's reference emitter, kept in the "
        "weights file for the swarm (docs/bearing-calibration.md)",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="weights JSON to write")
    p.set_defaults(handler=cmd_calibrate)


def _before_after(label: str, before, after) -> str:
    return (
        f"{label:9} J {before.j:10.3f} -> {after.j:10.3f} deg^2"
        f"   RMS {before.rms:7.3f} -> {after.rms:7.3f} deg"
    )


def cmd_calibrate(args) -> int:
    check_output_dir(args.plots)
    check_output_path(args.output, args.data)
    data = ds_mod.read_csv(args.data)
    settings = FitSettings(
        mode=args.mode,
        optimizer=args.optimizer,
        seed=args.seed,
        repeats=args.repeats,
        generations=args.generations,
        population=args.population,
        starts=args.starts,
    )
    bar = progress.bar(f"{args.optimizer} {args.mode}") if args.optimizer != "lsq" else None
    cal = calibrate(
        data,
        settings,
        args.holdout,
        args.engine,
        bar,
        args.robot_id,
        args.correction,
        args.emitter_gain,
    )
    _print_calibration(args, cal)
    extra = {"correction": cal.correction.to_document()} if cal.correction else {}
    save_weights(
        args.output,
        cal.result.weights,
        mode=args.mode,
        optimizer=args.optimizer,
        seed=args.seed,
        dataset_sha256=data.sha256,
        fitness=cal.fitness(),
        scored_with=cal.engine,
        **extra,
    )
    print(f"\nwrote {args.output}")
    if args.plots is not None:
        from theodolite.bearing import plots

        for path in plots.calibration_figures(cal, args.plots):
            print(f"plot {path}")
        if cal.result.ga is None:
            print(
                "fitness and weight-distribution figures (Figs. 9, 10, 14, 15) need --optimizer ga",
                file=sys.stderr,
            )
    return 0


def _print_calibration(args, cal: Calibration) -> None:
    split = f", held out {cal.held.size} rows in whole cells" if cal.held.size else ""
    print(f"dataset {args.data}: M = {cal.data.size}, training on {cal.train.size}{split}")
    print(
        f"optimizer {args.optimizer} ({cal.settings.describe()}), mode {args.mode}, "
        f"seed {args.seed}: {cal.result.seconds:.3f} s"
    )
    if cal.engine == "kernel":
        verdict = "ok" if cal.agreement_ok else f"ABOVE the {AGREEMENT_LIMIT_DEG} deg limit"
        print(
            f"scored with the firmware kernel; float model within {cal.agreement_deg:.4f} deg "
            f"({verdict})"
        )
    else:
        print("scored with the float model")
    print(_before_after("training", cal.train_before, cal.train_after))
    if cal.held_before and cal.held_after:
        print(_before_after("held-out", cal.held_before, cal.held_after))
    weights = cal.result.weights
    print(f"eta    {' '.join(f'{v:.4f}' for v in weights.eta)}")
    print(f"lambda {' '.join(f'{v:.4f}' for v in weights.lam)}")
    print()
    print(
        mean_error_table(
            [
                ("Eq. 1 (uncalibrated)", cal.train_before),
                (f"{args.mode} {args.optimizer}", cal.train_after),
            ]
        )
    )
    if cal.held_before and cal.held_after:
        labelled = [("held-out Eq. 1", cal.held_before), (f"held-out {args.mode}", cal.held_after)]
        print()
        print(rms_cell_table(labelled, "angle"))
        print()
        print(rms_cell_table(labelled, "distance"))
    if cal.train_corrected is not None:
        _print_corrected(args, cal)


def _print_corrected(args, cal: Calibration) -> None:
    held = cal.held_corrected
    print("\nrange model and range-aware bearing correction (firmware kernel):")
    print(_before_after("training", cal.train_after, cal.train_corrected))
    if held is not None and cal.held_after is not None:
        print(_before_after("held-out", cal.held_after, held))
        print(f"held-out RMS ratio corrected / {args.mode}: {held.rms / cal.held_after.rms:.3f}")
    print()
    rows = [(f"{args.mode} {args.optimizer}", cal.train_after), ("corrected", cal.train_corrected)]
    print(mean_error_table(rows))
    ev = held if held is not None else cal.train_corrected
    print(f"\nrange error by distance ({'held-out' if held is not None else 'training'} rows):")
    print(range_table(ev))


# -- evaluate --------------------------------------------------------------------------------


def _register_evaluate(subparsers) -> None:
    p = add_command(
        subparsers,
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
    p.add_argument(
        "--engine",
        choices=ev_mod.ENGINES,
        default="auto",
        help="auto: the firmware's bit-exact kernel",
    )
    p.set_defaults(handler=cmd_evaluate)


def cmd_evaluate(args) -> int:
    data = ds_mod.read_csv(args.data)
    weights, corr = None, None
    if args.weights:
        weights, meta = load_weights(args.weights)
        corr = correction.from_meta(meta, str(args.weights))
    ev = ev_mod.evaluate(data, weights, args.engine, corr)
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
    if ev.has_range:
        corrected = "yes" if corr is not None and corr.bearing_on else "no"
        print(f"\nrange error by distance (bearing corrected: {corrected}):")
        print(range_table(ev))
    return 0


# -- layout ----------------------------------------------------------------------------------


def _register_layout(subparsers) -> None:
    p = add_command(
        subparsers,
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
    check_output_path(args.plot, args.weights)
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


# -- the board ------------------------------------------------------------------------------


def _add_port(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--port",
        required=True,
        help="serial device, pty or pyserial URL (e.g. /dev/ttyACM0, /dev/pts/3)",
    )
    p.add_argument("--baud", type=int, default=DEFAULT_BAUD, help="default %(default)s")
    p.add_argument("--trace", action="store_true", help="hex-dump the serial traffic on stderr")


def _connect(args) -> MonaClient:
    trace = hexdump_trace if args.trace else None
    return MonaClient.connect(args.port, baud=args.baud, trace=trace)


def _info(args) -> int:
    with _connect(args) as client:
        info = client.info()
        corr_status, corr_seq, corr_flags = client.correction_state()
    print(f"firmware        {info.firmware_version}")
    print(f"protocol        {info.protocol_version} (schema 0x{info.schema_hash:08X})")
    if info.weight_status == "DEFAULTS":
        print("weights         defaults (eta = lambda = 1): no valid EEPROM slot")
    else:
        slot = info.weight_status.split("_")[1]
        print(f"weights         EEPROM slot {slot}, sequence {info.weight_seq}")
    print(f"robot id        {info.robot_id}")
    print(f"window          {info.window}")
    print(f"emitters        {info.emit}")
    print(f"sampling        {info.samples} samples per channel, {info.set_us} us per set")
    if corr_status == "DEFAULTS":
        print("correction      off (defaults): none stored, Eq. 1-3 unchanged, no range")
    else:
        on = [n for bit, n in ((1, "range"), (2, "bearing correction")) if corr_flags & bit]
        print(
            f"correction      EEPROM slot {corr_status.split('_')[1]}, sequence {corr_seq}: "
            f"{', '.join(on) or 'off'}"
        )
    return 0


def _bearing_line(b) -> str:
    if not b.valid:
        return "no neighbour"
    sat = f"  saturated 0x{b.saturated:02X}" if b.saturated else ""
    rng = {"OK": "", "NEARER": "< ", "FARTHER": "> "}.get(b.range_status)
    dist = f"  range {rng}{b.range_01mm / 100:.2f} cm" if rng is not None else ""
    return (
        f"{b.deg:8.2f} deg  signal {b.signal:5d}  active {b.active}  centre IR{b.centre + 1}"
        f"{dist}{sat}"
    )


def _read(args) -> int:
    with _connect(args) as client:
        s = client.read_raw(args.sets)
        b = client.get_bearing()
    print("IR1..IR8 " + " ".join(f"{v:5d}" for v in s))
    print("bearing  " + _bearing_line(b))
    return 0


def _watch(args) -> int:
    if args.count < 0:
        raise TheodoliteError(f"--count must be >= 0 (0: until Ctrl-C), got {args.count}")
    with _connect(args) as client:
        sets = rate_to_sets(args.rate, client.info().set_us)
        client.start_stream(sets)
        shown = 0
        try:
            for b in client.streamed():
                print(_bearing_line(b), flush=True)
                shown += 1
                if args.count and shown >= args.count:
                    break
        except NoReply as exc:
            raise DeviceFailure(f"the stream stopped: {exc}") from None
        finally:
            client.stop_stream()
    return 0


def _upload(args) -> int:
    weights, meta = load_weights(args.weights)
    corr = correction.from_meta(meta, str(args.weights))
    with _connect(args) as client:
        slot, seq = client.upload(weights)
        print(
            f"uploaded {args.weights} to EEPROM slot {slot.split('_')[1]}, sequence {seq} "
            f"(window {weights.window}, robot {weights.robot_id}); read back and verified"
        )
        if corr is not None:
            slot, seq = client.set_correction(corr)
            print(
                f"range model and correction to EEPROM slot {slot.split('_')[1]}, sequence "
                f"{seq}; read back and verified"
            )
    return 0


def _download(args) -> int:
    check_output_path(args.output)
    with _connect(args) as client:
        info = client.info()
        weights = client.get_weights()
    device = {
        "port": args.port,
        "firmware": info.firmware_version,
        "weight_status": info.weight_status,
        "weight_seq": info.weight_seq,
    }
    save_weights(args.output, weights, device=device)
    print(f"wrote {args.output} from {info.weight_status.lower()} (sequence {info.weight_seq})")
    return 0


def _emit(args) -> int:
    with _connect(args) as client:
        client.emit(args.mode)
    print(f"emitters {args.mode}")
    return 0


def _export(args) -> int:
    check_output_path(args.output, args.weights)
    weights, meta = load_weights(args.weights)
    corr = correction.from_meta(meta, str(args.weights))
    fmt = eeprom_image.write_image(args.output, weights, args.slot, args.seq, corr)
    print(
        f"wrote {args.output} ({fmt}): slot {args.slot}, sequence {args.seq}; flash with "
        f"avrdude -p atmega2560 -c wiring -P PORT -U eeprom:w:{args.output}:i"
        if fmt == "Intel HEX"
        else f"wrote {args.output} ({fmt}): slot {args.slot}, sequence {args.seq}; "
        f"boot it with theodolite sim board --eeprom {args.output}"
    )
    return 0


def _register_device(subparsers) -> None:
    p = add_command(
        subparsers,
        "info",
        help="firmware and protocol versions, weight slot, window, sampling",
        description="Print what the board reports about itself (INFO).",
    )
    _add_port(p)
    p.set_defaults(handler=_info)

    p = add_command(
        subparsers,
        "read",
        help="ambient-corrected intensities IR1..IR8 and the current bearing",
        description="READ_RAW averaged over --sets measurement sets, then GET_BEARING.",
    )
    _add_port(p)
    p.add_argument("--sets", type=int, default=4, help="sets to average, 1..16 (%(default)s)")
    p.set_defaults(handler=_read)

    p = add_command(
        subparsers,
        "watch",
        help="stream bearings until Ctrl-C",
        description="STREAM bearings at about --rate Hz and print one line each.",
    )
    _add_port(p)
    p.add_argument("--rate", type=float, default=DEFAULT_WATCH_HZ, help="Hz (%(default)s)")
    p.add_argument("--count", type=int, default=0, help="stop after N bearings (0: never)")
    p.set_defaults(handler=_watch)

    p = add_command(
        subparsers,
        "upload",
        help="write a weights file to the board's EEPROM and verify it",
        description="Validate W.json (theodolite.bearing-weights/1), SET_WEIGHTS, read the "
        "weights back and compare; prints the EEPROM slot and sequence number.",
    )
    _add_port(p)
    p.add_argument("weights", help="weights file (theodolite.bearing-weights/2 or /1)")
    p.set_defaults(handler=_upload)

    p = add_command(
        subparsers,
        "download",
        help="save the board's weights as a weights file",
        description="GET_WEIGHTS and write them as theodolite.bearing-weights/1.",
    )
    _add_port(p)
    p.add_argument("-o", "--output", required=True, help="weights file to write")
    p.set_defaults(handler=_download)

    p = add_command(
        subparsers,
        "emit",
        help="own IR emitters off, on or modulated (to be someone's neighbour)",
        description="Switch the board's own emitters; neighbours see only 'modulated'.",
    )
    _add_port(p)
    p.add_argument("mode", choices=sorted(EMIT_MODES, key=EMIT_MODES.get))
    p.set_defaults(handler=_emit)

    p = add_command(
        subparsers,
        "export-eeprom",
        help="turn a weights file into an EEPROM image (.eep Intel HEX or .bin raw)",
        description="Write the firmware's EEPROM weight record for W.json, as avrdude "
        "(.eep/.hex) or the virtual board (.bin) load it.",
    )
    p.add_argument("weights", help="weights file (theodolite.bearing-weights/2 or /1)")
    p.add_argument("-o", "--output", required=True, help="image file: .eep, .hex or .bin")
    p.add_argument("--slot", choices=("A", "B"), default="A", help="default %(default)s")
    p.add_argument("--seq", type=int, default=1, help="sequence number (%(default)s)")
    p.set_defaults(handler=_export)
