"""The range model and range-aware bearing correction on the host: weights files /1 and /2,
the fit on a simulated robot judged between its cells, saturation flags, neighbour gains,
the CLI's range figures and the EEPROM image."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from theodolite.bearing import correction, eeprom_image, plans
from theodolite.bearing import dataset as ds_mod
from theodolite.bearing import evaluate as ev_mod
from theodolite.bearing.calibration import FitSettings, fit, fit_correction
from theodolite.bearing.weights import Weights, WeightsError, load_weights, save_weights
from theodolite.cli import main as cli_main

pytestmark = pytest.mark.host


@pytest.fixture(scope="module")
def robot3():
    """Robot 3 calibrated on plan range; its held-out plan range-between."""
    train, _ = ds_mod.simulate_plan(3, plans.get_plan("range"))
    held, _ = ds_mod.simulate_plan(3, plans.get_plan("range-between"), noise_seed=1003)
    weights = fit(train, FitSettings(mode="eta-lambda", optimizer="lsq", starts=2)).weights
    return train, held, weights, fit_correction(train, weights)


def test_a_v1_file_loads_with_no_correction(tmp_path):
    path = tmp_path / "w1.json"
    doc = {"format": "theodolite.bearing-weights/1", "eta": [1] * 8, "lambda": [1] * 8}
    path.write_text(json.dumps(doc))
    weights, meta = load_weights(path)
    assert weights == Weights.defaults()
    assert correction.from_meta(meta, str(path)) is None


def test_a_v2_file_round_trips_its_correction(tmp_path, robot3):
    _, _, weights, corr = robot3
    path = tmp_path / "w2.json"
    save_weights(path, weights, correction=corr.to_document())
    doc = json.loads(path.read_text())
    assert doc["format"] == "theodolite.bearing-weights/2"
    _, meta = load_weights(path)
    assert correction.from_meta(meta, str(path)) == corr


@pytest.mark.parametrize(
    "change, message",
    [
        ({"gain_log2_q5": [0] * 8}, "gain_q5 must be 9 integers"),
        ({"range_log2_q11": [-1] * 9}, "range_q11 must be 9 integers in 0..32767"),
        ({"range_on": False}, "needs the range model"),
        ({"bearing_steps": "x"}, "missing or bad entry"),
    ],
)
def test_a_bad_correction_is_a_one_line_error(tmp_path, robot3, change, message):
    _, _, weights, corr = robot3
    path = tmp_path / "bad.json"
    save_weights(path, weights, correction={**corr.to_document(), **change})
    with pytest.raises(WeightsError, match=message):
        correction.from_meta(load_weights(path)[1], str(path))


def test_correction_off_is_eq3_unchanged(robot3):
    _, held, weights, _ = robot3
    plain = ev_mod.evaluate(held, weights)
    off = ev_mod.evaluate(held, weights, "kernel", correction.OFF)
    np.testing.assert_array_equal(plain.errors, off.errors)
    range_only = correction.Correction(robot3[3].range_q11, robot3[3].gain_q5, range_on=True)
    ranged = ev_mod.evaluate(held, weights, "kernel", range_only)
    np.testing.assert_array_equal(plain.errors, ranged.errors)  # range alone: Eq. 3's bearing
    assert ranged.has_range and not off.has_range


def test_the_correction_generalises_between_the_trained_cells(robot3):
    _, held, weights, corr = robot3
    plain = ev_mod.evaluate(held, weights)
    corrected = ev_mod.evaluate(held, weights, "kernel", corr)
    assert corrected.rms < 0.6 * plain.rms  # robot 3: 0.47x in the bench
    stats = corrected.range_stats()
    assert stats["range_rel_rms"] < 0.10 and 0 < stats["range_nearer_share"] < 0.2
    assert 0 < stats["range_refused_share"] < 1  # robot 3 has sectors without range


def test_saturated_readings_are_flagged_nearer_with_an_upper_bound(robot3):
    _, held, weights, corr = robot3
    res = correction.range_batch(
        held.intensities, np.zeros(len(held.intensities), int), weights, corr
    )
    s = held.intensities[res.status == correction.RANGE_STATUS["OK"]][:1].repeat(2, axis=0)
    res = correction.range_batch(s, [0b1, 0], weights, corr)  # IR1 saturated, then not
    assert res.status.tolist() == [correction.RANGE_STATUS["NEARER"], correction.RANGE_STATUS["OK"]]
    assert res.range_01mm[0] == res.range_01mm[1] > 0


@pytest.mark.parametrize("seed", [2, 4])
def test_fit_refuses_range_only_where_the_training_readings_miss_it(seed):
    """Robot 2's intensities give range everywhere: no node unresolved. Robot 4's do not
    between 7.5 and 15 deg (its strongest receiver reads more at 19.5 cm than at 5.5 cm):
    those nodes are unresolved, and what the board still reports meets the target."""
    from theodolite.bearing import kernel
    from theodolite.dev.bench import range_correction as rc

    train = rc.robot_data(seed, "range")
    weights = fit(train, FitSettings(mode="eta-lambda", optimizer="lsq")).weights
    raw, status, _ = kernel.bearing_batch_raw(train.intensities, weights)
    ok = status == kernel.STATUS_OK
    corr = fit_correction(train, weights)
    rms, _ = correction.node_rel_rms(
        corr,
        train.distance_cm,
        raw,
        ok,
        train.intensities,
        correction.saturation_mask(train.intensities),
    )
    resolved = ~np.array(corr.unresolved)
    assert np.all(rms[resolved] <= correction.UNRESOLVED_REL_RMS)
    reported = ev_mod.evaluate(train, weights, "kernel", corr).range_stats()
    everywhere = fit_correction(train, weights, unresolved_rel_rms=None)
    if seed == 2:
        assert resolved.all() and corr == everywhere
    else:
        sector = np.array([7.5, 11.25, 15.0]) / kernel.BAM16_DEG  # the non-monotonic sector
        assert correction.refused(corr, sector.astype(np.int64)).all() and resolved.any()
        assert reported["range_rel_rms"] <= correction.RANGE_TARGET_REL
        unrefused = ev_mod.evaluate(train, weights, "kernel", everywhere).range_stats()
        assert unrefused["range_rel_rms"] > 2 * correction.RANGE_TARGET_REL


def test_an_unresolved_node_refuses_range_and_keeps_the_bearing(robot3):
    """G = -128 at a node: range NONE (0) on its two segments, everything else as with G = 0
    there, the corrected bearing included."""
    from theodolite.bearing import kernel

    _, held, weights, corr = robot3
    g = list(corr.without_refusal().gain_q5)
    g[6] = 0
    free = replace(corr, gain_q5=tuple(g))
    g[6] = correction.UNRESOLVED
    one = replace(corr, gain_q5=tuple(g))
    s, sat = held.intensities, correction.saturation_mask(held.intensities)
    a, b = (
        correction.range_batch(s, sat, weights, one),
        correction.range_batch(s, sat, weights, free),
    )
    raw, status, _ = kernel.bearing_batch_raw(s, weights)
    it, _ = correction.theta_node(raw)
    sector = ((it == 5) | (it == 6)) & (status == kernel.STATUS_OK)
    assert sector.sum() > 20 and (~sector).sum() > 20
    assert np.any(b.status[sector] == correction.RANGE_STATUS["OK"])  # range there before
    np.testing.assert_array_equal(a.angle, b.angle)
    assert (
        np.all(a.status[sector] == correction.RANGE_STATUS["NONE"])
        and not a.range_01mm[sector].any()
    )
    np.testing.assert_array_equal(a.status[~sector], b.status[~sector])
    np.testing.assert_array_equal(a.range_01mm[~sector], b.range_01mm[~sector])


def test_a_stronger_neighbour_reads_nearer_and_its_gain_undoes_it(robot3):
    from theodolite.dev.bench import range_correction as rc

    _, _, weights, corr = robot3
    strong = rc.robot_data(3, "range-between", 1.2)
    raw = ev_mod.evaluate(strong, weights, "kernel", corr)
    gain = rc.rig_gain(1.2)
    assert gain == pytest.approx(1.2, abs=0.01)
    known = ev_mod.evaluate(strong, weights, "kernel", corr, neighbour_gain=gain)
    ok = raw.extra["range_status"] == 0
    assert np.median(raw.extra["range_cm"][ok] / strong.distance_cm[ok]) < 0.97
    assert known.range_stats()["range_rel_rms"] < raw.range_stats()["range_rel_rms"]


def test_the_eeprom_image_holds_the_correction_record(robot3):
    _, _, weights, corr = robot3
    data = eeprom_image.image(weights, "A", 3, corr)
    rec = data[0x080 : 0x080 + eeprom_image.CORR_RECORD_BYTES]
    assert rec == eeprom_image.encode_correction(corr, 3)
    assert data[0x100:0x152] == b"\xff" * 0x52  # slot B erased


def test_cli_calibrate_with_correction_then_evaluate_json(tmp_path, capsys):
    train, held = tmp_path / "range.csv", tmp_path / "between.csv"
    for plan, path, noise in (("range", train, "5"), ("range-between", held, "105")):
        assert cli_main(
            ["bearing", "simulate-dataset", "--robot-seed", "2", "--plan", plan,
             "--noise-seed", noise, "-o", str(path)]
        ) == 0  # fmt: skip
    out = tmp_path / "w.json"
    args = ["bearing", "calibrate", str(train), "--mode", "eta"]
    assert cli_main([*args, "--correction", "range", "--emitter-gain", "1.1", "-o", str(out)]) == 0
    assert "range error by distance" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["correction"]["emitter_gain"] == 1.1 and doc["correction"]["bearing_on"]
    assert cli_main(["bearing", "evaluate", str(held), "--weights", str(out), "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in ("rms_deg", "range_rms_cm", "range_rel_rms", "range_max_rel_error"):
        assert figures[key] > 0
    assert 0 <= figures["range_refused_share"] < 1 and 0 < figures["range_nearer_share"] < 1
    assert set(figures["range_by_distance"]) == {f"{d:g}" for d in np.arange(5.5, 20, 1.0)}
