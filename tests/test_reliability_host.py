"""Campaign 5 in make test: the command list from the parser, and the cases the first probe
and the full campaign found, each kept as a regression (one `python -m theodolite.cli` run)."""

from __future__ import annotations

import os
import stat

import pytest

from theodolite.dev.reliability import campaign_host_input as host
from theodolite.fileio import atomic_write_text
from theodolite.laser.session_log import LogError, SessionLog

pytestmark = pytest.mark.host


def test_every_argument_of_every_command_has_a_role():
    assert host.unclassified() == []
    names = {c.key for c in host.commands()}
    assert {("bearing", "upload"), ("laser", "track"), ("laser", "replay")} <= names
    assert {b.cmd for b in host.all_cases()} >= names - {
        c.key for c in host.commands() if c.group in host.SKIP_GROUPS
    }


FOUND = [  # (command, argument, kind): each gave a traceback, a clobbered input or a hang
    ("bearing", "layout", "weights", "malformed: deep nesting"),
    ("bearing", "layout", "weights", "malformed: psi not a list"),
    ("bearing", "layout", "plot", "same as --weights"),
    ("bearing", "calibrate", "output", "same as --data"),
    ("bearing", "calibrate", "plots", "under a regular file"),
    ("bearing", "simulate-dataset", "robot_seed", "value -1"),
    ("laser", "replay", "png", "same as --log"),
    ("laser", "calibrate-geometry", "output", "same as --points"),
    ("laser", "plan", "room", "malformed: tiny step"),
    ("laser", "replay", "log", "malformed: record a list"),
    ("laser", "setup", "file", "binary"),
    ("bearing", "info", "port", "port bad-enum"),
    ("bearing", "read", "port", "port bad-counts"),
    ("bearing", "info", "port", "port busy"),
    ("bearing", "upload", "port", "port vanish on SET_WEIGHTS"),
    ("bearing", "upload", "port", "port vanish on GET_WEIGHTS"),
    ("bearing", "collect", "port", "port bad-counts"),  # wrote 65535 into the CSV
    ("bearing", "collect", "port", "port vanish on READ_RAW"),
    ("bearing", "watch", "port", "port vanish on STREAM"),
    ("bearing", "info", "port", "port stream"),  # waited for ever while BEARINGs came
    ("laser", "track", "log", "same as --setup"),
    ("sim", "demo", "heterogeneity", "value inf"),
    ("examples", "list", "copy", "a regular file"),
    ("bearing", "watch", "port", "port bad-counts"),  # a silent stream was exit 2
]


def test_the_cases_the_campaign_found_stay_fixed():
    from concurrent.futures import ThreadPoolExecutor

    cases = host.all_cases()
    chosen = [next(b for b in cases if (*b.cmd, b.dest, b.kind) == found) for found in FOUND]
    with ThreadPoolExecutor(host.WORKERS) as pool:  # each case is its own process
        outcomes = list(pool.map(lambda b: host.run_case(b, 1), chosen))
    failed = {
        b.describe(): (o.problems, o.stderr[-300:])
        for b, o in zip(chosen, outcomes, strict=True)
        if o.problems or (b.must_refuse and o.code != b.expect)
    }
    assert failed == {}
    said = {b.kind: o.stderr for b, o in zip(chosen, outcomes, strict=True) if b.cmd[1] == "upload"}
    # an upload cut off says whether the weights were committed, and what to check
    assert "new weights were committed (slot A, sequence 3)" in said["port vanish on GET_WEIGHTS"]
    assert "may or may not hold the new weights" in said["port vanish on SET_WEIGHTS"]


def test_written_files_honour_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o640
    (tmp_path / "a.txt").chmod(0o604)
    atomic_write_text(tmp_path / "a.txt", "y")  # an existing file keeps its mode
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o604


def test_a_log_never_truncates_the_partial_log_of_an_interrupted_session(tmp_path):
    (tmp_path / "run.log.partial").write_text("the only record of a crashed session\n")
    with pytest.raises(LogError, match="interrupted session"):
        SessionLog(tmp_path / "run.log", "", "test")
    assert (tmp_path / "run.log.partial").read_text() == "the only record of a crashed session\n"


def test_watch_refuses_a_negative_count_before_opening_the_port(capsys):
    from theodolite.cli import main

    assert main(["bearing", "watch", "--port", "/dev/no-such-port", "--count", "-1"]) == 2
    assert "--count must be >= 0" in capsys.readouterr().err
