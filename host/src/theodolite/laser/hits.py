"""Per-hit angles: every (laser, photodiode) pulse of a capture as one measurement.

Eq. 5.3 folds a laser's lit photodiodes into one pulse-width-weighted angle; the pose solver
(laser.pose) instead uses each photodiode's own Eq. 5.1 angle, mapped to the geometric angle
of laser m's plane through photodiode j. A hit carries what the outlier screen needs: how
many pulses the photodiode saw in the window (more than one: a reflection) and whether its
edges could be interpolated and its width is whole (otherwise a partial pulse).
"""

from __future__ import annotations

from dataclasses import dataclass

from theodolite.laser.angles import photo_angles
from theodolite.laser.frames import LASER_NAMES, Capture
from theodolite.laser.setup import Setup

WIDTH_SATURATED_STEPS = 255  # the CCPU's 8-bit pulse width: a pulse this long was cut


@dataclass(frozen=True)
class Hit:
    """Laser `laser`'s plane at geometric angle phi_rad passed through photodiode `photo`."""

    laser: int
    photo: int
    phi_rad: float
    t: float  # host time of the capture (the motion estimator's time stamp)
    width_counts: float
    pulses: int  # pulses in the window: > 1 is a reflection
    interpolated: bool  # both edges had usable sub-count timing

    @property
    def name(self) -> str:
        return f"{LASER_NAMES[self.laser]}{self.photo}"

    @property
    def partial(self) -> bool:
        return (
            not self.interpolated
            or self.width_counts <= 0
            or self.width_counts >= WIDTH_SATURATED_STEPS
        )


def capture_hits(capture: Capture, setup: Setup, t: float) -> list[Hit]:
    """One Hit per photodiode that saw a whole pulse in this capture (none for NO_HIT)."""
    if not capture.hit:
        return []
    mapping = setup.lasers[LASER_NAMES[capture.laser]]
    return [
        Hit(
            laser=capture.laser,
            photo=a.photo,
            phi_rad=float(mapping.geometric_rad(a.raw_rad)),
            t=t,
            width_counts=a.width,
            pulses=a.pulses,
            interpolated=a.interpolated,
        )
        for a in photo_angles(capture, setup)
    ]
