"""AE record statistics against numpy/scipy/vallenae, plus property tests."""

import numpy as np
import pytest
import scipy.stats
import vallenae.features as vf
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core import ae

FS = 1e6


@pytest.fixture
def x() -> np.ndarray:
    rng = np.random.default_rng(7)
    sig = rng.standard_normal(20_000) * 2e-3 + 1e-3
    sig[5000:5100] += 0.05 * np.sin(np.arange(100) * 0.7)
    return sig


def test_moments_match_numpy_and_scipy(x: np.ndarray) -> None:
    assert ae.mean(x) == pytest.approx(np.mean(x), rel=1e-12)
    assert ae.variance(x) == pytest.approx(np.var(x), rel=1e-12)
    assert ae.std(x) == pytest.approx(np.std(x), rel=1e-12)
    assert ae.skewness(x) == pytest.approx(scipy.stats.skew(x), rel=1e-9)
    assert ae.excess_kurtosis(x) == pytest.approx(scipy.stats.kurtosis(x), rel=1e-9)
    assert ae.peak_max(x) == np.max(x)
    assert ae.peak_min(x) == np.min(x)
    assert ae.peak_to_peak(x) == pytest.approx(np.ptp(x), rel=1e-15)
    assert ae.max_rate_of_change(x, fs=FS) == pytest.approx(np.max(np.abs(np.diff(x))) * FS)
    assert np.mean(ae.remove_mean(x)) == pytest.approx(0.0, abs=1e-15)


def test_rms_energy_signal_strength_match_vallenae(x: np.ndarray) -> None:
    assert ae.rms(x) == pytest.approx(vf.rms(x), rel=1e-12)
    # vallenae reports energy in eu = 1e-14 V^2 s and signal strength in nVs
    assert ae.energy_eu(x, fs=FS) == pytest.approx(vf.energy(x, FS), rel=1e-12)
    assert ae.energy(x, fs=FS) == pytest.approx(vf.energy(x, FS) * 1e-14, rel=1e-12)
    assert ae.signal_strength(x, fs=FS) == pytest.approx(vf.signal_strength(x, FS) * 1e-9)
    assert ae.amplitude_db(0.0316) == pytest.approx(vf.amplitude_to_db(0.0316), rel=1e-12)


def test_rms_windowed_is_eq_7_1_per_window(x: np.ndarray) -> None:
    out = ae.rms_windowed(x, fs=FS, window_s=1e-3)
    assert out.shape == (20,)
    np.testing.assert_allclose(out, np.sqrt(np.mean(x.reshape(20, 1000) ** 2, axis=1)))
    # a short last window of >= half a window is kept, a shorter one dropped
    assert ae.rms_windowed(x[:1500], fs=FS, window_s=1e-3).size == 2
    assert ae.rms_windowed(x[:1499], fs=FS, window_s=1e-3).size == 1


def test_asl_snr_and_em_spikes() -> None:
    rng = np.random.default_rng(3)
    noise = rng.standard_normal(10_000) * 1e-3
    assert ae.asl(np.full(10, 1e-3)) == pytest.approx(60.0)
    assert ae.snr(3 * noise, noise) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="zero RMS"):
        ae.snr(noise, np.zeros(10))
    spiky = noise.copy()
    spiky[4500] = 0.2  # one sample, 200 sigma: an electromagnetic spike
    flags = ae.em_spike_windows(spiky, fs=FS, window_s=1e-3)
    assert flags.tolist() == [i == 4 for i in range(10)]
    assert not ae.em_spike_windows(noise, fs=FS).any()


@settings(max_examples=40, deadline=None)
@given(
    amp=st.floats(1e-4, 10.0),
    f_hz=st.sampled_from([10e3, 50e3, 125e3, 250e3]),
    periods=st.integers(1, 50),
)
def test_rms_of_sine_is_amplitude_over_sqrt2(amp: float, f_hz: float, periods: int) -> None:
    n = round(periods * FS / f_hz)
    t = np.arange(n) / FS
    assert ae.rms(amp * np.sin(2 * np.pi * f_hz * t)) == pytest.approx(amp / np.sqrt(2), rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(scale=st.floats(1e-3, 1e3), repeat=st.integers(1, 5))
def test_energy_scales_with_amplitude_squared_and_duration(scale: float, repeat: int) -> None:
    base = np.sin(np.linspace(0, 20 * np.pi, 1000, endpoint=False)) * 1e-2
    e0 = ae.energy(base, fs=FS)
    assert ae.energy(scale * base, fs=FS) == pytest.approx(scale**2 * e0, rel=1e-9)
    assert ae.energy(np.tile(base, repeat), fs=FS) == pytest.approx(repeat * e0, rel=1e-9)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), sigma=st.floats(1e-6, 1.0))
def test_kurtosis_of_gaussian_noise_is_near_zero(seed: int, sigma: float) -> None:
    n = 100_000
    x = np.random.default_rng(seed).standard_normal(n) * sigma
    # the standard error of the sample excess kurtosis is sqrt(24 / n) = 0.015; 5 of them
    assert abs(ae.excess_kurtosis(x)) < 5 * np.sqrt(24 / n)
    assert abs(ae.skewness(x)) < 5 * np.sqrt(6 / n)
