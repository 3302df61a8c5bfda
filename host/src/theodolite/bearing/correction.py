"""Range from the intensities and a range-aware bearing correction, on top of Eq. 1-3.

The model (docs/bearing-calibration.md, "Range and corrected bearing"), all in the
firmware's fixed point, bit for bit with firmware-avr/src/bearing.c (`bearing_range`):

    l     = log2(S)                        S: the front window's intensity sum (Q8)
    y     = H(l) + G(theta)                log2 of the range in 0.1 mm (Q11)
    range = 2^y                            0.1 mm
    phi_c = theta + C(theta, y)            theta: the Eq. 3 bearing (bam16)

H is a 9-node table over l = 4..12, G a 9-node table over theta = -30..30 deg (the bearing
dependence of the window's sum: narrow receivers), C a 9 x 5 table over theta and y
(5..20 cm in steps of 2^0.5), all with linear (bilinear) interpolation and clamped at their
ends. The host fits the tables by regularised linear least squares on the calibration data
(`fit`); correction off is Eq. 1-3 unchanged. A reading whose window has a saturated sensor,
or an intensity above the table, is reported as nearer than its range ("NEARER"): the sum is
then an underestimate, so the range is an upper bound, never a made-up figure. Where the
calibration readings show that the intensities do not give range (a theta node whose
readings miss it by more than 1.5 x the 10% target), the fit stores G = -128 at that node
and the board reports no range ("NONE") on its segments; y counts it as G = 0 for C.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from theodolite.bearing.weights import WeightsError

THETA_NODES = 9  # -30..30 deg every 7.5 deg
THETA_SCALE = 48  # 7.5 deg = 65536 / 48 bam16: bam16 x 48 counts nodes in 1/65536
THETA_ORIGIN = 4 * 65536  # -30 deg, the first node, in those units
L_NODES = 9  # log2(sum) = 4..12
L_ORIGIN = 4 * 256  # Q8
Y_NODES = 5  # range 5, 7.1, 10, 14.1, 20 cm
Y_ORIGIN = 18362  # round(log2(500) * 2048): 5 cm in 0.1 mm, Q11
Y_STEP_SHIFT = 10  # 1024 = 0.5 in Q11
C_UNIT_BAM = 64  # one step of the correction table: 64 bam16 = 0.3516 deg
G_FRAC = 5  # G is Q5 log2
FRONT_MASK = 0xC7  # IR1, IR2, IR3, IR7, IR8
RANGE_MAX = 0xFFFF
BAM16_DEG = 360.0 / 65536.0
RANGE_STATUS = {"OK": 0, "NEARER": 1, "FARTHER": 2, "NONE": 3}
# log2(1 + i / 256) in Q8 (i = 0..255) and 2^(i / 128) in Q14 (i = 0..127): the firmware's
# tables, read without interpolation.
LOG2_TABLE = tuple(int(math.floor(math.log2(1 + i / 256) * 256 + 0.5)) for i in range(256))
EXP2_TABLE = tuple(int(math.floor(2 ** (i / 128) * 16384 + 0.5)) for i in range(128))
REG_H, REG_G, REG_C = 0.02, 0.2, 0.02  # second-difference penalties (per sqrt(row)), chosen on
# robots 1-5 of the scene model with held-out plan range-between (docs/bearing-calibration.md)
# A READ_RAW average this close to full scale had a sample at 1023: the host's saturation
# flag for datasets, which keep counts only (the firmware flags any sample at 1023).
SATURATED_COUNTS = 1000
MIN_READINGS = 20  # the penalties make the tables well posed; fewer readings say too little
# G = -128 marks a theta node where calibration shows the intensities cannot give range
# (docs/bearing-calibration.md, "Unresolved sectors"): the board reports range NONE there.
UNRESOLVED = -128
RANGE_TARGET_REL = 0.10  # the range target the bench judges (relative RMS, 5-20 cm)
UNRESOLVED_REL_RMS = 1.5 * RANGE_TARGET_REL  # per node, on the training plan: chosen there
MIN_NODE_READINGS = 10  # a node that fewer readings lean on has no evidence of range


class CorrectionError(WeightsError):
    """A correction that the firmware cannot hold, or a document that is not one."""


@dataclass(frozen=True)
class Correction:
    """The range model (H, G) and the bearing correction table (C), as the firmware stores
    them, plus this robot's own emitter gain measured in the calibration rig."""

    range_q11: tuple[int, ...] = (
        0,
    ) * L_NODES  # H: log2(range / 0.1 mm), Q11 (0..32767), l = 4..12
    gain_q5: tuple[int, ...] = (0,) * THETA_NODES  # G: log2 units, Q5, at -30..30 deg
    bearing_steps: tuple[int, ...] = (0,) * (THETA_NODES * Y_NODES)  # C: theta-major
    range_on: bool = False
    bearing_on: bool = False
    emitter_gain: float = 1.0  # this robot's emitter against the rig's reference
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        checks = (
            ("range_q11", self.range_q11, L_NODES, 0, 32767),
            ("gain_q5", self.gain_q5, THETA_NODES, -128, 127),
            ("bearing_steps", self.bearing_steps, THETA_NODES * Y_NODES, -128, 127),
        )
        for name, values, n, lo, hi in checks:
            if len(values) != n or any(not isinstance(v, int) or not lo <= v <= hi for v in values):
                raise CorrectionError(f"correction {name} must be {n} integers in {lo}..{hi}")
        if self.bearing_on and not self.range_on:
            raise CorrectionError("the bearing correction needs the range model (range_on)")
        if not (math.isfinite(self.emitter_gain) and 0.1 <= self.emitter_gain <= 10.0):
            raise CorrectionError(f"emitter_gain {self.emitter_gain} must lie in 0.1..10")

    @property
    def flags(self) -> int:
        return int(self.range_on) | int(self.bearing_on) << 1

    @property
    def unresolved(self) -> tuple[bool, ...]:
        """Per theta node: no range there (G = UNRESOLVED)."""
        return tuple(v == UNRESOLVED for v in self.gain_q5)

    def without_refusal(self) -> Correction:
        """The same tables with no node unresolved (G = 0 there, the y the kernel computes):
        what the board would report if it did not refuse range."""
        return replace(self, gain_q5=tuple(0 if v == UNRESOLVED else v for v in self.gain_q5))

    def gain_code(self) -> int:
        """emitter_gain in Q2.14 (u16), as the EEPROM record keeps it."""
        return min(0xFFFF, int(math.floor(self.emitter_gain * 16384 + 0.5)))

    def to_document(self) -> dict:
        return {
            "range_on": self.range_on,
            "bearing_on": self.bearing_on,
            "range_log2_q11": list(self.range_q11),
            "gain_log2_q5": list(self.gain_q5),
            "bearing_steps": [
                list(self.bearing_steps[i * Y_NODES : (i + 1) * Y_NODES])
                for i in range(THETA_NODES)
            ],
            "emitter_gain": self.emitter_gain,
            **self.meta,
        }

    @classmethod
    def from_document(cls, doc, where: str) -> Correction:
        if not isinstance(doc, dict):
            raise CorrectionError(f"{where}: key 'correction' must be an object")
        try:
            steps = [int(v) for row in doc["bearing_steps"] for v in row]
            known = {"range_on", "bearing_on", "range_log2_q11", "gain_log2_q5", "bearing_steps"}
            return cls(
                tuple(int(v) for v in doc["range_log2_q11"]),
                tuple(int(v) for v in doc["gain_log2_q5"]),
                tuple(steps),
                bool(doc["range_on"]),
                bool(doc["bearing_on"]),
                float(doc.get("emitter_gain", 1.0)),
                {k: v for k, v in doc.items() if k not in known | {"emitter_gain"}},
            )
        except CorrectionError as exc:
            raise CorrectionError(f"{where}: {exc}") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise CorrectionError(f"{where}: correction: missing or bad entry {exc}") from None


OFF = Correction()


def from_meta(meta: dict, where: str) -> Correction | None:
    """The correction a weights file carries (its "correction" key), or None."""
    doc = meta.get("correction")
    return None if doc is None else Correction.from_document(doc, where)


def saturation_mask(intensities) -> np.ndarray:
    """Per row, bit i set where IR(i+1) reads at least SATURATED_COUNTS."""
    s = np.asarray(intensities, dtype=np.int64)
    return ((s >= SATURATED_COUNTS) * (1 << np.arange(s.shape[1]))).sum(axis=1).astype(np.uint8)


# -- the fixed-point kernel (twin of bearing.c's bearing_range) -----------------------------


def log2_q8(total: np.ndarray) -> np.ndarray:
    """log2(total) in Q8 for total >= 1, from the top 9 bits (int64 in, int64 out)."""
    t = np.maximum(np.asarray(total, dtype=np.int64), 1)
    n = np.floor(np.log2(t)).astype(np.int64)  # exact for integers below 2^52
    n = np.where((1 << n) > t, n - 1, n)
    n = np.where((2 << n) <= t, n + 1, n)
    m = (t << (15 - n)) - 32768  # 15-bit mantissa fraction: its top 8 bits index the table
    return (n << 8) + np.array(LOG2_TABLE, dtype=np.int64)[m >> 7]


def exp2_range(y: np.ndarray) -> np.ndarray:
    """2^(y / 2048), rounded, saturating at RANGE_MAX, for 0 <= y <= 32767 (Q11)."""
    y = np.asarray(y, dtype=np.int64)
    n, i = y >> 11, (y & 2047) >> 4
    m = np.array(EXP2_TABLE, dtype=np.int64)[i]
    r = ((m << np.minimum(n, 16)) + 8192) >> 14
    return np.where(n >= 16, RANGE_MAX, np.minimum(r, RANGE_MAX))


def _node(v: np.ndarray, last: int, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """Segment index and 0..256 fraction of a clamped axis position v (1 node = 2^shift)."""
    v = np.clip(v, 0, last << shift)
    i, f = v >> shift, (v >> (shift - 8)) & 0xFF
    top = i >= last
    return np.where(top, last - 1, i), np.where(top, 256, f)


def theta_node(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _node(
        np.asarray(angle, dtype=np.int64) * THETA_SCALE + THETA_ORIGIN, THETA_NODES - 1, 16
    )


def l_node(ell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _node(np.asarray(ell, dtype=np.int64) - L_ORIGIN, L_NODES - 1, 8)


def y_node(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return _node(np.asarray(y, dtype=np.int64) - Y_ORIGIN, Y_NODES - 1, Y_STEP_SHIFT)


@dataclass(frozen=True)
class RangeResult:
    angle: np.ndarray  # bam16 int16, corrected where the correction is on
    range_01mm: np.ndarray  # uint16, 0 with status NONE
    status: np.ndarray  # RANGE_STATUS codes
    y_q11: np.ndarray  # log2 of the range (Q11), before the exp
    bearing_status: np.ndarray | None = None  # the kernel's bearing status, from range_batch


def apply(
    corr: Correction,
    angle: np.ndarray,
    ok: np.ndarray,
    intensities: np.ndarray,
    saturated: np.ndarray,
    centre: np.ndarray | None = None,
    neighbour_gain_q8: int = 0,
) -> RangeResult:
    """bearing_range for every row: the raw bearing `angle` (bam16) with its status `ok`,
    the intensities (N, 8), saturation masks (N,) and window centres (None: all 0, the
    front window; the firmware serves centre 0 only). neighbour_gain_q8 is log2 of the
    neighbour's emitter gain in Q8 (host only: a swarm that knows whom it sees)."""
    angle = np.asarray(angle, dtype=np.int64)
    s = np.asarray(intensities, dtype=np.int64)
    total = s[:, 0] + s[:, 1] + s[:, 2] + s[:, 6] + s[:, 7]
    live = np.asarray(ok, dtype=bool) & (total > 0) & corr.range_on
    if centre is not None:
        live &= np.asarray(centre) == 0
    ell = log2_q8(total) - neighbour_gain_q8
    il, fl = l_node(ell)
    h = np.array(corr.range_q11, dtype=np.int64)
    g = np.array(corr.gain_q5, dtype=np.int64)
    it, ft = theta_node(angle)
    refuse = refused(corr, angle)
    g = np.where(g == UNRESOLVED, 0, g)  # y still serves C: G = 0 there, as in the fit
    y = h[il] + (((h[il + 1] - h[il]) * fl) >> 8) + ((g[it] * (256 - ft) + g[it + 1] * ft) >> 2)
    y = np.clip(y, 0, 32767)
    rng = exp2_range(y)
    sat = (np.asarray(saturated, dtype=np.int64) & FRONT_MASK) != 0
    status = np.where(
        sat | (ell > (L_NODES - 1 + 4) * 256),
        RANGE_STATUS["NEARER"],
        np.where(ell < L_ORIGIN, RANGE_STATUS["FARTHER"], RANGE_STATUS["OK"]),
    )
    status = np.where(live & ~refuse, status, RANGE_STATUS["NONE"])
    out_angle = angle
    if corr.bearing_on:
        c = np.array(corr.bearing_steps, dtype=np.int64).reshape(THETA_NODES, Y_NODES)
        iy, fy = y_node(y)
        a = c[it, iy] * (256 - ft) + c[it + 1, iy] * ft
        b = c[it, iy + 1] * (256 - ft) + c[it + 1, iy + 1] * ft
        delta = (a * (256 - fy) + b * fy + 512) >> 10
        out_angle = np.where(live, angle + delta, angle)
    return RangeResult(
        ((out_angle + 32768) % 65536 - 32768).astype(np.int16),
        np.where(live & ~refuse, rng, 0).astype(np.uint16),
        status.astype(np.uint8),
        y,
    )


def range_batch(
    intensities, saturated, weights, corr: Correction, neighbour_gain_q8: int = 0
) -> RangeResult:
    """What the firmware reports for each row: the kernel's bearing, then bearing_range."""
    from theodolite.bearing import kernel

    angle, status, centre = kernel.bearing_batch_raw(intensities, weights)
    res = apply(
        corr,
        angle,
        status == kernel.STATUS_OK,
        np.asarray(intensities),
        np.asarray(saturated),
        centre,
        neighbour_gain_q8,
    )
    return replace(res, bearing_status=status)


# -- the fit ---------------------------------------------------------------------------------


def _hat(i: np.ndarray, f: np.ndarray, nodes: int) -> np.ndarray:
    """Interpolation weights (N, nodes) of the kernel's own segment and fraction."""
    w = np.zeros((i.size, nodes))
    rows = np.arange(i.size)
    w[rows, i] = (256 - f) / 256.0
    w[rows, i + 1] += f / 256.0
    return w


def _diff2(n: int) -> np.ndarray:
    d = np.zeros((n - 2, n))
    for j in range(n - 2):
        d[j, j : j + 3] = (1.0, -2.0, 1.0)
    return d


def _solve(a: np.ndarray, b: np.ndarray, penalties: list[np.ndarray]) -> np.ndarray:
    scale = math.sqrt(max(a.shape[0], 1))
    lhs = np.vstack([a, *[p * scale for p in penalties]])
    rhs = np.concatenate([b, np.zeros(sum(p.shape[0] for p in penalties))])
    return np.linalg.lstsq(lhs, rhs, rcond=None)[0]


def _fit_range(il, fl, it, ft, distance_cm: np.ndarray) -> tuple[tuple, tuple]:
    """H and G (as stored) fitted on the rows given (node indices and fractions)."""
    a = np.hstack([_hat(il, fl, L_NODES), _hat(it, ft, THETA_NODES)])
    target = np.log2(np.asarray(distance_cm, dtype=float) * 100.0)
    zero_mean = np.concatenate([np.zeros(L_NODES), np.ones(THETA_NODES)])[None, :] * 10.0
    pen_h = np.hstack([_diff2(L_NODES) * REG_H, np.zeros((L_NODES - 2, THETA_NODES))])
    pen_g = np.hstack([np.zeros((THETA_NODES - 2, L_NODES)), _diff2(THETA_NODES) * REG_G])
    x = _solve(a, target, [zero_mean / math.sqrt(a.shape[0]), pen_h, pen_g])
    h = tuple(int(v) for v in np.clip(np.round(x[:L_NODES] * 2048), 0, 32767))
    # -128 is reserved: it marks an unresolved node
    g = tuple(int(v) for v in np.clip(np.round(x[L_NODES:] * 32), UNRESOLVED + 1, 127))
    return h, g


def _nearest_node(raw_angle: np.ndarray) -> np.ndarray:
    """The theta node each reading leans on most (interpolation weight >= 0.5)."""
    it, ft = theta_node(raw_angle)
    return np.where(ft >= 128, it + 1, it)


def node_rel_rms(
    corr: Correction, distance_cm, raw_angle, ok, intensities, saturated
) -> tuple[np.ndarray, np.ndarray]:
    """Per theta node, the relative range RMS of the readings the board reports (status OK)
    that lean most on it (0 where none do), and how many they are."""
    res = apply(corr, raw_angle, ok, intensities, saturated)
    reported = res.status == RANGE_STATUS["OK"]
    rel = res.range_01mm / (np.asarray(distance_cm, dtype=float) * 100.0) - 1.0
    nearest = _nearest_node(raw_angle)
    rms, count = np.zeros(THETA_NODES), np.zeros(THETA_NODES, dtype=int)
    for k in range(THETA_NODES):
        e = rel[reported & (nearest == k)]
        count[k] = e.size
        if e.size:
            rms[k] = float(np.sqrt(np.mean(e**2)))
    return rms, count


def refused(corr: Correction, raw_angle) -> np.ndarray:
    """Rows whose theta segment has an unresolved node: the board refuses their range."""
    bad = np.array(corr.gain_q5) == UNRESOLVED
    it, _ = theta_node(raw_angle)
    return bad[it] | bad[it + 1]


def fit(
    angle_deg: np.ndarray,
    distance_cm: np.ndarray,
    raw_angle: np.ndarray,
    ok: np.ndarray,
    intensities: np.ndarray,
    saturated: np.ndarray,
    emitter_gain: float = 1.0,
    unresolved_rel_rms: float | None = UNRESOLVED_REL_RMS,
) -> Correction:
    """Range model and bearing correction for one robot's calibration data (raw_angle: the
    kernel's Eq. 3 bearing with the fitted weights, bam16). H and G are fitted on the
    unsaturated readings. Unless unresolved_rel_rms is None, the theta nodes that fewer than
    MIN_NODE_READINGS of the reported readings lean on are marked UNRESOLVED (no evidence),
    then, while some node's readings miss the range by more than unresolved_rel_rms
    (node_rel_rms), the worst; H and G are fitted again on the readings the board still
    reports after each mark. Then C on every reading, with the y the kernel computes (G = 0
    at an unresolved node)."""
    s = np.asarray(intensities, dtype=np.int64)
    ok = np.asarray(ok, dtype=bool)
    distance_cm = np.asarray(distance_cm, dtype=float)
    total = s[:, 0] + s[:, 1] + s[:, 2] + s[:, 6] + s[:, 7]
    sat = (np.asarray(saturated, dtype=np.int64) & FRONT_MASK) != 0
    use = ok & (total > 0)
    clean = use & ~sat
    if clean.sum() < MIN_READINGS or use.sum() < MIN_READINGS:
        raise CorrectionError(
            f"too few usable readings for a range model ({int(clean.sum())} unsaturated):"
            " collect more cells (plan 'range')"
        )
    it, ft = theta_node(raw_angle)
    il, fl = l_node(log2_q8(total))
    bad = np.zeros(THETA_NODES, dtype=bool)  # the nodes marked unresolved so far

    def range_model(rows: np.ndarray) -> Correction:
        h, g = _fit_range(il[rows], fl[rows], it[rows], ft[rows], distance_cm[rows])
        g = tuple(UNRESOLVED if b else v for v, b in zip(g, bad, strict=True))
        return Correction(h, g, range_on=True, emitter_gain=emitter_gain)

    def judged(corr: Correction) -> tuple[np.ndarray, np.ndarray]:
        return node_rel_rms(corr, distance_cm, raw_angle, ok, s, saturated)

    ranged = range_model(clean)
    if unresolved_rel_rms is not None:
        # counted once, before any refusal halves a neighbour's readings
        bad |= judged(ranged)[1] < MIN_NODE_READINGS
        while True:
            kept = clean & ~(bad[it] | bad[it + 1])  # the readings the board still reports
            if kept.sum() < MIN_READINGS:
                ranged = replace(ranged, gain_q5=(UNRESOLVED,) * THETA_NODES)
                break
            ranged = range_model(kept)
            rms = np.where(bad, 0.0, judged(ranged)[0])
            worst = int(np.argmax(rms))
            if rms[worst] <= unresolved_rel_rms:
                break
            bad[worst] = True  # one at a time: each refit changes every node's residuals
    y = apply(ranged, raw_angle, ok, s, saturated).y_q11
    iy, fy = y_node(y)
    wt, wy = _hat(it[use], ft[use], THETA_NODES), _hat(iy[use], fy[use], Y_NODES)
    b = (wt[:, :, None] * wy[:, None, :]).reshape(-1, THETA_NODES * Y_NODES)
    err = (
        np.asarray(angle_deg, dtype=float)[use]
        - np.asarray(raw_angle, dtype=float)[use] * BAM16_DEG
    )
    err = (err + 180.0) % 360.0 - 180.0
    pen_t = np.kron(_diff2(THETA_NODES), np.eye(Y_NODES)) * REG_C
    pen_y = np.kron(np.eye(THETA_NODES), _diff2(Y_NODES)) * REG_C
    steps = _solve(b, err / (C_UNIT_BAM * BAM16_DEG), [pen_t, pen_y])
    c = tuple(int(v) for v in np.clip(np.round(steps), -128, 127))
    return replace(ranged, bearing_steps=c, bearing_on=True)


def estimate_emitter_gain(reference_intensities, robot_intensities) -> float:
    """A robot's emitter gain measured in the rig: the reference receiver sees the robot's
    emitter and the reference emitter at the same cells (rows in the same order); the gain
    is the median ratio of the window sums over the cells where neither saturates."""
    ref = np.asarray(reference_intensities, dtype=float)[:, [0, 1, 2, 6, 7]]
    rob = np.asarray(robot_intensities, dtype=float)[:, [0, 1, 2, 6, 7]]
    if ref.shape != rob.shape:
        raise CorrectionError("the two emitter-gain datasets must measure the same cells")
    keep = (ref.max(axis=1) < 1000) & (rob.max(axis=1) < 1000) & (ref.sum(axis=1) >= 40)
    if keep.sum() < 5:
        raise CorrectionError("fewer than 5 unsaturated cells with signal: cannot measure the gain")
    return float(np.median(rob[keep].sum(axis=1) / ref[keep].sum(axis=1)))


def gain_q8(gain: float) -> int:
    """log2 of an emitter gain in Q8 (what `apply` takes for a known neighbour)."""
    return int(math.floor(math.log2(gain) * 256 + 0.5))
