"""The live rig's scene: the laser scene model's edges a chunk at a time, with the receiver
wherever it is when the chunk is made (a path, or the last `move` on the control socket).

The motors are one Scene for the whole run (phases, speeds, wobble), so their edges continue
across chunks; the pulses come from the receiver's pose at each chunk. Every edge of chunk n
lies in [t_n, t_n+1): a pulse cut by a chunk's end keeps its rise in one chunk and its fall in
the next, and a photodiode left lit by a chunk whose pose then moved its pulse away is put out
at the next chunk's start, so no photodiode stays lit for a revolution. Noise: wobble (in the
motor model), encoder and photodiode jitter and comparator chatter, as SceneConfig has them;
the rig has no flicker, reflections or stalls.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from theodolite.laser.scene import GRAY, Scene, SceneConfig

CHUNK_REVS = 0.25  # scene time per event file, in revolutions


def chunk_name(index: int) -> str:
    """The event file tb_ccpu_rig.v plays as chunk `index`."""
    return f"events-{index}.txt"


class ChunkedScene:
    """Writes the scene's edges for tb_ccpu_rig, one chunk file at a time.

    clock_s: one CCPU clock in scene seconds (chatter glitches last a clock or two);
    time_scale: simulated seconds per scene second."""

    def __init__(self, config: SceneConfig, clock_s: float, time_scale: float):
        self.config = config
        self.motors = Scene(config)
        self.clock_s = clock_s
        self.time_scale = time_scale
        self.chunk_s = CHUNK_REVS / float(np.mean(config.rev_hz))
        self.index = 0  # the next chunk to write
        self._rng = np.random.default_rng((config.seed, 1))
        self._last_ps = 0
        self._lit: set[int] = set()  # pulse signals high at the end of the last chunk
        self._pose: tuple | None = None
        self._pulses: list = []

    def start_s(self, index: int) -> float:
        return index * self.chunk_s

    def receiver(self, position_mm, orientation_deg) -> Scene:
        """A scene with the receiver at this pose (coverage checks, pulses)."""
        return Scene(
            replace(
                self.config,
                position_mm=tuple(float(v) for v in position_mm),
                orientation_deg=tuple(float(v) for v in orientation_deg),
            )
        )

    def aim(self, position_mm, orientation_deg) -> None:
        """Put the receiver at this pose for the chunks from the next one on."""
        pose = (tuple(position_mm), tuple(orientation_deg))
        if pose != self._pose:
            self._pose = pose
            self._pulses = self.receiver(position_mm, orientation_deg).pulses()

    def write_next(self, directory: Path, position_mm, orientation_deg) -> Path:
        """Write the next chunk with the receiver at this pose; returns its path."""
        self.aim(position_mm, orientation_deg)
        t, index, level = self._edges(self.start_s(self.index), self.start_s(self.index + 1))
        path = Path(directory) / chunk_name(self.index)
        ps = np.round(t * self.time_scale * 1e12).astype(np.int64)
        delay = np.diff(ps, prepend=self._last_ps)
        if len(ps):
            self._last_ps = int(ps[-1])
        table = np.column_stack([delay, index, level]).ravel().tolist()
        tmp = path.with_suffix(".partial")
        with open(tmp, "w") as fh:
            fh.write(("%d %d %d\n" * len(delay)) % tuple(table))
        tmp.replace(path)
        self.index += 1
        return path

    # ------------------------------------------------------------ edges of one chunk
    def _edges(self, t0: float, t1: float):
        cfg = self.config
        n_las = len(self.motors.lasers)
        ts, idx, lvl = [], [], []

        def add(t, index, level, clamp=False):
            t = np.atleast_1d(np.asarray(t, float))
            level = np.broadcast_to(np.asarray(level, np.int64), t.shape)
            if clamp:  # jitter must not carry an edge into another chunk
                t = np.clip(t, t0, np.nextafter(t1, t0))
            keep = (t >= t0) & (t < t1)
            ts.append(t[keep])
            idx.append(np.full(int(keep.sum()), index, np.int64))
            lvl.append(level[keep])

        n4 = cfg.counts_per_rev
        phase = cfg.encoder_phase
        for m in range(n_las):
            th0, th1 = float(self.motors.theta(m, t0)), float(self.motors.theta(m, t1))
            k = np.arange(math.ceil(th0 * n4 - phase), math.ceil(th1 * n4 - phase))
            t = self.motors.time_of(m, (k + phase) / n4)
            if cfg.encoder_jitter_counts:
                period = 1.0 / (cfg.rev_hz[m] * n4)
                jit = self._rng.normal(0.0, cfg.encoder_jitter_counts, t.shape)
                t = t + np.clip(jit, -0.3, 0.3) * period
            if self.index == 0 and len(k):
                state0 = GRAY[int(k[0]) % 4]
                add(t0, m, state0[0])
                add(t0, n_las + m, state0[1])
            new_state = np.array(GRAY)[(k + 1) % 4]
            a_edges = (k % 2) == 0
            add(t[a_edges], m, new_state[a_edges, 0], clamp=True)
            add(t[~a_edges], n_las + m, new_state[~a_edges, 1], clamp=True)
            bb = cfg.beam_break_deg / 360.0
            revs = np.arange(math.ceil(th0 - bb), math.ceil(th1)).astype(float)
            add(self.motors.time_of(m, revs), 2 * n_las + m, 1)
            add(self.motors.time_of(m, revs + bb), 2 * n_las + m, 0)

        n_pd = len(cfg.photodiodes_mm)
        for p in self._pulses:
            m = p.laser
            frac = (cfg.direction[m] * (math.degrees(p.centre_rad) - cfg.zero_offset_deg[m])) / 360
            frac %= 1.0
            half = p.half_width_rad / (2 * np.pi)
            th0, th1 = float(self.motors.theta(m, t0)), float(self.motors.theta(m, t1))
            revs = np.arange(math.floor(th0 - frac - half), math.ceil(th1 - frac + half) + 1)
            centres = revs + frac
            centres = centres[(centres + half > th0) & (centres - half < th1)]
            t_rise = self.motors.time_of(m, centres - half)
            t_fall = self.motors.time_of(m, centres + half)
            if cfg.photo_jitter_s:
                t_rise = t_rise + self._rng.normal(0.0, cfg.photo_jitter_s, t_rise.shape)
                t_fall = t_fall + self._rng.normal(0.0, cfg.photo_jitter_s, t_fall.shape)
            index = 3 * n_las + m * n_pd + p.photo
            add(t_rise, index, 1)
            add(t_fall, index, 0)
            if cfg.chatter:  # the comparator toggles briefly just before the real edge
                for t_edge, level in ((t_rise, 1), (t_fall, 0)):
                    glitch = t_edge - self._rng.uniform(4, 12, t_edge.shape) * self.clock_s
                    width = self._rng.uniform(0.8, 2.5, t_edge.shape) * self.clock_s
                    inside = (t_edge >= t0) & (t_edge < t1)
                    add(glitch[inside], index, level, clamp=True)
                    add((glitch + width)[inside], index, 1 - level, clamp=True)

        t = np.concatenate(ts)
        index = np.concatenate(idx)
        level = np.concatenate(lvl)
        order = np.argsort(t, kind="stable")
        t, index, level = t[order], index[order], level[order]
        return self._put_out_stale(t0, t, index, level)

    def _put_out_stale(self, t0, t, index, level):
        """Put out at t0 every photodiode signal the last chunk left lit whose first edge here
        is not its fall; remember which signals this chunk leaves lit."""
        first_pulse = 3 * len(self.motors.lasers)
        stale = []
        for sig in sorted(self._lit):
            mine = np.flatnonzero(index == sig)
            if not len(mine) or level[mine[0]] != 0:
                stale.append(sig)
        if stale:
            t = np.concatenate([np.full(len(stale), t0), t])
            index = np.concatenate([np.array(stale, np.int64), index])
            level = np.concatenate([np.zeros(len(stale), np.int64), level])
        self._lit = set()
        for sig in np.unique(index[index >= first_pulse]).tolist():
            if level[np.flatnonzero(index == sig)[-1]] == 1:
                self._lit.add(sig)
        return t, index, level
