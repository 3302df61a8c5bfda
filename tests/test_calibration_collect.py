"""`theodolite bearing collect --sim`: the real firmware in simavr measures the plan."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import dataset, plans
from theodolite.bearing.scene import Robot
from theodolite.cli import main

pytestmark = pytest.mark.avr


def test_collect_on_the_virtual_board_matches_the_scene_and_resumes(
    firmware_build, tmp_path, capsys
):
    path = tmp_path / "board.csv"
    argv = ["bearing", "collect", "--sim", "--robot-seed", "3", "--sets", "1", "-o", str(path)]
    assert main(argv) == 0
    data = dataset.read_csv(path)
    plan = plans.get_plan("paper")
    assert data.size == plan.size
    # The firmware's READ_RAW of the simulated neighbour equals the scene model's own
    # emulation of it (noise off) within one ADC step.
    expect = Robot.from_seed(3).read_raw_batch(data.angle_deg, data.distance_cm, samples=1)
    assert np.abs(data.intensities - expect).max() <= 1
    before = path.read_bytes()
    capsys.readouterr()
    assert main(argv) == 0  # a complete file: nothing left to measure
    assert "resuming" in capsys.readouterr().out
    assert path.read_bytes() == before


def test_collect_needs_exactly_one_source(tmp_path, capsys):
    assert main(["bearing", "collect", "-o", str(tmp_path / "x.csv")]) == 2
    assert "either --port PORT" in capsys.readouterr().err
