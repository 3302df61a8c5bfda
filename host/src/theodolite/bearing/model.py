"""The weighted bearing model of Eq. 1-3 in float64, vectorised over weight sets.

phi = atan2(sum_i eta_i s_i sin(lambda_i psi_i), sum_i eta_i s_i cos(lambda_i psi_i)) over
the front window (IR1, IR2, IR3, IR7, IR8). Eq. 1 is eta = lambda = 1, Eq. 2 lambda = 1.
For a fixed weight set both sums are dot products with the intensities, so a population of
weight sets scores a dataset with two matrix products and one arctan2 (docs/bearing-calibration.md).
"""

from __future__ import annotations

import numpy as np

from theodolite.bearing.scene import NOMINAL_PSI_DEG

FRONT = (0, 1, 2, 6, 7)  # IR1, IR2, IR3, IR7, IR8: the paper's five sensors
PSI_FRONT_RAD = np.radians(np.asarray(NOMINAL_PSI_DEG)[list(FRONT)])


def wrap_deg(angle_deg):
    """Wrap to [-180, 180)."""
    return (np.asarray(angle_deg) + 180.0) % 360.0 - 180.0


def coefficients(eta, lam):
    """Per-sensor sine and cosine coefficients (..., 5) for front-window weights (..., 5)."""
    eta = np.asarray(eta, dtype=float)
    angle = np.asarray(lam, dtype=float) * PSI_FRONT_RAD
    return eta * np.sin(angle), eta * np.cos(angle)


def bearing_deg(intensities, eta=None, lam=None, dtype=np.float64):
    """Estimated bearings: intensities (M, 8); eta, lam (5,) or (P, 5) front weights.

    Returns (M,) or (P, M) degrees. A sample with no signal on the window gives 0.
    """
    s = np.asarray(intensities, dtype=dtype)[:, list(FRONT)]
    eta = np.ones(5) if eta is None else eta
    lam = np.ones(5) if lam is None else lam
    c_sin, c_cos = coefficients(eta, lam)
    y = (c_sin.astype(dtype) @ s.T) if np.ndim(c_sin) > 1 else s @ c_sin.astype(dtype)
    x = (c_cos.astype(dtype) @ s.T) if np.ndim(c_cos) > 1 else s @ c_cos.astype(dtype)
    return np.degrees(np.arctan2(y, x))


def errors_deg(angles_deg, intensities, eta=None, lam=None, dtype=np.float64):
    """Bearing errors e = true - estimate (Eq. 5), wrapped to [-180, 180)."""
    est = bearing_deg(intensities, eta, lam, dtype)
    return wrap_deg(np.asarray(angles_deg, dtype=dtype) - est)


def fitness_j(angles_deg, intensities, eta=None, lam=None, dtype=np.float64):
    """J = sum(e^2) / M (Eq. 4), deg^2; (P,) for a population of weight sets."""
    e = errors_deg(angles_deg, intensities, eta, lam, dtype)
    return np.mean(e * e, axis=-1)


def full_weights(front_values, fill: float = 1.0) -> tuple[float, ...]:
    """8 per-sensor values from 5 front-window values; sensors outside keep `fill`."""
    out = [fill] * 8
    for idx, value in zip(FRONT, np.asarray(front_values, dtype=float), strict=True):
        out[idx] = float(value)
    return tuple(out)


def front_weights(values8) -> np.ndarray:
    """The 5 front-window entries of an 8-vector."""
    return np.asarray(values8, dtype=float)[list(FRONT)]


BLOCK_ELEMENTS = 100_000
RAD2_TO_DEG2 = (180.0 / np.pi) ** 2
MODES = {"eta": 5, "eta-lambda": 10}  # free parameters per mode (front-window weights)


def split_params(params, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """eta, lambda (..., 5) from optimiser parameters (..., 5) or (..., 10)."""
    params = np.asarray(params, dtype=float)
    if mode == "eta":
        return params, np.ones_like(params)
    if mode == "eta-lambda":
        return params[..., :5], params[..., 5:]
    raise ValueError(f"unknown mode {mode!r}")


class Objective:
    """J (Eq. 4) of many weight sets on one dataset: params (N, K) -> J (N,) in deg^2.

    The error is computed in the frame of the true bearing t, so no wrap is needed:
    t - phi = -atan2(Y cos t - X sin t, X cos t + Y sin t), Y and X the sums of Eq. 3; both
    are one matrix product of the coefficients [eta sin(lam psi), eta cos(lam psi)] with a
    fixed (10, M) basis built once from the data. A sample whose sums are both zero is
    estimated as 0 deg, as atan2(0, 0) in bearing_deg.
    """

    def __init__(self, angles_deg, intensities, mode: str, dtype=np.float32):
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}")
        self.mode = mode
        self.dtype = dtype
        s = np.asarray(intensities, dtype=float)[:, list(FRONT)]
        t = np.radians(np.asarray(angles_deg, dtype=float))[:, None]
        self.size = s.shape[0]
        self._num = np.concatenate([s * np.cos(t), -s * np.sin(t)], axis=1).T.astype(dtype)
        self._den = np.concatenate([s * np.sin(t), s * np.cos(t)], axis=1).T.astype(dtype)
        self._t_rad = t[:, 0].astype(dtype)

    def __call__(self, params) -> np.ndarray:
        eta, lam = split_params(np.atleast_2d(params), self.mode)
        c_sin, c_cos = coefficients(eta, lam)
        coeff = np.concatenate([c_sin, c_cos], axis=1).astype(self.dtype)
        # Blocks of ~100k errors stay in cache; one (N, M) array would not.
        step = max(1, BLOCK_ELEMENTS // self.size)
        return np.concatenate(
            [self._block(coeff[i : i + step]) for i in range(0, len(coeff), step)]
        )

    def _block(self, coeff: np.ndarray) -> np.ndarray:
        num = coeff @ self._num
        den = coeff @ self._den
        e = np.arctan2(num, den)
        dark = (num == 0) & (den == 0)
        if dark.any():
            e = np.where(dark, self._t_rad, e)
        return np.einsum("ij,ij->i", e, e).astype(np.float64) * (RAD2_TO_DEG2 / self.size)
