"""Weights and the `theodolite.bearing-weights/2` file format (and reading /1)."""

from __future__ import annotations

import json
import math

import pytest

from theodolite.bearing.weights import (
    FRONT_SENSORS,
    PSI_DEG,
    Weights,
    WeightsError,
    load_weights,
    save_weights,
)
from theodolite.errors import TheodoliteError

pytestmark = pytest.mark.host


def test_conventions():
    assert PSI_DEG == (0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0)
    assert FRONT_SENSORS == (0, 1, 2, 6, 7)
    assert Weights.defaults().eta == (1.0,) * 8 and Weights.defaults().window == "front"
    assert issubclass(WeightsError, TheodoliteError)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"eta": (1.0,) * 7}, "eta has 7 values"),
        ({"eta": (1.0,) * 7 + (math.nan,)}, r"eta\[7\] \(IR8\) is nan"),
        ({"lam": (2.5,) + (1.0,) * 7}, r"lambda\[0\] \(IR1\) is 2.5"),
        ({"lam": (-0.1,) + (1.0,) * 7}, "must lie in"),
        ({"window": "sideways"}, "window 'sideways' is unknown"),
        ({"robot_id": 70000}, "robot_id"),
    ],
)
def test_invalid_weights_are_refused_with_one_line(kwargs, message):
    args = {"eta": (1.0,) * 8, "lam": (1.0,) * 8} | kwargs
    with pytest.raises(WeightsError, match=message) as info:
        Weights(**args)
    assert "\n" not in str(info.value)


def test_save_then_load_round_trips_with_meta(tmp_path):
    w = Weights(tuple(0.1 * i for i in range(8)), (1.0,) * 8, "rotating", 7)
    meta = {"mode": "eq3", "optimizer": "ga", "seed": 1, "fitness": {"J_deg2": 1.5}}
    path = tmp_path / "w.json"
    save_weights(path, w, **meta)
    doc = json.loads(path.read_text())
    assert doc["format"] == "theodolite.bearing-weights/2"
    assert doc["lambda"] == [1.0] * 8 and doc["psi_deg"] == list(PSI_DEG)
    loaded, loaded_meta = load_weights(path)
    assert loaded == w and loaded_meta == meta
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_missing_optional_meta_is_fine(tmp_path):
    path = tmp_path / "w.json"
    path.write_text(
        json.dumps({"format": "theodolite.bearing-weights/1", "eta": [1] * 8, "lambda": [1] * 8})
    )
    w, meta = load_weights(path)
    assert w == Weights.defaults() and meta == {}


@pytest.mark.parametrize(
    "doc,message",
    [
        ({"format": "other/1", "eta": [1] * 8, "lambda": [1] * 8}, "key 'format'"),
        ({"format": "theodolite.bearing-weights/1", "eta": [1] * 8}, "key 'lambda' is missing"),
        (
            {"format": "theodolite.bearing-weights/1", "eta": [1] * 8, "lambda": [3] * 8},
            r"lambda\[0\]",
        ),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_files_name_the_file_and_the_key(tmp_path, doc, message):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(WeightsError, match=message) as info:
        load_weights(path)
    assert str(path) in str(info.value)


def test_unreadable_and_non_json_files(tmp_path):
    with pytest.raises(WeightsError, match="cannot read weights file"):
        load_weights(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{not json")
    with pytest.raises(WeightsError, match="not JSON"):
        load_weights(tmp_path / "x.json")
