"""The firmware's bearing kernel (firmware-avr/src/bearing.c) on the host, through ctypes.

`make -C firmware-avr host-lib` builds build/host/libbearing.so from the same C file the
firmware links, so `bearing_batch` returns the firmware's bits (docs/firmware-avr.md).
"""

from __future__ import annotations

import ctypes
import math
from functools import cache

import numpy as np

from theodolite.bearing.weights import SENSORS, WINDOWS, Weights
from theodolite.errors import TheodoliteError
from theodolite.paths import FIRMWARE_DIR
from theodolite.protocol.mona_spec import PROTOCOL

LIBRARY = FIRMWARE_DIR / "build" / "host" / "libbearing.so"
WEIGHT_SCALE = 16384  # Q2.14: the EEPROM format of eta and lambda
BAM16_DEG = 360.0 / 65536.0  # one unit of the firmware's bearing
S_MAX = 4095  # BEARING_S_MAX: the kernel's sums stay in int32 up to 12-bit intensities
NO_NEIGHBOUR = PROTOCOL.enums["bearing_status"]["NO_NEIGHBOUR"]
WINDOW_CODES = {name: PROTOCOL.enums["window"][name.upper()] for name in WINDOWS}


class KernelError(TheodoliteError):
    """The shared library is missing or was given bad input."""


class _Weights(ctypes.Structure):
    _fields_ = [
        ("eta", ctypes.c_uint16 * SENSORS),
        ("lam", ctypes.c_uint16 * SENSORS),
        ("window", ctypes.c_uint8),
    ]


@cache
def _library() -> ctypes.CDLL:
    if not LIBRARY.exists():
        raise KernelError(f"{LIBRARY} is missing: run make -C firmware-avr host-lib")
    lib = ctypes.CDLL(str(LIBRARY))
    ptr = np.ctypeslib.ndpointer
    lib.bearing_compute_batch.argtypes = [
        ctypes.POINTER(_Weights),
        ptr(np.uint16, flags="C_CONTIGUOUS"),
        ctypes.c_uint32,
        ptr(np.int16, flags="C_CONTIGUOUS"),
        ptr(np.uint8, flags="C_CONTIGUOUS"),
        ptr(np.uint8, flags="C_CONTIGUOUS"),
    ]
    lib.bearing_compute_batch.restype = None
    return lib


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


def bearing_batch_raw(intensities, weights: Weights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """angle (bam16 int16), status (uint8) and window centre (uint8) per row, from one C call."""
    s = np.asarray(intensities)
    if s.ndim != 2 or s.shape[1] != SENSORS:
        raise KernelError(f"intensities must have shape (N, {SENSORS}), got {s.shape}")
    if s.size and (not np.issubdtype(s.dtype, np.integer) or s.min() < 0 or s.max() > S_MAX):
        raise KernelError(f"intensities must be integer counts in 0..{S_MAX}")
    s = np.ascontiguousarray(s, dtype=np.uint16)
    n = s.shape[0]
    eta, lam = weight_codes(weights)
    cw = _Weights((ctypes.c_uint16 * SENSORS)(*eta), (ctypes.c_uint16 * SENSORS)(*lam))
    cw.window = WINDOW_CODES[weights.window]
    angle = np.zeros(n, dtype=np.int16)
    status = np.zeros(n, dtype=np.uint8)
    centre = np.zeros(n, dtype=np.uint8)
    if n:
        _library().bearing_compute_batch(ctypes.byref(cw), s, n, angle, status, centre)
    return angle, status, centre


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


def accuracy(n: int, window: str, domain: str, seed: int = 0) -> dict:
    """Max and RMS error (deg) of the kernel against reference_deg on n vectors."""
    rng = np.random.default_rng(seed)
    weights = Weights(
        tuple(rng.uniform(0.5, 1.5, SENSORS)), tuple(rng.uniform(0.5, 1.5, SENSORS)), window
    )
    if domain == "scene":
        s = scene_vectors(n, window, rng)
    else:
        s = rng.integers(0, 1024, (n, SENSORS))
    angle, status, centre = bearing_batch_raw(s, weights)
    valid = status != NO_NEIGHBOUR
    err = angle[valid] * BAM16_DEG - reference_deg(s[valid], weights, centre[valid])
    err = (err + 180.0) % 360.0 - 180.0
    return {
        "window": window,
        "domain": domain,
        "vectors": n,
        "valid": int(valid.sum()),
        "max_err_deg": float(np.abs(err).max()) if err.size else 0.0,
        "rms_err_deg": float(np.sqrt(np.mean(err**2))) if err.size else 0.0,
    }


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m theodolite.bearing.kernel",
        description="Accuracy of the firmware's fixed-point bearing kernel against float64 "
        "(Eq. 3 with the stored weights). The last line is machine-readable.",
    )
    parser.add_argument("--vectors", type=int, default=100_000, help="vectors per row")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rows = [
        accuracy(args.vectors, window, domain, args.seed)
        for domain in ("scene", "uniform")
        for window in WINDOWS
    ]
    print(f"{'window':9} {'domain':8} {'vectors':>8} {'valid':>8} {'max_deg':>9} {'rms_deg':>9}")
    for r in rows:
        print(
            f"{r['window']:9} {r['domain']:8} {r['vectors']:8d} {r['valid']:8d} "
            f"{r['max_err_deg']:9.5f} {r['rms_err_deg']:9.5f}"
        )
    scene = [r for r in rows if r["domain"] == "scene"]
    print(
        f"max_err_deg={max(r['max_err_deg'] for r in scene):.5f} "
        f"rms_err_deg={max(r['rms_err_deg'] for r in scene):.5f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
