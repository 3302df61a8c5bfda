"""Optimisers beyond the paper's GA: a linear start plus bounded least squares, and DE.

Both fit the front-window weights of Eq. 2 (mode "eta") or Eq. 3 (mode "eta-lambda") in
[0, 2] and return 5 or 10 values in the GA's order (eta1..5, then lambda1..5).
lambda_1 multiplies psi_1 = 0, so it cannot change a bearing: these optimisers hold it at 1
instead of searching a flat direction. Eq. 2 and 3 are unchanged when all eta are scaled by
one factor, so results are rescaled to max(eta) = 1 (docs/bearing-calibration.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution, least_squares, nnls

from theodolite.bearing import model
from theodolite.bearing.model import FRONT, PSI_FRONT_RAD

BOUNDS = (0.0, 2.0)
SUM_WEIGHT = 1e3  # row weight of sum(eta) = 5 in the linear solve (fixes the free scale)
LSQ_STARTS = 16  # random lambda starts for eta-lambda, besides lambda = 1
DE_POPSIZE = 20
DE_MAXITER = 300
DE_TOL = 1e-8


@dataclass(frozen=True)
class FitResult:
    params: np.ndarray  # (5,) or (10,): eta1..5 [, lambda1..5]
    j: float  # float64 J of params on the training data, deg^2
    evaluations: int
    starts: int = 1


def _front(intensities) -> np.ndarray:
    return np.asarray(intensities, dtype=float)[:, list(FRONT)]


def linear_eta(angles_deg, intensities, lam=None) -> np.ndarray:
    """Non-negative eta solving sum_i eta_i s_i sin(lam_i psi_i - phi) = 0 in least squares.

    At the true bearing phi the numerator of Eq. 3 rotated by -phi vanishes, which is linear
    in eta. One row per sample plus one heavy row sum(eta) = 5 to remove the free scale.
    """
    s = _front(intensities)
    a = (np.ones(5) if lam is None else np.asarray(lam)) * PSI_FRONT_RAD
    t = np.radians(np.asarray(angles_deg, dtype=float))[:, None]
    rows = s * np.sin(a[None, :] - t)
    rows /= np.maximum(np.abs(s).sum(axis=1, keepdims=True), 1e-12)  # each sample counts once
    a_aug = np.vstack([rows, SUM_WEIGHT * np.ones((1, 5))])
    b_aug = np.concatenate([np.zeros(len(rows)), [SUM_WEIGHT * 5.0]])
    eta, _ = nnls(a_aug, b_aug)
    return _normalise(eta)


def _normalise(eta: np.ndarray) -> np.ndarray:
    top = float(np.max(eta))
    return np.clip(eta / top, *BOUNDS) if top > 0 else np.ones_like(eta)


class _AngularResiduals:
    """Residuals t - phi (deg) and their analytic Jacobian for least_squares."""

    def __init__(self, angles_deg, intensities, mode: str):
        self.s = _front(intensities)
        self.t = np.asarray(angles_deg, dtype=float)
        self.mode = mode

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.mode == "eta":
            return x, np.ones(5)
        return x[:5], np.concatenate([[1.0], x[5:]])

    def _sums(self, x):
        eta, lam = self.unpack(x)
        a = lam * PSI_FRONT_RAD
        y = self.s @ (eta * np.sin(a))
        xx = self.s @ (eta * np.cos(a))
        return eta, a, y, xx

    def residuals(self, x: np.ndarray) -> np.ndarray:
        _, _, y, xx = self._sums(x)
        return model.wrap_deg(self.t - np.degrees(np.arctan2(y, xx)))

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        eta, a, y, xx = self._sums(x)
        r2 = xx * xx + y * y
        inv = np.divide(-np.degrees(1.0), r2, out=np.zeros_like(r2), where=r2 > 0)[:, None]
        d_eta = self.s * (xx[:, None] * np.sin(a) - y[:, None] * np.cos(a)) * inv
        if self.mode == "eta":
            return d_eta
        d_lam = (
            eta * self.s * PSI_FRONT_RAD * (xx[:, None] * np.cos(a) + y[:, None] * np.sin(a)) * inv
        )
        return np.hstack([d_eta, d_lam[:, 1:]])


def _to_params(x: np.ndarray, mode: str) -> np.ndarray:
    """Optimiser vector (5 or 9) -> the GA's 5 or 10 values, with max(eta) = 1."""
    if mode == "eta":
        return _normalise(x)
    return np.concatenate([_normalise(x[:5]), [1.0], x[5:]])


def _j(angles_deg, intensities, params, mode) -> float:
    eta, lam = model.split_params(params, mode)
    return float(model.fitness_j(angles_deg, intensities, eta, lam))


def fit_lsq(angles_deg, intensities, mode: str, seed: int = 0, starts: int = LSQ_STARTS):
    """Linear start, then trust-region least squares on the angular error itself.

    eta-lambda is not convex in lambda: besides lambda = 1 it starts from `starts` random
    lambda vectors (drawn from `seed`), each with its own linear eta, and keeps the best.
    """
    res = _AngularResiduals(angles_deg, intensities, mode)
    lams = [np.ones(5)]
    if mode == "eta-lambda":
        rng = np.random.default_rng(seed)
        lams += [np.concatenate([[1.0], rng.uniform(*BOUNDS, size=4)]) for _ in range(starts)]
    best, evaluations = None, 0
    for lam in lams:
        eta0 = linear_eta(angles_deg, intensities, lam)
        x0 = eta0 if mode == "eta" else np.concatenate([eta0, lam[1:]])
        sol = least_squares(
            res.residuals, x0, jac=res.jacobian, bounds=BOUNDS, method="trf", x_scale="jac"
        )
        evaluations += sol.nfev
        params = _to_params(sol.x, mode)
        j = _j(angles_deg, intensities, params, mode)
        if best is None or j < best[1]:
            best = (params, j)
    return FitResult(best[0], best[1], evaluations, len(lams))


def fit_de(
    angles_deg,
    intensities,
    mode: str,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
):
    """scipy's differential_evolution on J, vectorised over its population, explicit rng."""
    objective = model.Objective(angles_deg, intensities, mode, dtype=np.float64)
    dims = 5 if mode == "eta" else 9
    count = {"n": 0, "gen": 0}

    def batch(x: np.ndarray) -> np.ndarray:  # x is (dims, S)
        x = np.atleast_2d(x.T)
        count["n"] += len(x)
        if mode == "eta":
            return objective(x)
        return objective(np.hstack([x[:, :5], np.ones((len(x), 1)), x[:, 5:]]))

    def step(intermediate_result):  # scipy passes the result so far under this name
        count["gen"] += 1
        if progress:
            progress(count["gen"], DE_MAXITER)

    sol = differential_evolution(
        batch,
        [BOUNDS] * dims,
        vectorized=True,
        updating="deferred",
        rng=np.random.default_rng(seed),
        popsize=DE_POPSIZE,
        maxiter=DE_MAXITER,
        tol=DE_TOL,
        polish=True,
        callback=step,
    )
    params = _to_params(sol.x, mode)
    return FitResult(params, _j(angles_deg, intensities, params, mode), count["n"] + sol.nfev)
