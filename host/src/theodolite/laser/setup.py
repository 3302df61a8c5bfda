"""The laser setup file (TOML): geometry, per-laser angle mapping, receiver, workspace, noise.

    format = "theodolite.laser-setup/1"
    baseline_mm = 400.0            # l: distance from laser A to laser C
    counts_per_rev = 20504         # nominal encoder counts per revolution (4x of 5126 lines)
    angle_noise_deg = 0.0205       # per-angle std used for uncertainty (thesis Section 6.3)

    [lasers.A]                     # also [lasers.C] and [lasers.D]
    zero_offset_deg = 0.0          # geometric angle at raw sweep angle 0
    direction = 1                  # +1: geometric angle grows with the sweep, -1: it shrinks

    [receiver]
    photodiodes_mm = [[..3..], [..3..], [..3..], [..3..]]  # centres, receiver frame
    photodiode_side_mm = 5.0       # square photodiodes
    tool_offset_mm = [0.0, 0.0, 0.0]  # reported point = reference point + this (laser frame)
    orientation_deg = [0.0, 0.0, 0.0]  # receiver yaw, pitch, roll (z-y-x) in the laser frame
    reference_mm = [0.0, 0.0, 0.0]  # optional: the point reported, receiver frame (default:
                                    # the photodiodes' centroid)

    [workspace]                    # box drawn by the live view, in the laser frame
    min_mm = [100.0, -1000.0, -1000.0]
    max_mm = [2000.0, 1000.0, 1000.0]

Geometric angle = zero_offset + direction * raw sweep angle (GUIDE section 2). Loading checks
every value and reports the offending line; saving is atomic. Files written before the
orientation and the reference point existed load with their defaults (no rotation, centroid).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from theodolite.errors import TheodoliteError
from theodolite.fileio import atomic_write_text, read_text
from theodolite.laser.rotation import from_euler_deg

FORMAT = "theodolite.laser-setup/1"
LASERS = ("A", "C", "D")
RECEIVER_KEYS = (
    "photodiodes_mm",
    "photodiode_side_mm",
    "tool_offset_mm",
    "orientation_deg",
    "reference_mm",
)


class SetupError(TheodoliteError):
    """A setup file that cannot be read or fails validation."""


@dataclass(frozen=True)
class LaserMapping:
    zero_offset_deg: float = 0.0
    direction: int = 1

    def geometric_rad(self, raw_rad):
        """Raw sweep angle (radians, from the beam-break) -> geometric angle in [0, 2 pi)."""
        phi = np.deg2rad(self.zero_offset_deg) + self.direction * np.asarray(raw_rad, float)
        return np.mod(phi, 2.0 * np.pi)

    def raw_rad(self, geometric_rad):
        """The inverse of geometric_rad: the raw sweep angle in [0, 2 pi)."""
        raw = self.direction * (np.asarray(geometric_rad, float) - np.deg2rad(self.zero_offset_deg))
        return np.mod(raw, 2.0 * np.pi)


# A regular tetrahedron of edge 30 mm around its centroid: the thesis's receiver shape.
_TETRA = 30.0 / math.sqrt(8.0) * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])


@dataclass(frozen=True)
class Setup:
    baseline_mm: float = 400.0
    counts_per_rev: int = 20504
    angle_noise_deg: float = 0.0205
    lasers: dict = field(default_factory=lambda: {k: LaserMapping() for k in LASERS})
    photodiodes_mm: tuple = tuple(map(tuple, _TETRA.tolist()))
    photodiode_side_mm: float = 5.0
    tool_offset_mm: tuple = (0.0, 0.0, 0.0)
    orientation_deg: tuple = (0.0, 0.0, 0.0)
    reference_mm: tuple | None = None  # None: the photodiodes' centroid
    workspace_min_mm: tuple = (100.0, -1000.0, -1000.0)
    workspace_max_mm: tuple = (2000.0, 1000.0, 1000.0)

    def geometric_angles(self, raw_a, raw_c, raw_d):
        """Raw sweep angles (rad) of lasers A, C, D -> geometric (phi_a, phi_c, phi_d)."""
        m = self.lasers
        return m["A"].geometric_rad(raw_a), m["C"].geometric_rad(raw_c), m["D"].geometric_rad(raw_d)

    @property
    def rotation(self) -> np.ndarray:
        """R: receiver frame -> laser frame (a photodiode sits at t + R d_j)."""
        return from_euler_deg(self.orientation_deg)

    @property
    def reference_point_mm(self) -> np.ndarray:
        """The receiver-frame point a fix reports (before the tool offset)."""
        if self.reference_mm is None:
            return np.mean(np.asarray(self.photodiodes_mm, float), axis=0)
        return np.asarray(self.reference_mm, float)

    def with_changes(self, **changes) -> Setup:
        return replace(self, **changes)


class _Lines:
    """Line numbers of the keys in a TOML text, so validation errors can point at them."""

    _TABLE = re.compile(r"^\s*\[+\s*([^\]]+?)\s*\]+")
    _KEY = re.compile(r"^\s*([A-Za-z0-9_\-\.\"]+)\s*=")

    def __init__(self, text: str) -> None:
        self.where: dict[str, int] = {}
        table = ""
        for number, line in enumerate(text.splitlines(), 1):
            if m := self._TABLE.match(line):
                table = m.group(1).replace('"', "")
                self.where.setdefault(table, number)
            elif m := self._KEY.match(line):
                key = m.group(1).replace('"', "")
                self.where.setdefault(f"{table}.{key}" if table else key, number)

    def line(self, dotted: str) -> str:
        parts = dotted.split(".")
        while parts:
            if (n := self.where.get(".".join(parts))) is not None:
                return f"line {n}"
            parts.pop()
        return "top level"


def _number(doc, key, dotted, lines, *, positive=False, minimum=None, integer=False):
    value = doc.get(key)
    ok = isinstance(value, int if integer else (int, float)) and not isinstance(value, bool)
    if ok:
        ok = math.isfinite(value) and (not positive or value > 0)
        ok = ok and (minimum is None or value >= minimum)
    if not ok:
        kind = "an integer" if integer else "a number"
        cond = " > 0" if positive else (f" >= {minimum}" if minimum is not None else "")
        raise SetupError(f"{lines.line(dotted)}: {dotted} must be {kind}{cond}, got {value!r}")
    return int(value) if integer else float(value)


def _vector(value, count, dotted, lines) -> tuple:
    if (
        not isinstance(value, list)
        or len(value) != count
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise SetupError(f"{lines.line(dotted)}: {dotted} must be {count} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _table(doc, key, lines) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise SetupError(f"{lines.line(key)}: {key} must be a table ([{key}])")
    return value


def parse_setup(text: str, source: str = "setup") -> Setup:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SetupError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SetupError(f"{source}: nested too deeply to be a setup file") from None
    lines = _Lines(text)
    try:
        return _validate(doc, lines)
    except SetupError as exc:
        raise SetupError(f"{source}: {exc}") from None


def _validate(doc: dict, lines: _Lines) -> Setup:
    if doc.get("format") != FORMAT:
        raise SetupError(
            f"{lines.line('format')}: format must be {FORMAT!r}, got {doc.get('format')!r}"
        )
    known = {"format", "baseline_mm", "counts_per_rev", "angle_noise_deg"}
    known |= {"lasers", "receiver", "workspace"}
    for key in doc:
        if key not in known:
            raise SetupError(f"{lines.line(key)}: unknown key {key!r}")
    lasers_doc = _table(doc, "lasers", lines)
    lasers = {}
    for name in LASERS:
        dotted = f"lasers.{name}"
        entry = lasers_doc.get(name)
        if not isinstance(entry, dict):
            raise SetupError(f"{lines.line('lasers')}: missing table [{dotted}]")
        direction = entry.get("direction", 1)
        if direction not in (1, -1) or isinstance(direction, bool):
            raise SetupError(
                f"{lines.line(dotted + '.direction')}: {dotted}.direction must be 1 or -1, "
                f"got {direction!r}"
            )
        offset = _number(entry, "zero_offset_deg", dotted + ".zero_offset_deg", lines)
        lasers[name] = LaserMapping(offset, int(direction))
    receiver = _table(doc, "receiver", lines)
    diodes = receiver.get("photodiodes_mm")
    if not isinstance(diodes, list) or len(diodes) != 4:
        raise SetupError(
            f"{lines.line('receiver.photodiodes_mm')}: receiver.photodiodes_mm must list "
            "4 photodiode centres [x, y, z]"
        )
    diodes = tuple(_vector(d, 3, "receiver.photodiodes_mm", lines) for d in diodes)
    for key in receiver:
        if key not in RECEIVER_KEYS:
            raise SetupError(f"{lines.line('receiver.' + key)}: unknown key receiver.{key!r}")
    orientation = receiver.get("orientation_deg", [0.0, 0.0, 0.0])
    orientation = _vector(orientation, 3, "receiver.orientation_deg", lines)
    reference = receiver.get("reference_mm")
    if reference is not None:
        reference = _vector(reference, 3, "receiver.reference_mm", lines)
    ws = _table(doc, "workspace", lines)
    ws_min = _vector(ws.get("min_mm"), 3, "workspace.min_mm", lines)
    ws_max = _vector(ws.get("max_mm"), 3, "workspace.max_mm", lines)
    if not all(a < b for a, b in zip(ws_min, ws_max, strict=True)):
        raise SetupError(f"{lines.line('workspace.max_mm')}: workspace.max_mm must exceed min_mm")
    return Setup(
        baseline_mm=_number(doc, "baseline_mm", "baseline_mm", lines, positive=True),
        counts_per_rev=_number(
            doc, "counts_per_rev", "counts_per_rev", lines, integer=True, minimum=4
        ),
        angle_noise_deg=_number(doc, "angle_noise_deg", "angle_noise_deg", lines, minimum=0),
        lasers=lasers,
        photodiodes_mm=diodes,
        photodiode_side_mm=_number(
            receiver, "photodiode_side_mm", "receiver.photodiode_side_mm", lines, positive=True
        ),
        tool_offset_mm=_vector(receiver.get("tool_offset_mm"), 3, "receiver.tool_offset_mm", lines),
        orientation_deg=orientation,
        reference_mm=reference,
        workspace_min_mm=ws_min,
        workspace_max_mm=ws_max,
    )


def load_setup(path: Path | str) -> Setup:
    return parse_setup(read_text(path, "setup", SetupError), str(path))


def _list(values) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def dump_setup(setup: Setup) -> str:
    out = [
        f'format = "{FORMAT}"',
        f"baseline_mm = {float(setup.baseline_mm)!r}  # distance from laser A to laser C",
        f"counts_per_rev = {int(setup.counts_per_rev)}  # nominal encoder counts per revolution",
        f"angle_noise_deg = {float(setup.angle_noise_deg)!r}  # per-angle std for uncertainty",
    ]
    for name in LASERS:
        m = setup.lasers[name]
        out += [
            "",
            f"[lasers.{name}]",
            f"zero_offset_deg = {float(m.zero_offset_deg)!r}  # geometric angle at raw angle 0",
            f"direction = {int(m.direction)}  # +1 or -1: sense of the sweep",
        ]
    diodes = ", ".join(_list(d) for d in setup.photodiodes_mm)
    out += [
        "",
        "[receiver]",
        f"photodiodes_mm = [{diodes}]",
        f"photodiode_side_mm = {float(setup.photodiode_side_mm)!r}",
        f"tool_offset_mm = {_list(setup.tool_offset_mm)}  # tool tip minus reference point",
        f"orientation_deg = {_list(setup.orientation_deg)}  # yaw, pitch, roll (z-y-x)",
    ]
    if setup.reference_mm is not None:
        out.append(f"reference_mm = {_list(setup.reference_mm)}  # receiver frame")
    out += [
        "",
        "[workspace]",
        f"min_mm = {_list(setup.workspace_min_mm)}",
        f"max_mm = {_list(setup.workspace_max_mm)}",
    ]
    return "\n".join(out) + "\n"


def save_setup(setup: Setup, path: Path | str) -> None:
    atomic_write_text(path, dump_setup(setup))
