"""Faults for the CCPU physics bench, as edits of the scene's edge list (laser.scene.Events)
before tb_ccpu_top plays it: glitches, illegal encoder steps, a motor that stops and restarts,
missing beam-breaks, stuck photodiodes, reflections and a receiver that leaves the view.

A fault is a dict: {"kind": ..., "on_rev": r0, "off_rev": r1, ...} with the fault present for
scene times [r0, r1) revolutions of the nominal motor speed. Signal indices are those of
tb_ccpu_top: [0, L) encoder A, [L, 2L) encoder B, [2L, 3L) beam-break, 3L + l*P + p the pulse
of laser l on photodiode p (gated by laser_en), 3L + L*P + p photodiode p's own line (not
gated: glitches and stuck levels go there).
"""

from __future__ import annotations

import numpy as np

from theodolite.laser.scene import Events

LASERS = 3
PHOTOS = 4
REFLECTION_DEG = 25.0  # a reflection off a wall: later in the sweep, at 40 % of the width
REFLECTION_WIDTH = 0.4


def enc_a(m: int) -> int:
    return m


def enc_b(m: int) -> int:
    return LASERS + m


def beam(m: int) -> int:
    return 2 * LASERS + m


def pulse(laser: int, p: int) -> int:
    return 3 * LASERS + laser * PHOTOS + p


def photo_line(p: int) -> int:
    return 3 * LASERS + LASERS * PHOTOS + p


def _window(ev: Events, fault: dict, rev_s: float) -> np.ndarray:
    return (ev.t_s >= fault["on_rev"] * rev_s) & (ev.t_s < fault["off_rev"] * rev_s)


def _merge(ev: Events, keep: np.ndarray, t, index, level) -> Events:
    t_s = np.concatenate([ev.t_s[keep], np.asarray(t, float)])
    idx = np.concatenate([ev.index[keep], np.asarray(index, np.int64)])
    lvl = np.concatenate([ev.level[keep], np.asarray(level, np.int64)])
    order = np.argsort(t_s, kind="stable")
    return Events(t_s[order], idx[order], lvl[order])


def _pairs(ev: Events, index: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions in `ev` of each (rise, fall) of a pulse line (levels alternate 1, 0)."""
    pos = np.flatnonzero(ev.index == index)
    if len(pos) and ev.level[pos[0]] == 0:
        pos = pos[1:]
    n = len(pos) // 2
    return pos[0 : 2 * n : 2], pos[1 : 2 * n : 2]


def _glitch_times(ev: Events, fault: dict, rev_s: float, clock_s: float, rng) -> np.ndarray:
    """Where the glitches go: every `every_rev` revolutions; on an encoder line half way
    between two edges of its motor (so a glitch never meets a real edge in the filter)."""
    start, stop = fault["on_rev"] * rev_s, fault["off_rev"] * rev_s
    every = fault.get("every_rev", 0.137) * rev_s
    t = np.arange(start, stop, every) + rng.uniform(0, every)
    t = t[t < stop]
    sig = fault["signal"]
    if sig < 2 * LASERS:
        m = sig % LASERS
        edges = np.sort(ev.t_s[(ev.index == enc_a(m)) | (ev.index == enc_b(m))])
        k = np.clip(np.searchsorted(edges, t), 1, len(edges) - 1)
        t = 0.5 * (edges[k - 1] + edges[k])
    else:  # away from the line's own edges (a beam-break pulse)
        own = np.sort(ev.t_s[ev.index == sig])
        if len(own):
            k = np.clip(np.searchsorted(own, t), 1, len(own) - 1)
            near = np.minimum(np.abs(t - own[k - 1]), np.abs(own[k] - t))
            t = t[near > fault["width_clocks"] * 4 * clock_s]
    return t


def _level_at(ev: Events, index: int, t: np.ndarray) -> np.ndarray:
    pos = np.flatnonzero(ev.index == index)
    if not len(pos):
        return np.zeros(len(t), np.int64)
    k = np.searchsorted(ev.t_s[pos], t, side="right") - 1
    return np.where(k >= 0, ev.level[pos[np.maximum(k, 0)]], 0)


def apply(ev: Events, faults: list[dict], rev_s: float, clock_s: float, seed: int = 1) -> Events:
    """The scene's edges with every fault of `faults` applied (rev_s: one nominal revolution
    in scene seconds, clock_s: one CCPU clock in scene seconds)."""
    rng = np.random.default_rng(seed)
    for fault in faults:
        ev = _apply_one(ev, fault, rev_s, clock_s, rng)
    return ev


def _apply_one(ev, fault, rev_s, clock_s, rng) -> Events:
    kind = fault["kind"]
    keep = np.ones(len(ev.t_s), bool)
    on, off = fault["on_rev"] * rev_s, fault["off_rev"] * rev_s
    if kind == "glitch":  # the line flips for width_clocks, then back
        sig = fault["signal"]
        t = _glitch_times(ev, fault, rev_s, clock_s, rng)
        width = fault["width_clocks"] * clock_s
        level = 1 - _level_at(ev, sig, t)
        n = len(t)
        return _merge(ev, keep, np.r_[t, t + width], [sig] * 2 * n, np.r_[level, 1 - level])
    if kind == "illegal":  # both encoder lines of motor m flip in the same instant, and back
        m = fault["motor"]
        t = _glitch_times(ev, {**fault, "signal": enc_a(m)}, rev_s, clock_s, rng)
        width = fault.get("width_clocks", 10) * clock_s
        ts, idx, lvl = [], [], []
        for sig in (enc_a(m), enc_b(m)):
            level = 1 - _level_at(ev, sig, t)
            ts += [t, t + width]
            idx += [[sig] * len(t)] * 2
            lvl += [level, 1 - level]
        return _merge(ev, keep, np.concatenate(ts), np.concatenate(idx), np.concatenate(lvl))
    if kind == "stall":  # motor m stops at on and turns on again at off, where it stopped
        m = fault["motor"]
        mine = np.isin(
            ev.index, [enc_a(m), enc_b(m), beam(m)] + [pulse(m, p) for p in range(PHOTOS)]
        )
        t = ev.t_s.copy()
        t[mine & (t >= on)] += off - on
        keep = t < ev.t_s.max()
        return _merge(Events(t, ev.index, ev.level), keep, [], [], [])
    if kind == "no_beam_break":  # motor m turns, its beam-break stays dark
        keep &= ~((ev.index == beam(fault["motor"])) & _window(ev, fault, rev_s))
        return _merge(ev, keep, [], [], [])
    if kind == "stuck_high":  # photodiode p's comparator stuck high
        p = fault["photo"]
        keep &= ~((ev.index == photo_line(p)) & _window(ev, fault, rev_s))
        return _merge(ev, keep, [on, off], [photo_line(p)] * 2, [1, 0])
    if kind in ("stuck_low", "out_of_view"):  # one photodiode, or all, never lit
        photos = [fault["photo"]] if kind == "stuck_low" else range(PHOTOS)
        for p in photos:
            for laser in range(LASERS):
                rise, fall = _pairs(ev, pulse(laser, p))
                inside = (ev.t_s[rise] >= on) & (ev.t_s[rise] < off)
                keep[rise[inside]] = False
                keep[fall[inside]] = False
        return _merge(ev, keep, [], [], [])
    if kind == "reflection":  # a second, narrower pulse per revolution on one photodiode
        laser, p = fault["laser"], fault["photo"]
        rise, fall = _pairs(ev, pulse(laser, p))
        inside = (ev.t_s[rise] >= on) & (ev.t_s[rise] < off)
        r, f = ev.t_s[rise[inside]], ev.t_s[fall[inside]]
        mid, half = 0.5 * (r + f), 0.5 * (f - r) * REFLECTION_WIDTH
        shift = REFLECTION_DEG / 360.0 * rev_s
        n = len(r)
        t = np.r_[mid + shift - half, mid + shift + half]
        return _merge(ev, keep, t, [pulse(laser, p)] * 2 * n, np.r_[np.ones(n), np.zeros(n)])
    raise ValueError(f"unknown fault kind {kind!r}")
