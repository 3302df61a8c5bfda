"""The firmware's bearing kernel on the host (ctypes): C checks, accuracy and the batch API."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make

pytestmark = pytest.mark.cfw


@pytest.fixture(scope="module")
def kernel():
    make("firmware-avr", "host-lib")
    from theodolite.bearing import kernel

    return kernel


@pytest.mark.parametrize("window", ["front", "rotating"])
def test_kernel_is_within_the_error_target_on_neighbour_vectors(kernel, window):
    result = kernel.accuracy(10_000, window, "scene", seed=3)
    assert result["valid"] > 9_000
    assert result["max_err_deg"] <= 0.02
    assert result["rms_err_deg"] <= 0.005


def test_a_single_sensor_reads_its_own_angle(kernel):
    from theodolite.bearing.weights import PSI_DEG, Weights

    s = np.zeros((8, 8), dtype=np.int64)
    for i in range(8):
        s[i, i] = 600
    deg, valid = kernel.bearing_batch(s, Weights.defaults(window="rotating"))
    assert valid.all()
    expected = [-180.0 if p == 180.0 else p for p in PSI_DEG]  # bam16 wraps 180 to -180
    np.testing.assert_array_equal(deg, expected)


def test_no_neighbour_rows_are_invalid_not_zero_degrees(kernel):
    from theodolite.bearing.weights import Weights

    s = np.array([[7] * 8, [0] * 8, [0, 0, 300, 0, 0, 0, 0, 0]])
    deg, valid = kernel.bearing_batch(s, Weights.defaults())
    assert valid.tolist() == [False, False, True]
    assert deg[2] == pytest.approx(90.0)


def test_lambda_moves_the_sensor_angle(kernel):
    from theodolite.bearing.weights import Weights

    w = Weights.defaults()
    moved = Weights(w.eta, (1.0, 1.0, 0.5, 1.0, 1.0, 1.0, 1.0, 1.0))  # IR3 at 45 deg
    deg, _ = kernel.bearing_batch(np.array([[0, 0, 500, 0, 0, 0, 0, 0]]), moved)
    assert deg[0] == pytest.approx(45.0, abs=0.01)


def test_quantize_gives_the_stored_q14_values(kernel):
    from theodolite.bearing.weights import Weights

    w = Weights((0.1,) * 8, (2.0, 0.0, 1.99999, 1.0, 0.5, 0.3333, 1.5, 1e-9))
    q = kernel.quantize(w)
    for v in q.eta + q.lam:
        assert v * 16384 == int(v * 16384)
    assert q.lam[0] == 2.0 and q.lam[1] == 0.0 and q.lam[7] == 0.0
    assert q.eta[0] == round(0.1 * 16384) / 16384
    assert kernel.quantize(q) == q


def test_batch_of_100k_rows_is_one_call(kernel):
    from theodolite.bearing.weights import Weights

    rng = np.random.default_rng(0)
    s = rng.integers(0, 1024, (100_000, 8))
    deg, valid = kernel.bearing_batch(s, Weights.defaults())
    assert deg.shape == valid.shape == (100_000,)
    assert deg.dtype == np.float64 and valid.dtype == bool
    assert np.all((deg >= -180) & (deg < 180))


def test_bad_intensities_are_refused(kernel):
    from theodolite.bearing.weights import Weights

    with pytest.raises(kernel.KernelError, match="shape"):
        kernel.bearing_batch(np.zeros((3, 5), dtype=int), Weights.defaults())
    with pytest.raises(kernel.KernelError, match="integer counts"):
        kernel.bearing_batch(np.full((1, 8), 0.5), Weights.defaults())
    with pytest.raises(kernel.KernelError, match=r"0\.\.4095"):
        kernel.bearing_batch(np.full((1, 8), 5000), Weights.defaults())
