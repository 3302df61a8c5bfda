"""|atan2(y, x)| from multiplies and adds, for the GA's search (docs/bearing-calibration.md).

numpy vectorises arctan2 (SVML) only on AVX-512; on AVX2 it calls scalar libm, ~12-24 ns per
element against a fraction of a ns for a multiply-add. The GA needs only squared errors, so
only |atan2| is computed, without branches:

    a = |y|, b = |x|, u = (b - a) / (b + a) in [-1, 1]
    atan2(a, b) = pi/4 - atan(u)                       (first quadrant, no min/max swap)
    |atan2(y, x)| = pi/2 - sign(x) (pi/4 + atan(u))    (x < 0 mirrors it about pi/2)

atan(u) is the degree-13 odd minimax polynomial u Q(u^2) on [-1, 1] (absolute error 2.5e-7
rad, 3.3e-7 evaluated in float32); the whole |atan2| is within 6e-7 rad, rounding near pi
included (tests/test_fast_search.py checks 1e-6). No ratio y / x is formed, so huge ratios
and zeros are ordinary inputs, not overflows. Only y = x = 0 has no answer: it gives NaN,
which the caller must handle.
"""

from __future__ import annotations

import numpy as np

# Remez fit of atan(u) on [0, 1] as u Q(u^2), the absolute error levelled; float32 coefficients.
ATAN_COEFFS = tuple(
    np.float32(c)
    for c in (
        0.9999961256980896,
        -0.3331736922264099,
        0.19807815551757812,
        -0.1323334276676178,
        0.07962366938591003,
        -0.0336042195558548,
        0.006811792962253094,
    )
)
QUARTER_PI = np.float32(np.pi / 4)
HALF_PI = np.float32(np.pi / 2)


def abs_atan2(y: np.ndarray, x: np.ndarray, work: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """|atan2(y, x)| for float32 arrays of one shape, returned in work[1]; y is overwritten.

    work holds two float32 scratch arrays of that shape; every step writes in place, so a
    block that fits in cache stays there. A 0/0 element gives NaN.
    """
    b, s = work
    a = np.abs(y, out=y)
    np.abs(x, out=b)
    np.add(b, a, out=s)
    u = np.divide(np.subtract(b, a, out=a), s, out=a)
    z = np.multiply(u, u, out=b)
    p = np.multiply(z, ATAN_COEFFS[-1], out=s)
    for c in ATAN_COEFFS[-2:0:-1]:
        np.multiply(np.add(p, c, out=p), z, out=p)
    np.multiply(np.add(p, ATAN_COEFFS[0], out=p), u, out=p)  # atan(u)
    np.copysign(np.add(p, QUARTER_PI, out=p), x, out=p)
    return np.subtract(HALF_PI, p, out=p)
