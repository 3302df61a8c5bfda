"""The firmware's C bearing kernel through ctypes: the reference the numpy kernel is proved on.

`make -C firmware-avr host-lib` builds the checkout's firmware-avr/build/host/libbearing.so
from the same two C files the firmware links (bearing.c, bearing_model.c). The core package
computes bearings with its numpy twin (theodolite.bearing.kernel); this module runs the C so
tests and `python -m theodolite.dev.ckernel` can check the twin bit for bit.

`python -m theodolite.dev.ckernel --vectors 100000` (part of `make -C firmware-avr bench`)
prints the kernel's accuracy against float64, the rotating window's error against the true
bearing with its centre rule and the former one, and how many vectors the two kernels agree on;
its last line is machine-readable: `max_err_deg=E rms_err_deg=E`.
"""

from __future__ import annotations

import argparse
import ctypes
import sys
from functools import cache

import numpy as np

from theodolite.bearing import correction as corr_mod
from theodolite.bearing import kernel
from theodolite.bearing.weights import SENSORS, WINDOWS, Weights
from theodolite.dev import checkout
from theodolite.errors import TheodoliteError


class KernelLibraryMissing(TheodoliteError):
    """The checkout's libbearing.so has not been built."""


class _Weights(ctypes.Structure):  # bearing_weights_t
    _fields_ = [
        ("eta", ctypes.c_uint16 * SENSORS),
        ("lam", ctypes.c_uint16 * SENSORS),
        ("window", ctypes.c_uint8),
    ]


class _Model(ctypes.Structure):  # bearing_model_t
    _fields_ = [("row", (ctypes.c_int16 * kernel.ROW) * SENSORS), ("window", ctypes.c_uint8)]


class _Correction(ctypes.Structure):  # bearing_correction_t
    _fields_ = [
        ("h", ctypes.c_int16 * corr_mod.L_NODES),
        ("g", ctypes.c_int8 * corr_mod.THETA_NODES),
        ("c", ctypes.c_int8 * (corr_mod.THETA_NODES * corr_mod.Y_NODES)),
        ("flags", ctypes.c_uint8),
        ("emitter_gain", ctypes.c_uint16),
    ]


@cache
def _library() -> ctypes.CDLL:
    path = checkout.find("the C kernel").kernel_library
    if not path.exists():
        raise KernelLibraryMissing(f"{path} is missing: run make -C firmware-avr host-lib")
    lib = ctypes.CDLL(str(path))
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
    lib.bearing_model_load.argtypes = [ctypes.POINTER(_Model), ctypes.POINTER(_Weights)]
    lib.bearing_model_load.restype = None
    lib.bearing_cordic.argtypes = [
        ctypes.c_uint32,
        ctypes.POINTER(ctypes.c_int32),
        ctypes.POINTER(ctypes.c_int32),
    ]
    lib.bearing_cordic.restype = None
    lib.bearing_atan2.argtypes = [ctypes.c_int32, ctypes.c_int32]
    lib.bearing_atan2.restype = ctypes.c_int16
    lib.bearing_range_batch.argtypes = [
        ctypes.POINTER(_Weights),
        ctypes.POINTER(_Correction),
        ptr(np.uint16, flags="C_CONTIGUOUS"),
        ptr(np.uint8, flags="C_CONTIGUOUS"),
        ctypes.c_uint32,
        ptr(np.int16, flags="C_CONTIGUOUS"),
        ptr(np.uint8, flags="C_CONTIGUOUS"),
        ptr(np.uint16, flags="C_CONTIGUOUS"),
        ptr(np.uint8, flags="C_CONTIGUOUS"),
    ]
    lib.bearing_range_batch.restype = None
    lib.bearing_log2_q8.argtypes = [ctypes.c_uint16]
    lib.bearing_log2_q8.restype = ctypes.c_uint16
    return lib


def _c_weights(eta, lam, window: str) -> _Weights:
    cw = _Weights((ctypes.c_uint16 * SENSORS)(*eta), (ctypes.c_uint16 * SENSORS)(*lam))
    cw.window = kernel.WINDOW_CODES[window]
    return cw


def c_bearing_batch_raw(intensities, weights: Weights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """angle (bam16 int16), status (uint8) and window centre (uint8) per row, from one C call."""
    s = kernel.check_counts(intensities)
    n = s.shape[0]
    cw = _c_weights(*kernel.weight_codes(weights), weights.window)
    angle = np.zeros(n, dtype=np.int16)
    status = np.zeros(n, dtype=np.uint8)
    centre = np.zeros(n, dtype=np.uint8)
    if n:
        _library().bearing_compute_batch(ctypes.byref(cw), s, n, angle, status, centre)
    return angle, status, centre


def c_range_batch(intensities, saturated, weights: Weights, corr: corr_mod.Correction):
    """angle (bam16, corrected), status, range (0.1 mm) and range status per row, from C."""
    s = kernel.check_counts(intensities)
    sat = np.ascontiguousarray(saturated, dtype=np.uint8)
    n = s.shape[0]
    cw = _c_weights(*kernel.weight_codes(weights), weights.window)
    ck = _Correction(
        (ctypes.c_int16 * corr_mod.L_NODES)(*corr.range_q11),
        (ctypes.c_int8 * corr_mod.THETA_NODES)(*corr.gain_q5),
        (ctypes.c_int8 * (corr_mod.THETA_NODES * corr_mod.Y_NODES))(*corr.bearing_steps),
        corr.flags,
        corr.gain_code(),
    )
    out = (
        np.zeros(n, dtype=np.int16),
        np.zeros(n, dtype=np.uint8),
        np.zeros(n, dtype=np.uint16),
        np.zeros(n, dtype=np.uint8),
    )
    if n:
        _library().bearing_range_batch(ctypes.byref(cw), ctypes.byref(ck), s, sat, n, *out)
    return out


def c_log2_q8(v: int) -> int:
    return _library().bearing_log2_q8(v)


def random_correction(rng: np.random.Generator) -> corr_mod.Correction:
    """A correction with random tables: plausible (falling H) or anywhere in the types' range,
    in half of them with unresolved G nodes."""
    wild = rng.random() < 0.3
    if wild:
        h = rng.integers(0, 32768, corr_mod.L_NODES)
    else:
        h = 26000 - np.arange(corr_mod.L_NODES) * 1000 + rng.integers(-400, 400, corr_mod.L_NODES)
    g = rng.integers(-128 if wild else -40, 128 if wild else 40, corr_mod.THETA_NODES)
    if rng.random() < 0.5:  # unresolved nodes: range NONE on their segments
        g[rng.random(corr_mod.THETA_NODES) < 0.3] = corr_mod.UNRESOLVED
    c = rng.integers(-128 if wild else -30, 128 if wild else 30, corr_mod.THETA_NODES * 5)
    flags = int(rng.integers(1, 4))
    return corr_mod.Correction(
        tuple(int(v) for v in h),
        tuple(int(v) for v in g),
        tuple(int(v) for v in c),
        range_on=True,
        bearing_on=bool(flags & 2),
    )


def compare_range(n: int, seed: int = 0, sets: int = 20) -> dict:
    """The numpy range + corrected bearing against the C on n vectors (scene and uniform,
    random saturation masks) over `sets` random weight and correction sets."""
    rng = np.random.default_rng([0x52414E47, seed])  # "RANG"
    same = total = 0
    for k in range(sets):
        m = n // sets
        s, weights = kernel.accuracy_inputs(
            m, "front", "scene" if k % 2 == 0 else "uniform", seed + k
        )
        sat = (rng.random(m) < 0.1) * rng.integers(0, 256, m)
        corr = random_correction(rng)
        ref = c_range_batch(s, sat, weights, corr)
        twin = corr_mod.range_batch(s, sat, weights, corr)
        rows = np.logical_and.reduce(
            [
                a == b
                for a, b in zip(
                    (twin.angle, twin.bearing_status, twin.range_01mm, twin.status),
                    ref,
                    strict=True,
                )
            ]
        )
        same += int(rows.sum())
        total += m
    return {"vectors": total, "bit_exact": same}


def c_model_rows(eta, lam) -> np.ndarray:
    """bearing_model_load's (8, 9) int16 rows for Q2.14 codes eta and lambda."""
    model = _Model()
    cw = _c_weights(eta, lam, "front")
    _library().bearing_model_load(ctypes.byref(model), ctypes.byref(cw))
    return np.ctypeslib.as_array(model.row).copy()


def c_cordic(angle_bam32: int) -> tuple[int, int]:
    """bearing_cordic: cos and sin (Q1.30) of an angle in bam32."""
    c, s = ctypes.c_int32(), ctypes.c_int32()
    _library().bearing_cordic(angle_bam32 & 0xFFFFFFFF, ctypes.byref(c), ctypes.byref(s))
    return c.value, s.value


def c_atan2(y: int, x: int) -> int:
    """bearing_atan2(y, x) in bam16."""
    return _library().bearing_atan2(y, x)


def compare(n: int, window: str, domain: str, seed: int = 0) -> dict:
    """kernel.accuracy's figures for the numpy kernel plus `bit_exact`: rows where angle,
    status and centre equal the C kernel's."""
    s, weights = kernel.accuracy_inputs(n, window, domain, seed)
    twin = kernel.bearing_batch_raw(s, weights)
    ref = c_bearing_batch_raw(s, weights)
    same = np.logical_and.reduce([a == b for a, b in zip(twin, ref, strict=True)])
    stats = kernel.error_stats(s, weights, *twin)
    return {"window": window, "domain": domain, "vectors": n, **stats, "bit_exact": int(same.sum())}


def vector_centre(s: np.ndarray) -> np.ndarray:
    """The rotating window's former centre, for comparison: the sensor nearest the direction of
    the unweighted all-8 vector (in float; the firmware used an integer version until the
    centre became the strongest sensor, docs/firmware-avr.md)."""
    psi = np.radians(np.arange(SENSORS) * 45.0)
    x, y = s @ np.cos(psi), s @ np.sin(psi)
    return (np.round(np.degrees(np.arctan2(y, x)) / 45.0).astype(int) % SENSORS).astype(np.uint8)


def centre_rules(n: int, heterogeneity: float, seed: int = 0) -> list[dict]:
    """The rotating window's bearing against the true bearing (eta = lambda = 1) with the
    firmware's centre and with the all-8 vector's, on neighbours all round: 10 robots of the
    scene model, 5-30 cm, 4-set averages with noise. `far` counts readings whose centre is
    more than one sensor (45 deg) from the sensor nearest the neighbour; `between_rms_deg` is
    over neighbours within 5 deg of the midpoint between two sensors."""
    from theodolite.bearing.scene import Robot

    rng = np.random.default_rng([0x43454E54, seed])  # "CENT"
    weights = Weights.defaults(window="rotating")
    rows = kernel.model_rows(*kernel.weight_codes(weights))
    parts = []
    for robot_seed, count in enumerate(np.diff(np.linspace(0, n, 11).astype(int))):
        robot = Robot.from_seed(robot_seed, heterogeneity)
        b = rng.uniform(-180.0, 180.0, count)
        s = robot.read_raw_batch(b, rng.uniform(5.0, 30.0, count), samples=4, rng=rng)
        parts.append((s, b))
    s = np.concatenate([p[0] for p in parts])
    truth = np.concatenate([p[1] for p in parts])
    angle, status, firmware = kernel.bearing_batch_raw(s, weights)
    valid = status != kernel.NO_NEIGHBOUR
    nearest = np.round(truth / 45.0).astype(int) % SENSORS
    between = (np.abs((truth % 45.0) - 22.5) < 5.0)[valid]  # within 5 deg of a midpoint
    out = []
    for rule, centre in (("strongest", firmware), ("all-8 vector", vector_centre(s))):
        x, y = kernel.window_sums(rows, s, centre)
        a = kernel.atan2_bam16(y, x).astype(np.int32) + centre.astype(np.int32) * 8192
        err = (a.astype(np.int16) * kernel.BAM16_DEG - truth + 180.0) % 360.0 - 180.0
        err = np.abs(err[valid])
        off = (centre.astype(int) - nearest) % SENSORS
        out.append(
            {
                "rule": rule,
                "heterogeneity": heterogeneity,
                "valid": int(valid.sum()),
                "rms_deg": float(np.sqrt(np.mean(err**2))),
                "p99_deg": float(np.percentile(err, 99)),
                "max_deg": float(err.max()),
                "between_rms_deg": float(np.sqrt(np.mean(err[between] ** 2))),
                "far": int((valid & (off > 1) & (off < SENSORS - 1)).sum()),
            }
        )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m theodolite.dev.ckernel",
        description="Accuracy of the firmware's fixed-point bearing kernel against float64 "
        "(Eq. 3 with the stored weights), and the numpy kernel checked bit for bit against "
        "the C (make -C firmware-avr host-lib). The last line is machine-readable.",
    )
    parser.add_argument("--vectors", type=int, default=100_000, help="vectors per row")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        rows = [
            compare(args.vectors, window, domain, args.seed)
            for domain in ("scene", "uniform")
            for window in WINDOWS
        ]
    except TheodoliteError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(
        f"{'window':9} {'domain':8} {'vectors':>8} {'valid':>8} {'max_deg':>9} {'rms_deg':>9} "
        f"{'bit_exact':>9}"
    )
    for r in rows:
        print(
            f"{r['window']:9} {r['domain']:8} {r['vectors']:8d} {r['valid']:8d} "
            f"{r['max_err_deg']:9.5f} {r['rms_err_deg']:9.5f} {r['bit_exact']:9d}"
        )
    print(
        "\nrotating window against the true bearing (eta = lambda = 1, neighbours all round), "
        "by window centre:"
    )
    print(
        f"{'centre':13} {'hetero':>6} {'valid':>7} {'rms_deg':>8} {'p99_deg':>8} {'max_deg':>8} "
        f"{'between':>8} {'far':>5}"
    )
    for heterogeneity in (1.0, 1.5):
        for r in centre_rules(args.vectors, heterogeneity, args.seed):
            print(
                f"{r['rule']:13} {r['heterogeneity']:6.1f} {r['valid']:7d} {r['rms_deg']:8.3f} "
                f"{r['p99_deg']:8.2f} {r['max_deg']:8.2f} {r['between_rms_deg']:8.3f} {r['far']:5d}"
            )
    print(
        "(between: RMS within 5 deg of a midpoint between two sensors; far: readings whose "
        "centre is more than 45 deg from the sensor nearest the neighbour)\n"
    )
    ranged = compare_range(args.vectors, args.seed)
    rows.append({"domain": "range", **ranged})
    print(
        f"range + corrected bearing: numpy = C on {ranged['bit_exact']} of {ranged['vectors']}"
        " vectors (20 random weight and correction sets, random saturation)"
    )
    total = sum(r["vectors"] for r in rows)
    exact = sum(r["bit_exact"] for r in rows)
    print(f"numpy kernel = C kernel bit for bit on {exact} of {total} vectors")
    scene = [r for r in rows if r["domain"] == "scene"]
    print(
        f"max_err_deg={max(r['max_err_deg'] for r in scene):.5f} "
        f"rms_err_deg={max(r['rms_err_deg'] for r in scene):.5f}"
    )
    if exact != total:
        print(
            f"error: the numpy kernel differs from the C on {total - exact} vectors",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
