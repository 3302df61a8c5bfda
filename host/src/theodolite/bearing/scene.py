"""IR scene model of the Mona communication board (docs/ir-scene-model.md).

A receiving robot (the one that estimates the bearing) sees one neighbour whose IR emitter
faces it. Each of its 8 receivers sits on the rim of an 8 cm board at a nominal 45 deg step
and reports millivolts at ADC0..ADC7 (IR1..IR8). The signal is

    mv_i = gain_i * K * beam(gamma_i) * view_i(beta_i) / r_i**2 + ambient + noise

r_i is the distance from receiver i to the emitter (parallax: receivers are 4 cm off the
board centre), beta_i the angle between the receiver's axis and the emitter, gamma_i the
angle between the emitter's axis and the receiver. A robot is drawn from a seed: per-sensor
gain, axis and position misalignment and viewing width scale with `heterogeneity` (0 gives
the ideal board). Frame: GUIDE section 2, x to the right, y straight ahead, bearings
clockwise from IR1. Distances are the gap between the two boards' rims, as in the paper's
experiments (5-20 cm between 8 cm boards).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

VREF_MV = 5000.0  # ADC reference: AVcc of the ATmega2560
ADC_BITS = 10
ADC_MAX = (1 << ADC_BITS) - 1
N_SENSORS = 8
NOMINAL_PSI_DEG = (0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0)


def _cos_power_for_half(half_angle_deg: float) -> float:
    """Exponent n such that cos(half_angle)**n = 1/2."""
    return float(np.log(0.5) / np.log(np.cos(np.radians(half_angle_deg))))


@dataclass(frozen=True)
class SceneParams:
    """Physical constants shared by every robot; docs/ir-scene-model.md explains each."""

    board_radius_cm: float = 4.0
    # Received mV for a unit-gain receiver 1 cm from the emitter, both on axis.
    intensity_mv_cm2: float = 200_000.0
    emitter_half_power_deg: float = 25.0
    receiver_half_power_deg: float = 28.0
    receiver_cutoff_deg: float = 80.0  # the housing blocks light beyond this incidence
    noise_floor_mv: float = 4.0  # per-reading Gaussian noise, plus...
    noise_relative: float = 0.01  # ...this fraction of the signal (shot/gain noise)
    # Spread of the per-sensor heterogeneity at heterogeneity = 1.
    gain_sigma: float = 0.40  # log-normal sigma of the receiver gain
    axis_sigma_deg: float = 15.0  # receiver axis misalignment
    position_sigma_deg: float = 2.0  # receiver placement error along the rim
    width_sigma: float = 0.25  # log-normal sigma of the viewing half-angle


@dataclass(frozen=True)
class Robot:
    """One receiving robot: its per-sensor deviations from the nominal board."""

    seed: int
    heterogeneity: float
    gain: tuple[float, ...]
    axis_offset_deg: tuple[float, ...]
    position_offset_deg: tuple[float, ...]
    half_power_deg: tuple[float, ...]
    params: SceneParams = field(default_factory=SceneParams)

    @classmethod
    def from_seed(
        cls, seed: int, heterogeneity: float = 1.0, params: SceneParams | None = None
    ) -> Robot:
        """The robot numbered `seed`: the same seed and heterogeneity give the same robot."""
        if heterogeneity < 0:
            raise ValueError("heterogeneity must be >= 0")
        p = params or SceneParams()
        rng = np.random.default_rng([0x4D4F4E41, int(seed)])  # "MONA", seed
        z = rng.standard_normal((4, N_SENSORS))
        h = float(heterogeneity)
        return cls(
            seed=int(seed),
            heterogeneity=h,
            gain=tuple(np.exp(p.gain_sigma * h * z[0]).tolist()),
            axis_offset_deg=tuple((p.axis_sigma_deg * h * z[1]).tolist()),
            position_offset_deg=tuple((p.position_sigma_deg * h * z[2]).tolist()),
            half_power_deg=tuple(
                (p.receiver_half_power_deg * np.exp(p.width_sigma * h * z[3])).tolist()
            ),
            params=p,
        )

    def describe(self) -> dict:
        """The robot's parameters as plain data (for reports and dataset provenance)."""
        d = asdict(self)
        d["params"] = asdict(self.params)
        return d

    def signal_mv(self, bearings_deg, distances_cm) -> np.ndarray:
        """Noise-free emitter contribution (N, 8) in mV, before ambient and clipping."""
        p = self.params
        b = np.radians(np.atleast_1d(np.asarray(bearings_deg, dtype=float)))[:, None]
        d = np.atleast_1d(np.asarray(distances_cm, dtype=float))[:, None]
        if np.any(d <= 0):
            raise ValueError("distance_cm must be > 0 (gap between the boards' rims)")
        rim = p.board_radius_cm
        # Emitter on the neighbour's rim, facing the receiver's centre.
        e_range = rim + d
        ex, ey = e_range * np.sin(b), e_range * np.cos(b)
        pos = np.radians(np.asarray(NOMINAL_PSI_DEG) + np.asarray(self.position_offset_deg))
        sx, sy = rim * np.sin(pos), rim * np.cos(pos)
        vx, vy = ex - sx, ey - sy  # receiver -> emitter
        r = np.hypot(vx, vy)
        axis = pos + np.radians(np.asarray(self.axis_offset_deg))
        cos_beta = (vx * np.sin(axis) + vy * np.cos(axis)) / r
        # Emitter axis points to the receiving board's centre, -e; the ray to receiver i is -v.
        cos_gamma = np.clip((vx * ex + vy * ey) / (r * e_range), 0.0, 1.0)
        n_recv = np.log(0.5) / np.log(np.cos(np.radians(np.asarray(self.half_power_deg))))
        visible = cos_beta > np.cos(np.radians(p.receiver_cutoff_deg))
        view = np.where(visible, np.clip(cos_beta, 0.0, 1.0) ** n_recv, 0.0)
        beam = cos_gamma ** _cos_power_for_half(p.emitter_half_power_deg)
        return np.asarray(self.gain) * p.intensity_mv_cm2 * beam * view / r**2

    def sensor_mv_batch(
        self,
        bearings_deg,
        distances_cm,
        emitter_on: bool = True,
        ambient_mv=0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Millivolts (N, 8) at ADC0..ADC7; rng=None gives the noise-free reading.

        ambient_mv is a scalar or 8 values (one per sensor), added before noise and clipping.
        """
        b = np.atleast_1d(np.asarray(bearings_deg, dtype=float))
        d = np.broadcast_to(np.asarray(distances_cm, dtype=float), b.shape)
        amb = np.broadcast_to(np.asarray(ambient_mv, dtype=float), (N_SENSORS,))
        mv = self.signal_mv(b, d) if emitter_on else np.zeros((b.size, N_SENSORS))
        mv = mv + amb
        if rng is not None:
            sigma = self.params.noise_floor_mv + self.params.noise_relative * mv
            mv = mv + sigma * rng.standard_normal(mv.shape)
        return np.clip(mv, 0.0, VREF_MV)

    def sensor_mv(
        self,
        bearing_deg: float,
        distance_cm: float,
        emitter_on: bool = True,
        ambient_mv=0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Millivolts (8,) at ADC0..ADC7 (IR1..IR8) for one neighbour position."""
        return self.sensor_mv_batch([bearing_deg], [distance_cm], emitter_on, ambient_mv, rng)[0]

    def read_raw_batch(
        self,
        bearings_deg,
        distances_cm,
        samples: int = 8,
        ambient_mv=0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Ambient-corrected intensities (N, 8) as the firmware's READ_RAW reports them.

        Host emulation of the firmware's rejection: the mean over `samples` of
        counts(emitter on) - counts(emitter off), clipped at 0 and rounded to an integer.
        """
        if samples < 1:
            raise ValueError("samples must be >= 1")
        b = np.atleast_1d(np.asarray(bearings_deg, dtype=float))
        d = np.broadcast_to(np.asarray(distances_cm, dtype=float), b.shape)
        total = np.zeros((b.size, N_SENSORS))
        for _ in range(samples):
            on = adc_counts(self.sensor_mv_batch(b, d, True, ambient_mv, rng))
            off = adc_counts(self.sensor_mv_batch(b, d, False, ambient_mv, rng))
            total += on - off
        return np.floor(np.clip(total / samples, 0, ADC_MAX) + 0.5).astype(np.int64)


def adc_counts(mv) -> np.ndarray:
    """10-bit conversion of millivolts: floor(mv * 1024 / VREF), saturating at 0 and 1023."""
    counts = np.floor(np.asarray(mv, dtype=float) * (1 << ADC_BITS) / VREF_MV)
    return np.clip(counts, 0, ADC_MAX).astype(np.int64)
