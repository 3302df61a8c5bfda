"""The firmware's fixed-point bearing kernel, bit for bit, in numpy.

This is the twin of firmware-avr/src/bearing_model.c (`bearing_model_load`: integer CORDIC,
one power-of-two scale, 9 coefficients per window centre) and firmware-avr/src/bearing.c
(`bearing_compute`: threshold count, the rotating window's centre at the strongest sensor, 9
exact multiply-accumulates, table atan2 in bam16). Every step is integer arithmetic with the
C's widths, shifts and roundings, so `bearing_batch` returns the bits the robot reports
(docs/firmware-avr.md, "Bearing kernel").

Why a twin and not the C itself: the package is installed as a wheel on machines that have
neither a compiler nor the source checkout, and scoring weights with the firmware's arithmetic
must work there too. The C stays the reference: `python -m theodolite.dev.ckernel` and
tests/test_kernel.py load the checkout's build/host/libbearing.so and check that both agree
bit for bit (angle, status, centre) on more than 100,000 vectors and thousands of weight sets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from theodolite.bearing.weights import SENSORS, WINDOWS, Weights
from theodolite.errors import TheodoliteError
from theodolite.protocol.mona_spec import PROTOCOL

WEIGHT_SCALE = 16384  # Q2.14: the EEPROM format of eta and lambda
BAM16_DEG = 360.0 / 65536.0  # one unit of the firmware's bearing
S_MAX = 4095  # BEARING_S_MAX: the kernel's sums stay in int32 up to 12-bit intensities
THRESHOLD = 8  # BEARING_THRESHOLD: counts; a sensor below this sees no neighbour
BAM_PER_SENSOR = 8192  # BEARING_BAM_PER_SENSOR: 45 deg in bam16
STATUS_OK = PROTOCOL.enums["bearing_status"]["OK"]
NO_NEIGHBOUR = PROTOCOL.enums["bearing_status"]["NO_NEIGHBOUR"]
WINDOW_CODES = {name: PROTOCOL.enums["window"][name.upper()] for name in WINDOWS}
ROW = 9  # BEARING_ROW: coefficients per window centre

# The C's constant tables, copied rather than recomputed: they are the firmware's definition,
# and recomputing them here would make the twin's bits depend on this platform's libm
# (tests/test_kernel.py checks both against the C source and against their formulas).
# atan(i / 64), i = 0..64, in quarter bam16 units: round(atan(i / 64) * 4 * 32768 / pi).
ATAN_TABLE = (
    0, 652, 1303, 1954, 2604, 3253, 3900, 4545, 5188, 5829, 6467, 7101, 7733,
    8361, 8985, 9605, 10221, 10832, 11439, 12040, 12637, 13228, 13814, 14394, 14968, 15537,
    16100, 16656, 17206, 17750, 18288, 18819, 19344, 19862, 20374, 20879, 21378, 21870, 22355,
    22834, 23306, 23771, 24230, 24682, 25128, 25568, 26001, 26427, 26848, 27262, 27670, 28072,
    28467, 28857, 29241, 29619, 29991, 30357, 30718, 31073, 31423, 31767, 32106, 32439, 32768,
)  # fmt: skip
# atan(2^-i), i = 0..21, in bam32: round(atan(2^-i) / (2 pi) * 2^32).
CORDIC_ATAN = (
    536870912, 316933406, 167458907, 85004756, 42667331, 21354465, 10679838, 5340245,
    2670163, 1335087, 667544, 333772, 166886, 83443, 41722, 20861,
    10430, 5215, 2608, 1304, 652, 326,
)  # fmt: skip
CORDIC_GAIN_Q30 = 652032874  # prod 1 / sqrt(1 + 2^-2i), Q1.30
BAM32_QUARTER = 0x40000000
# Row layout (bearing.h): the sensor (offset from the centre) and the column of v per entry.
ROW_OFFSET = (0, 1, -1, 2, -2, 1, -1, 2, -2)
ROW_COLUMN = (0, 1, 1, 3, 3, 2, 2, 4, 4)
WINDOW_OFFSETS = np.array([0, 1, -1, 2, -2])  # sensors c, c+1, c-1, c+2, c-2

# The atan table with its last entry repeated: the step after index 64 is 0, which is what
# the C's `if (idx < 64)` does (t & 0xFF is 0 there).
_ATAN = np.array([*ATAN_TABLE, ATAN_TABLE[-1]], dtype=np.int64)


class KernelError(TheodoliteError):
    """The kernel was given bad input."""


def _int32(v: int) -> int:
    """v wrapped to int32 (two's complement), as a C cast to int32_t."""
    return (v + 0x80000000) % 0x100000000 - 0x80000000


def quantize_value(v: float) -> int:
    """The Q2.14 code the firmware stores for v: float32 on the wire, then round half up."""
    v32 = float(np.float32(v))
    return int(math.floor(v32 * WEIGHT_SCALE + 0.5))


def weight_codes(weights: Weights) -> tuple[list[int], list[int]]:
    """eta and lambda as the firmware's Q2.14 integers."""
    return [quantize_value(v) for v in weights.eta], [quantize_value(v) for v in weights.lam]


def quantize(weights: Weights) -> Weights:
    """The weights as the firmware stores (and GET_WEIGHTS returns) them."""
    eta, lam = weight_codes(weights)
    return Weights(
        tuple(q / WEIGHT_SCALE for q in eta),
        tuple(q / WEIGHT_SCALE for q in lam),
        weights.window,
        weights.robot_id,
    )


def cordic(angle_bam32: int) -> tuple[int, int]:
    """bearing_cordic: cos and sin (Q1.30) of an angle in bam32 (2^32 per turn)."""
    angle_bam32 &= 0xFFFFFFFF
    z = _int32(angle_bam32)
    negate = z > BAM32_QUARTER or z < -BAM32_QUARTER  # fold the other half turn in
    if negate:
        z = _int32(angle_bam32 + 0x80000000)
    x, y = CORDIC_GAIN_Q30, 0
    for i, dz in enumerate(CORDIC_ATAN):  # |x|, |y| < 2^31 and |z| <= 2^30: no int32 wrap
        dx, dy = y >> i, x >> i  # arithmetic shifts, as gcc's on int32_t
        if z >= 0:
            x, y, z = x - dx, y + dy, z - dz
        else:
            x, y, z = x + dx, y - dy, z + dz
    return (-x, -y) if negate else (x, y)


def model_rows(eta: Sequence[int], lam: Sequence[int]) -> np.ndarray:
    """bearing_model_load: the (8, 9) int16 coefficient rows for Q2.14 codes eta and lambda.

    Codes up to 32768 (2.0) keep every intermediate in int32, as in the C.
    """
    v = []  # per sensor: eta, eta cos|sin (lambda 45), (lambda 90), Q2.29
    for i in range(SENSORS):
        e = int(eta[i])
        vi = [_int32(e << 15)]
        for k in (1, 2):
            c, s = cordic(int(lam[i]) << (14 + k))  # lambda * k * 45 deg
            vi += [_int32(e * ((c + (1 << 14)) >> 15)), _int32(e * ((s + (1 << 14)) >> 15))]
        v.append(vi)
    largest = max(abs(x) for vi in v for x in vi)
    shift = 0
    while (largest + (1 << (shift - 1) if shift else 0)) >> shift > 32767:
        shift += 1
    half = 1 << (shift - 1) if shift else 0
    sign = (1, 1, 1, 1, 1, 1, -1, 1, -1)  # sin is odd: the left-hand sensors count negative
    rows = [
        [(sign[j] * v[(c + ROW_OFFSET[j]) & 7][ROW_COLUMN[j]] + half) >> shift for j in range(ROW)]
        for c in range(SENSORS)
    ]
    return np.array(rows, dtype=np.int16)  # in int16 by the choice of shift


def atan2_bam16(y, x) -> np.ndarray:
    """atan2(y, x) in bam16 (int16) for int32 arrays y, x, as the firmware's table atan2."""
    y = np.asarray(y, dtype=np.int64)
    x = np.asarray(x, dtype=np.int64)
    ax, ay = np.abs(x), np.abs(y)
    big = np.maximum(ax, ay)
    for _ in range(2):  # |v| <= 2^31: two byte drops bring it below 2^23
        drop = np.where(big >= 0x800000, 8, 0)
        big, ax, ay = big >> drop, ax >> drop, ay >> drop
    steep = ay > ax
    num, den = np.where(steep, ax, ay), np.where(steep, ay, ax)
    # ratio_q14: the 14 restoring steps are floor(num * 2^14 / den) for num < den.
    t = np.where(num >= den, 0x4000, (num << 14) // np.maximum(den, 1))
    idx = t >> 8  # 64 segments, linear in between
    quarter = _ATAN[idx]
    quarter = quarter + (((_ATAN[idx + 1] - quarter) * (t & 0xFF) + 128) >> 8)
    a = (quarter + 2) >> 2  # bam16, 0..8192 (45 deg)
    a = np.where(steep, 16384 - a, a)
    a = np.where(x < 0, 32768 - a, a)
    a = np.where(y < 0, -a, a)
    return a.astype(np.int16)  # numpy's integer casts wrap, as the C's (int16_t)(uint16_t)


def strongest(s: np.ndarray) -> np.ndarray:
    """The rotating window's centre per row of s (N, 8): the first of the largest intensities
    (numpy's argmax, as the C's strict compare in index order)."""
    return np.argmax(s, axis=1).astype(np.uint8)


def window_sums(rows: np.ndarray, s: np.ndarray, centre: np.ndarray | None):
    """x and y (int64) of the window centred on `centre` (None: on IR1 for every row).

    The C's 9 multiply-accumulates, in int32 as there: |k| <= 2^15 and s <= 4095 keep every
    product and sum below 2^31, so they are exact.
    """
    s = s.astype(np.int32)
    if centre is None:
        win = [s[:, o & 7] for o in WINDOW_OFFSETS]  # sensors c, c+1, c-1, c+2, c-2
        k: list[Any] = [int(v) for v in rows[0]]
    else:
        flat, base, c = s.ravel(), np.arange(0, s.size, SENSORS), centre.astype(np.intp)
        win = [flat[base + ((c + o) & 7)] for o in WINDOW_OFFSETS]
        k = [rows[:, j].astype(np.int32)[c] for j in range(ROW)]
    x = k[0] * win[0] + k[1] * win[1] + k[2] * win[2] + k[3] * win[3] + k[4] * win[4]
    y = k[5] * win[1] + k[6] * win[2] + k[7] * win[3] + k[8] * win[4]
    return x.astype(np.int64), y.astype(np.int64)


def bearing_compute(
    rows: np.ndarray, window: int, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """bearing_compute for every row of s (N, 8) in 0..S_MAX with model rows (8, 9)."""
    # active == 0: no sensor at the threshold; the 8 flags of a row read as one uint64.
    inactive = (s >= THRESHOLD).view(np.uint64)[:, 0] == 0
    if window == WINDOW_CODES["rotating"]:
        centre = strongest(s)
        x, y = window_sums(rows, s, centre)
    else:
        centre = np.zeros(s.shape[0], dtype=np.uint8)
        x, y = window_sums(rows, s, None)
    none = inactive | ((x == 0) & (y == 0))
    angle = atan2_bam16(y, x).astype(np.int32) + centre.astype(np.int32) * BAM_PER_SENSOR
    angle = np.where(none, 0, angle).astype(np.int16)  # wraps as (int16_t)(uint16_t)
    status = np.where(none, NO_NEIGHBOUR, STATUS_OK).astype(np.uint8)
    return angle, status, centre


def check_counts(intensities) -> np.ndarray:
    """intensities as a C-contiguous (N, 8) uint16 array of counts, or KernelError."""
    s = np.asarray(intensities)
    if s.ndim != 2 or s.shape[1] != SENSORS:
        raise KernelError(f"intensities must have shape (N, {SENSORS}), got {s.shape}")
    if s.size and (not np.issubdtype(s.dtype, np.integer) or s.min() < 0 or s.max() > S_MAX):
        raise KernelError(f"intensities must be integer counts in 0..{S_MAX}")
    return np.ascontiguousarray(s, dtype=np.uint16)


def bearing_batch_raw(intensities, weights: Weights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """angle (bam16 int16), status (uint8) and window centre (uint8) per row, as the firmware."""
    s = check_counts(intensities)
    eta, lam = weight_codes(weights)
    return bearing_compute(model_rows(eta, lam), WINDOW_CODES[weights.window], s)


def bearing_batch(intensities, weights: Weights) -> tuple[np.ndarray, np.ndarray]:
    """Bearing in degrees (N,) and valid (N,): exactly what the firmware computes.

    valid is False where the firmware reports NO_NEIGHBOUR (every intensity below the
    threshold); those bearings are 0.
    """
    angle, status, _ = bearing_batch_raw(intensities, weights)
    return angle.astype(np.float64) * BAM16_DEG, status != NO_NEIGHBOUR


def reference_deg(intensities, weights: Weights, centre) -> np.ndarray:
    """Eq. 3 in float64 with the stored (quantized) weights over the window centred on `centre`.

    Sensor c + k (k = -2..2) sits at lambda * k * 45 deg from the centre, as in the firmware;
    the centre is the firmware's own choice (0 for the front window).
    """
    q = quantize(weights)
    eta, lam = np.asarray(q.eta), np.asarray(q.lam)
    s = np.asarray(intensities, dtype=np.float64)
    rows = np.arange(s.shape[0])
    centre = np.asarray(centre, dtype=np.int64)
    x = np.zeros(s.shape[0])
    y = np.zeros(s.shape[0])
    for k in range(-2, 3):
        idx = (centre + k) % SENSORS
        a = np.radians(lam[idx] * k * 45.0)
        v = eta[idx] * s[rows, idx]
        x += v * np.cos(a)
        y += v * np.sin(a)
    return np.degrees(np.arctan2(y, x)) + 45.0 * centre


def scene_vectors(n: int, window: str, rng: np.random.Generator) -> np.ndarray:
    """Intensities a neighbour produces (the valid input domain of the accuracy figure).

    Ten robots of the scene model, neighbours 5-30 cm away at bearings the window serves
    (front: -90..90 deg, rotating: all round), 4-set READ_RAW averages with noise.
    """
    from theodolite.bearing.scene import Robot

    span = 90.0 if window == "front" else 180.0
    parts = []
    for seed, count in enumerate(np.diff(np.linspace(0, n, 11).astype(int))):
        robot = Robot.from_seed(seed)
        b = rng.uniform(-span, span, count)
        d = rng.uniform(5.0, 30.0, count)
        parts.append(robot.read_raw_batch(b, d, samples=4, rng=rng))
    return np.concatenate(parts)


def accuracy_inputs(n: int, window: str, domain: str, seed: int = 0) -> tuple[np.ndarray, Weights]:
    """The n intensity vectors and the weights `accuracy` scores (domain "scene" or "uniform")."""
    rng = np.random.default_rng(seed)
    weights = Weights(
        tuple(rng.uniform(0.5, 1.5, SENSORS)), tuple(rng.uniform(0.5, 1.5, SENSORS)), window
    )
    if domain == "scene":
        s = scene_vectors(n, window, rng)
    else:
        s = rng.integers(0, 1024, (n, SENSORS))
    return s, weights


def error_stats(s, weights: Weights, angle, status, centre) -> dict:
    """Valid count, max and RMS error (deg) of kernel results against reference_deg."""
    valid = status != NO_NEIGHBOUR
    err = angle[valid] * BAM16_DEG - reference_deg(s[valid], weights, centre[valid])
    err = (err + 180.0) % 360.0 - 180.0
    return {
        "valid": int(valid.sum()),
        "max_err_deg": float(np.abs(err).max()) if err.size else 0.0,
        "rms_err_deg": float(np.sqrt(np.mean(err**2))) if err.size else 0.0,
    }


def accuracy(n: int, window: str, domain: str, seed: int = 0) -> dict:
    """Max and RMS error (deg) of the kernel against reference_deg on n vectors."""
    s, weights = accuracy_inputs(n, window, domain, seed)
    stats = error_stats(s, weights, *bearing_batch_raw(s, weights))
    return {"window": window, "domain": domain, "vectors": n, **stats}
