"""`theodolite bench laser --quick` runs and ends with its machine-readable line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.host


def test_bench_quick_prints_table_and_json_last_line():
    proc = subprocess.run(
        [sys.executable, "-m", "theodolite.cli", "bench", "laser", "--quick"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0].split()[:2] == ["figure", "measured"]
    out = json.loads(lines[-1])
    assert out["triangulation_fixes_per_s"] > 0 and 0 <= out["mc_vs_analytic_max_rel"] < 1
    assert out["decode_x_line_rate_1mbaud"] > 0 and out["pipeline_x_line_rate_1mbaud"] > 0
    assert 0 < out["track_latency_ms_median"] <= out["track_latency_ms_p95"]
