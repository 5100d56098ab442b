"""The fused passes of compute_features against the plain functions and scipy they stand for."""

import numpy as np
import pytest
import scipy.fft
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core import ae
from sim_core.ae import _fft, _kernels, _passes
from tests.sim_core.test_ae_kernels import record  # the same synthetic AE record

FS = 1e6
BACKENDS = ["scipy"] + (["fftw"] if _fft.pyfftw is not None else [])


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 7000),  # chunks of 2048, blocks of 64: whole and partial ones
    w=st.integers(1, 3000),
    dtype=st.sampled_from([np.float32, np.float64]),
)
def test_analytic_pass_equals_plain(seed: int, n: int, w: int, dtype: type) -> None:
    x: np.ndarray = (record(seed, n, 3) + 3e-3).astype(dtype)
    yh = np.roll(x, 1)
    z = (x + 1j * yh).astype(np.result_type(dtype, np.complex64))
    y: np.ndarray = np.full(n, np.nan, dtype=dtype)
    s1, s2, ab, s3, s4, rms_win, y_max, y_min, step, top, bottom, env = _passes.analytic_pass(
        z, y, w
    )
    np.testing.assert_array_equal(y, x)  # Re z, written out
    np.testing.assert_allclose(env, np.hypot(x, yh), rtol=1e-6 if dtype == np.float32 else 1e-14)
    x64 = x.astype(np.float64)
    # float64 sums of the samples: equal to rounding in the order of summation
    assert s1 == pytest.approx(np.sum(x64), rel=1e-9)
    assert s2 == pytest.approx(np.sum(x64**2), rel=1e-12)
    assert ab == pytest.approx(np.sum(np.abs(x64)), rel=1e-12)
    assert s3 == pytest.approx(np.sum(x64**3), rel=1e-9, abs=1e-12 * np.sum(np.abs(x64) ** 3))
    assert s4 == pytest.approx(np.sum(x64**4), rel=1e-12)
    np.testing.assert_allclose(rms_win, ae.rms_windowed(x, fs=FS, window_s=w / FS), rtol=1e-12)
    assert (y_max, y_min) == (ae.peak_max(x), ae.peak_min(x))  # exact: a sample each
    assert step * FS == pytest.approx(ae.max_rate_of_change(x, fs=FS), rel=1e-6, abs=0)
    pad = -n % _passes.BLOCK
    np.testing.assert_array_equal(
        top, np.concatenate([x64, np.full(pad, -np.inf)]).reshape(-1, 64).max(axis=1)
    )
    np.testing.assert_array_equal(
        bottom, np.concatenate([x64, np.full(pad, np.inf)]).reshape(-1, 64).min(axis=1)
    )
    # without z: the same over y as it is, and no envelope
    again = _passes.record_pass(y, w)
    assert again[:5] == (s1, s2, ab, s3, s4) and again[-1].size == 0


def test_extrema_follow_the_float_order_through_signs_and_zeros() -> None:
    big = float(np.finfo(np.float32).max)
    cases = [
        ([-0.0, 0.0, -1e-30, 1e-30, -3.5, 2.25, -big], 2.25, -big, big + 2.25),
        ([-1e-30, -0.0, -2e-30], 0.0, -2e-30, 2e-30),
        ([-5.0, -4.0, -6.0], -4.0, -6.0, 2.0),
        ([3.0], 3.0, 3.0, 0.0),  # one sample: no step
    ]
    for values, top, bottom, step in cases:
        for dtype in (np.float32, np.float64):
            x = np.array(values, np.float32).astype(dtype)
            out = _passes.record_pass(x, 4)
            assert (out[6], out[7]) == (float(x.max()), float(x.min()))
            assert (out[6], out[7]) == pytest.approx((top, bottom), rel=1e-6)
            assert out[8] == pytest.approx(step, rel=1e-6)
            np.testing.assert_array_equal(out[9], [x.max()])  # one block of 64
            np.testing.assert_array_equal(out[10], [x.min()])


def test_analytic_pass_rejects_mismatched_arrays() -> None:
    with pytest.raises(ValueError, match="equal"):
        _passes.analytic_pass(np.zeros(10, np.complex64), np.zeros(9, np.float32), 4)
    with pytest.raises(ValueError, match="contiguous"):
        _passes.record_pass(np.zeros(20)[::2], 4)


@pytest.mark.parametrize("nf", [4096, 1000])
def test_spectrum_pass_is_band_power_then_gain(nf: int) -> None:
    rng = np.random.default_rng(nf)
    spec = scipy.fft.rfft(rng.standard_normal(nf)).astype(np.complex128)
    gain = rng.uniform(0, 1, spec.size)
    for remove_mean in (True, False):
        bins = ae.spectrum.band_bins(FS, nf, spec.size, remove_mean=remove_mean)
        ref = _kernels.band_power_pass(spec, bins, nf)
        out = spec.copy()
        power = _passes.spectrum_pass(out, gain, bins, nf)
        np.testing.assert_allclose(power, ref, rtol=1e-13)
        np.testing.assert_array_equal(out, spec * gain)  # every bin, in or out of a band
    out = spec.copy()
    assert _passes.spectrum_pass(out, gain, np.zeros(0, np.int64), nf).size == 0
    np.testing.assert_array_equal(out, spec * gain)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n", [4096, 3001])
def test_one_inverse_gives_the_filtered_record_and_its_hilbert_transform(
    backend: str, n: int
) -> None:
    x = record(4, n, 3)
    gain = ae.zero_phase_gain(n, FS).copy()
    gain[0] = 0.0
    if n % 2 == 0:
        gain[-1] = 0.0
    y_ref = scipy.fft.irfft(scipy.fft.rfft(x) * gain, n=n)
    with _fft.use_backend(backend):
        plan = _fft.AnalyticFFT(n, np.float64)
        for _ in range(2):  # the second use finds the zero half still zero
            plan.samples[:] = x
            spec = plan.forward()
            spec *= 2.0 * gain / n
            z = plan.analytic()
            scale = np.max(np.abs(y_ref))
            np.testing.assert_allclose(z.real, y_ref, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(z, scipy.signal.hilbert(y_ref), rtol=0, atol=1e-12 * scale)


def test_compute_features_envelope_is_scipy_hilbert_of_its_filtered_record() -> None:
    x = record(8, 131072, 10)
    for dtype, tol in [(np.float64, 1e-12), (np.float32, 2e-6)]:
        f = ae.compute_features(x, FS, keep_filtered=True, work_dtype=dtype)
        assert f.filtered is not None and f.envelope is not None
        assert f.envelope.dtype == dtype and f.filtered.dtype == dtype
        ref = np.abs(scipy.signal.hilbert(f.filtered.astype(np.float64)))
        np.testing.assert_allclose(f.envelope, ref, rtol=0, atol=tol * ref.max())
