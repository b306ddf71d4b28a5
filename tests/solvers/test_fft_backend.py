"""The small-batch real FFTs of :mod:`pinnpce.solvers.fft` are bitwise numpy.fft's.

Each backend (scipy's pocketfft binding, numpy's pocketfft ufuncs, numpy.fft itself) is
checked on its own, so that an install whose binding computes anything else fails here
rather than shifting the discretized SMPC map's numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.solvers import fft

SHAPES = [(256,), (5, 256), (3, 5, 255), (7, 129), (2, 3, 4, 64), (1, 2)]
BACKENDS = ["scipy", "numpy_ufunc", "numpy_fft"]


@pytest.fixture(params=BACKENDS)
def backend(request, monkeypatch):
    """Only the named backend available to rfft_small / irfft_small."""
    if request.param == "scipy" and fft._scipy_pocketfft is None:
        pytest.skip("scipy has no pocketfft binding here")
    if request.param == "numpy_ufunc" and fft._numpy_pocketfft is None:
        pytest.skip("numpy has no pocketfft ufuncs here")
    if request.param != "scipy":
        monkeypatch.setattr(fft, "_scipy_pocketfft", None)
    if request.param == "numpy_fft":
        monkeypatch.setattr(fft, "_numpy_pocketfft", None)
    return request.param


@pytest.mark.parametrize("shape", SHAPES)
def test_small_transforms_are_bitwise_numpy_fft(backend, shape):
    rng = np.random.default_rng(len(shape) * 1000 + shape[-1])
    x = rng.standard_normal(shape)
    spectrum = np.fft.rfft(x, axis=-1)
    assert np.array_equal(fft.rfft_small(x), spectrum)
    assert np.array_equal(fft.irfft_small(spectrum, shape[-1]),
                          np.fft.irfft(spectrum, n=shape[-1], axis=-1))
    strided = rng.standard_normal(shape[::-1]).T  # not C-contiguous
    assert np.array_equal(fft.rfft_small(strided), np.fft.rfft(strided, axis=-1))
    spec_strided = np.fft.rfft(strided, axis=-1)[..., ::-1][..., ::-1]
    assert np.array_equal(fft.irfft_small(spec_strided, shape[-1]),
                          np.fft.irfft(spec_strided, n=shape[-1], axis=-1))


def test_round_trip_recovers_the_signal():
    x = np.random.default_rng(3).standard_normal((4, 96))
    np.testing.assert_allclose(fft.irfft_small(fft.rfft_small(x), 96), x, rtol=0, atol=1e-14)


def test_inputs_outside_the_fast_path_fall_back_to_numpy_fft():
    x32 = np.random.default_rng(4).standard_normal((2, 16)).astype(np.float32)
    assert np.array_equal(fft.rfft_small(x32), np.fft.rfft(x32, axis=-1))
    spectrum = np.fft.rfft(np.random.default_rng(5).standard_normal(16))
    # a spectrum truncated to fewer modes than n//2 + 1: numpy.fft zero-pads
    assert np.array_equal(fft.irfft_small(spectrum[:5], 16), np.fft.irfft(spectrum[:5], n=16))
    assert np.array_equal(fft.irfft_small(spectrum.astype(np.complex64), 16),
                          np.fft.irfft(spectrum.astype(np.complex64), n=16))


@pytest.mark.parametrize("n", [16, 255, 256])
def test_fixed_length_kernels_are_bitwise_numpy_fft(backend, n):
    rfft_n, irfft_n = fft.last_axis_kernels(n)
    x = np.random.default_rng(n).standard_normal((3, 5, n))
    spectrum = np.fft.rfft(x, axis=-1)
    assert np.array_equal(rfft_n(x), spectrum)
    assert np.array_equal(irfft_n(spectrum), np.fft.irfft(spectrum, n=n, axis=-1))


def test_fixed_length_kernels_refuse_a_length_below_one():
    with pytest.raises(ValueError, match="FFT length"):
        fft.last_axis_kernels(0)
