"""The firmware's bearing kernel on the host: the numpy twin, its accuracy and the batch API,
and the twin checked bit for bit against the C (build/host/libbearing.so through ctypes)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import REPO, make

from theodolite.bearing import kernel
from theodolite.bearing.weights import PSI_DEG, SENSORS, Weights

LSB = 1 / kernel.WEIGHT_SCALE
W_TOP = 2.0 - LSB  # the largest weight below 2.0


@pytest.fixture(scope="module")
def ckernel():
    """The C kernel built from the checkout (make -C firmware-avr host-lib)."""
    make("firmware-avr", "host-lib")
    from theodolite.dev import ckernel

    return ckernel


def c_table(source: str, name: str) -> list[int]:
    """The integers of a `static const ... name[N] PROGMEM = { ... };` table in a C file."""
    text = (REPO / "firmware-avr" / "src" / source).read_text()
    body = re.search(rf"{name}\[\w+\] PROGMEM = \{{(.*?)\}};", text, re.S)
    assert body, f"{name} not found in {source}"
    return [int(v) for v in re.findall(r"\d+", body.group(1))]


def assert_same(twin, ref, what=""):
    for field, a, b in zip(("angle", "status", "centre"), twin, ref, strict=True):
        assert a.dtype == b.dtype, field
        bad = np.flatnonzero(a != b)
        assert bad.size == 0, f"{what}{field} differs on {bad.size} rows, first {bad[:5]}"


def random_weights(rng: np.random.Generator, window: str) -> Weights:
    """Weights uniform in [0, 2] with some pinned to the ends (0, 2 - 1 LSB, 2)."""
    eta, lam = rng.uniform(0, 2, SENSORS), rng.uniform(0, 2, SENSORS)
    for v in (eta, lam):
        pick = rng.random(SENSORS)
        v[pick < 0.1] = 0.0
        v[(pick >= 0.1) & (pick < 0.2)] = W_TOP
        v[(pick >= 0.2) & (pick < 0.25)] = 2.0
    return Weights(tuple(eta), tuple(lam), window)


def edge_vectors() -> np.ndarray:
    """All zero, all at/below the threshold, maxima, single sensors, opposite pairs."""
    rows = [[0] * 8, [7] * 8, [8] * 8, [4095] * 8, [7, 8] * 4, [4095, 0] * 4, [0, 4095] * 4]
    for i in range(SENSORS):
        for v in (1, 7, 8, 9, 600, 4094, 4095):
            row = [0] * 8
            row[i] = v
            rows.append(row)
            rows.append([4095 if j != i else 0 for j in range(8)])
        for v in (8, 4095):
            row = [0] * 8
            row[i] = row[(i + 4) % 8] = v  # opposite sensors: x and y can cancel
            rows.append(row)
            row = [0] * 8
            row[(i + 2) % 8] = row[(i - 2) % 8] = v  # the window's +-90 deg pair
            rows.append(row)
    return np.array(rows)


EDGE_WEIGHTS = [
    Weights.defaults(),
    Weights((0.0,) * 8, (1.0,) * 8),  # every coefficient 0: no neighbour however bright
    Weights((W_TOP,) * 8, (W_TOP,) * 8),
    Weights((2.0,) * 8, (2.0,) * 8),
    Weights((1.0,) * 8, (0.0,) * 8),  # every sensor at the centre's angle
    Weights((LSB,) * 8, (1.0,) * 8),  # the smallest eta: the common scale does all the work
    Weights((0.0, W_TOP, 0.0, W_TOP, 0.0, W_TOP, 0.0, W_TOP), (W_TOP, 0.0) * 4),
    Weights((LSB, W_TOP) * 4, (2.0, LSB) * 4),
    # lambda codes whose CORDIC cos or sin rounds a tie from Q1.30 to Q15 (+2^14 >> 15)
    Weights((1.0, W_TOP) * 4, tuple(c * LSB for c in (67, 134, 16317, 32634, 32701, 0, 1, 32768))),
]


# --- the numpy kernel alone -------------------------------------------------------------------


@pytest.mark.host
def test_constant_tables_are_the_c_tables_and_follow_their_formulas():
    assert list(kernel.ATAN_TABLE) == c_table("bearing.c", "atan_table")
    assert list(kernel.CORDIC_ATAN) == c_table("bearing_model.c", "cordic_atan")
    assert kernel.ATAN_TABLE == tuple(
        round(math.atan(i / 64) * 4 * 32768 / math.pi) for i in range(65)
    )
    assert kernel.CORDIC_ATAN == tuple(
        round(math.atan(2.0**-i) / (2 * math.pi) * 2**32) for i in range(22)
    )
    gain = math.prod(1 / math.sqrt(1 + 2.0 ** (-2 * i)) for i in range(22))
    assert kernel.CORDIC_GAIN_Q30 == round(gain * 2**30)


@pytest.mark.host
@pytest.mark.parametrize("window", ["front", "rotating"])
def test_kernel_is_within_the_error_target_on_neighbour_vectors(window):
    result = kernel.accuracy(10_000, window, "scene", seed=3)
    assert result["valid"] > 9_000
    assert result["max_err_deg"] <= 0.02
    assert result["rms_err_deg"] <= 0.005


@pytest.mark.host
def test_a_single_sensor_reads_its_own_angle():
    s = np.zeros((8, 8), dtype=np.int64)
    for i in range(8):
        s[i, i] = 600
    deg, valid = kernel.bearing_batch(s, Weights.defaults(window="rotating"))
    assert valid.all()
    expected = [-180.0 if p == 180.0 else p for p in PSI_DEG]  # bam16 wraps 180 to -180
    np.testing.assert_array_equal(deg, expected)


@pytest.mark.host
def test_no_neighbour_rows_are_invalid_not_zero_degrees():
    s = np.array([[7] * 8, [0] * 8, [0, 0, 300, 0, 0, 0, 0, 0]])
    deg, valid = kernel.bearing_batch(s, Weights.defaults())
    assert valid.tolist() == [False, False, True]
    assert deg[2] == pytest.approx(90.0)


@pytest.mark.host
def test_lambda_moves_the_sensor_angle():
    w = Weights.defaults()
    moved = Weights(w.eta, (1.0, 1.0, 0.5, 1.0, 1.0, 1.0, 1.0, 1.0))  # IR3 at 45 deg
    deg, _ = kernel.bearing_batch(np.array([[0, 0, 500, 0, 0, 0, 0, 0]]), moved)
    assert deg[0] == pytest.approx(45.0, abs=0.01)


@pytest.mark.host
def test_quantize_gives_the_stored_q14_values():
    w = Weights((0.1,) * 8, (2.0, 0.0, 1.99999, 1.0, 0.5, 0.3333, 1.5, 1e-9))
    q = kernel.quantize(w)
    for v in q.eta + q.lam:
        assert v * 16384 == int(v * 16384)
    assert q.lam[0] == 2.0 and q.lam[1] == 0.0 and q.lam[7] == 0.0
    assert q.eta[0] == round(0.1 * 16384) / 16384
    assert kernel.quantize(q) == q


@pytest.mark.host
def test_batch_of_100k_rows_is_one_call():
    rng = np.random.default_rng(0)
    s = rng.integers(0, 1024, (100_000, 8))
    deg, valid = kernel.bearing_batch(s, Weights.defaults())
    assert deg.shape == valid.shape == (100_000,)
    assert deg.dtype == np.float64 and valid.dtype == bool
    assert np.all((deg >= -180) & (deg < 180))


@pytest.mark.host
def test_empty_batch_gives_empty_arrays():
    angle, status, centre = kernel.bearing_batch_raw(
        np.zeros((0, 8), dtype=int), Weights.defaults()
    )
    assert angle.shape == status.shape == centre.shape == (0,)
    assert (angle.dtype, status.dtype, centre.dtype) == (np.int16, np.uint8, np.uint8)


@pytest.mark.host
def test_bad_intensities_are_refused():
    with pytest.raises(kernel.KernelError, match="shape"):
        kernel.bearing_batch(np.zeros((3, 5), dtype=int), Weights.defaults())
    with pytest.raises(kernel.KernelError, match="integer counts"):
        kernel.bearing_batch(np.full((1, 8), 0.5), Weights.defaults())
    with pytest.raises(kernel.KernelError, match=r"0\.\.4095"):
        kernel.bearing_batch(np.full((1, 8), 5000), Weights.defaults())


# --- the numpy kernel against the C, bit for bit ----------------------------------------------


@pytest.mark.cfw
@pytest.mark.parametrize("window", ["front", "rotating"])
def test_numpy_kernel_is_the_c_kernel_bit_for_bit(ckernel, window):
    """>= 100,000 vectors over both windows: uniform counts, neighbour scenes, small counts
    about the threshold, edge rows; weights uniform in [0, 2] and pinned to the ends."""
    rng = np.random.default_rng(20 if window == "front" else 21)
    edges = edge_vectors()
    checked = 0
    for _ in range(4):
        s = np.concatenate(
            [
                rng.integers(0, 4096, (8_000, SENSORS)),
                kernel.scene_vectors(4_000, window, rng),
                rng.integers(0, 13, (1_000, SENSORS)),
                edges,
            ]
        )
        weights = random_weights(rng, window)
        assert_same(kernel.bearing_batch_raw(s, weights), ckernel.c_bearing_batch_raw(s, weights))
        checked += len(s)
    for weights in EDGE_WEIGHTS:
        weights = Weights(weights.eta, weights.lam, window)
        s = np.concatenate([edges, rng.integers(0, 4096, (500, SENSORS))])
        assert_same(
            kernel.bearing_batch_raw(s, weights), ckernel.c_bearing_batch_raw(s, weights), weights
        )
        checked += len(s)
    assert checked >= 50_000  # per window: >= 100,000 over both


@pytest.mark.cfw
def test_model_load_is_the_c_on_thousands_of_weight_sets(ckernel):
    """bearing_model_load's rows, and the angles they give on a fixed batch, for 3000 sets."""
    rng = np.random.default_rng(7)
    batch = np.concatenate([rng.integers(0, 4096, (48, SENSORS)), edge_vectors()[:16]])
    batch = batch.astype(np.uint16)
    for i in range(3000):
        weights = random_weights(rng, "rotating" if i % 2 else "front")
        eta, lam = kernel.weight_codes(weights)
        rows = kernel.model_rows(eta, lam)
        np.testing.assert_array_equal(rows, ckernel.c_model_rows(eta, lam), err_msg=str(weights))
        window = kernel.WINDOW_CODES[weights.window]
        assert_same(
            kernel.bearing_compute(rows, window, batch),
            ckernel.c_bearing_batch_raw(batch, weights),
            f"{weights}: ",
        )


@pytest.mark.cfw
def test_cordic_and_atan2_are_the_c(ckernel):
    """The two building blocks over their whole input range, beyond what the kernel feeds."""
    rng = np.random.default_rng(11)
    q = kernel.BAM32_QUARTER
    angles = [0, q - 1, q, q + 1, -q - 1, -q, -q + 1, 0x80000000, 0xFFFFFFFF, 1 << 31 | 1]
    angles += [int(a) for a in rng.integers(0, 1 << 32, 3000, dtype=np.uint64)]
    assert [kernel.cordic(a) for a in angles] == [ckernel.c_cordic(a) for a in angles]

    # Not -2^31: the C's abs overflows there (UB); the kernel's sums stay below 2^30.
    big = (1 << 31) - 1
    ends = [0, 1, -1, 255, 0x7FFFFF, 0x800000, -0x800000, 0xFFFFFF, 1 << 24, big, -big]
    pairs = [(y, x) for y in ends for x in ends]
    for scale in (1 << 8, 1 << 16, 1 << 24, big):
        v = rng.integers(-scale, scale + 1, (2000, 2))
        pairs += [(int(y), int(x)) for y, x in v]
    ys, xs = np.array(pairs).T
    twin = kernel.atan2_bam16(ys, xs)
    ref = np.array([ckernel.c_atan2(y, x) for y, x in pairs], dtype=np.int16)
    np.testing.assert_array_equal(twin, ref)


@pytest.mark.cfw
def test_command_counts_the_bit_exact_vectors(ckernel, capsys):
    assert ckernel.main(["--vectors", "2000"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "numpy kernel = C kernel bit for bit on 10000 of 10000 vectors" in lines
    assert re.fullmatch(r"max_err_deg=[0-9.]+ rms_err_deg=[0-9.]+", lines[-1])


@pytest.mark.cfw
def test_missing_library_says_how_to_build_it(ckernel, tmp_path, monkeypatch):
    fake = tmp_path / "checkout"
    for name in ckernel.checkout.MARKERS:
        (fake / name).mkdir(parents=True)
    ckernel._library.cache_clear()
    monkeypatch.setattr(ckernel.checkout, "_override", fake)
    try:
        with pytest.raises(ckernel.KernelLibraryMissing, match="run make -C firmware-avr host-lib"):
            ckernel.c_bearing_batch_raw(np.zeros((1, 8), dtype=int), Weights.defaults())
    finally:
        ckernel._library.cache_clear()


@pytest.mark.cfw
def test_range_and_corrected_bearing_match_the_c_on_100000_vectors(ckernel):
    """bearing_range (range, its status, the corrected angle) bit for bit: scene and uniform
    vectors, random saturation masks, 20 random correction sets (plausible and extreme)."""
    result = ckernel.compare_range(100_000, seed=3)
    assert result == {"vectors": 100_000, "bit_exact": 100_000}


@pytest.mark.cfw
def test_robot_4s_unresolved_sector_reports_no_range_on_the_c_and_the_twin(ckernel):
    """Robot 4 fitted as in the bench: on its held-out plan the C and the numpy twin agree
    bit for bit, and both report range NONE (0) wherever the raw bearing's segment touches
    an unresolved node, with the corrected bearing still applied."""
    from theodolite.bearing import correction
    from theodolite.bearing.calibration import FitSettings, fit, fit_correction
    from theodolite.dev.bench import range_correction as rc

    train, held = rc.robot_data(4, "range"), rc.robot_data(4, "range-between")
    weights = fit(train, FitSettings(mode="eta-lambda", optimizer="lsq")).weights
    corr = fit_correction(train, weights)
    s, sat = held.intensities, correction.saturation_mask(held.intensities)
    angle, status, range_01mm, range_status = ckernel.c_range_batch(s, sat, weights, corr)
    twin = correction.range_batch(s, sat, weights, corr)
    np.testing.assert_array_equal(angle, twin.angle)
    np.testing.assert_array_equal(range_01mm, twin.range_01mm)
    np.testing.assert_array_equal(range_status, twin.status)
    raw, _, _ = kernel.bearing_batch_raw(s, weights)
    refused = correction.refused(corr, raw) & (status == kernel.STATUS_OK)
    assert 0 < refused.sum() < len(s)
    assert np.all(range_status[refused] == correction.RANGE_STATUS["NONE"])
    assert not range_01mm[refused].any()
    assert np.any(angle[refused] != raw[refused])  # the bearing correction still runs


@pytest.mark.cfw
def test_log2_matches_the_c_over_its_whole_input_range(ckernel):
    from theodolite.bearing import correction

    v = np.arange(1, 1 << 16)
    np.testing.assert_array_equal(correction.log2_q8(v), [ckernel.c_log2_q8(int(x)) for x in v])


def model_rows(weights: Weights) -> np.ndarray:
    return kernel.model_rows(*kernel.weight_codes(weights))


def _avr_vector_lines() -> list[list[str]]:
    """make -C firmware-avr avr-vectors: test/kernel_vectors.c in simavr and on the host; the
    target fails unless the two outputs are equal byte for byte. Returns the AVR's lines."""
    make("firmware-avr", "avr-vectors")
    text = (REPO / "firmware-avr/build/avr-test/kernel_vectors.avr.txt").read_text()
    lines = [line.split() for line in text.splitlines()]
    assert lines[-1] == ["E"], "the AVR program did not finish its output"
    return lines[:-1]


@pytest.mark.avr
def test_avr_build_of_the_kernel_is_the_host_c_and_the_numpy_twin():
    """The kernel compiled for the AVR (inline-asm multiplies, 16-bit int) run in simavr: its
    multiplies are the exact products, and its bearings, ranges, corrected angles and window
    sums (x, y of the asm block) are the host C's byte for byte (the make target) and the
    numpy twin's, on every vector."""
    from theodolite.bearing import correction

    lines = _avr_vector_lines()
    mul = [[int(v, 16) for v in line[1:5] + line[6:]] for line in lines if line[0] == "M"]
    assert len(mul) >= 2000
    for a, b, c, acc, p8, p16, pacc, floor8 in mul:
        a, acc = a - (a >> 15 << 16), acc - (acc >> 31 << 32)
        assert (p8, p16, pacc, floor8) == (
            (a * b) % 2**32,
            (a * c) % 2**32,
            (acc + a * c) % 2**32,
            (a * b >> 8) % 2**16,
        ), (a, b, c, acc)
    checked = 0
    sets = []
    for line in lines:
        if line[0] == "W":
            codes = [int(v, 16) / kernel.WEIGHT_SCALE for v in line[2:]]
            window = ("front", "rotating")[int(line[1])]
            weights = Weights(tuple(codes[:SENSORS]), tuple(codes[SENSORS:]), window)
        elif line[0] == "K":
            v = [int(x, 16) for x in line[1:]]
            signed8 = [x - 256 if x > 127 else x for x in v[10:]]
            corr = correction.Correction(
                tuple(v[1:10]), tuple(signed8[:9]), tuple(signed8[9:]), True, bool(v[0] & 2)
            )
            sets.append((weights, corr, []))
        elif line[0] == "V":
            sets[-1][2].append([int(x, 16) for x in line[1:10] + line[11:]])
    for weights, corr, rows in sets:
        r = np.array(rows)
        s, sat = r[:, :8], r[:, 8]
        angle, status, centre = kernel.bearing_batch_raw(s, weights)
        twin = correction.range_batch(s, sat, weights, corr)
        np.testing.assert_array_equal(r[:, 9], twin.angle.astype(np.uint16))
        np.testing.assert_array_equal(r[:, 10], status)
        np.testing.assert_array_equal(r[:, 11], centre)
        np.testing.assert_array_equal(r[:, 13], twin.range_01mm)
        np.testing.assert_array_equal(r[:, 14], twin.status)
        x, y = kernel.window_sums(model_rows(weights), s, r[:, 15])
        np.testing.assert_array_equal(r[:, 16], x % 2**32)
        np.testing.assert_array_equal(r[:, 17], y % 2**32)
        checked += len(r)
    assert checked >= 2000 and len({w.window for w, _, _ in sets}) == 2
