"""Measurement plans: where the neighbour is placed, in collection order."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from theodolite.errors import TheodoliteError


@dataclass(frozen=True)
class Plan:
    name: str
    angles_deg: tuple[float, ...]
    distances_cm: tuple[float, ...]
    repeats: int
    description: str

    def points(self) -> list[tuple[float, float, int]]:
        """(angle_deg, distance_cm, repeat) for every sample: angle, then distance, repeat."""
        return [
            (a, d, r)
            for a in self.angles_deg
            for d in self.distances_cm
            for r in range(self.repeats)
        ]

    @property
    def size(self) -> int:
        return len(self.angles_deg) * len(self.distances_cm) * self.repeats


PLANS = {
    "paper": Plan(
        "paper",
        (-30.0, -15.0, 0.0, 15.0, 30.0),
        tuple(float(d) for d in range(5, 21)),
        5,
        "the paper's M = 400 (Section 4.2, Table 3): 5 angles x 16 distances x 5 repeats",
    ),
    "dense": Plan(
        "dense",
        tuple(float(a) for a in np.arange(-60, 61, 5)),
        tuple(float(d) for d in np.arange(5.0, 20.5, 1.5)),
        2,
        "25 angles from -60 to 60 deg every 5 deg x 11 distances 5-20 cm x 2 repeats (M = 550)",
    ),
    "range": Plan(
        "range",
        tuple(float(a) for a in np.arange(-30.0, 30.1, 7.5)),
        tuple(float(d) for d in range(5, 21)),
        3,
        "for --correction range: 9 angles -30..30 deg every 7.5 deg x 16 distances 5-20 cm"
        " x 3 repeats (M = 432)",
    ),
    "range-between": Plan(
        "range-between",
        tuple(float(a) for a in np.arange(-26.25, 26.3, 7.5)),
        tuple(float(d) for d in np.arange(5.5, 20.0, 1.0)),
        2,
        "held out from 'range': the 8 angles and 15 distances half way between its cells"
        " x 2 repeats (M = 240)",
    ),
}


def get_plan(name: str) -> Plan:
    try:
        return PLANS[name]
    except KeyError:
        raise TheodoliteError(f"unknown plan {name!r}: choose one of {', '.join(PLANS)}") from None
