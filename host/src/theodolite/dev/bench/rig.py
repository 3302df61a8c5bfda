"""`theodolite bench rig`: `laser track --port` in closed loop against the live virtual rig.

Starts the rig (theodolite.dev.rig: the CCPU Verilog under Verilator, its UART on a pty) and
runs the real `theodolite laser track --port PTY --setup SETUP --mode tracking --log LOG` in
its own process, exactly as against an FPGA board. The host acquires, sends SET_WINDOW from
the captures and switches the CCPU to tracking; the rig counts what the host sent.

Revolutions per fix are counted in simulated time: on every NDJSON line the bench asks the
rig for its simulated revolutions (the NDJSON's own revs_per_fix is host time over the CCPU's
motor period, so against a rig slower than real time it is inflated by the inverse of the
sim-to-wall ratio). The figures come from the longest run of consecutive fixes made while
the CCPU was tracking; CRC errors are counted again by replaying the session log.

Prints a table and, as its last line, one JSON object with every figure.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from theodolite.dev.rig import RigRequest, VirtualRig
from theodolite.errors import TheodoliteError
from theodolite.laser.session_log import replay_log

TARGETS = {  # figure: (limit, "max" or "min")
    "consecutive_tracking_fixes": (50, "min"),
    "revs_per_fix_tracking_mean": (1.2, "max"),
    "crc_errors": (0, "max"),
}
TRACK_TIMEOUT_S = 1800.0


@dataclass(frozen=True)
class RigBench:
    fixes: int = 50  # consecutive fixes wanted in tracking
    lines: int = 1024  # encoder lines of the rig (4 x lines counts per revolution)
    position_mm: tuple = (1000.0, 100.0, -50.0)
    noise: str = "typical"


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _track(rig: VirtualRig, fixes: int, log_path: Path) -> tuple[list[dict], str]:
    """Run `laser track` against the rig; every fix with the rig's simulated revolutions and
    the CCPU's mode when it arrived."""
    cmd = [
        sys.executable,
        "-m",
        "theodolite.cli",
        "laser",
        "track",
        "--port",
        str(rig.port),
        "--setup",
        str(rig.setup_path),
        "--mode",
        "tracking",
        "--fixes",
        str(fixes),
        "--log",
        str(log_path),
    ]
    _log(" ".join(["theodolite", *cmd[3:]]))
    records = []
    with tempfile.TemporaryFile(mode="w+") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True)
        deadline = time.monotonic() + TRACK_TIMEOUT_S
        assert proc.stdout is not None
        for line in proc.stdout:
            times = rig.times()
            record = json.loads(line)
            record["sim_revs"] = times["revs"]
            record["ccpu_mode"] = rig.stats()["mode"]
            records.append(record)
            if time.monotonic() > deadline:
                proc.kill()
                break
        proc.wait()
        err.seek(0)
        stderr = err.read()
    if proc.returncode != 0:
        raise TheodoliteError(f"laser track failed ({proc.returncode}): {stderr.strip()[-500:]}")
    return records, stderr


def _longest_tracking_run(records: list[dict]) -> list[dict]:
    best: list[dict] = []
    run: list[dict] = []
    for r in records:
        if r["ccpu_mode"] == "tracking" and r["position_mm"] is not None:
            run.append(r)
            if len(run) > len(best):
                best = list(run)
        else:
            run = []
    return best


def run(args: RigBench) -> int:
    # a few fixes more than asked: the acquisition fix and the switch to tracking come first
    want = args.fixes + 4
    req = RigRequest(position_mm=args.position_mm, noise=args.noise, lines=args.lines)
    _log(f"starting the rig at {4 * args.lines} counts/rev (a new scale builds first) ...")
    with VirtualRig(req) as rig, tempfile.TemporaryDirectory() as tmp:
        before = rig.times()
        sent_before = rig.stats()
        wall0 = time.monotonic()
        records, stderr = _track(rig, want, Path(tmp) / "session.ndjson")
        wall = time.monotonic() - wall0
        after = rig.times()
        sent = rig.stats()
        pipeline, _ = replay_log(Path(tmp) / "session.ndjson", out=None)
    streak = _longest_tracking_run(records)
    revs = [b["sim_revs"] - a["sim_revs"] for a, b in zip(streak, streak[1:], strict=False)]
    sim_s = (after["revs"] - before["revs"]) * after["rev_sim_s"]
    figures = {
        "consecutive_tracking_fixes": len(streak),
        "revs_per_fix_tracking_mean": statistics.fmean(revs) if revs else None,
        "revs_per_fix_tracking_median": statistics.median(revs) if revs else None,
        "revs_per_fix_tracking_max": max(revs) if revs else None,
        "fixes": len(records),
        "set_window_sent": int(sent.get("cmd_SET_WINDOW", 0))
        - int(sent_before.get("cmd_SET_WINDOW", 0)),
        "set_mode_sent": int(sent.get("cmd_SET_MODE", 0)) - int(sent_before.get("cmd_SET_MODE", 0)),
        "crc_errors": pipeline.reader.stats.crc_errors,
        "resyncs": pipeline.reader.stats.resyncs,
        "frames_dropped_by_rig": int(sent.get("tx_frames_dropped", 0))
        - int(sent_before.get("tx_frames_dropped", 0)),
        "sim_to_wall_ratio": sim_s / wall,
        "sim_revs_per_wall_s": (after["revs"] - before["revs"]) / wall,
        "sim_to_cpu_ratio": sim_s / (after["cpu_s"] - before["cpu_s"]),
        "load_average": os.getloadavg()[0],
        "counts_per_rev": 4 * args.lines,
        "noise": args.noise,
        "track_summary": stderr.strip().splitlines()[-1] if stderr.strip() else "",
    }
    rows = [
        ("consecutive fixes with the CCPU tracking", "consecutive_tracking_fixes", "{}"),
        ("revolutions per fix, tracking, mean", "revs_per_fix_tracking_mean", "{:.3f}"),
        ("  median", "revs_per_fix_tracking_median", "{:.3f}"),
        ("  max", "revs_per_fix_tracking_max", "{:.3f}"),
        ("SET_WINDOW commands sent by the host", "set_window_sent", "{}"),
        ("SET_MODE commands sent by the host", "set_mode_sent", "{}"),
        ("CRC errors (session log replayed)", "crc_errors", "{}"),
        ("frames the rig dropped (nobody reading)", "frames_dropped_by_rig", "{}"),
        ("simulated s per wall s", "sim_to_wall_ratio", "{:.4g}"),
        ("simulated revolutions per wall s", "sim_revs_per_wall_s", "{:.3f}"),
        ("simulated s per CPU s of the simulator", "sim_to_cpu_ratio", "{:.4g}"),
        ("load average during the run (2 cores)", "load_average", "{:.1f}"),
    ]
    print(f"live rig: {4 * args.lines} counts/rev, noise {args.noise}, {req.position_mm} mm")
    for label, key, fmt in rows:
        v = figures.get(key)
        text = fmt.format(v) if v is not None else "n/a"
        print(f"{label:45s} {text:>12s}  {_verdict(key, v)}")
    print(json.dumps(figures))
    return 0


def _verdict(key: str, value) -> str:
    if key not in TARGETS or value is None:
        return ""
    limit, kind = TARGETS[key]
    ok = value <= limit if kind == "max" else value >= limit
    return f"{'ok' if ok else 'MISSED'} ({'<=' if kind == 'max' else '>='} {limit:g})"
