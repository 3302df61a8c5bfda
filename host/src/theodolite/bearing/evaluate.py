"""Scoring weights on a dataset: J, RMS, per-angle mean errors, cell tables.

Two engines compute the bearings: "kernel", the firmware's fixed-point arithmetic bit for bit
(theodolite.bearing.kernel, what the robot will report), and "float", the float64 model of
Eq. 3 that the optimisers use. `agreement_deg` measures how far apart they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from theodolite.bearing import correction as corr_mod
from theodolite.bearing import model
from theodolite.bearing.dataset import Dataset
from theodolite.bearing.weights import Weights
from theodolite.errors import TheodoliteError

ENGINES = ("auto", "kernel", "float")
PAPER_ANGLE_ORDER = (0.0, 15.0, 30.0, -15.0, -30.0)  # column order of Tables 4, 6 and 10


def resolve_engine(engine: str) -> str:
    """The engine `engine` names: "auto" is the kernel, which the package always has."""
    if engine not in ENGINES:
        raise TheodoliteError(f"engine {engine!r} is unknown: use one of {', '.join(ENGINES)}")
    return "kernel" if engine == "auto" else engine


def estimate(intensities, weights: Weights, engine: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Bearings (M,) in degrees and valid (M,); an invalid sample is estimated as 0 deg."""
    engine = resolve_engine(engine)
    s = np.asarray(intensities)
    if engine == "kernel":
        from theodolite.bearing import kernel

        return kernel.bearing_batch(s.astype(np.int64), weights)
    if weights.window != "front":
        raise TheodoliteError("the float model covers the front window only: use --engine kernel")
    eta, lam = model.front_weights(weights.eta), model.front_weights(weights.lam)
    return model.bearing_deg(s, eta, lam), s[:, list(model.FRONT)].sum(axis=1) > 0


@dataclass(frozen=True)
class Evaluation:
    engine: str
    angle_deg: np.ndarray
    distance_cm: np.ndarray
    errors: np.ndarray  # e = true - estimate (Eq. 5), wrapped
    valid: np.ndarray
    # with a range: range_cm, range_status and range_status_unrefused (the status with no
    # sector refused, from the same tables' without_refusal())
    extra: dict = field(default_factory=dict)

    @property
    def m(self) -> int:
        return int(self.errors.size)

    @property
    def j(self) -> float:
        return float(np.mean(self.errors**2))

    @property
    def rms(self) -> float:
        return float(np.sqrt(self.j))

    def mean_error_by_angle(self) -> dict[float, float]:
        return {
            float(a): float(self.errors[self.angle_deg == a].mean())
            for a in np.unique(self.angle_deg)
        }

    def rms_by(self, key: str) -> dict[float, float]:
        values = self.angle_deg if key == "angle" else self.distance_cm
        return {
            float(v): float(np.sqrt(np.mean(self.errors[values == v] ** 2)))
            for v in np.unique(values)
        }

    @property
    def has_range(self) -> bool:
        return "range_cm" in self.extra

    def range_stats(self, rows=None) -> dict:
        """Range errors over the unflagged readings (status OK, what the board reports) of
        `rows` (default all): RMS in cm, relative RMS and largest relative error; flagged
        share of all rows (nearer, farther, refused, none); the share flagged nearer
        (saturated or above the table); and the share of the other readings (unsaturated, in
        the table) that the board refuses as unresolved (docs/bearing-calibration.md)."""
        rows = np.ones(self.m, dtype=bool) if rows is None else rows
        status, unrefused = self.extra["range_status"], self.extra["range_status_unrefused"]
        ok = rows & (status == corr_mod.RANGE_STATUS["OK"])
        would = rows & (unrefused == corr_mod.RANGE_STATUS["OK"])
        err = self.extra["range_cm"][ok] - self.distance_cm[ok]
        rel = err / self.distance_cm[ok]
        n = int(rows.sum())
        nearer = unrefused[rows] == corr_mod.RANGE_STATUS["NEARER"]
        return {
            "range_rms_cm": float(np.sqrt(np.mean(err**2))) if err.size else None,
            "range_rel_rms": float(np.sqrt(np.mean(rel**2))) if rel.size else None,
            "range_max_rel_error": float(np.max(np.abs(rel))) if rel.size else None,
            "range_flagged_share": float(1 - ok.sum() / n) if n else 0.0,
            "range_nearer_share": float(np.mean(nearer)) if n else 0.0,
            "range_refused_share": float(1 - ok.sum() / would.sum()) if would.any() else 0.0,
        }

    def range_by_distance(self) -> dict[float, dict]:
        return {
            float(d): self.range_stats(self.distance_cm == d) for d in np.unique(self.distance_cm)
        }

    def to_json(self) -> dict:
        out = {
            "M": self.m,
            "J_deg2": self.j,
            "rms_deg": self.rms,
            "mean_error_by_angle": {f"{a:g}": e for a, e in self.mean_error_by_angle().items()},
            "max_abs_error_deg": float(np.max(np.abs(self.errors))),
            "invalid": int(np.count_nonzero(~self.valid)),
            "engine": self.engine,
        }
        if self.has_range:
            out.update(self.range_stats())
            out["rms_deg_by_distance"] = {f"{d:g}": e for d, e in self.rms_by("distance").items()}
            out["range_by_distance"] = {f"{d:g}": v for d, v in self.range_by_distance().items()}
        return out


def evaluate(
    dataset: Dataset,
    weights: Weights | None = None,
    engine: str = "auto",
    correction: corr_mod.Correction | None = None,
    neighbour_gain: float = 1.0,
) -> Evaluation:
    """Eq. 1 (weights None: eta = lambda = 1, front window) or the given weights; with a
    correction whose range model is on, also the range and (bearing_on) the corrected
    bearing, exactly as the firmware computes them. neighbour_gain: the emitter gain of the
    neighbour in this dataset, when the receiver knows it (1: the calibration neighbour)."""
    weights = weights or Weights.defaults()
    engine = resolve_engine(engine)
    if correction is None or not correction.range_on:
        est, valid = estimate(dataset.intensities, weights, engine)
        errors = model.wrap_deg(dataset.angle_deg - est)
        return Evaluation(engine, dataset.angle_deg, dataset.distance_cm, errors, valid)
    if engine != "kernel":
        raise TheodoliteError(
            "the range model and correction run on the kernel: use --engine kernel"
        )
    s = np.asarray(dataset.intensities).astype(np.int64)
    mask, gain = corr_mod.saturation_mask(s), corr_mod.gain_q8(neighbour_gain)
    res = corr_mod.range_batch(s, mask, weights, correction, gain)
    # the status each reading would have without the unresolved sectors (same y and angle)
    free = res
    if any(correction.unresolved):
        free = corr_mod.range_batch(s, mask, weights, correction.without_refusal(), gain)
    from theodolite.bearing import kernel

    seen = np.asarray(res.bearing_status) != kernel.NO_NEIGHBOUR
    est = np.where(seen, res.angle.astype(np.float64) * kernel.BAM16_DEG, 0.0)
    extra = {
        "range_cm": res.range_01mm.astype(np.float64) / 100.0,
        "range_status": res.status,
        "range_status_unrefused": free.status,
    }
    errors = model.wrap_deg(dataset.angle_deg - est)
    return Evaluation(engine, dataset.angle_deg, dataset.distance_cm, errors, seen, extra)


def agreement_deg(dataset: Dataset, weights: Weights) -> float:
    """Largest |float model - firmware kernel| bearing difference over the valid samples.

    The float model is given the weights the firmware stores (Q2.14), so the figure is the
    kernel's arithmetic error alone.
    """
    from theodolite.bearing import kernel

    stored = kernel.quantize(weights)
    k_est, k_valid = estimate(dataset.intensities, stored, "kernel")
    f_est, f_valid = estimate(dataset.intensities, stored, "float")
    both = k_valid & f_valid
    if not both.any():
        return 0.0
    return float(np.max(np.abs(model.wrap_deg(k_est[both] - f_est[both]))))
