"""Campaign 5: every `theodolite` command given bad input, as a new user would give it.

The command list comes from the CLI's own parser (commands()), so a new command is covered
with no one adding it here: each of its arguments is classified by role (ROLES: an input file,
an output path, a number, a port, ...; an argument of a role nobody named fails
tests/test_reliability_host.py until it is), and every role has its bad values (BAD): input
files missing, empty, a directory, binary, truncated, malformed and with NaN; outputs under
/proc, under a regular file, a directory, or one of the command's inputs; numbers NaN, inf,
negative, zero; ports that do not exist, are busy, silent, answer garbage, speak another
protocol version, send impossible values, stream while replies are lost, or vanish in the
middle of a command (a real pty whose other end ptydevice.PtyDevice holds).

Each case runs `python -m theodolite.cli ...` in a fresh workspace (Enter pressed at every
prompt), under
CASE_TIMEOUT_S, and passes when: no traceback; exit 0 or the expected code (2 for input,
1 for a device) with a one-line `error:` message; no file left behind by a failed command;
no input changed. Long-running commands (LONG) may also still be running at the timeout,
unless the value is one that must be refused.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from theodolite.dev.ctrl_c import default_sigint
from theodolite.dev.reliability.ptydevice import PtyDevice
from theodolite.dev.reliability.registry import CampaignResult, Case, Scale, campaign

CASE_TIMEOUT_S = 30.0  # a request deadline is 6 s; the slowest refusal seen is under 10 s
LONG_TIMEOUT_S = 8.0  # a long-running command still running after this accepted the value
SKIP_GROUPS = ("bench",)  # minutes per run even when refusing nothing; their options are
# sizes and flags checked by the benchmarks' own tests
LONG = {  # commands that run until stopped or for minutes: refusal is all that is checked
    ("sim", "board"),
    ("sim", "rig"),
    ("sim", "demo"),
    ("laser", "simulate"),
}
EXIT_INPUT, EXIT_DEVICE = 2, 1
ENTER_PRESSES = "\n" * 1000  # stdin: a user pressing Enter at every prompt (collect --port)

# (group, command, dest) or (None, None, dest) -> role. A new argument must be named here.
ROLES: dict[tuple[str | None, str | None, str], str] = {
    (None, None, "data"): "dataset",
    (None, None, "weights"): "weights",
    (None, None, "setup"): "setup",
    (None, None, "points"): "points",
    (None, None, "room"): "room",
    (None, None, "output"): "output",
    (None, None, "png"): "output",
    (None, None, "port"): "port",
    (None, None, "serve"): "serve",
    (None, None, "position"): "xyz",
    (None, None, "angles"): "xyz",
    (None, None, "sigma_deg"): "sigma",
    ("bearing", "layout", "plot"): "output",
    ("bearing", "calibrate", "plots"): "outdir",
    ("laser", "replay", "log"): "log",
    ("laser", "track", "log"): "output",
    ("laser", "setup", "file"): "setup",
    ("sim", "board", "eeprom"): "eeprom",
    ("sim", "board", "flash"): "output",
    ("sim", "demo", "out"): "outdir",
    ("sim", "rig", "orientation"): "xyz",
    ("sim", "rig", "path"): "opaque",  # a receiver path file: only the rig's own tests know it
    ("examples", "list", "copy"): "outdir",
}
INPUT_ROLES = ("dataset", "weights", "setup", "points", "room", "log", "eeprom")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


@dataclass(frozen=True)
class Command:
    group: str
    name: str
    actions: tuple[argparse.Action, ...]

    @property
    def key(self) -> tuple[str, str]:
        return (self.group, self.name)


def commands() -> list[Command]:
    """Every `theodolite GROUP COMMAND`, read from the CLI's parser."""
    from theodolite.cli import build_parser

    out = []
    for group, gp in _subcommands(build_parser()).items():
        for name, cp in _subcommands(gp).items():
            acts = tuple(a for a in cp._actions if a.dest not in ("help", "quiet"))
            out.append(Command(group, name, acts))
    return out


def role(cmd: Command, action: argparse.Action) -> str:
    """What an argument takes; KeyError for one no one has classified yet."""
    if action.nargs == 0:
        return "flag"
    if action.choices is not None:
        return "choice"
    from theodolite.cli import finite, positive, seed

    if action.type in (int, float, seed, finite, positive):
        return "float" if action.type in (float, finite) else "int"
    for key in ((cmd.group, cmd.name, action.dest), (None, None, action.dest)):
        if key in ROLES:
            return ROLES[key]
    raise KeyError(f"theodolite {cmd.group} {cmd.name}: argument {action.dest!r} has no role")


def unclassified() -> list[str]:
    """Arguments of the CLI no role covers (the test keeps this empty)."""
    missing = []
    for cmd in commands():
        for action in cmd.actions:
            try:
                role(cmd, action)
            except KeyError as exc:
                missing.append(str(exc.args[0]))
    return missing


# -- valid inputs, to vary one argument at a time --------------------------------------------

ROOM = (
    '{"format": "theodolite.laser-room/1", "room": {"min": [0, 0, 0], "max": [4000, 3000, 3000]},'
    ' "obstacles": [], "field": {"min": [500, 500, 500], "max": [3500, 2500, 1500],'
    ' "step_mm": 1000}, "candidates": {"min": [0, 0, 2800], "max": [4000, 3000, 2800],'
    ' "step_mm": 2000}, "max_range_mm": 5000}\n'
)


def make_inputs(work: Path) -> dict[str, Path]:
    """One valid file of each input role in `work`."""
    import numpy as np

    from theodolite import examples
    from theodolite.bearing import dataset, eeprom_image, plans
    from theodolite.bearing.weights import Weights, save_weights
    from theodolite.laser.geometry import forward_angles
    from theodolite.laser.setup import LASERS, Setup, save_setup

    files = {r: work / n for r, n in zip(INPUT_ROLES, _NAMES, strict=True)}
    data, comments = dataset.simulate_plan(1, plans.get_plan("paper"), samples=1)
    dataset.write_csv(files["dataset"], data, comments)
    weights = Weights.defaults()
    save_weights(files["weights"], weights)
    setup = Setup()
    save_setup(setup, files["setup"])
    known = np.array([[x, y, z] for x in (600.0, 1200.0) for y in (-300, 300) for z in (-200, 300)])
    phi = forward_angles(known, setup.baseline_mm)
    raw = np.rad2deg([setup.lasers[k].raw_rad(p) for k, p in zip(LASERS, phi, strict=True)]).T
    rows = ["x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg"]
    rows += [",".join(f"{v:.9f}" for v in (*p, *r)) for p, r in zip(known, raw, strict=True)]
    files["points"].write_text("\n".join(rows) + "\n")
    files["room"].write_text(ROOM)
    log = next(p for p in examples.files() if p.name == "ccpu-session.ndjson")
    shutil.copyfile(log, files["log"])
    eeprom_image.write_image(files["eeprom"], weights)
    return files


_NAMES = ("data.csv", "w.json", "setup.toml", "points.csv", "room.json", "s.log", "e.bin")

_ONES = "[1,1,1,1,1,1,1,1]"
_WEIGHTS = f'{{"format": "theodolite.bearing-weights/1", "eta": {_ONES}, "lambda": {_ONES}'

# Malformed content per input role: (label, text). The generic kinds (missing, empty,
# directory, binary, truncated) apply to every role.
MALFORMED: dict[str, list[tuple[str, str]]] = {
    "dataset": [
        (
            "bad cell",
            "angle_deg,distance_cm,repeat,ir1,ir2,ir3,ir4,ir5,ir6,ir7,ir8\n0,5,0,x,1,1,1,1,1,1,1\n",
        ),
        (
            "nan cell",
            "angle_deg,distance_cm,repeat,ir1,ir2,ir3,ir4,ir5,ir6,ir7,ir8\n0,5,0,nan,1,1,1,1,1,1,1\n",
        ),
        (
            "65535 count",
            "angle_deg,distance_cm,repeat,ir1,ir2,ir3,ir4,ir5,ir6,ir7,ir8\n0,5,0,65535,1,1,1,1,1,1,1\n",
        ),
        ("header only", "angle_deg,distance_cm,repeat,ir1,ir2,ir3,ir4,ir5,ir6,ir7,ir8\n"),
        ("json", '{"a": 1}\n'),
    ],
    "weights": [
        ("wrong types", '{"format": "theodolite.bearing-weights/1", "eta": "x", "lambda": {}}'),
        (
            "psi not a list",
            _WEIGHTS + ', "psi_deg": 3}',
        ),
        (
            "nan weight",
            _WEIGHTS.replace("[1,", "[NaN,", 1) + "}",
        ),
        (
            "robot id text",
            _WEIGHTS + ', "robot_id": "a", "window": []}',
        ),
        ("a list", "[1, 2, 3]"),
        ("deep nesting", "[" * 100_000 + "]" * 100_000),
    ],
    "setup": [
        ("toml syntax", "format = \n"),
        ("wrong types", 'format = "theodolite.laser-setup/1"\nbaseline_mm = "far"\nlasers = 3\n'),
        ("nan baseline", 'format = "theodolite.laser-setup/1"\nbaseline_mm = nan\n'),
        ("deep nesting", "a = " + "[" * 50_000 + "]" * 50_000 + "\n"),
    ],
    "points": [
        ("bad cell", "x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg\n1,2,x,4,5,6\n"),
        ("inf cell", "x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg\n1,2,inf,4,5,6\n"),
        ("nul byte", "x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg\n1,2,\0,4,5,6\n"),
        ("header only", "x_mm,y_mm,z_mm,raw_a_deg,raw_c_deg,raw_d_deg\n"),
    ],
    "room": [
        ("wrong types", '{"format": "theodolite.laser-room/1", "room": [], "obstacles": 3}'),
        ("obstacles a number", ROOM.replace('"obstacles": []', '"obstacles": 3')),
        ("tiny step", ROOM.replace('"step_mm": 1000', '"step_mm": 1e-300')),
        ("nan range", ROOM.replace('"max_range_mm": 5000', '"max_range_mm": NaN')),
        ("deep nesting", "[" * 100_000 + "]" * 100_000),
    ],
    "log": [
        ("header only", '{"format":"theodolite.laser-log/1","setup":""}\n'),
        ("setup not text", '{"format":"theodolite.laser-log/1","setup":5}\n'),
        ("record a number", None),  # the valid header, then a bare number
        ("bad hex", None),  # the valid header, then rx that is not hex
        ("record a list", None),
    ],
    "eeprom": [("short", "\x01\x02")],
}


def _log_variant(valid: str, label: str) -> str:
    header = valid.splitlines()[0]
    tail = {
        "record a number": "5",
        "bad hex": '{"t": 1.0, "rx": "zz"}',
        "record a list": "[1, 2]",
    }[label]
    return f"{header}\n{tail}\n"


# -- the cases -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bad:
    """One bad value for one argument of one command."""

    cmd: tuple[str, str]
    dest: str
    kind: str  # what is wrong, e.g. "binary", "under /proc", "vanish on SET_WEIGHTS"
    expect: int  # the exit code a refusal must have (EXIT_INPUT or EXIT_DEVICE)
    must_refuse: bool = True  # False: the value may be valid (0, a negative seed...)

    def describe(self) -> str:
        return f"theodolite {' '.join(self.cmd)} --{self.dest}: {self.kind}"


PORT_KINDS = [
    ("missing", "does not exist"),
    ("directory", "is a directory"),
    ("regular file", "is a regular file"),
    ("busy", "PtyDevice busy"),
    ("silent", "PtyDevice silent"),
    ("garbage", "PtyDevice garbage"),
    ("wrong-version", "PtyDevice wrong-version"),
    ("wrong-schema", "PtyDevice wrong-schema"),
    ("bad-enum", "PtyDevice bad-enum"),
    ("bad-counts", "PtyDevice bad-counts"),
    ("stream", "PtyDevice stream"),
]
# Requests each port command sends after the PING handshake, where the board can vanish.
VANISH_ON = {
    "info": ("INFO",),
    "read": ("READ_RAW", "GET_BEARING"),
    "watch": ("INFO", "STREAM"),
    "upload": ("SET_WEIGHTS", "GET_WEIGHTS"),
    "download": ("INFO", "GET_WEIGHTS"),
    "emit": ("EMIT",),
    "collect": ("READ_RAW",),
}


def bad_values(cmd: Command) -> Iterator[Bad]:
    """Every bad value of every argument of `cmd`."""
    inputs = [a.dest for a in cmd.actions if role(cmd, a) in INPUT_ROLES]
    for action in cmd.actions:
        r = role(cmd, action)
        d = action.dest
        if r in INPUT_ROLES:
            kinds = ["missing", "empty", "directory", "binary", "truncated"]
            kinds += [f"malformed: {label}" for label, _ in MALFORMED.get(r, [])]
            for k in kinds:  # the accepted ones: a session log cut short (what an interrupted
                # session leaves) and a missing EEPROM file (sim board creates it)
                fine = (r, k) in (("log", "truncated"), ("eeprom", "missing"))
                yield Bad(cmd.key, d, k, EXIT_INPUT, must_refuse=not fine)
        elif r in ("output", "outdir"):
            for k in (
                "under /proc",
                "under a regular file",
                "a directory" if r == "output" else "a regular file",
            ):
                yield Bad(cmd.key, d, k, EXIT_INPUT)
            for other in inputs:
                if r == "output":
                    yield Bad(cmd.key, d, f"same as --{other}", EXIT_INPUT)
        elif r in ("int", "float"):
            values = ["nan", "inf", "-1", "0"] if r == "float" else ["-1", "0"]
            for v in values:
                yield Bad(cmd.key, d, f"value {v}", EXIT_INPUT, must_refuse=v in ("nan", "inf"))
        elif r == "port":
            for k, _ in PORT_KINDS:
                yield Bad(cmd.key, d, f"port {k}", EXIT_DEVICE)
            for req in VANISH_ON.get(cmd.name, ()):
                yield Bad(cmd.key, d, f"port vanish on {req}", EXIT_DEVICE)
        elif r in ("xyz", "sigma"):
            sim_only = cmd.key == ("laser", "track")  # --position: read with --sim only
            for v in ("nan,0,0", "1,2", "x"):
                yield Bad(cmd.key, d, f"value {v}", EXIT_INPUT, must_refuse=not sim_only)
        elif r == "serve":
            for v in ("notaport", "99999", "203.0.113.1:1"):  # the last: not our address
                yield Bad(cmd.key, d, f"value {v}", EXIT_INPUT)


def all_cases() -> list[Bad]:
    """The campaign's case list in a fixed shuffled order (a run of consecutive seeds spans
    many commands)."""
    cases = [b for c in commands() if c.group not in SKIP_GROUPS for b in bad_values(c)]
    random.Random(0).shuffle(cases)
    return cases


# -- running one case ------------------------------------------------------------------------


def _valid_argv(cmd: Command, files: dict[str, Path], work: Path, port: str) -> list[str]:
    """A command line that works (or at least gets past its arguments) for `cmd`."""
    argv: list[str] = [cmd.group, cmd.name]
    for action in cmd.actions:
        needed = action.required or (
            cmd.key == ("laser", "track") and action.dest in ("port", "setup")
        )
        needed = needed or (cmd.key == ("bearing", "collect") and action.dest == "port")
        if not needed:
            continue
        r = role(cmd, action)
        value = {
            "output": str(work / f"out-{action.dest}.out"),
            "outdir": str(work / "outdir"),
            "port": port,
            "xyz": "1000,0,0" if action.dest == "position" else "60,60,5",
            "float": "400",
            "int": "1",
        }.get(r) or (str(files[r]) if r in files else None)
        if r == "choice":
            value = sorted(action.choices)[-1]
        if value is None:
            raise KeyError(f"no valid value for {cmd.key} {action.dest} ({r})")
        if action.option_strings:
            argv += [action.option_strings[-1], value]
        else:
            argv.append(value)
    if cmd.key == ("laser", "track"):
        argv += ["--duration", "2"]
    if cmd.key == ("bearing", "watch"):
        argv += ["--count", "3"]
    return argv


def _replace(argv: list[str], cmd: Command, dest: str, value: str) -> list[str]:
    action = next(a for a in cmd.actions if a.dest == dest)
    if action.option_strings:
        for opt in action.option_strings:
            if opt in argv:
                i = argv.index(opt)
                return argv[:i] + [f"{opt}={value}"] + argv[i + 2 :]
        return [*argv, f"{action.option_strings[-1]}={value}"]
    i = 2 + [a.dest for a in cmd.actions if not a.option_strings].index(dest)
    return argv[:i] + [value] + argv[i + 1 :]


def _bad_file(bad: Bad, r: str, files: dict[str, Path], work: Path, rng: random.Random) -> str:
    valid = files[r]
    target = work / f"bad-{valid.name}"
    kind = bad.kind
    if kind == "missing":
        return str(work / "no-such-file")
    if kind == "directory":
        target.mkdir()
        return str(target)
    if kind == "empty":
        target.write_bytes(b"")
    elif kind == "binary":
        target.write_bytes(b"\0\xff\xfe" + rng.randbytes(2000))
    elif kind == "truncated":
        data = valid.read_bytes()
        target.write_bytes(data[: len(data) // 2])
    else:
        label = kind.split(": ", 1)[1]
        text = dict(MALFORMED[r])[label]
        if text is None:
            text = _log_variant(valid.read_text(), label)
        target.write_text(text)
    return str(target)


def _bad_output(bad: Bad, cmd: Command, files: dict[str, Path], argv, work: Path) -> str:
    kind = bad.kind
    if kind == "under /proc":
        return "/proc/theodolite-campaign/out.file"
    if kind == "under a regular file":
        return str(files["weights"] / "out.file")
    if kind == "a directory":
        (work / "adir").mkdir(exist_ok=True)
        return str(work / "adir")
    if kind == "a regular file":
        return str(files["setup"])
    other = kind.removeprefix("same as --")
    action = next(a for a in cmd.actions if a.dest == other)
    return _value_of(argv, cmd, action)


def _value_of(argv, cmd: Command, action: argparse.Action) -> str:
    if action.option_strings:
        for opt in action.option_strings:
            if opt in argv:
                return argv[argv.index(opt) + 1]
            for a in argv:
                if a.startswith(opt + "="):
                    return a.split("=", 1)[1]
        r = role(cmd, action)
        raise KeyError(f"{action.dest} ({r}) is not on the command line")
    else:
        i = 2 + [a.dest for a in cmd.actions if not a.option_strings].index(action.dest)
        if i < len(argv):
            return argv[i]
    r = role(cmd, action)
    raise KeyError(f"{action.dest} ({r}) is not on the command line")


@dataclass
class Outcome:
    code: int | None  # None: still running at the timeout (killed)
    stderr: str
    seconds: float
    problems: list[str] = field(default_factory=list)


def _run(argv: list[str], cwd: Path, timeout: float) -> tuple[int | None, str, str]:
    env = dict(os.environ, PYTHONUNBUFFERED="1", COLUMNS="200")
    proc = subprocess.Popen(
        [sys.executable, "-m", "theodolite.cli", *argv],
        cwd=cwd,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,  # killed as a group: a simulator it started goes with it
        preexec_fn=default_sigint,  # SIGINT stops it even when the campaign runs in the background
    )
    try:
        out, err = proc.communicate(ENTER_PRESSES, timeout=timeout)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
        return None, out, err


def _snapshot(work: Path) -> dict[str, str]:
    """Every file under work with its hash (what a failed command must leave as it was)."""
    out = {}
    for p in sorted(work.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(work))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def run_case(bad: Bad, seed: int) -> Outcome:
    """Run one bad case in a fresh workspace and judge it."""
    import time

    cmd = next(c for c in commands() if c.key == bad.cmd)
    rng = random.Random(seed)
    work = Path(tempfile.mkdtemp(prefix="theodolite-host-"))
    device = None
    try:
        files = make_inputs(work)
        behaviour, vanish_on = "ok", ""
        if bad.kind.startswith("port "):
            kind = bad.kind.removeprefix("port ")
            if kind.startswith("vanish on "):
                behaviour, vanish_on = "vanish", kind.removeprefix("vanish on ")
            elif kind in dict(PORT_KINDS) and dict(PORT_KINDS)[kind].startswith("PtyDevice"):
                behaviour = kind
        device = PtyDevice(behaviour, vanish_on, seed).__enter__()
        argv = _valid_argv(cmd, files, work, device.port)
        action = next(a for a in cmd.actions if a.dest == bad.dest)
        r = role(cmd, action)
        if r in INPUT_ROLES:
            value = _bad_file(bad, r, files, work, rng)
        elif r in ("output", "outdir"):
            if bad.kind.startswith("same as --"):  # that input on the line, then the output
                other = next(
                    a for a in cmd.actions if a.dest == bad.kind.removeprefix("same as --")
                )
                argv = _replace(argv, cmd, other.dest, str(files[role(cmd, other)]))
            value = _bad_output(bad, cmd, files, argv, work)
        elif r == "port":
            kind = bad.kind.removeprefix("port ")
            value = {
                "missing": "/dev/theodolite-no-such-port",
                "directory": str(work),
                "regular file": str(files["weights"]),
            }.get(kind, device.port)
        else:
            value = bad.kind.removeprefix("value ")
        argv = _replace(argv, cmd, bad.dest, value)
        before = _snapshot(work)
        long = cmd.key in LONG
        start = time.monotonic()
        code, _, err = _run(argv, work, LONG_TIMEOUT_S if long else CASE_TIMEOUT_S)
        outcome = Outcome(code, err, time.monotonic() - start)
        _judge(outcome, bad, long, before, _snapshot(work), argv)
        return outcome
    finally:
        if device is not None:
            device.close()
        shutil.rmtree(work, ignore_errors=True)


def _judge(o: Outcome, bad: Bad, long: bool, before, after, argv) -> None:
    # ours, or argparse's "theodolite ...: error: ..."; a prompt answered from a pipe
    # leaves the message on the prompt's line (a terminal would echo the newline)
    err_lines = [ln for ln in o.stderr.splitlines() if "error: " in ln]
    if "Traceback" in o.stderr:
        last = o.stderr.strip().splitlines()[-1]
        o.problems.append(f"traceback: {last}")
    if o.code is None:
        if not long or bad.must_refuse:
            o.problems.append(f"no answer within {LONG_TIMEOUT_S if long else CASE_TIMEOUT_S:g} s")
        return
    allowed = {0, bad.expect, 130} | ({EXIT_DEVICE} if not bad.must_refuse else set())
    if o.code not in allowed:  # a value that may be valid may meet a device that fails later
        o.problems.append(f"exit {o.code}, expected {bad.expect}")
    if o.code == 0 and bad.must_refuse and bad.expect == EXIT_INPUT:
        o.problems.append("accepted")
    if o.code != 0 and len(err_lines) != 1:
        o.problems.append(f"{len(err_lines)} error lines")
    changed = [k for k in before if before[k] != after.get(k)]
    if changed:
        o.problems.append(f"changed {', '.join(changed)}")
    if o.code != 0:
        left = sorted(set(after) - set(before))
        if left:
            o.problems.append(f"left behind {', '.join(left)}")


@campaign("host-input", number=5, title="bad input to every theodolite command")
def run(seed: int, scale: Scale) -> CampaignResult:
    from concurrent.futures import ThreadPoolExecutor

    cases = all_cases()
    result = CampaignResult()
    seeds = list(result.case_seeds(seed, scale, full=len(cases), small=SMALL_CASES))
    tracebacks = 0
    with ThreadPoolExecutor(WORKERS) as pool:  # each case is its own process
        outcomes = pool.map(lambda s: (s, run_case(cases[s % len(cases)], s)), seeds)
        for case_seed, outcome in outcomes:
            bad = cases[case_seed % len(cases)]
            tracebacks += any(p.startswith("traceback") for p in outcome.problems)
            last = outcome.stderr.strip().splitlines()[-1][:120] if outcome.stderr.strip() else ""
            detail = "; ".join(outcome.problems) or f"exit {outcome.code}: {last}"
            result.record(
                Case(case_seed, bad.describe(), detail),
                failed=bool(outcome.problems),
                score=outcome.seconds,
            )
    result.figures["host_cases"] = result.cases
    result.figures["tracebacks"] = tracebacks
    result.rows.append(("commands", str(len({c.cmd for c in cases}))))
    return result


SMALL_CASES = 12  # make test's share: a few seconds per case (one Python start each)
WORKERS = 2  # cases at a time (the machine's cores)
