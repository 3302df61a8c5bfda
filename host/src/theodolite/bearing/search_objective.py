"""J (Eq. 4) for the GA's search: model.Objective's sums with the fast |atan2| of fastatan.

Same rotated-frame error as model.Objective (t - phi = -atan2(num, den), num and den one
matrix product of the coefficients with a (10, M) basis), but:
- |atan2| from multiplies and adds (fastatan), 6e-7 rad at worst, instead of numpy's
  arctan2, which is scalar libm on machines without AVX-512;
- in eta mode (lambda = 1) the 5-row basis s sin(psi - t), s cos(psi - t): half the product;
- blocks of BLOCK_ELEMENTS errors in four float32 arrays allocated once per thread (fresh
  arrays of this size come from mmap and page-fault on every block); each product is made
  in slices of few enough rows that OpenBLAS runs it on one thread (its threads stall on a
  busy machine). Blocks of 256 rows, not 128, measured 20% faster on two threads: each of
  the ~20 ufunc passes hands the GIL over, and a longer pass pays that less often;
- both cores by default: each of DEFAULT_THREADS threads scores a share of whole blocks
  (numpy releases the GIL in ufuncs and BLAS); the result does not depend on the count.
A weight set with a sample whose sums are both zero (0/0) is scored again by the exact
model.Objective, which counts it as an estimate of 0 deg. Reported figures never come from
here: calibrate and evaluate score with the kernel or the float64 model.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from theodolite.bearing import fastatan, model

BLOCK_ELEMENTS = 102_400  # errors per block: 256 rows of M = 400
MAX_BLAS_MNK = 262_144  # OpenBLAS runs sgemm single-threaded up to 4 x 65536 M*N*K
PSI32 = model.PSI_FRONT_RAD.astype(np.float32)
DEFAULT_THREADS = min(2, os.cpu_count() or 1)


class SearchObjective:
    """params (N, K) -> J (N,) in deg^2, float32, for selection in the GA."""

    def __init__(self, angles_deg, intensities, mode: str, threads: int = DEFAULT_THREADS):
        if threads < 1:
            raise ValueError("threads must be >= 1")
        self.exact = model.Objective(angles_deg, intensities, mode)
        self.mode = mode
        s = np.asarray(intensities, dtype=float)[:, list(model.FRONT)]
        t = np.radians(np.asarray(angles_deg, dtype=float))[:, None]
        self.size = s.shape[0]
        if mode == "eta":  # lambda = 1: sin(psi_i - t) folds into a 5-row basis
            num, den = s * np.sin(model.PSI_FRONT_RAD - t), s * np.cos(model.PSI_FRONT_RAD - t)
        else:
            num = np.concatenate([s * np.cos(t), -s * np.sin(t)], axis=1)
            den = np.concatenate([s * np.sin(t), s * np.cos(t)], axis=1)
        self._num = np.ascontiguousarray(num.T, np.float32)
        self._den = np.ascontiguousarray(den.T, np.float32)
        self._rows = max(1, BLOCK_ELEMENTS // self.size)
        self._blas_rows = max(1, MAX_BLAS_MNK // (len(self._num) * self.size))
        self.threads = threads
        self._pool = ThreadPoolExecutor(threads) if threads > 1 else None
        self._local = threading.local()

    def coefficients(self, params: np.ndarray) -> np.ndarray:
        """(N, 5) eta in eta mode, else (N, 10) [eta sin(lam psi), eta cos(lam psi)]."""
        p32 = params.astype(np.float32)
        if self.mode == "eta":
            return p32
        eta, angle = p32[:, :5], p32[:, 5:] * PSI32
        return np.concatenate([eta * np.sin(angle), eta * np.cos(angle)], axis=1, dtype=np.float32)

    def __call__(self, params) -> np.ndarray:
        params = np.atleast_2d(params)
        coeff = self.coefficients(params)
        sums = np.empty(len(coeff), np.float32)
        if self._pool is None or len(coeff) <= self._rows:
            self._score(coeff, sums)
        else:  # one contiguous share of whole blocks per thread
            blocks = -(-len(coeff) // self._rows)
            share = -(-blocks // self.threads) * self._rows
            cuts = range(0, len(coeff), share)
            parts = [(coeff[i : i + share], sums[i : i + share]) for i in cuts]
            list(self._pool.map(self._score, *zip(*parts, strict=True)))
        j = sums.astype(np.float64) * (model.RAD2_TO_DEG2 / self.size)
        dark = ~np.isfinite(j)
        if dark.any():
            j[dark] = self.exact(params[dark])
        return j

    def _score(self, coeff: np.ndarray, out: np.ndarray) -> None:
        """Row sums of squared errors into out, block by block, in this thread's buffers."""
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:  # one set per thread, reused: no allocation, no page faults
            buffers = self._local.buffers = np.empty((4, self._rows, self.size), np.float32)
        with np.errstate(invalid="ignore"):  # 0/0: NaN, scored again by the exact path
            for i in range(0, len(coeff), self._rows):
                block = coeff[i : i + self._rows]
                y, x, *work = buffers[:, : len(block)]
                for k in range(0, len(block), self._blas_rows):
                    part = block[k : k + self._blas_rows]
                    np.matmul(part, self._num, out=y[k : k + len(part)])
                    np.matmul(part, self._den, out=x[k : k + len(part)])
                theta = fastatan.abs_atan2(y, x, (work[0], work[1]))
                np.vecdot(theta, theta, out=out[i : i + len(block)])
