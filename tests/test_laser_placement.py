"""Transmitter placement: line of sight, exact vs greedy set cover, room validation, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from theodolite.laser.placement import (
    Box,
    RoomError,
    _segments_hit_box,
    coverage,
    parse_room,
    solve,
)

pytestmark = pytest.mark.host


def room_doc(**over):
    # A wall at x = 4000..4200 across the whole room: each side needs its own transmitter.
    doc = {
        "format": "theodolite.laser-room/1",
        "room": {"min": [0, 0, 0], "max": [8000, 4000, 3000]},
        "obstacles": [{"min": [4000, 0, 0], "max": [4200, 4000, 3000]}],
        "field": {"min": [500, 500, 1000], "max": [7500, 3500, 1000], "step_mm": 1000},
        "candidates": {"min": [0, 0, 2900], "max": [8000, 4000, 2900], "step_mm": 1000},
        "max_range_mm": 10000,
    }
    doc.update(over)
    return doc


def test_segment_box_test():
    box = Box(np.array([1.0, -1, -1]), np.array([2.0, 1, 1]))
    start = np.zeros(3)
    ends = np.array([[3.0, 0, 0], [0.5, 0, 0], [3.0, 3, 0], [3.0, 0, 3.3], [1.5, 0, 0]])
    assert _segments_hit_box(start, ends, box).tolist() == [True, False, False, False, True]
    # A segment along an axis, outside the slab of another axis, is never blocked.
    assert not _segments_hit_box(np.array([0.0, 5, 0]), np.array([3.0, 5, 0]), box)


def test_wall_needs_one_transmitter_per_side():
    room = parse_room(room_doc())
    cover = coverage(room)
    plan = solve(cover)
    assert plan.method == "exact (milp)" and len(plan.chosen) == 2 and plan.lower_bound == 2
    sides = np.sign(room.candidates[plan.chosen, 0] - 4100)
    assert sorted(sides.tolist()) == [-1, 1]
    assert cover[:, plan.chosen].any(axis=1).all()


def test_exact_beats_greedy_on_a_classic_instance():
    # Optimum {0..3} + {4..7}; greedy first takes the bigger set 2 and then needs two more.
    cover = np.zeros((8, 4), bool)
    cover[[0, 1, 2, 3], 0] = True
    cover[[4, 5, 6, 7], 1] = True
    cover[[0, 1, 2, 4, 5], 2] = True
    cover[[3, 6], 3] = True
    exact = solve(cover)
    greedy = solve(cover, exact_max=0)
    assert exact.method == "exact (milp)" and sorted(exact.chosen.tolist()) == [0, 1]
    assert greedy.method == "greedy" and len(greedy.chosen) == 3
    assert greedy.lower_bound <= 2


def test_range_limit_leaves_points_uncoverable_and_reported():
    far = parse_room(
        room_doc(obstacles=[], candidates={"points": [[0, 0, 2900]]}, max_range_mm=3500.0)
    )
    cover = coverage(far)
    plan = solve(cover)
    dist = np.linalg.norm(far.field - [0, 0, 2900], axis=1)
    assert plan.uncoverable.tolist() == np.flatnonzero(dist > 3500.0).tolist()
    assert len(plan.uncoverable) > 0 and len(plan.chosen) == 1


@pytest.mark.parametrize(
    "over, words",
    [
        ({"format": "x"}, "format"),
        ({"max_range_mm": -1}, "max_range_mm"),
        ({"field": {"min": [0, 0, 0], "max": [1, 1, 1], "step_mm": 0}}, "step_mm"),
        ({"field": {"min": [0, 0, 0], "max": [9000, 1, 1], "step_mm": 100}}, "outside the room"),
        ({"room": {"min": [0, 0, 0], "max": [0, 1, 1]}}, "max must exceed min"),
        ({"field": {"min": [0, 0, 0], "max": [8000, 4000, 3000], "step_mm": 1}}, "coarser"),
    ],
)
def test_room_validation(over, words):
    with pytest.raises(RoomError, match=words):
        parse_room(room_doc(**over))


def test_cli_plan_writes_png_and_plan(tmp_path):
    (tmp_path / "room.json").write_text(json.dumps(room_doc()))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "theodolite.cli",
            "laser",
            "plan",
            str(tmp_path / "room.json"),
            "--png",
            str(tmp_path / "cov.png"),
            "-o",
            str(tmp_path / "plan.json"),
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["transmitters"] == 2 and out["method"] == "exact (milp)"
    assert (tmp_path / "cov.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "plan.json").read_text()) == out
    (tmp_path / "bad.json").write_text("{nope")
    bad = subprocess.run(
        [sys.executable, "-m", "theodolite.cli", "laser", "plan", str(tmp_path / "bad.json")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "not JSON" in bad.stderr and "Traceback" not in bad.stderr
