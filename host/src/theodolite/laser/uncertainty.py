"""Position uncertainty from angle noise: first-order propagation and a Monte-Carlo check.

The thesis's Section 6.3 propagates each angle's error separately through Eq. 3.2-3.4 (its
Eq. 6.1). Here the full Jacobian J = d(x, y, z)/d(phi_a, phi_c, phi_d) gives the whole 3x3
covariance, C = J diag(sigma^2) J^T, so the correlations between x, y and z (both come from
the same phi_a and phi_c) are kept. GDOP is the dimensionless ratio

    gdop = sqrt(trace C) / (sigma_rms * r),   r = |p| (range from laser D),

i.e. how many times worse the fix is than a single ideal angle measurement at that range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from theodolite.laser.geometry import GeometryError, forward_angles, jacobian_at, triangulate


@dataclass(frozen=True)
class Uncertainty:
    position_mm: np.ndarray  # (..., 3)
    cov_mm2: np.ndarray  # (..., 3, 3)
    std_mm: np.ndarray  # (..., 3)
    gdop: np.ndarray  # (...)

    def as_json(self) -> dict:
        return {
            "position_mm": self.position_mm.tolist(),
            "std_mm": self.std_mm.tolist(),
            "cov_mm2": self.cov_mm2.tolist(),
            "gdop": self.gdop.tolist(),
        }


def _sigmas(sigma_rad) -> np.ndarray:
    sigma = np.broadcast_to(np.asarray(sigma_rad, dtype=float), (3,))
    if not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
        raise GeometryError(f"angle noise must be >= 0, got {sigma_rad!r}")
    return sigma


def propagate(phi_a, phi_c, phi_d, baseline_mm, sigma_rad) -> Uncertainty:
    """First-order covariance of the fix for independent angle noise sigma_rad (scalar or 3)."""
    sigma = _sigmas(sigma_rad)
    position = triangulate(phi_a, phi_c, phi_d, baseline_mm)
    jac = jacobian_at(position, phi_a, phi_c, phi_d, baseline_mm)
    cov = np.einsum("...ik,k,...jk->...ij", jac, sigma**2, jac)
    std = np.sqrt(np.einsum("...ii->...i", cov))
    sigma_rms = float(np.sqrt(np.mean(sigma**2)))
    rng_mm = np.linalg.norm(position, axis=-1)
    trace = np.sqrt(np.einsum("...ii->...", cov))
    gdop = trace / (sigma_rms * rng_mm) if sigma_rms > 0 else np.zeros_like(rng_mm)
    return Uncertainty(position, cov, std, np.asarray(gdop))


def propagate_point(point_mm, baseline_mm, sigma_rad) -> Uncertainty:
    return propagate(*forward_angles(point_mm, baseline_mm), baseline_mm, sigma_rad)


@dataclass(frozen=True)
class MonteCarlo:
    mean_mm: np.ndarray  # (3,)
    std_mm: np.ndarray  # (3,)
    cov_mm2: np.ndarray  # (3, 3)
    samples: int


def monte_carlo(point_mm, baseline_mm, sigma_rad, samples: int, rng) -> MonteCarlo:
    """Std of the fix when the true point's angles get Gaussian noise, by brute force."""
    sigma = _sigmas(sigma_rad)
    truth = np.asarray(forward_angles(point_mm, baseline_mm))
    noisy = truth[:, None] + sigma[:, None] * rng.standard_normal((3, samples))
    fixes = triangulate(noisy[0], noisy[1], noisy[2], baseline_mm)
    cov = np.cov(fixes, rowvar=False)
    return MonteCarlo(fixes.mean(axis=0), np.sqrt(np.diag(cov)), cov, samples)
