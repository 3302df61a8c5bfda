"""Bearing datasets: the CSV format, its validation, simulation and the held-out split.

Format (docs/bearing-calibration.md): optional `#` comment lines (provenance), then the header
`angle_deg,distance_cm,repeat,ir1,...,ir8` and one row per sample: true bearing in degrees
(GUIDE convention), rim gap in cm, repeat index, and the 8 ambient-corrected intensities in
ADC counts as READ_RAW reports them.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from theodolite.bearing.plans import Plan
from theodolite.bearing.scene import ADC_MAX, Robot
from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_text

IR_COLUMNS = tuple(f"ir{i}" for i in range(1, 9))
COLUMNS = ("angle_deg", "distance_cm", "repeat", *IR_COLUMNS)


class DatasetError(TheodoliteError):
    """A dataset file that cannot be used; the message names file, line and column."""


@dataclass(frozen=True)
class Dataset:
    angle_deg: np.ndarray  # (M,)
    distance_cm: np.ndarray  # (M,)
    repeat: np.ndarray  # (M,) int
    intensities: np.ndarray  # (M, 8) int ADC counts
    sha256: str = ""
    source: str = ""

    @property
    def size(self) -> int:
        return int(self.angle_deg.size)

    def subset(self, mask) -> Dataset:
        mask = np.asarray(mask)
        return Dataset(
            self.angle_deg[mask],
            self.distance_cm[mask],
            self.repeat[mask],
            self.intensities[mask],
            self.sha256,
            self.source,
        )

    def to_csv_text(self, comments: tuple[str, ...] = ()) -> str:
        lines = [f"# {c}" for c in comments] + [",".join(COLUMNS)]
        for a, d, r, s in zip(
            self.angle_deg, self.distance_cm, self.repeat, self.intensities, strict=True
        ):
            values = ",".join(_fmt(v) for v in s)
            lines.append(f"{_fmt(a)},{_fmt(d)},{int(r)},{values}")
        return "\n".join(lines) + "\n"


def _fmt(value) -> str:
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def write_csv(path: Path | str, dataset: Dataset, comments: tuple[str, ...] = ()) -> None:
    atomic_write_text(path, dataset.to_csv_text(comments))


def parse_csv(text: str, source: str = "<data>") -> Dataset:
    """Parse and validate dataset text; errors say `source:line:column: what is wrong`."""
    lines = text.splitlines()
    header_no = next(
        (i for i, line in enumerate(lines) if line.strip() and not line.startswith("#")), None
    )
    if header_no is None:
        raise DatasetError(f"{source}: no header line; expected {','.join(COLUMNS)}")
    names = [n.strip() for n in lines[header_no].split(",")]
    missing = [c for c in COLUMNS if c not in names]
    unknown = [n for n in names if n not in COLUMNS]
    if missing or unknown or len(names) != len(set(names)):
        what = []
        if missing:
            what.append(f"missing column(s) {', '.join(missing)}")
        if unknown:
            what.append(f"unknown column(s) {', '.join(unknown)}")
        if len(names) != len(set(names)):
            what.append("duplicated column(s)")
        raise DatasetError(
            f"{source}:{header_no + 1}: bad header: {'; '.join(what)}; expected {','.join(COLUMNS)}"
        )
    order = [names.index(c) for c in COLUMNS]
    rows = []
    for line_no, line in enumerate(lines[header_no + 1 :], start=header_no + 2):
        if not line.strip() or line.startswith("#"):
            continue
        cells = line.split(",")
        if len(cells) != len(names):
            raise DatasetError(
                f"{source}:{line_no}: {len(cells)} fields, the header has {len(names)}"
            )
        rows.append([_cell(source, line_no, cells[k], names[k], k) for k in order])
    if not rows:
        raise DatasetError(f"{source}: no data rows after the header")
    data = np.asarray(rows, dtype=float)
    return Dataset(
        angle_deg=data[:, 0],
        distance_cm=data[:, 1],
        repeat=data[:, 2].astype(np.int64),
        intensities=data[:, 3:].astype(np.int64),
        sha256=hashlib.sha256(text.encode()).hexdigest(),
        source=source,
    )


def _cell(source: str, line_no: int, text: str, column: str, index: int) -> float:
    where = f"{source}:{line_no}:{index + 1}: column {column}"
    try:
        value = float(text)
    except ValueError:
        raise DatasetError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise DatasetError(f"{where}: {text.strip()} is not a finite number")
    if column == "angle_deg" and not -180.0 <= value <= 180.0:
        raise DatasetError(f"{where}: bearing {value} outside [-180, 180] deg")
    if column == "distance_cm" and value <= 0:
        raise DatasetError(f"{where}: distance {value} must be > 0 cm")
    if column == "repeat" and (value < 0 or not value.is_integer()):
        raise DatasetError(f"{where}: repeat {value} must be a non-negative integer")
    if column.startswith("ir"):
        if value < 0:
            raise DatasetError(f"{where}: negative intensity {value}")
        if value > ADC_MAX:
            raise DatasetError(f"{where}: intensity {value} above the ADC range 0..{ADC_MAX}")
        if not value.is_integer():
            raise DatasetError(f"{where}: intensity {value} is not a whole count (READ_RAW u16)")
    return value


def read_csv(path: Path | str) -> Dataset:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such dataset file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read dataset: {exc}") from None
    return parse_csv(text, str(path))


def simulate(
    robot: Robot,
    plan: Plan,
    samples: int = 8,
    ambient_mv: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Dataset:
    """Measure `plan` on a simulated robot, as READ_RAW would over `samples` readings."""
    points = plan.points()
    angles = np.array([p[0] for p in points])
    dists = np.array([p[1] for p in points])
    reps = np.array([p[2] for p in points], dtype=np.int64)
    counts = robot.read_raw_batch(angles, dists, samples, ambient_mv, rng)
    return Dataset(angles, dists, reps, counts)


NOISE_STREAM = 0x4E4F4953  # "NOIS": the noise stream of simulate_plan, beside the seed
READ_RAW_SETS_MAX = 16


def simulate_plan(
    robot_seed: int,
    plan: Plan,
    heterogeneity: float = 1.0,
    samples: int = 8,
    ambient_mv: float = 0.0,
    noise_seed: int | None = None,
) -> tuple[Dataset, tuple[str, ...]]:
    """`plan` measured on the simulated robot `robot_seed` (docs/ir-scene-model.md), and the
    comment line that records how; the same seeds give the same data."""
    if not (math.isfinite(heterogeneity) and heterogeneity >= 0):
        raise DatasetError("heterogeneity must be >= 0 (0: an ideal board, 1: typical)")
    if not math.isfinite(ambient_mv):
        raise DatasetError(f"the ambient IR must be a finite number of mV, got {ambient_mv}")
    if not 1 <= samples <= READ_RAW_SETS_MAX:
        raise DatasetError(f"samples must be 1..{READ_RAW_SETS_MAX} (READ_RAW sets)")
    noise_seed = robot_seed if noise_seed is None else noise_seed
    rng = np.random.default_rng([NOISE_STREAM, noise_seed])
    data = simulate(Robot.from_seed(robot_seed, heterogeneity), plan, samples, ambient_mv, rng)
    comments = (
        f"theodolite simulate-dataset robot_seed={robot_seed}"
        f" heterogeneity={heterogeneity:g} plan={plan.name} samples={samples}"
        f" ambient_mv={ambient_mv:g} noise_seed={noise_seed}",
    )
    return data, comments


def holdout_mask(dataset: Dataset, fraction: float, seed: int) -> np.ndarray:
    """True for held-out rows: whole (angle, distance) cells, the same share at every angle.

    Holding out rows would leak: the other repeats of a cell stay in training and differ
    only by noise. Per angle, round(fraction * distances) cells are drawn (at least one).
    """
    if not 0.0 < fraction < 1.0:
        raise TheodoliteError(f"--holdout {fraction} must be strictly between 0 and 1")
    rng = np.random.default_rng([0x484F4C44, int(seed)])  # "HOLD", seed
    mask = np.zeros(dataset.size, dtype=bool)
    for angle in np.unique(dataset.angle_deg):
        at = dataset.angle_deg == angle
        dists = np.unique(dataset.distance_cm[at])
        k = max(1, int(round(fraction * dists.size)))
        if k >= dists.size:
            raise TheodoliteError(
                f"--holdout {fraction} leaves no training data at {angle:g} deg "
                f"({dists.size} distances): use a smaller fraction"
            )
        chosen = rng.choice(dists, size=k, replace=False)
        mask |= at & np.isin(dataset.distance_cm, chosen)
    return mask


def collect(
    plan: Plan,
    path: Path | str,
    place: Callable[[float, float], None],
    measure: Callable[[], np.ndarray],
    progress: Callable[[int, int], None] | None = None,
    comments: tuple[str, ...] = (),
) -> Dataset:
    """Measure every point of `plan` that `path` does not hold yet, saving after each cell.

    place(angle, distance) puts the neighbour there (a prompt, or the simulator);
    measure() returns the 8 READ_RAW counts of one repeat. The file is rewritten atomically
    after every (angle, distance) cell, so an interruption loses at most the cell under way
    and the next run resumes where this one stopped.
    """
    path = Path(path)
    have = read_csv(path) if path.exists() else None
    points = plan.points()
    wanted = set(points)
    rows: list[tuple[float, float, int, np.ndarray]] = []
    if have is not None:
        for a, d, r, s in zip(
            have.angle_deg, have.distance_cm, have.repeat, have.intensities, strict=True
        ):
            if (float(a), float(d), int(r)) not in wanted:
                raise DatasetError(
                    f"{path}: holds a sample at {a:g} deg, {d:g} cm, repeat {r} that plan "
                    f"{plan.name!r} does not measure: use another -o or the plan it was made with"
                )
            rows.append((float(a), float(d), int(r), s))
    done = {(a, d, r) for a, d, r, _ in rows}
    total = len(points)
    for angle in plan.angles_deg:
        for dist in plan.distances_cm:
            todo = [r for r in range(plan.repeats) if (angle, dist, r) not in done]
            if not todo:
                continue
            place(angle, dist)
            for r in todo:
                counts = np.asarray(measure(), dtype=np.int64)
                if counts.shape != (8,):
                    raise DatasetError(f"the board returned {counts.size} intensities, not 8")
                rows.append((angle, dist, r, counts))
                done.add((angle, dist, r))
            write_csv(path, _from_rows(rows, plan), comments)
            if progress:
                progress(len(done), total)
    return read_csv(path)


def _from_rows(rows, plan: Plan) -> Dataset:
    """Rows in the plan's order, whatever order they were measured in."""
    order = {p: i for i, p in enumerate(plan.points())}
    rows = sorted(rows, key=lambda row: order[row[:3]])
    return Dataset(
        np.array([r[0] for r in rows]),
        np.array([r[1] for r in rows]),
        np.array([r[2] for r in rows], dtype=np.int64),
        np.array([r[3] for r in rows], dtype=np.int64).reshape(-1, 8),
    )
