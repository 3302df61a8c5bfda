"""Laser scene model: the physics the CCPU bench feeds into the Verilog (docs/laser-scene-model.md).

Three line lasers turn on motors at the GUIDE's positions (A at y = -l/2 and C at y = +l/2
sweeping vertical planes about z, D at the origin sweeping a plane about y). Each motor has an
encoder (4 edges per line) and a beam-break at its zero; its speed may wobble once per
revolution and its encoder edges may jitter. The receiver is a tetrahedron with a square
photodiode on each face; a photodiode pulses while the swept plane (of finite thickness)
crosses its square, so a slower sweep or a larger projected square gives a wider pulse.

The model works out *when* every edge happens, in physical seconds, from the geometry alone:
the angle at which a plane through a laser's axis contains a photodiode is an azimuth about
that axis (not a triangulation). The bench scales time (a revolution of the simulated CCPU
takes far fewer clocks than a real one) and plays the edges into the HDL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.laser.rotation import from_euler_deg
from theodolite.laser.setup import LaserMapping, Setup

LASER_NAMES = ("A", "C", "D")
GRAY = ((0, 0), (1, 0), (1, 1), (0, 1))  # encoder states, A leading B when turning forwards
MAX_PULSE_STEPS = 255  # the CCPU keeps no wider pulse (WIDTH_W = 8 in fpga/rtl/ccpu_top.v)
NEWTON_STEPS = 4  # inverse of the wobbling motor angle: converges to < 1e-12 rev


class SceneError(TheodoliteError):
    """A scene that cannot be simulated: receiver behind the lasers or outside their fans."""


@dataclass(frozen=True)
class Laser:
    """A laser's axis and its angle reference: the beam at geometric angle phi points along
    cos(phi) u + sin(phi) v (GUIDE section 2)."""

    name: str
    origin: np.ndarray
    axis: np.ndarray
    u: np.ndarray
    v: np.ndarray

    def azimuth_rad(self, points) -> np.ndarray:
        """Geometric angle of the plane through this laser's axis that contains `points`."""
        rel = np.asarray(points, float) - self.origin
        return np.arctan2(rel @ self.v, rel @ self.u)

    def elevation_rad(self, points) -> np.ndarray:
        """Angle of `points` out of the plane perpendicular to the axis (fan coverage)."""
        rel = np.asarray(points, float) - self.origin
        return np.arcsin(np.clip(rel @ self.axis / np.linalg.norm(rel, axis=-1), -1.0, 1.0))


def make_lasers(baseline_mm: float) -> tuple[Laser, Laser, Laser]:
    half = 0.5 * baseline_mm
    x, y, z = np.eye(3)
    return (
        Laser("A", np.array([0.0, -half, 0.0]), z, y, x),
        Laser("C", np.array([0.0, half, 0.0]), z, -y, x),
        Laser("D", np.zeros(3), y, x, -z),
    )


@dataclass(frozen=True)
class Pulse:
    """Where laser `laser`'s plane meets photodiode `photo`: centre and half width (rad)."""

    laser: int
    photo: int
    centre_rad: float
    half_width_rad: float


@dataclass(frozen=True)
class Events:
    """Every edge of a scene, time-ordered: time (s), signal index, new level."""

    t_s: np.ndarray
    index: np.ndarray
    level: np.ndarray

    def write(self, path, time_scale: float) -> None:
        """Write the HDL wrapper's events.txt: delay since the previous event in ps (scaled)."""
        ps = np.round(self.t_s * time_scale * 1e12).astype(np.int64)
        delay = np.diff(ps, prepend=0)
        table = np.column_stack([delay, self.index, self.level]).ravel().tolist()
        with open(path, "w") as fh:  # one format call: several times faster than np.savetxt
            fh.write(("%d %d %d\n" * len(delay)) % tuple(table))


@dataclass(frozen=True)
class SceneConfig:
    position_mm: tuple = (1000.0, 0.0, 0.0)
    orientation_deg: tuple = (0.0, 0.0, 0.0)  # receiver yaw, pitch, roll
    baseline_mm: float = 400.0
    lines: int = 5126  # encoder lines: 4x decoding gives 4 * lines counts per revolution
    rev_hz: tuple = (10.0, 10.07, 9.93)  # motor speeds of A, C, D
    zero_offset_deg: tuple = (270.0, 270.0, 180.0)  # geometric angle at the beam-break
    direction: tuple = (1, -1, 1)
    encoder_phase: float = 0.37  # first encoder edge after the beam-break, in counts
    beam_break_deg: float = 1.0  # width of the beam-break pulse
    photodiode_side_mm: float = 5.0
    receiver_scale: float = 1.0  # 0 puts every photodiode at the centroid (a point receiver)
    beam_thickness_mm: float = 1.0
    fan_half_deg: float = 45.0
    max_incidence_deg: float = 80.0  # a photodiode seen more obliquely does not trigger
    wobble: float = 0.0  # once-per-revolution speed variation (fraction)
    encoder_jitter_counts: float = 0.0  # r.m.s. encoder edge jitter
    photo_jitter_s: float = 0.0  # r.m.s. photodiode edge jitter
    chatter: bool = False  # comparator chatter (glitches shorter than the filter) near edges
    flicker_hz: float = 0.0  # ambient AC light on the comparator threshold: 0, 100 or 120
    flicker_depth: float = 0.3  # edge shift as a fraction of the beam's crossing time
    reflections: bool = False  # a weaker second pulse on one photodiode per laser
    occluded: tuple = ()  # photodiodes that never see any laser
    stalled: int | None = None  # this motor stops at stall_at_s
    stall_at_s: float = 0.0
    seed: int = 1
    photodiodes_mm: tuple = field(default_factory=lambda: Setup().photodiodes_mm)

    @classmethod
    def typical(cls, **changes) -> SceneConfig:
        """Noise as a good bench setup would have it."""
        base: dict[str, Any] = dict(
            wobble=0.003,
            encoder_jitter_counts=0.02,
            photo_jitter_s=0.1e-6,
            chatter=True,
        )
        base.update(changes)
        return cls(**base)

    @property
    def counts_per_rev(self) -> int:
        return 4 * self.lines


class Scene:
    """A configured scene: geometry, motors and the edges they make."""

    def __init__(self, config: SceneConfig):
        self.config = config
        self.lasers = make_lasers(config.baseline_mm)
        rng = np.random.default_rng(config.seed)
        self._phase0 = rng.random(3)  # motor angles at t = 0, in revolutions
        self._wobble_phase = rng.random(3) * 2 * np.pi
        self._rng = rng
        rot = from_euler_deg(config.orientation_deg)
        local = np.asarray(config.photodiodes_mm, float)
        self.normals = (local / np.linalg.norm(local, axis=1, keepdims=True)) @ rot.T
        self.photodiodes = np.asarray(config.position_mm, float) + config.receiver_scale * (
            local @ rot.T
        )
        # two in-plane edge directions of every (square) photodiode
        helper = np.where(np.abs(self.normals[:, 2:3]) < 0.9, [[0, 0, 1]], [[1, 0, 0]])
        e1 = np.cross(self.normals, helper)
        self.edge1 = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
        self.edge2 = np.cross(self.normals, self.edge1)

    # ------------------------------------------------------------ geometry
    def check_coverage(self) -> None:
        """Raise SceneError unless every laser can reach the receiver."""
        pos = np.asarray(self.config.position_mm, float)
        where = "(" + ", ".join(f"{v:g}" for v in pos) + ")"
        if pos[0] <= 0.0:
            raise SceneError(
                f"position x = {pos[0]:g} mm is behind the lasers; the workspace is x > 0"
            )
        for i, laser in enumerate(self.lasers):
            elev = math.degrees(float(laser.elevation_rad(pos)))
            if abs(elev) > self.config.fan_half_deg:
                raise SceneError(
                    f"position {where} mm is {abs(elev):.1f} deg out of laser "
                    f"{laser.name}'s fan (+-{self.config.fan_half_deg:g} deg): outside coverage"
                )
            mine = [p for p in self.pulses() if p.laser == i]
            if not mine:
                raise SceneError(
                    f"no photodiode of the receiver at {where} mm faces laser "
                    f"{laser.name}: outside coverage"
                )
            widest = (
                max(2 * p.half_width_rad for p in mine) / (2 * math.pi) * self.config.counts_per_rev
            )
            if widest > MAX_PULSE_STEPS:
                raise SceneError(
                    f"position {where} mm is too close to laser {laser.name}: its pulses are "
                    f"{widest:.0f} encoder steps wide and the CCPU keeps pulses up to "
                    f"{MAX_PULSE_STEPS} steps; move the receiver further away"
                )

    def pulses(self) -> list[Pulse]:
        """Every (laser, photodiode) pulse, with its centre angle and half width."""
        out = []
        cfg = self.config
        cos_max = math.cos(math.radians(cfg.max_incidence_deg))
        for i, laser in enumerate(self.lasers):
            rel = self.photodiodes - laser.origin
            centre = laser.azimuth_rad(self.photodiodes)
            for j in range(len(self.photodiodes)):
                if j in cfg.occluded:
                    continue
                dist = np.linalg.norm(rel[j])
                if abs(laser.elevation_rad(self.photodiodes[j])) > math.radians(cfg.fan_half_deg):
                    continue
                if -(rel[j] @ self.normals[j]) / dist < cos_max:
                    continue  # facing away, or too oblique to trigger the comparator
                # the plane's normal at the crossing: the direction the beam sweeps
                radial = rel[j] - (rel[j] @ laser.axis) * laser.axis
                r_perp = np.linalg.norm(radial)
                sweep = np.cross(laser.axis, radial / r_perp)
                half_extent = (
                    0.5
                    * cfg.photodiode_side_mm
                    * (abs(self.edge1[j] @ sweep) + abs(self.edge2[j] @ sweep))
                )
                half = (half_extent + 0.5 * cfg.beam_thickness_mm) / r_perp
                out.append(Pulse(i, j, float(centre[j]), float(half)))
        return out

    def reference_point_mm(self) -> np.ndarray:
        """Where the setup's reference point (the photodiodes' centroid) is: the truth a pose
        fix aims at."""
        return self.photodiodes.mean(axis=0)

    def centroid_angles_rad(self) -> np.ndarray:
        """Geometric angles (A, C, D) of the receiver's centroid: the truth the fix aims at."""
        pos = np.asarray(self.config.position_mm, float)
        return np.array([float(laser.azimuth_rad(pos)) for laser in self.lasers])

    def eq53_angles_rad(self) -> np.ndarray:
        """Geometric angles (A, C, D) an ideal instrument would report with Eq. 5.3: the
        pulse-width-weighted mean of the photodiode centre angles (the receiver's own bias)."""
        out = np.zeros(3)
        for i in range(3):
            mine = [p for p in self.pulses() if p.laser == i]
            if not mine:
                raise SceneError(f"laser {LASER_NAMES[i]} reaches no photodiode")
            ref = mine[0].centre_rad
            w = np.array([p.half_width_rad for p in mine])
            d = np.array([(p.centre_rad - ref + np.pi) % (2 * np.pi) - np.pi for p in mine])
            out[i] = ref + float((w * d).sum() / w.sum())
        return out

    def setup(self) -> Setup:
        """The setup file a perfect calibration would give for this scene. The host's raw angle
        is (count + dt/span) counts: the last encoder edge before a photodiode edge is count - 1
        steps after the first edge past the beam-break, which sits encoder_phase counts on."""
        cfg = self.config
        step_deg = 360.0 / cfg.counts_per_rev
        lasers = {}
        for i, name in enumerate(LASER_NAMES):
            offset = cfg.zero_offset_deg[i] - cfg.direction[i] * (1 - cfg.encoder_phase) * step_deg
            lasers[name] = LaserMapping(zero_offset_deg=offset % 360.0, direction=cfg.direction[i])
        return Setup(
            baseline_mm=cfg.baseline_mm,
            counts_per_rev=cfg.counts_per_rev,
            lasers=lasers,
            photodiodes_mm=tuple(
                map(tuple, (cfg.receiver_scale * np.asarray(cfg.photodiodes_mm, float)).tolist())
            ),
            photodiode_side_mm=cfg.photodiode_side_mm,
            orientation_deg=tuple(float(v) for v in cfg.orientation_deg),  # a calibrated mount
        )

    # ------------------------------------------------------------ motors
    def theta(self, motor: int, t) -> np.ndarray:
        """Motor angle in revolutions at times t (s), from the beam-break zero."""
        cfg = self.config
        t = np.asarray(t, float)
        if cfg.stalled == motor:
            t = np.minimum(t, cfg.stall_at_s)
        f = cfg.rev_hz[motor]
        ph = self._wobble_phase[motor]
        w = cfg.wobble / (2 * np.pi)
        return self._phase0[motor] + f * t + w * (np.sin(2 * np.pi * f * t + ph) - np.sin(ph))

    def time_of(self, motor: int, theta) -> np.ndarray:
        """Inverse of theta() for a running motor (Newton's method)."""
        cfg = self.config
        theta = np.asarray(theta, float)
        f = cfg.rev_hz[motor]
        ph = self._wobble_phase[motor]
        t = (theta - self._phase0[motor]) / f
        for _ in range(NEWTON_STEPS):
            err = self._theta_free(motor, t) - theta
            t = t - err / (f * (1 + cfg.wobble * np.cos(2 * np.pi * f * t + ph)))
        return t

    def _theta_free(self, motor: int, t) -> np.ndarray:
        cfg = self.config
        f = cfg.rev_hz[motor]
        ph = self._wobble_phase[motor]
        w = cfg.wobble / (2 * np.pi)
        return self._phase0[motor] + f * t + w * (np.sin(2 * np.pi * f * t + ph) - np.sin(ph))

    # ------------------------------------------------------------ edges
    def events(self, duration_s: float, clock_s: float) -> Events:
        """Every edge in [0, duration_s); clock_s is one CCPU clock in scene seconds (chatter
        glitches last a clock or two, shorter than the glitch filter)."""
        cfg = self.config
        n_las = len(self.lasers)
        n_pd = len(self.photodiodes)
        ts, idx, lvl = [], [], []

        def add(t, index, level):
            t = np.atleast_1d(np.asarray(t, float))
            keep = (t >= 0) & (t < duration_s)
            ts.append(t[keep])
            idx.append(np.full(int(keep.sum()), index, np.int64))
            lvl.append(np.broadcast_to(np.asarray(level, np.int64), t.shape)[keep])

        n4 = cfg.counts_per_rev
        for m in range(n_las):
            th0 = float(self.theta(m, 0.0))
            th1 = float(self.theta(m, duration_s))
            k = np.arange(math.ceil(th0 * n4 - cfg.encoder_phase), math.floor(th1 * n4 - 0.5))
            t = self.time_of(m, (k + cfg.encoder_phase) / n4)
            if cfg.encoder_jitter_counts:
                period = 1.0 / (cfg.rev_hz[m] * n4)
                jit = self._rng.normal(0.0, cfg.encoder_jitter_counts, t.shape)
                t = t + np.clip(jit, -0.3, 0.3) * period
            if cfg.stalled == m:
                k, t = k[t < cfg.stall_at_s], t[t < cfg.stall_at_s]
            state0 = GRAY[int(k[0]) % 4] if len(k) else (0, 0)
            add(0.0, m, state0[0])
            add(0.0, n_las + m, state0[1])
            new_state = np.array(GRAY)[(k + 1) % 4]
            a_edges = (k % 2) == 0
            add(t[a_edges], m, new_state[a_edges, 0])
            add(t[~a_edges], n_las + m, new_state[~a_edges, 1])
            revs = np.arange(math.ceil(th0), math.floor(th1) + 1)
            t_bb = self.time_of(m, revs.astype(float))
            t_bb_end = self.time_of(m, revs + cfg.beam_break_deg / 360.0)
            if cfg.stalled == m:
                t_bb, t_bb_end = t_bb[t_bb < cfg.stall_at_s], t_bb_end[t_bb < cfg.stall_at_s]
            add(t_bb, 2 * n_las + m, 1)
            add(t_bb_end, 2 * n_las + m, 0)

        pulses = self.pulses()
        if cfg.reflections:
            pulses = pulses + self._reflections(pulses)
        for p in pulses:
            m = p.laser
            frac = (cfg.direction[m] * (math.degrees(p.centre_rad) - cfg.zero_offset_deg[m])) / 360
            frac %= 1.0
            half_rev = p.half_width_rad / (2 * np.pi)
            th0 = float(self.theta(m, 0.0))
            th1 = float(self.theta(m, duration_s))
            revs = np.arange(math.floor(th0) - 1, math.ceil(th1) + 1) + frac
            revs = revs[(revs - half_rev > th0) & (revs + half_rev < th1)]
            t_rise = self.time_of(m, revs - half_rev)
            t_fall = self.time_of(m, revs + half_rev)
            if cfg.stalled == m:
                ok = t_fall < cfg.stall_at_s
                t_rise, t_fall = t_rise[ok], t_fall[ok]
            if cfg.flicker_hz:
                # ambient light adds to the beam: edges move outwards at the flicker's peaks
                cross_s = cfg.beam_thickness_mm / 1000.0 / (cfg.rev_hz[m] * 2 * np.pi)
                amb = lambda t: 0.5 * (1 + np.sin(2 * np.pi * cfg.flicker_hz * t))  # noqa: E731
                t_rise = t_rise - cfg.flicker_depth * cross_s * amb(t_rise)
                t_fall = t_fall + cfg.flicker_depth * cross_s * amb(t_fall)
            if cfg.photo_jitter_s:
                t_rise = t_rise + self._rng.normal(0.0, cfg.photo_jitter_s, t_rise.shape)
                t_fall = t_fall + self._rng.normal(0.0, cfg.photo_jitter_s, t_fall.shape)
            index = 3 * n_las + m * n_pd + p.photo
            add(t_rise, index, 1)
            add(t_fall, index, 0)
            if cfg.chatter:
                # the comparator toggles briefly just before the real edge
                for t_edge in (t_rise, t_fall):
                    glitch = t_edge - self._rng.uniform(4, 12, t_edge.shape) * clock_s
                    width = self._rng.uniform(0.8, 2.5, t_edge.shape) * clock_s
                    level = 1 if t_edge is t_rise else 0
                    add(glitch, index, level)
                    add(glitch + width, index, 1 - level)

        if cfg.flicker_hz:
            # at the flicker's peaks the ambient alone briefly crosses the threshold
            peaks = (np.arange(0, duration_s * cfg.flicker_hz) + 0.25) / cfg.flicker_hz
            for j in range(n_pd):
                index = 3 * n_las + n_las * n_pd + j
                width = self._rng.uniform(0.8, 2.5, peaks.shape) * clock_s
                add(peaks, index, 1)
                add(peaks + width, index, 0)

        t = np.concatenate(ts)
        order = np.argsort(t, kind="stable")
        return Events(t[order], np.concatenate(idx)[order], np.concatenate(lvl)[order])

    def _reflections(self, pulses: list[Pulse]) -> list[Pulse]:
        """A reflection off a wall: 25 deg later in the sweep, at 40 % of the width."""
        out = []
        for laser in range(len(self.lasers)):
            mine = [p for p in pulses if p.laser == laser]
            if mine:
                p = mine[0]
                out.append(
                    Pulse(laser, p.photo, p.centre_rad + math.radians(25.0), 0.4 * p.half_width_rad)
                )
        return out
