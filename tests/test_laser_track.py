"""Fix assembly: one NDJSON record per complete set of angles, honest status on failures."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.laser.geometry import forward_angles
from theodolite.laser.setup import Setup
from theodolite.laser.track import FixAssembler, LaserAngle

pytestmark = pytest.mark.host

SETUP = Setup().with_changes(tool_offset_mm=(0.0, 0.0, 10.0))


def angles_of(point):
    return [float(a) for a in forward_angles(np.array(point), SETUP.baseline_mm)]


def test_complete_set_gives_tool_position_with_std():
    asm = FixAssembler(SETUP)
    phi = angles_of([900.0, 100.0, -200.0])
    assert asm.add(1.0, LaserAngle(0, phi[0])) is None
    assert asm.add(1.1, LaserAngle(1, phi[1])) is None
    fix = asm.add(1.2, LaserAngle(2, phi[2]))
    assert fix["status"] == "ok" and fix["seq"] == 0 and fix["t"] == 1.2
    np.testing.assert_allclose(fix["position_mm"], [900.0, 100.0, -190.0], atol=1e-3)
    assert all(s > 0 for s in fix["std_mm"])
    assert set(fix) == {"t", "seq", "position_mm", "std_mm", "status", "revs_per_fix"}


def test_failed_capture_and_degenerate_geometry_are_reported_not_guessed():
    asm = FixAssembler(SETUP)
    phi = angles_of([900.0, 100.0, -200.0])
    asm.add(0.0, LaserAngle(0, phi[0]))
    asm.add(0.1, LaserAngle(1, None, "no_hit"))
    fix = asm.add(0.2, LaserAngle(2, phi[2]))
    assert fix["status"] == "no_hit C" and fix["position_mm"] is None
    for laser, value in enumerate([np.deg2rad(100), np.deg2rad(100), 0.0]):
        fix = asm.add(1.0, LaserAngle(laser, value))
    assert fix["status"].startswith("degenerate:") and fix["seq"] == 1
    assert asm.counts == {"ok": 0, "failed": 2}
