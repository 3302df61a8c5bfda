"""Ctrl-C in the middle of collect, upload and track loses nothing (campaign 5): collect keeps
every finished cell and resumes, upload says what to check, track closes its log and every
fix it printed is in it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from theodolite import examples
from theodolite.bearing.dataset import read_csv
from theodolite.bearing.weights import Weights, save_weights
from theodolite.dev.ctrl_c import default_sigint
from theodolite.dev.reliability.ptydevice import PtyDevice
from theodolite.laser.session_log import read_log
from theodolite.laser.setup import parse_setup, save_setup

DEADLINE_S = 120.0


def theodolite(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "theodolite.cli", *args],
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,  # Ctrl-C works even when the suite runs in the background
    )


def wait_for(predicate, what: str) -> None:
    end = time.monotonic() + DEADLINE_S
    while not predicate():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def interrupt(proc: subprocess.Popen) -> tuple[int, str, str]:
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=DEADLINE_S)
    return proc.returncode, out, err


def rows(path: Path) -> int:
    try:
        return read_csv(path).size
    except Exception:
        return 0


@pytest.mark.avr
def test_ctrl_c_in_collect_keeps_every_finished_cell_and_the_rerun_resumes(
    tmp_path, firmware_build
):
    out = tmp_path / "d.csv"
    proc = theodolite(
        "bearing", "collect", "--sim", "--sets", "1", "-o", str(out), "-q", cwd=tmp_path
    )
    wait_for(lambda: rows(out) >= 20, "two cells in the file")
    code, _, err = interrupt(proc)
    assert code == 130 and "Traceback" not in err and err.strip().endswith("interrupted"), err
    kept = read_csv(out)
    assert [p.name for p in tmp_path.iterdir()] == ["d.csv"]  # no temporary file left
    rerun = theodolite(
        "bearing", "collect", "--sim", "--sets", "1", "-o", str(out), "-q", cwd=tmp_path
    )
    stdout, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err
    assert stdout.startswith(f"resuming {out}")
    done = read_csv(out)
    assert done.size == 400
    before = {
        (a, d, r): tuple(s)
        for a, d, r, s in zip(
            kept.angle_deg, kept.distance_cm, kept.repeat, kept.intensities, strict=True
        )
    }
    after = {
        (a, d, r): tuple(s)
        for a, d, r, s in zip(
            done.angle_deg, done.distance_cm, done.repeat, done.intensities, strict=True
        )
    }
    assert all(after[k] == v for k, v in before.items())  # nothing measured before was lost


@pytest.mark.host
def test_ctrl_c_during_an_upload_says_the_commit_is_unknown_and_what_to_check(tmp_path):
    weights = tmp_path / "w.json"
    save_weights(weights, Weights.defaults())
    with PtyDevice("stall", "SET_WEIGHTS") as board:
        proc = theodolite("bearing", "upload", "--port", board.port, str(weights), cwd=tmp_path)
        wait_for(lambda: "SET_WEIGHTS" in board.log.requests, "SET_WEIGHTS at the board")
        code, _, err = interrupt(proc)
    assert code == 130 and "Traceback" not in err
    assert "may or may not hold the new weights" in err and "theodolite bearing info" in err


@pytest.mark.host
def test_ctrl_c_in_track_closes_the_log_with_every_printed_fix(tmp_path):
    session = next(p for p in examples.files() if p.name == "ccpu-session.ndjson")
    header, chunks = read_log(session)
    data = [d for _, d in chunks]
    save_setup(parse_setup(header["setup"]), tmp_path / "s.toml")
    master, slave = os.openpty()
    stop = threading.Event()

    def ccpu():  # the recorded session's bytes, over and over, as a CCPU would send them
        while not stop.is_set():
            for d in data:
                if stop.is_set():
                    return
                os.write(master, d)
                time.sleep(0.01)

    feeder = threading.Thread(target=ccpu, daemon=True)
    log = tmp_path / "run.log"
    try:
        proc = theodolite(
            "laser",
            "track",
            "--port",
            os.ttyname(slave),
            "--setup",
            "s.toml",
            "--log",
            str(log),
            cwd=tmp_path,
        )
        feeder.start()
        wait_for(
            lambda: (
                log.with_name("run.log.partial").exists()
                and log.with_name("run.log.partial").stat().st_size > 20_000
            ),
            "a few fixes logged",
        )
        code, out, err = interrupt(proc)
    finally:
        stop.set()
        feeder.join(5)
        os.close(master)
        os.close(slave)
    assert code in (0, 130) and "Traceback" not in err, err
    assert log.exists() and not log.with_name("run.log.partial").exists()
    printed = [line for line in out.splitlines() if line.startswith("{")]
    logged: list = []
    _, rx = read_log(log, logged)
    for _ in rx:
        pass
    assert printed and len(logged) == len(printed)
