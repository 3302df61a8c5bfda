"""Bearing weights (eta, lambda per sensor) and their file format `theodolite.bearing-weights/2`
(/1 files, without the range model and correction, are still read).

Conventions (GUIDE section 2): sensors IR1..IR8 at PSI_DEG, bearing 0 = IR1, clockwise positive.
The paper's weights live in [0, 2] (Section 3.2); the firmware stores them in Q2.14.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_text, load_json

PSI_DEG = (0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0)  # IR1..IR8
FRONT_SENSORS = (0, 1, 2, 6, 7)  # IR1, IR2, IR3, IR7, IR8: the paper's five sensors
WINDOWS = ("front", "rotating")
FORMAT = "theodolite.bearing-weights/2"
READ_FORMATS = ("theodolite.bearing-weights/1", FORMAT)  # /2 adds the optional "correction"
WEIGHT_MIN = 0.0
WEIGHT_MAX = 2.0
SENSORS = 8
ROBOT_ID_MAX = 0xFFFF  # a u16 in the EEPROM record
CORE_KEYS = ("format", "eta", "lambda", "psi_deg", "window", "robot_id")


class WeightsError(TheodoliteError):
    """Weights out of range, or a weights file that does not follow the format."""


def _check_values(name: str, values) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise WeightsError(f"{name} must be a list of {SENSORS} numbers: {exc}") from None
    if len(out) != SENSORS:
        raise WeightsError(f"{name} has {len(out)} values, expected {SENSORS} (IR1..IR8)")
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise WeightsError(f"{name}[{i}] (IR{i + 1}) is {v}: weights must be finite")
        if not WEIGHT_MIN <= v <= WEIGHT_MAX:
            raise WeightsError(
                f"{name}[{i}] (IR{i + 1}) is {v}: weights must lie in "
                f"[{WEIGHT_MIN:g}, {WEIGHT_MAX:g}]"
            )
    return out


@dataclass(frozen=True)
class Weights:
    """eta (intensity gains) and lam (angle scales) for IR1..IR8, the window and robot id."""

    eta: tuple[float, ...]
    lam: tuple[float, ...]
    window: str = "front"
    robot_id: int = 0

    def __post_init__(self):
        object.__setattr__(self, "eta", _check_values("eta", self.eta))
        object.__setattr__(self, "lam", _check_values("lambda", self.lam))
        if self.window not in WINDOWS:
            raise WeightsError(
                f"window {self.window!r} is unknown: use one of {', '.join(WINDOWS)}"
            )
        if not isinstance(self.robot_id, int) or not 0 <= self.robot_id <= ROBOT_ID_MAX:
            raise WeightsError(f"robot_id {self.robot_id!r} must be an integer 0..{ROBOT_ID_MAX}")

    @classmethod
    def defaults(cls, window: str = "front", robot_id: int = 0) -> Weights:
        """eta = lambda = 1: the paper's Eq. 1."""
        return cls((1.0,) * SENSORS, (1.0,) * SENSORS, window, robot_id)


def to_document(weights: Weights, **meta) -> dict:
    """The JSON document for a weights file (meta: mode, optimizer, seed, fitness, ...)."""
    clash = set(meta) & set(CORE_KEYS)
    if clash:
        raise WeightsError(f"meta keys {sorted(clash)} are set from the Weights themselves")
    doc = {
        "format": FORMAT,
        "eta": list(weights.eta),
        "lambda": list(weights.lam),
        "psi_deg": list(PSI_DEG),
        "window": weights.window,
        "robot_id": weights.robot_id,
    }
    doc.update(meta)
    return doc


def save_weights(path, weights: Weights, **meta) -> None:
    """Write a `theodolite.bearing-weights/2` file atomically."""
    atomic_write_text(Path(path), json.dumps(to_document(weights, **meta), indent=2) + "\n")


def from_document(doc, where: str) -> tuple[Weights, dict]:
    """Weights and the remaining meta keys from a parsed document; `where` names it in errors."""
    if not isinstance(doc, dict):
        raise WeightsError(f"{where}: expected a JSON object, found {type(doc).__name__}")
    if doc.get("format") not in READ_FORMATS:
        raise WeightsError(
            f"{where}: key 'format' is {doc.get('format')!r}, expected one of {list(READ_FORMATS)}"
        )
    for key in ("eta", "lambda"):
        if key not in doc:
            raise WeightsError(f"{where}: key {key!r} is missing")
    if "psi_deg" in doc and doc["psi_deg"] != list(PSI_DEG):
        raise WeightsError(f"{where}: key 'psi_deg' must be the nominal angles {list(PSI_DEG)}")
    try:
        weights = Weights(
            tuple(doc["eta"]) if isinstance(doc["eta"], list) else doc["eta"],
            tuple(doc["lambda"]) if isinstance(doc["lambda"], list) else doc["lambda"],
            doc.get("window", "front"),
            doc.get("robot_id", 0),
        )
    except WeightsError as exc:
        raise WeightsError(f"{where}: {exc}") from None
    meta = {k: v for k, v in doc.items() if k not in CORE_KEYS}
    return weights, meta


def load_weights(path) -> tuple[Weights, dict]:
    """Read a weights file; errors name the file and the bad key."""
    return from_document(load_json(path, "weights", WeightsError), str(path))
