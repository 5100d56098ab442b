"""The numba passes and compute_features against the plain functions they stand for."""

import numpy as np
import pytest
import scipy.fft
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core import ae
from sim_core.ae import _kernels

FS = 1e6


def record(seed: int, n: int, n_bursts: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n) * 1e-3
    for at in rng.integers(0, n, n_bursts):
        m = min(n - at, int(rng.integers(20, 800)))
        t = np.arange(m)
        x[at : at + m] += (
            rng.uniform(5e-3, 0.1)
            * np.exp(-t / rng.uniform(20, 200))
            * np.sin(2 * np.pi * rng.uniform(0.05, 0.4) * t)
        )
    return x


def block_extrema(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest and smallest sample of each 64-sample block (the last one may be short)."""
    pad = -x.size % 64
    hi = np.concatenate([x, np.full(pad, -np.inf, x.dtype)]).reshape(-1, 64).max(axis=1)
    lo = np.concatenate([x, np.full(pad, np.inf, x.dtype)]).reshape(-1, 64).min(axis=1)
    return hi, lo


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 6000),
    n_bursts=st.integers(0, 6),
    thr=st.sampled_from([2e-3, 4e-3, 1e-2]),
    hdt=st.integers(1, 300),
    hlt=st.integers(0, 300),
)
def test_hits_kernel_equals_plain(
    seed: int, n: int, n_bursts: int, thr: float, hdt: int, hlt: int
) -> None:
    x = record(seed, n, n_bursts)
    plain = ae.detect_hits(x, fs=FS, threshold=thr, hdt_s=hdt / FS, hlt_s=hlt / FS)
    top, bottom = block_extrema(x)
    for kernel, blocks in [
        (_kernels.hits_pass, ()),
        (_kernels.hits_pass.py_func, ()),
        (_kernels.hits_pass, (top, bottom)),  # quiet blocks passed over unread
        (_kernels.hits_pass.py_func, (top, bottom)),
    ]:
        start, stop, peak, cnt, cnt_pk, sq, ab = kernel(x, thr, hdt, hlt, *blocks)
        np.testing.assert_array_equal(start, plain.start)
        np.testing.assert_array_equal(stop, plain.stop)
        np.testing.assert_array_equal(peak, plain.peak)
        np.testing.assert_array_equal(cnt, plain.counts)
        np.testing.assert_array_equal(cnt_pk, plain.counts_to_peak)
        np.testing.assert_allclose(sq / FS, plain.energy, rtol=1e-12)
        np.testing.assert_allclose(ab / FS, plain.signal_strength, rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 6000), hdt=st.integers(1, 300))
def test_hits_kernel_on_float32_equals_plain(seed: int, n: int, hdt: int) -> None:
    # float32 samples take the block scan's own-precision comparison
    x = record(seed, n, 4).astype(np.float32)
    plain = ae.detect_hits(x.astype(np.float64), fs=FS, threshold=4e-3, hdt_s=hdt / FS, hlt_s=0)
    for blocks in [(), block_extrema(x)]:
        start, stop, peak, cnt, _, sq, ab = _kernels.hits_pass(x, 4e-3, hdt, 0, *blocks)
        np.testing.assert_array_equal(start, plain.start)
        np.testing.assert_array_equal(stop, plain.stop)
        np.testing.assert_array_equal(peak, plain.peak)
        np.testing.assert_array_equal(cnt, plain.counts)
        # float32 samples, float64 sums: the same to summation order
        np.testing.assert_allclose(sq / FS, plain.energy, rtol=1e-12)
        np.testing.assert_allclose(ab / FS, plain.signal_strength, rtol=1e-12)


def test_block_scan_never_skips_a_sample_at_the_threshold() -> None:
    # float32(0.1) lies above 0.1: a threshold rounded to float32 as is would be above it
    x = np.zeros(4096, dtype=np.float32)
    x[1000] = 0.1
    assert np.float64(np.float32(0.1)) > 0.1
    assert _kernels.hits_pass(x, 0.1, 10, 0)[0].tolist() == [1000]
    assert _kernels.hits_pass(x, float(np.float32(0.1)) * (1 + 1e-12), 10, 0)[0].size == 0
    assert _kernels.quiet_until(x, 0, 0.1) == 960  # the 64-sample block holding it
    assert _kernels.quiet_until(x, 1024, 0.1) == 4096
    top, bottom = block_extrema(x)
    assert _kernels.hits_pass(x, 0.1, 10, 0, top, bottom)[0].tolist() == [1000]
    assert _kernels.quiet_blocks_until(top, bottom, 0, 0.1, x.size) == 960
    assert _kernels.quiet_blocks_until(top, bottom, 990, 0.1, x.size) == 990
    assert _kernels.quiet_blocks_until(top, bottom, 1024, 0.1, x.size) == 4096
    x[1000] = -0.1  # negative crossings count as well
    assert _kernels.hits_pass(x, 0.1, 10, 0, *block_extrema(x))[0].tolist() == [1000]


@pytest.mark.parametrize("n", [131072, 50_000])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_compute_features_equals_the_small_functions(n: int, dtype: type) -> None:
    x = (record(3, n, 8) + 2e-3).astype(dtype)
    thr = 5e-3
    f = ae.compute_features(x, FS, threshold=thr, keep_filtered=True, work_dtype=dtype)
    y = ae.bandpass(x.astype(np.float64), fs=FS, method="fft")
    # float32 FFTs carry ~1e-7 relative rounding; float64 ~1e-15
    rtol = 1e-5 if dtype == np.float32 else 1e-9
    scale = float(np.max(np.abs(y)))
    assert f.filtered is not None and f.envelope is not None
    np.testing.assert_allclose(f.filtered, y, rtol=0, atol=rtol * scale)
    n_fft = scipy.fft.next_fast_len(n, real=True)
    env_ref = ae.envelope(np.concatenate([y, np.zeros(n_fft - n)]))[:n]
    np.testing.assert_allclose(f.envelope, env_ref, rtol=0, atol=rtol * scale)
    assert f.band_hz == (50e3, 450e3)
    assert f.offset == pytest.approx(ae.mean(x), rel=1e-6)
    for name, ref in [
        ("rms", ae.rms(y)),
        ("energy", ae.energy(y, fs=FS)),
        ("energy_eu", ae.energy_eu(y, fs=FS)),
        ("max", ae.peak_max(y)),
        ("min", ae.peak_min(y)),
        ("p2p", ae.peak_to_peak(y)),
        ("variance", ae.variance(y)),
        ("std", ae.std(y)),
        ("skewness", ae.skewness(y)),
        ("kurtosis", ae.excess_kurtosis(y)),
        ("max_rate", ae.max_rate_of_change(y, fs=FS)),
        ("signal_strength", ae.signal_strength(y, fs=FS)),
        ("asl", ae.asl(y)),
    ]:
        assert getattr(f, name) == pytest.approx(ref, rel=100 * rtol), name
    assert abs(f.mean) < 1e-6 * scale
    np.testing.assert_allclose(f.rms_windows, ae.rms_windowed(y, fs=FS), rtol=100 * rtol)
    x0 = x.astype(np.float64)
    bands = ae.band_energies(ae.remove_mean(x0[: ae.fft_length(n)]), fs=FS)
    np.testing.assert_allclose(f.band_energies, bands, rtol=100 * rtol)
    plain = ae.detect_hits(f.filtered, fs=FS, threshold=thr)
    assert f.hits.start.size > 0
    np.testing.assert_array_equal(f.hits.start, plain.start)
    np.testing.assert_array_equal(f.hits.counts, plain.counts)
    np.testing.assert_allclose(f.hits.energy, plain.energy, rtol=1e-6)  # summation order
    assert f.hits.as_rows()[0].keys() >= {"arrival_s", "amplitude_db", "energy_eu"}
    assert set(f.scalars()) <= set(ae.UNITS) | {"n_samples"}


def test_compute_features_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="1-D"):
        ae.compute_features(np.zeros((2, 2)), FS)
    with pytest.raises(ValueError, match="threshold"):
        ae.compute_features(np.ones(100), FS, threshold=-1.0)
    with pytest.raises(ValueError, match="NaN or inf"):
        ae.compute_features(np.array([0.0, 1.0, np.nan, 2.0] * 100), FS)
    with pytest.raises(ValueError, match="work_dtype"):
        ae.compute_features(np.ones(100), FS, work_dtype=np.int16)


@pytest.mark.parametrize(("n", "step"), [(131072, 8), (131072, 2), (50_000, 4), (50_001, 3)])
def test_folded_envelope_is_the_full_envelope_subsampled(n: int, step: int) -> None:
    x = record(9, n, 6)
    full = ae.compute_features(x, FS, work_dtype=np.float64)
    sub = ae.compute_features(x, FS, envelope_step=step, work_dtype=np.float64)
    assert full.envelope is not None and sub.envelope is not None
    assert sub.envelope_step == step and full.envelope_step == 1
    assert sub.envelope.size == -(-n // step)
    scale = float(full.envelope.max())
    if n == 131072:  # same transform length: the same analytic signal, sampled
        np.testing.assert_allclose(sub.envelope, full.envelope[::step], rtol=0, atol=1e-9 * scale)
    else:  # zero-padded to different lengths: the circular ends differ, the interior agrees
        core = slice(2000 // step, -2000 // step)
        np.testing.assert_allclose(
            sub.envelope[core], full.envelope[::step][core], rtol=0, atol=1e-3 * scale
        )
    assert sub.rms == pytest.approx(full.rms, rel=1e-6)  # n_fft may differ: circular ends
    with pytest.raises(ValueError, match="envelope_step"):
        ae.compute_features(x, FS, envelope_step=0)


def test_compute_features_counts_em_spike_windows() -> None:
    x = np.random.default_rng(2).standard_normal(20_000) * 1e-3
    assert ae.compute_features(x, FS).em_spike_windows is None
    assert ae.compute_features(x, FS, spike_kurtosis_limit=20.0).em_spike_windows == 0
    x[7500] = 0.3  # one sample: a broadband spike, still extreme after the band-pass
    assert ae.compute_features(x, FS, spike_kurtosis_limit=20.0).em_spike_windows == 1


def test_threshold_from_noise_is_the_quietest_window_times_the_factor() -> None:
    x = record(11, 60_000, 5)
    f = ae.compute_features(x, FS, window_s=5e-3, threshold_from_noise=5.0, keep_filtered=True)
    assert f.threshold == pytest.approx(5.0 * float(np.min(f.rms_windows)), rel=1e-12)
    same = ae.compute_features(x, FS, window_s=5e-3, threshold=f.threshold)
    np.testing.assert_array_equal(f.hits.start, same.hits.start)
    assert f.hits.start.size > 0
    # an explicit threshold wins; a silent record gets none (no floor to scale)
    assert ae.compute_features(x, FS, threshold=0.05, threshold_from_noise=5.0).threshold == 0.05
    assert ae.compute_features(np.zeros(4096), FS, threshold_from_noise=5.0).threshold is None
