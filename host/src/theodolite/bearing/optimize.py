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

from theodolite.bearing import model
from theodolite.bearing.model import FRONT, PSI_FRONT_RAD

BOUNDS = (0.0, 2.0)
SUM_WEIGHT = 1e3  # weight of the scale-fixing row in the linear solve
LSQ_STARTS = 16  # random lambda starts for eta-lambda, besides lambda = 1
# Smallest eta relative to the largest in lsq and DE: the resolution of the paper's own
# 10-bit grid. Far smaller ratios are lost in the firmware (Q2.14 weights, int16 coefficient
# rows), yet in float they let a fit weight sensors hierarchically (tiny eta against zero
# counts) in ways the robot cannot reproduce. A weight left on the floor is tried at 0.
ETA_FLOOR = 1.0 / 1024
REPIN_ROUNDS = 3
LSQ_ETA_STARTS = 2  # random eta starts in eta mode, besides the linear solve
LSQ_MAX_NFEV = 100  # per trust-region run; a start that needs more is not the best one
DE_POPSIZE = 20
DE_MAXITER = 300
DE_TOL = 1e-8
_MINUS_DEG_PER_RAD = -np.degrees(1.0)  # d(phi in deg) / d(atan2 argument), with its sign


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
    in eta. One row per sample (scaled by its total intensity, so each sample counts once)
    plus one heavy row fixing the mean rotated denominator at 1: that removes the free scale
    and stops the trivial answer of weighting only sensors that read nothing.
    """
    s = _front(intensities)
    a = (np.ones(5) if lam is None else np.asarray(lam)) * PSI_FRONT_RAD
    t = np.radians(np.asarray(angles_deg, dtype=float))[:, None]
    norm = np.maximum(np.abs(s).sum(axis=1, keepdims=True), 1e-12)
    rows = s * np.sin(a[None, :] - t) / norm
    toward = (s * np.cos(a[None, :] - t) / norm).mean(axis=0, keepdims=True)
    a_aug = np.vstack([rows, SUM_WEIGHT * toward])
    b_aug = np.concatenate([np.zeros(len(rows)), [SUM_WEIGHT]])
    from scipy.optimize import nnls  # scipy on first use: the CLI starts without it

    eta, _ = nnls(a_aug, b_aug)
    return _normalise(eta)


def _normalise(eta: np.ndarray) -> np.ndarray:
    top = float(np.max(eta))
    return np.clip(eta / top, *BOUNDS) if top > 0 else np.ones_like(eta)


def representable(eta: np.ndarray) -> np.ndarray:
    """eta (..., 5) scaled to max 1 with ratios below ETA_FLOOR switched off (0)."""
    top = np.max(eta, axis=-1, keepdims=True)
    ratio = np.divide(eta, top, out=np.ones_like(eta), where=top > 0)
    return np.where(ratio < ETA_FLOOR, 0.0, ratio)


class _AngularResiduals:
    """Residuals t - phi (deg) and their analytic Jacobian for least_squares.

    The free scale of eta is removed by pinning one eta (`pinned`) at 1; sensors in `off`
    stay at eta = 0. The vector x holds the other eta, then lambda_2..5 in eta-lambda mode.
    least_squares asks for the Jacobian at the point whose residuals it has just taken, so the
    sums of the last point are kept; in eta mode the angles lambda psi are fixed, so their sine
    and cosine are taken once. Only the Jacobian's free columns are computed. Every value is
    the same float64 operation as without these shortcuts, so the fit is the same bit for bit.
    """

    def __init__(self, angles_deg, intensities, mode: str, pinned: int, off=(), floor=0.0):
        self.s = _front(intensities)
        self.t = np.asarray(angles_deg, dtype=float)
        self.mode = mode
        self.pinned = pinned
        self.off = [i for i in off if i != pinned]
        self.free = [i for i in range(5) if i != pinned and i not in self.off]
        self.floor = floor
        self._eta = np.ones(5)
        self._eta[self.off] = 0.0
        self._s_free = self.s[:, self.free]
        self._s_free_t = np.ascontiguousarray(self._s_free.T)
        a = np.ones(5) * PSI_FRONT_RAD  # lambda = 1: eta mode's angles
        self._trig = (np.sin(a), np.cos(a))
        # eta mode's Jacobian, transposed: the free sensors' sin and cos as columns
        self._trig_free = (self._trig[0][self.free][:, None], self._trig[1][self.free][:, None])
        self._last: tuple[bytes, tuple] | None = None

    def pack(self, eta: np.ndarray, lam: np.ndarray) -> np.ndarray:
        eta = np.asarray(eta, dtype=float) / eta[self.pinned]
        x = eta[self.free]
        return x if self.mode == "eta" else np.concatenate([x, lam[1:]])

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.free)
        eta = self._eta.copy()
        eta[self.free] = x[:n]
        lam = np.ones(5) if self.mode == "eta" else np.concatenate([[1.0], x[n:]])
        return eta, lam

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        n_lam = 0 if self.mode == "eta" else 4
        n = len(self.free)
        low = np.concatenate([np.full(n, self.floor), np.full(n_lam, BOUNDS[0])])
        return low, np.full(n + n_lam, BOUNDS[1])

    def _sums(self, x):
        key = x.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        eta, lam = self.unpack(x)
        if self.mode == "eta":
            sin_a, cos_a = self._trig
        else:
            a = lam * PSI_FRONT_RAD
            sin_a, cos_a = np.sin(a), np.cos(a)
        y = self.s @ (eta * sin_a)
        xx = self.s @ (eta * cos_a)
        sums = (eta, sin_a, cos_a, y, xx)
        self._last = (key, sums)
        return sums

    def residuals(self, x: np.ndarray) -> np.ndarray:
        y, xx = self._sums(x)[3:]
        return (self.t - np.degrees(np.arctan2(y, xx)) + 180.0) % 360.0 - 180.0  # wrap_deg

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        eta, sin_a, cos_a, y, xx = self._sums(x)
        r2 = xx * xx + y * y
        inv = np.divide(_MINUS_DEG_PER_RAD, r2, out=np.zeros_like(r2), where=r2 > 0)
        if self.mode == "eta":
            # built transposed, so the result is column-major as the full matrix's column
            # subset was: scipy's products with it then sum in the same order
            sin_f, cos_f = self._trig_free
            return (self._s_free_t * (xx * sin_f - y * cos_f) * inv).T
        free, inv = self.free, inv[:, None]
        d_eta = self._s_free * (xx[:, None] * sin_a[free] - y[:, None] * cos_a[free]) * inv
        d_lam = (
            eta[1:]
            * self.s[:, 1:]
            * PSI_FRONT_RAD[1:]
            * (xx[:, None] * cos_a[1:] + y[:, None] * sin_a[1:])
            * inv
        )
        return np.hstack([d_eta, d_lam])


def _as_params(eta: np.ndarray, lam: np.ndarray, mode: str) -> np.ndarray:
    """The GA's 5 or 10 values, with max(eta) = 1."""
    return _normalise(eta) if mode == "eta" else np.concatenate([_normalise(eta), lam])


def _j(angles_deg, intensities, params, mode) -> float:
    eta, lam = model.split_params(params, mode)
    return float(model.fitness_j(angles_deg, intensities, eta, lam))


def _trf(res: _AngularResiduals, eta, lam) -> tuple[np.ndarray, np.ndarray, int]:
    low, high = res.bounds()
    x0 = np.clip(res.pack(eta, lam), low, high)
    if x0.size == 0:
        return (*res.unpack(x0), 0)
    from scipy.optimize import least_squares

    sol = least_squares(
        res.residuals,
        x0,
        jac=res.jacobian,
        bounds=(low, high),
        method="trf",
        x_scale="jac",
        max_nfev=LSQ_MAX_NFEV,
    )
    return (*res.unpack(sol.x), sol.nfev)


def _pinned_fit(angles_deg, intensities, mode, eta, lam, off) -> tuple[np.ndarray, int]:
    """TRF with the largest eta pinned at 1, re-pinned while another eta outgrows it."""
    evaluations = 0
    for _ in range(REPIN_ROUNDS):
        pinned = int(np.argmax(eta))
        start = np.where(np.isin(np.arange(5), off), 0.0, np.maximum(eta, ETA_FLOOR * eta[pinned]))
        res = _AngularResiduals(angles_deg, intensities, mode, pinned, off, ETA_FLOOR)
        eta, lam, n = _trf(res, start, lam)
        evaluations += n
        if np.max(eta) <= 1.0 + 1e-9:
            break
    return _as_params(representable(eta), lam, mode), evaluations


def _refine(angles_deg, intensities, mode, eta, lam) -> tuple[np.ndarray, int]:
    """Bounded TRF from (eta, lam) with eta >= ETA_FLOOR (relative to the largest); then the
    sensors left on the floor are switched off (eta = 0) and the rest refitted. The better
    of the two is kept: a sensor that only hurts the fit ends at 0, not at the floor."""
    params, evaluations = _pinned_fit(angles_deg, intensities, mode, eta, lam, [])
    floored = np.flatnonzero(params[:5] <= ETA_FLOOR * (1 + 1e-6)).tolist()
    if not floored or len(floored) == 5:
        return params, evaluations
    lam_now = model.split_params(params, mode)[1]
    other, n = _pinned_fit(angles_deg, intensities, mode, params[:5], lam_now, floored)
    evaluations += n
    if _j(angles_deg, intensities, other, mode) <= _j(angles_deg, intensities, params, mode):
        params = other
    return params, evaluations


def fit_lsq(angles_deg, intensities, mode: str, seed: int = 0, starts: int = LSQ_STARTS):
    """Linear start, then trust-region least squares on the angular error itself.

    The angular error is not convex: in eta mode it also starts from LSQ_ETA_STARTS random
    eta vectors; in eta-lambda mode from the eta-mode fit (so Eq. 3 never ends worse than
    Eq. 2) and from `starts` random lambda vectors, each with its own linear eta. All drawn
    from `seed`; the best fit is kept.
    """
    rng = np.random.default_rng(seed)
    eta_lin = linear_eta(angles_deg, intensities)
    begin = [(eta_lin, np.ones(5))]
    if mode == "eta":
        begin += [(rng.uniform(ETA_FLOOR, 1.0, 5), np.ones(5)) for _ in range(LSQ_ETA_STARTS)]
    else:
        begin.append((fit_lsq(angles_deg, intensities, "eta", seed).params, np.ones(5)))
        for _ in range(starts):
            lam = np.concatenate([[1.0], rng.uniform(*BOUNDS, size=4)])
            begin.append((linear_eta(angles_deg, intensities, lam), lam))
    best, evaluations = None, 0
    for eta0, lam in begin:
        params, n = _refine(angles_deg, intensities, mode, eta0, lam)
        evaluations += n
        j = _j(angles_deg, intensities, params, mode)
        if best is None or j < best[1]:
            best = (params, j)
    assert best is not None  # begin is never empty
    return FitResult(best[0], best[1], evaluations, len(begin))


def fit_de(
    angles_deg,
    intensities,
    mode: str,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
):
    """scipy's differential_evolution on J, vectorised over its population, explicit rng.

    DE scores every candidate through `representable`, so like lsq it cannot win with
    eta ratios the firmware cannot hold.
    """
    objective = model.Objective(angles_deg, intensities, mode, dtype=np.float64)
    dims = 5 if mode == "eta" else 9
    count = {"n": 0, "gen": 0}

    def to_params(x: np.ndarray) -> np.ndarray:  # (S, dims) -> (S, 5 or 10)
        eta = representable(x[:, :5])
        if mode == "eta":
            return eta
        return np.hstack([eta, np.ones((len(x), 1)), x[:, 5:]])

    def batch(x: np.ndarray) -> np.ndarray:  # x is (dims, S)
        x = np.atleast_2d(x.T)
        count["n"] += len(x)
        return objective(to_params(x))

    def step(intermediate_result):  # scipy passes the result so far under this name
        count["gen"] += 1
        if progress:
            progress(count["gen"], DE_MAXITER)

    from scipy.optimize import differential_evolution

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
    params = to_params(np.atleast_2d(sol.x))[0]
    return FitResult(params, _j(angles_deg, intensities, params, mode), count["n"])
