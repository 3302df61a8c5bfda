"""Evaluation: Eq. 1 by default, the JSON report, and float model vs firmware kernel."""

from __future__ import annotations

import json

import numpy as np
import pytest

from theodolite.bearing import dataset, evaluate, model, optimize, plans
from theodolite.bearing.calibration import weights_from_params
from theodolite.bearing.scene import Robot
from theodolite.bearing.weights import Weights
from theodolite.cli import main
from theodolite.errors import TheodoliteError


def simulated(seed: int = 2) -> dataset.Dataset:
    rng = np.random.default_rng(seed)
    return dataset.simulate(Robot.from_seed(seed), plans.get_plan("paper"), 2, rng=rng)


@pytest.mark.host
def test_default_is_eq_1_on_the_front_window():
    ds = simulated()
    ev = evaluate.evaluate(ds, None, "float")
    assert ev.j == pytest.approx(float(model.fitness_j(ds.angle_deg, ds.intensities)))
    assert ev.rms == pytest.approx(np.sqrt(ev.j))
    by = ev.mean_error_by_angle()
    assert set(by) == {-30.0, -15.0, 0.0, 15.0, 30.0}
    assert by[15.0] == pytest.approx(float(ev.errors[ds.angle_deg == 15].mean()))


@pytest.mark.host
def test_json_has_the_documented_keys(tmp_path, capsys):
    path = tmp_path / "d.csv"
    dataset.write_csv(path, simulated())
    assert main(["bearing", "evaluate", str(path), "--json", "--engine", "float"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"M", "J_deg2", "rms_deg", "mean_error_by_angle", "max_abs_error_deg"} <= set(doc)
    assert doc["M"] == 400
    assert set(doc["mean_error_by_angle"]) == {"-30", "-15", "0", "15", "30"}
    assert doc["rms_deg"] == pytest.approx(np.sqrt(doc["J_deg2"]))


@pytest.mark.host
def test_bad_dataset_names_line_and_column(tmp_path, capsys):
    path = tmp_path / "d.csv"
    path.write_text(",".join(dataset.COLUMNS) + "\n15,6,0,100,20,0,0,0,0,0,x\n")
    assert main(["bearing", "evaluate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"error: {path}:2:11: column ir8: 'x' is not a number"


@pytest.mark.host
def test_float_model_and_kernel_agree_within_0_02_deg():
    """Where every weight in use is well resolved, the float model is the kernel to 0.02 deg.

    Not for every fit: the kernel rounds its coefficient rows to int16 relative to the
    largest, so an eta of ~0.02 next to an eta of 1 keeps ~9 bits and bearings move by up to
    ~0.1 deg (docs/bearing-calibration.md); calibrate prints the figure for every fit and
    scores with the kernel itself.
    """
    for seed in (1, 2):
        ds = simulated(seed)
        assert evaluate.agreement_deg(ds, Weights.defaults()) < 0.02
        fit = optimize.fit_lsq(ds.angle_deg, ds.intensities, "eta")
        assert evaluate.agreement_deg(ds, weights_from_params(fit.params, "eta")) < 0.02


@pytest.mark.host
def test_kernel_and_float_model_give_the_same_fitness_for_fitted_weights():
    """What the optimisers minimise (float J) is what the firmware will achieve (kernel J)."""
    for seed in (2, 4, 5):
        ds = simulated(seed)
        for mode in ("eta", "eta-lambda"):
            fit = optimize.fit_lsq(ds.angle_deg, ds.intensities, mode, starts=2)
            weights = weights_from_params(fit.params, mode)
            k, f = evaluate.evaluate(ds, weights, "kernel"), evaluate.evaluate(ds, weights, "float")
            assert k.rms == pytest.approx(f.rms, rel=0.005)
            assert evaluate.agreement_deg(ds, weights) < 0.2


@pytest.mark.host
def test_kernel_engine_scores_like_the_float_model():
    ds = simulated()
    k, f = evaluate.evaluate(ds, None, "kernel"), evaluate.evaluate(ds, None, "float")
    assert k.engine == "kernel"
    assert k.rms == pytest.approx(f.rms, abs=0.02)


@pytest.mark.host
def test_auto_engine_is_the_kernel_and_unknown_engines_are_refused():
    """The kernel is numpy in the package: no library to build, so "auto" always means it."""
    assert evaluate.resolve_engine("auto") == "kernel"
    assert evaluate.evaluate(simulated(), None).engine == "kernel"
    with pytest.raises(TheodoliteError, match="unknown"):
        evaluate.resolve_engine("fixed")
