"""`theodolite bearing simulate-dataset` and `calibrate` end to end (small GA settings)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from theodolite.bearing import dataset
from theodolite.bearing.weights import load_weights
from theodolite.cli import main

pytestmark = pytest.mark.host

SMALL_GA = ["--repeats", "3", "--generations", "8", "--population", "20"]


@pytest.fixture(scope="module")
def data_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "robot3.csv"
    assert (
        main(
            ["bearing", "simulate-dataset", "--robot-seed", "3", "--samples", "2", "-o", str(path)]
        )
        == 0
    )
    return path


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(["bearing", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_simulate_dataset_is_reproducible_and_valid(tmp_path, data_csv, capsys):
    again = tmp_path / "again.csv"
    code, out, _ = run(capsys, "simulate-dataset", "--robot-seed", 3, "--samples", 2, "-o", again)
    assert code == 0 and "400 rows" in out
    assert again.read_bytes() == data_csv.read_bytes()
    ds = dataset.read_csv(again)
    assert ds.size == 400 and ds.intensities.max() <= 1023
    other = tmp_path / "other.csv"
    run(capsys, "simulate-dataset", "--robot-seed", 4, "--samples", 2, "-o", other)
    assert other.read_bytes() != data_csv.read_bytes()


def test_dense_plan(tmp_path, capsys):
    path = tmp_path / "dense.csv"
    code, _, _ = run(capsys, "simulate-dataset", "--robot-seed", 1, "--plan", "dense", "-o", path)
    assert code == 0
    assert dataset.read_csv(path).size == 550


def test_calibrate_lsq_writes_the_weights_format(tmp_path, data_csv, capsys):
    out_path = tmp_path / "w.json"
    code, out, _ = run(
        capsys, "calibrate", data_csv, "--optimizer", "lsq", "--engine", "float", "-o", out_path
    )
    assert code == 0
    doc = json.loads(out_path.read_text())
    assert doc["format"] == "theodolite.bearing-weights/2"
    assert {"eta", "lambda", "psi_deg", "window", "mode", "optimizer", "seed"} <= set(doc)
    assert {"dataset_sha256", "robot_id", "fitness"} <= set(doc)
    assert doc["dataset_sha256"] == dataset.read_csv(data_csv).sha256
    assert doc["mode"] == "eta" and doc["optimizer"] == "lsq" and doc["window"] == "front"
    assert [doc["eta"][i] for i in (3, 4, 5)] == [1.0, 1.0, 1.0]  # outside the fit
    assert doc["lambda"] == [1.0] * 8
    fitness = doc["fitness"]
    assert fitness["rms_deg"] == pytest.approx(np.sqrt(fitness["J_deg2"]))
    assert fitness["holdout_rms_deg"] is None
    # The table of Tables 4 / 6 and the before/after figures are printed.
    assert "Eq. 1 (uncalibrated)" in out and "eta lsq" in out and "RMS" in out
    load_weights(out_path)


def test_calibration_improves_and_evaluate_agrees(tmp_path, data_csv, capsys):
    out_path = tmp_path / "w.json"
    run(
        capsys,
        "calibrate",
        data_csv,
        "--mode",
        "eta-lambda",
        "--starts",
        2,
        "--engine",
        "float",
        "-o",
        out_path,
    )
    rms_after = json.loads(out_path.read_text())["fitness"]["rms_deg"]
    _, before, _ = run(capsys, "evaluate", data_csv, "--json", "--engine", "float")
    _, after, _ = run(
        capsys, "evaluate", data_csv, "--weights", out_path, "--json", "--engine", "float"
    )
    assert json.loads(after)["rms_deg"] == pytest.approx(rms_after)
    assert rms_after < 0.6 * json.loads(before)["rms_deg"]


def test_ga_is_bit_for_bit_reproducible_from_the_seed(tmp_path, data_csv, capsys):
    paths = [tmp_path / f"w{i}.json" for i in range(3)]
    for path, seed in zip(paths, (7, 7, 8), strict=True):
        code, _, _ = run(
            capsys,
            "calibrate",
            data_csv,
            "--optimizer",
            "ga",
            *SMALL_GA,
            "--seed",
            seed,
            "--engine",
            "float",
            "-o",
            path,
        )
        assert code == 0
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert paths[0].read_bytes() != paths[2].read_bytes()


def test_de_runs_and_is_reproducible(tmp_path, data_csv, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        assert (
            run(
                capsys, "calibrate", data_csv, "--optimizer", "de", "--engine", "float", "-o", path
            )[0]
            == 0
        )
    assert a.read_bytes() == b.read_bytes()


def test_holdout_and_plots(tmp_path, data_csv, capsys):
    out_path, plots = tmp_path / "w.json", tmp_path / "figs"
    code, out, _ = run(
        capsys,
        "calibrate",
        data_csv,
        "--optimizer",
        "ga",
        "--mode",
        "eta-lambda",
        *SMALL_GA,
        "--holdout",
        0.25,
        "--plots",
        plots,
        "--engine",
        "float",
        "-o",
        out_path,
    )
    assert code == 0
    assert "held out 100 rows" in out and "RMS (deg) by distance" in out
    assert json.loads(out_path.read_text())["fitness"]["holdout_rms_deg"] > 0
    names = sorted(p.name for p in plots.iterdir())
    assert names == sorted(
        [
            "error_spread_eta_lambda.png",
            "error_spread_uncalibrated.png",
            "error_vs_distance_eta_lambda.png",
            "error_vs_distance_uncalibrated.png",
            "fitness_eta_lambda.png",
            "weights_eta_lambda.png",
        ]
    )
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in plots.iterdir())


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--holdout", "1.5"], "--holdout 1.5 must be strictly between 0 and 1"),
        (["--optimizer", "ga", "--population", "7"], "population must be an even number"),
    ],
)
def test_bad_settings_are_one_line_errors_and_write_nothing(
    tmp_path, data_csv, capsys, extra, message
):
    out_path = tmp_path / "w.json"
    code, _, err = run(capsys, "calibrate", data_csv, *extra, "--engine", "float", "-o", out_path)
    assert code == 2
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert not out_path.exists()


def test_missing_dataset_is_a_clear_error(tmp_path, capsys):
    code, _, err = run(capsys, "calibrate", tmp_path / "none.csv", "-o", tmp_path / "w.json")
    assert code == 2 and "no such dataset file" in err
