"""Transmitter placement (thesis Section 3.2.1): the fewest mount points covering the field.

A room file (JSON) gives the room box, box obstacles, the navigation field and the candidate
mount points (each as a box sampled on a grid, or explicit points) and the lasers' range:

    {"format": "theodolite.laser-room/1",
     "room": {"min": [0, 0, 0], "max": [6000, 4000, 2500]},
     "obstacles": [{"min": [..3..], "max": [..3..]}, ...],
     "field": {"min": [..], "max": [..], "step_mm": 250},
     "candidates": {"min": [..], "max": [..], "step_mm": 1000}   or  {"points": [[x, y, z], ..]},
     "max_range_mm": 5000}

A transmitter at candidate c covers field point f when the segment c-f misses every obstacle
(slab test) and |f - c| <= max range. The transmitter is treated as a point: its lasers sit
within l/2 of c, so a user who needs margin inflates the obstacles by l/2. Field points and
candidates inside obstacles are dropped. The set cover is solved exactly as a 0-1 integer
programme with scipy's milp up to EXACT_MAX_CANDIDATES candidates, greedily beyond, and the
method used is reported together with the LP lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.fileio import load_json

FORMAT = "theodolite.laser-room/1"
EXACT_MAX_CANDIDATES = 400
MILP_TIME_LIMIT_S = 60.0
MAX_GRID_POINTS = 200_000  # beyond this a room file is almost surely a typo in step_mm
CHUNK_PAIRS = 2_000_000  # candidate-field pairs per line-of-sight batch (memory bound)


class RoomError(TheodoliteError):
    """A room file that cannot be read or does not describe a plannable room."""


@dataclass(frozen=True)
class Box:
    lo: np.ndarray
    hi: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        return np.all((points > self.lo) & (points < self.hi), axis=-1)


@dataclass(frozen=True)
class Room:
    room: Box
    obstacles: tuple
    field: np.ndarray  # (n, 3) navigation points outside obstacles
    candidates: np.ndarray  # (m, 3) mount points outside obstacles
    max_range_mm: float


def _box(doc, where: str, flat_ok: bool = False) -> Box:
    if not isinstance(doc, dict):
        raise RoomError(f"{where} must be an object with min and max")
    try:
        lo = np.array(doc["min"], dtype=float)
        hi = np.array(doc["max"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise RoomError(f"{where} needs min and max, each [x, y, z] in mm") from None
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite([lo, hi])):
        raise RoomError(f"{where}: min and max must each be 3 numbers")
    if np.any(hi < lo) or (not flat_ok and np.any(hi == lo)):
        relation = "be at least" if flat_ok else "exceed"
        raise RoomError(f"{where}: max must {relation} min on every axis")
    return Box(lo, hi)


def _grid(doc, where: str) -> np.ndarray:
    if isinstance(doc, dict) and "points" in doc:
        try:
            pts = np.array(doc["points"], dtype=float).reshape(-1, 3)
        except (TypeError, ValueError):
            raise RoomError(f"{where}.points must be a list of [x, y, z]") from None
        if not np.all(np.isfinite(pts)) or len(pts) == 0:
            raise RoomError(f"{where}.points must be a non-empty list of finite [x, y, z]")
        return pts
    box = _box(doc, where, flat_ok=True)
    step = doc.get("step_mm")
    if not isinstance(step, (int, float)) or isinstance(step, bool) or not step > 0:
        raise RoomError(f"{where}.step_mm must be a positive number of mm")
    count = float(np.prod(np.floor((box.hi - box.lo) / step) + 1))  # before allocating them
    if count > MAX_GRID_POINTS:
        raise RoomError(f"{where}: step_mm={step} gives {count:.3g} points; use a coarser grid")
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in zip(box.lo, box.hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def parse_room(doc: dict) -> Room:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise RoomError(f'the room file must be a JSON object with "format": "{FORMAT}"')
    room = _box(doc.get("room"), "room")
    listed = doc.get("obstacles", [])
    if not isinstance(listed, list):
        raise RoomError("obstacles must be a list of boxes, each with min and max")
    obstacles = tuple(_box(o, f"obstacles[{i}]") for i, o in enumerate(listed))
    rng_mm = doc.get("max_range_mm")
    if not isinstance(rng_mm, (int, float)) or isinstance(rng_mm, bool) or not rng_mm > 0:
        raise RoomError("max_range_mm must be a positive number")

    def usable(points, where):
        inside_room = np.all((points >= room.lo) & (points <= room.hi), axis=1)
        if not np.all(inside_room):
            raise RoomError(f"{where}: {int(np.sum(~inside_room))} points lie outside the room")
        free = np.ones(len(points), bool)
        for ob in obstacles:
            free &= ~ob.contains(points)
        if not np.any(free):
            raise RoomError(f"{where}: every point lies inside an obstacle")
        return points[free]

    field = usable(_grid(doc.get("field"), "field"), "field")
    candidates = usable(_grid(doc.get("candidates"), "candidates"), "candidates")
    return Room(room, obstacles, field, candidates, float(rng_mm))


def load_room(path: Path | str) -> Room:
    path = Path(path)
    doc = load_json(path, "room", RoomError)
    try:
        return parse_room(doc)
    except RoomError as exc:
        raise RoomError(f"{path}: {exc}") from None


def _segments_hit_box(start, end, box: Box) -> np.ndarray:
    """Do segments start->end (broadcast, (..., 3)) pass through the box's interior?"""
    d = end - start
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (box.lo - start) / d
        t2 = (box.hi - start) / d
    t_lo = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
    t_hi = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
    enter = np.max(t_lo, axis=-1)
    leave = np.min(t_hi, axis=-1)
    return (enter < leave) & (enter < 1.0) & (leave > 0.0)


def coverage(room: Room, progress=None) -> np.ndarray:
    """Boolean (n_field, n_candidates): candidate j sees field point i within range."""
    n_f, n_c = len(room.field), len(room.candidates)
    cover = np.zeros((n_f, n_c), bool)
    per = max(1, CHUNK_PAIRS // max(1, n_f))
    for j0 in range(0, n_c, per):
        cand = room.candidates[j0 : j0 + per]
        start = cand[None, :, :]
        end = room.field[:, None, :]
        ok = np.linalg.norm(end - start, axis=-1) <= room.max_range_mm
        for ob in room.obstacles:
            ok &= ~_segments_hit_box(start, end, ob)
        cover[:, j0 : j0 + per] = ok
        if progress:
            progress(min(j0 + per, n_c), n_c)
    return cover


@dataclass(frozen=True)
class Plan:
    chosen: np.ndarray  # indices into room.candidates
    method: str  # "exact (milp)", "milp time limit: best found", or "greedy"
    lower_bound: float  # LP relaxation: no cover can use fewer transmitters
    uncoverable: np.ndarray  # indices of field points no candidate sees


def _greedy(cover: np.ndarray) -> list[int]:
    left = np.ones(cover.shape[0], bool)
    chosen: list[int] = []
    while left.any():
        gains = cover[left].sum(axis=0)
        j = int(np.argmax(gains))
        chosen.append(j)
        left &= ~cover[:, j]
    return chosen


def solve(cover: np.ndarray, *, exact_max: int = EXACT_MAX_CANDIDATES) -> Plan:
    from scipy.optimize import LinearConstraint, linprog, milp  # on first use: a quick start

    reachable = cover.any(axis=1)
    uncoverable = np.flatnonzero(~reachable)
    a = cover[reachable].astype(float)
    n_c = cover.shape[1]
    if a.shape[0] == 0:
        raise RoomError("no field point is visible from any candidate: check range and obstacles")
    ones = np.ones(n_c)
    lp = linprog(ones, A_ub=-a, b_ub=-np.ones(a.shape[0]), bounds=(0, 1), method="highs")
    bound = float(np.ceil(lp.fun - 1e-9)) if lp.success else 1.0
    if n_c <= exact_max:
        res = milp(
            ones,
            constraints=LinearConstraint(a, lb=1.0),
            integrality=ones,
            bounds=(0, 1),
            options={"time_limit": MILP_TIME_LIMIT_S},
        )
        if res.x is not None:
            chosen = np.flatnonzero(res.x > 0.5)
            method = "exact (milp)" if res.status == 0 else "milp time limit: best found"
            return Plan(chosen, method, bound, uncoverable)
    chosen = np.array(sorted(_greedy(cover[reachable])))
    return Plan(chosen, "greedy", bound, uncoverable)


def plot_plan(room: Room, cover: np.ndarray, plan: Plan, path: Path | str) -> None:
    """Top (x-y) and side (x-z) views: field points coloured by how many chosen units see them."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from theodolite.fileio import atomic_write_bytes

    count = cover[:, plan.chosen].sum(axis=1)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout="constrained")
    views = [((0, 1), "top view (x-y)"), ((0, 2), "side view (x-z)")]
    for ax, ((i, j), name) in zip(axes, views, strict=True):
        order = np.argsort(-count)  # uncovered points drawn last, on top
        sc = ax.scatter(
            room.field[order, i],
            room.field[order, j],
            c=count[order],
            cmap="viridis",
            s=12,
            vmin=0,
            vmax=max(1, int(count.max())),
        )
        miss = count == 0
        ax.scatter(room.field[miss, i], room.field[miss, j], c="red", s=14, label="not covered")
        for ob in room.obstacles:
            ax.add_patch(
                Rectangle((ob.lo[i], ob.lo[j]), *(ob.hi - ob.lo)[[i, j]], color="grey", alpha=0.5)
            )
        ax.scatter(
            room.candidates[:, i],
            room.candidates[:, j],
            marker="+",
            c="0.6",
            s=20,
            label="candidates",
        )
        ch = room.candidates[plan.chosen]
        ax.scatter(
            ch[:, i], ch[:, j], marker="*", c="orange", edgecolors="k", s=220, label="transmitters"
        )
        ax.set_xlim(room.room.lo[i], room.room.hi[i])
        ax.set_ylim(room.room.lo[j], room.room.hi[j])
        ax.set_aspect("equal")
        ax.set_xlabel(f"{'xyz'[i]} (mm)")
        ax.set_ylabel(f"{'xyz'[j]} (mm)")
        ax.set_title(name)
    fig.colorbar(sc, ax=axes, label="transmitters in view")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{len(plan.chosen)} transmitters, {plan.method}")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
