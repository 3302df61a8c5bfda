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
    ("bearing", "evaluate", "weights", "binary"),
    ("bearing", "layout", "weights", "malformed: psi not a list"),
    ("bearing", "layout", "plot", "same as --weights"),
    ("bearing", "calibrate", "output", "same as --data"),
    ("bearing", "calibrate", "plots", "under a regular file"),
    ("bearing", "simulate-dataset", "robot_seed", "value -1"),
    ("bearing", "simulate-dataset", "heterogeneity", "value nan"),
    ("laser", "replay", "png", "same as --log"),
    ("laser", "calibrate-geometry", "output", "same as --points"),
    ("laser", "plan", "room", "malformed: tiny step"),
    ("laser", "plan", "room", "malformed: obstacles a number"),
    ("laser", "replay", "log", "malformed: record a list"),
    ("laser", "setup", "file", "binary"),
    ("bearing", "info", "port", "port bad-enum"),
    ("bearing", "read", "port", "port bad-counts"),
    ("bearing", "info", "port", "port busy"),
    ("bearing", "upload", "port", "port vanish on SET_WEIGHTS"),
    ("bearing", "upload", "port", "port vanish on GET_WEIGHTS"),
]


@pytest.mark.parametrize("group,command,dest,kind", FOUND, ids=[" ".join(f) for f in FOUND])
def test_a_case_the_campaign_found_stays_fixed(group, command, dest, kind):
    bad = next(
        b
        for b in host.all_cases()
        if b.cmd == (group, command) and b.dest == dest and b.kind == kind
    )
    outcome = host.run_case(bad, 1)
    assert outcome.problems == [], outcome.stderr
    if bad.must_refuse:
        assert outcome.code == bad.expect


def test_an_upload_cut_off_says_whether_the_weights_were_committed():
    bad = next(
        b
        for b in host.all_cases()
        if b.cmd == ("bearing", "upload") and b.kind == "port vanish on GET_WEIGHTS"
    )
    assert "new weights were committed (slot A, sequence 3)" in host.run_case(bad, 1).stderr
    bad = next(
        b
        for b in host.all_cases()
        if b.cmd == ("bearing", "upload") and b.kind == "port vanish on SET_WEIGHTS"
    )
    assert "may or may not hold the new weights" in host.run_case(bad, 1).stderr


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
