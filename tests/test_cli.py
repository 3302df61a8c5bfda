"""The theodolite command's top level."""

from __future__ import annotations

import subprocess
import sys

import pytest

from theodolite import __version__

pytestmark = pytest.mark.host


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "theodolite.cli", *args], capture_output=True, text=True
    )


def test_version():
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"theodolite {__version__}"


def test_help_explains_the_tool():
    proc = run("--help")
    assert proc.returncode == 0 and "IR bearing" in proc.stdout and "rotating-laser" in proc.stdout


def test_unknown_option_is_one_line_and_non_zero():
    proc = run("--frobnicate")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
