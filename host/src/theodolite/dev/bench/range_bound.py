"""How well any estimator could give the range from a robot's intensities: the bench's bound.

A fitted range model knows the robot only through its calibration readings. This one knows
the robot exactly, from the scene model the readings are drawn from, so no calibration
can do better on average. Over a grid of neighbour positions in the region the readings
come from, it takes each reading's likelihood from its own scene model: the mean and
spread of READ_RAW at each grid point, drawn by Monte Carlo through the same simulation,
as a Gaussian in each of the 8 sensors. With a uniform prior over the region, the estimate
d = E[1/d] / E[1/d^2] under the posterior is the one that minimises the expected squared
relative error, the figure the range target is written in. Where two distances give the
same mean readings within the noise, the posterior keeps both and the bound says so.
docs/bearing-calibration.md has the figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from theodolite.bearing.scene import Robot

BEARING_STEP_DEG = 0.5
DISTANCE_STEP_CM = 0.1
MONTE_CARLO_SETS = 16  # READ_RAW draws per grid point for its mean and spread
VARIANCE_FLOOR = 0.1  # counts^2: the final rounding, and no zero-width likelihood


@dataclass(frozen=True)
class Region:
    """Where the neighbour may be: bearings and gaps (cm), both inclusive."""

    bearing_deg: tuple[float, float]
    distance_cm: tuple[float, float]

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        b = np.arange(self.bearing_deg[0], self.bearing_deg[1] + 1e-9, BEARING_STEP_DEG)
        d = np.arange(self.distance_cm[0], self.distance_cm[1] + 1e-9, DISTANCE_STEP_CM)
        bb, dd = np.meshgrid(b, d, indexing="ij")
        return bb.ravel(), dd.ravel()


def region_of(angles_deg, distances_cm) -> Region:
    """The smallest region holding every reading of a plan."""
    a, d = np.asarray(angles_deg, float), np.asarray(distances_cm, float)
    return Region((float(a.min()), float(a.max())), (float(d.min()), float(d.max())))


def estimate_range(
    robot: Robot, intensities, region: Region, samples: int, seed: int = 0
) -> np.ndarray:
    """The minimum-relative-error range (cm) of each reading (N, 8) taken over `samples`."""
    bearings, dists = region.grid()
    rng = np.random.default_rng([0x424F554E, seed])  # "BOUN"
    draws = np.stack(
        [robot.read_raw_batch(bearings, dists, samples, rng=rng) for _ in range(MONTE_CARLO_SETS)]
    ).astype(float)
    mean = draws.mean(axis=0)
    sigma = np.sqrt(draws.var(axis=0, ddof=1) + VARIANCE_FLOOR)
    log_norm = 2.0 * np.log(sigma).sum(axis=1)
    inv, inv2 = 1.0 / dists, 1.0 / dists**2
    out = np.empty(len(intensities))
    for i, x in enumerate(np.asarray(intensities, float)):
        nll = (((x - mean) / sigma) ** 2).sum(axis=1) + log_norm
        w = np.exp(-0.5 * (nll - nll.min()))
        out[i] = (w @ inv) / (w @ inv2)
    return out
