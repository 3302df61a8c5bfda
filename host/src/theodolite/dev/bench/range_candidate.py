"""A richer range model than the board's, in float on the host: the bench's candidate.

The board's y = H(l) + G(theta) sees the front counts only through their sum. Where the
bound (range_bound.py) shows the intensities still carry the range, their shape does: the
candidate is a polynomial of degree 2 or 3 in the log counts of IR1, IR2 and IR8 (IR3 and
IR7 read about 0 over the +-30 deg window and add little), centred on and clamped to their
calibration range, fitted to log2 of the distance by ridge least squares on the degree >= 2
terms. It is not on the board (its cost is in docs/bearing-calibration.md); the bench prints
it so a change of the board's model has its target measured.
"""

from __future__ import annotations

import itertools

import numpy as np

SENSORS = (0, 1, 7)  # IR1, IR2, IR8
COUNT_OFFSET = 2  # counts added before the log, so a dark sensor is finite
RIDGE = 0.3  # on the degree >= 2 coefficients, per square root of the rows
RANGE_CM = (5.0, 20.0)  # the estimate is clamped to the calibrated gaps


class PolynomialRange:
    """log2 range = polynomial in the clamped, centred log2 counts of SENSORS."""

    def __init__(self, degree: int, intensities, distance_cm):
        if degree < 1:
            raise ValueError("degree must be >= 1")
        self.degree = degree
        u = self._logs(intensities)
        self.lo, self.hi, self.mean = u.min(axis=0), u.max(axis=0), u.mean(axis=0)
        a = self._design(u)
        penalty = RIDGE * np.sqrt(len(a)) * np.diag([float(len(t) >= 2) for t in self._terms()])
        lhs = np.vstack([a, penalty])
        rhs = np.concatenate([np.log2(np.asarray(distance_cm, float)), np.zeros(len(penalty))])
        self.coeffs = np.linalg.lstsq(lhs, rhs, rcond=None)[0]

    def range_cm(self, intensities) -> np.ndarray:
        y = self._design(self._logs(intensities)) @ self.coeffs
        return np.clip(2.0**y, *RANGE_CM)

    @staticmethod
    def _logs(intensities) -> np.ndarray:
        return np.log2(np.asarray(intensities, float)[:, SENSORS] + COUNT_OFFSET)

    def _terms(self) -> list[tuple[int, ...]]:
        """Monomials as sensor-index tuples: () is the constant."""
        n = len(SENSORS)
        return [
            t
            for d in range(self.degree + 1)
            for t in itertools.combinations_with_replacement(range(n), d)
        ]

    def _design(self, u: np.ndarray) -> np.ndarray:
        x = np.clip(u, self.lo, self.hi) - self.mean
        return np.column_stack([np.prod(x[:, list(t)], axis=1) for t in self._terms()])
