"""make deps is idempotent: with everything installed it changes nothing and says so."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.host
def test_second_make_deps_does_nothing():
    stamp = REPO / ".venv" / ".theodolite-deps"
    before = stamp.stat().st_mtime_ns
    proc = subprocess.run(["make", "-s", "deps"], cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "deps: all in place"
    assert stamp.stat().st_mtime_ns == before
