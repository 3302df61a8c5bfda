"""Angles from CCPU captures (thesis Eq. 5.1-5.3), raw -> geometric angles, and fixes.

    edge position  = count + dt / span                      (counts; sub-count interpolation)
    photodiode j   = (rise_j + fall_j) / 2 * 2 pi / N        (Eq. 5.1, N = measured counts/rev)
    width tau_j    = fall_j - rise_j                         (Eq. 5.2, in counts; the CCPU sends
                                                              the fall and the width in steps,
                                                              so rise_j is below zero when the
                                                              beam-break came inside the pulse)
    laser angle    = sum(theta_j tau_j) / sum(tau_j)         (Eq. 5.3, pulse-width-weighted)
    geometric      = zero_offset + direction * raw           (theodolite.laser.setup)

A fix needs one capture with a hit from each of lasers A, C and D; FixAssembler collects them
from a stream of frames and triangulates with theodolite.laser.geometry.triangulate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.laser.frames import LASER_NAMES, Capture
from theodolite.laser.geometry import triangulate
from theodolite.laser.setup import Setup

TWO_PI = 2.0 * math.pi
SPAN_SATURATED = 0x0FFF  # the CCPU's 12-bit clock counters saturate here: no interpolation


class AngleError(TheodoliteError):
    """Captures that do not give an angle (no hit, missing laser)."""


@dataclass(frozen=True)
class PhotoAngle:
    """One photodiode's pulse: interpolated edges (counts) and its Eq. 5.1 angle."""

    photo: int
    rise: float
    fall: float
    raw_rad: float
    pulses: int
    interpolated: bool

    @property
    def width(self) -> float:
        return self.fall - self.rise


def edge_position(count: int, dt: int, span: int) -> tuple[float, bool]:
    """Sub-count position of an edge; (count + 0.5, False) when the timing is unusable."""
    if span == 0 or span >= SPAN_SATURATED or dt > span:
        return count + 0.5, False
    return count + dt / span, True


def counts_per_rev(capture: Capture, setup: Setup) -> int:
    """The measured count of the last revolution, or the setup's nominal one before any."""
    return capture.rev_count if capture.rev_count > 0 else setup.counts_per_rev


def photo_angles(capture: Capture, setup: Setup) -> list[PhotoAngle]:
    """Eq. 5.1 for every photodiode that saw a whole pulse."""
    n = counts_per_rev(capture, setup)
    out = []
    for j, pulses in enumerate(capture.pulses):
        if pulses == 0:
            continue
        rise, ok_r = edge_position(capture.rise_count[j], capture.rise_dt[j], capture.rise_span[j])
        fall, ok_f = edge_position(capture.fall_count[j], capture.fall_dt[j], capture.fall_span[j])
        raw = 0.5 * (rise + fall) / n * TWO_PI
        out.append(PhotoAngle(j, rise, fall, raw % TWO_PI, pulses, ok_r and ok_f))
    return out


def raw_angle(capture: Capture, setup: Setup) -> float:
    """Eq. 5.3: the pulse-width-weighted centroid of the photodiode angles (radians, raw)."""
    angles = photo_angles(capture, setup)
    if not angles or capture.has("NO_HIT"):
        raise AngleError(
            f"laser {capture.laser_name}: no photodiode saw a whole pulse "
            f"(flags: {', '.join(capture.flag_names) or 'none'})"
        )
    ref = angles[0].raw_rad  # average on the circle near the first photodiode
    num = sum(a.width * (ref + _wrap(a.raw_rad - ref)) for a in angles)
    den = sum(a.width for a in angles)
    if den <= 0:
        raise AngleError(f"laser {capture.laser_name}: pulses of zero width")
    return (num / den) % TWO_PI


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def geometric_angles(captures: dict[int, Capture], setup: Setup) -> np.ndarray:
    """(phi_a, phi_c, phi_d) in radians from one capture per laser (index 0, 1, 2)."""
    missing = [LASER_NAMES[i] for i in range(3) if i not in captures]
    if missing:
        raise AngleError(f"no capture from laser(s) {', '.join(missing)}")
    raw = [raw_angle(captures[i], setup) for i in range(3)]
    return np.array(setup.geometric_angles(*raw), dtype=float)


def fix_position(captures: dict[int, Capture], setup: Setup) -> np.ndarray:
    """Receiver position (mm) from one capture per laser, through D's triangulation."""
    phi = geometric_angles(captures, setup)
    return triangulate(phi[0], phi[1], phi[2], setup.baseline_mm)


def tracking_window(capture: Capture, setup: Setup, margin_deg: float) -> tuple[int, int]:
    """Counts [lo, hi) to track this laser next revolution: its pulses plus a margin."""
    angles = photo_angles(capture, setup)
    if not angles:
        raise AngleError(f"laser {capture.laser_name}: nothing to track")
    n = counts_per_rev(capture, setup)
    margin = margin_deg / 360.0 * n
    lo = math.floor(min(a.rise for a in angles) - margin) % n
    hi = math.ceil(max(a.fall for a in angles) + margin) % n
    return lo, hi


@dataclass(frozen=True)
class Fix:
    """A position from the latest capture of each laser."""

    position_mm: np.ndarray
    angles_rad: np.ndarray
    captures: tuple[Capture, Capture, Capture]


class FixAssembler:
    """Turns a stream of captures into fixes: a fix whenever every laser has a new hit.

    Captures without a hit are kept out (they are counted in `misses`)."""

    def __init__(self, setup: Setup):
        self.setup = setup
        self._latest: dict[int, Capture] = {}
        self._fresh: set[int] = set()
        self.misses = 0

    def add(self, capture: Capture) -> Fix | None:
        if not capture.hit:
            self.misses += 1
            return None
        self._latest[capture.laser] = capture
        self._fresh.add(capture.laser)
        if len(self._fresh) < 3:
            return None
        self._fresh.clear()
        angles = geometric_angles(self._latest, self.setup)
        pos = triangulate(angles[0], angles[1], angles[2], self.setup.baseline_mm)
        latest = self._latest
        return Fix(np.asarray(pos), angles, (latest[0], latest[1], latest[2]))
