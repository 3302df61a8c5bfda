"""The whole loop on the virtual board: collect -> calibrate -> evaluate -> upload -> bearings.

The weights fitted on the host, uploaded over the serial protocol, make the firmware in
simavr report for every held-out cell exactly the bearing that `evaluate` predicts.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from theodolite.bearing import dataset, evaluate, model
from theodolite.bearing.client import MonaClient
from theodolite.bearing.weights import load_weights
from theodolite.cli import main
from theodolite.dev.board import VirtualBoard

REPO = Path(__file__).resolve().parents[1]
ROBOT = 5


@pytest.mark.avr
def test_full_loop_on_the_virtual_board(firmware_build, tmp_path, capsys):
    lib = subprocess.run(["make", "-s", "-C", str(REPO / "firmware-avr"), "host-lib"])
    assert lib.returncode == 0
    data_csv, weights_json = tmp_path / "robot.csv", tmp_path / "weights.json"
    collect = ["bearing", "collect", "--sim", "--robot-seed", str(ROBOT), "--sets", "1"]
    assert main([*collect, "-o", str(data_csv)]) == 0
    calibrate = ["bearing", "calibrate", str(data_csv), "--mode", "eta-lambda", "--holdout", "0.25"]
    assert main([*calibrate, "-o", str(weights_json)]) == 0
    capsys.readouterr()
    weights, meta = load_weights(weights_json)

    data = dataset.read_csv(data_csv)
    held = data.subset(dataset.holdout_mask(data, 0.25, seed=0))
    first_of_cell = held.repeat == 0
    counts = held.intensities[first_of_cell]
    predicted, _ = evaluate.estimate(counts, weights, "kernel")

    elf, harness = firmware_build / "mona.elf", firmware_build / "virtual_board"
    with VirtualBoard(elf, harness, robot_seed=ROBOT) as board, MonaClient.open(board.port) as c:
        c.handshake()
        c.set_weights(weights)
        onboard = []
        for row in counts:
            board.set_raw(row)
            c.read_raw(1)  # let the new scene fill the sample window
            bearing = c.get_bearing()
            assert bearing.s == tuple(int(v) for v in row)
            onboard.append(bearing.deg)
    np.testing.assert_array_equal(onboard, predicted)

    # The board's errors on the held-out cells are the ones evaluate reports.
    errors = model.wrap_deg(held.angle_deg[first_of_cell] - np.asarray(onboard))
    held_csv = tmp_path / "held.csv"
    dataset.write_csv(held_csv, held.subset(first_of_cell))
    assert (
        main(["bearing", "evaluate", str(held_csv), "--weights", str(weights_json), "--json"]) == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["rms_deg"] == pytest.approx(float(np.sqrt(np.mean(errors**2))), abs=1e-9)
    # ... and calibration helps on those unseen cells.
    assert main(["bearing", "evaluate", str(held_csv), "--json"]) == 0
    uncalibrated = json.loads(capsys.readouterr().out)
    assert report["rms_deg"] < 0.5 * uncalibrated["rms_deg"]
    assert meta["fitness"]["holdout_rms_deg"] > 0
