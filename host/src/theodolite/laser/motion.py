"""The motion-aware estimator: a constant-velocity fit over a sliding window of hits.

The three lasers cross the receiver at different times in a revolution (and, in acquisition,
in different revolutions), so a moving receiver smears a per-fix solve by v times the spread
of the hit times. Here every hit keeps its time stamp t_i (the host time of its capture) and
the window (the last `window_captures` captures of each laser) is fitted with

    p_j(t_i) = t + v (t_i - t_ref) + R (d_j - c),    t_ref = the newest hit's time,

so the fix is the reference point at t_ref and v its velocity, both with their covariance
from the same weighted Jacobian as laser.pose (the outlier rule is the same too). Until some
laser has been seen at two times the velocity is not determined and the fix is the per-fix
solve (mode "position", no velocity).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from theodolite.laser.hits import Hit
from theodolite.laser.pose import PoseFix, PoseSettings, PoseSolver, Solution, solve_hits
from theodolite.laser.setup import Setup

MIN_TIME_SPREAD_S = 1e-6  # hits closer in time than this are one look


@dataclass(frozen=True)
class MotionSettings:
    window_captures: int = 2  # captures of each laser in the fit


class MotionEstimator(PoseSolver):
    """PoseSolver over a sliding window of time-stamped captures, with a velocity."""

    def __init__(
        self,
        setup: Setup,
        settings: PoseSettings | None = None,
        motion: MotionSettings | None = None,
    ) -> None:
        super().__init__(setup, settings)
        self.motion = motion or MotionSettings()
        self.window: dict[int, deque[list[Hit]]] = {
            m: deque(maxlen=self.motion.window_captures) for m in range(3)
        }
        self.velocity: np.ndarray | None = None

    def add(self, laser: int, hits: list[Hit]) -> None:
        """A new capture of `laser` (its hits, possibly none) enters the window."""
        if hits:
            self.window[laser].append(hits)

    def solve_window(self) -> PoseFix:
        hits = [h for captures in self.window.values() for cap in captures for h in cap]
        fix = self.solve(hits)
        self.velocity = fix.velocity_mm_s
        return fix

    def _fit(self, hits: list[Hit], seed: np.ndarray, rotation: np.ndarray) -> Solution:
        t_ref = max(h.t for h in hits)
        spread = max(
            (np.ptp([h.t for h in hits if h.laser == m]) for m in range(3) if _has(hits, m)),
            default=0.0,
        )
        if spread < MIN_TIME_SPREAD_S:
            return solve_hits(self.model, hits, seed, rotation)
        return solve_hits(
            self.model,
            hits,
            seed,
            rotation,
            velocity=True,
            t_ref=t_ref,
            seed_velocity=self.velocity,
        )


def _has(hits: list[Hit], laser: int) -> bool:
    return any(h.laser == laser for h in hits)
