"""Zero-phase Butterworth filters and the envelope against scipy.signal."""

import numpy as np
import pytest
import scipy.signal

from sim_core import ae

FS = 1e6


@pytest.fixture
def x() -> np.ndarray:
    rng = np.random.default_rng(11)
    return rng.standard_normal(32768) * 1e-3 + 0.01


def test_sos_is_scipy_butterworth() -> None:
    sos = ae.butter_sos(5e6)
    ref = scipy.signal.butter(6, [50e3, 500e3], btype="bandpass", fs=5e6, output="sos")
    np.testing.assert_array_equal(sos, ref)
    hp = ae.butter_sos(FS, 50e3, None)
    np.testing.assert_array_equal(hp, scipy.signal.butter(6, 50e3, "highpass", fs=FS, output="sos"))


def test_upper_edge_is_clamped_below_nyquist() -> None:
    assert ae.effective_band(1e6) == (50e3, 450e3)
    assert ae.effective_band(5e6) == (50e3, 500e3)
    with pytest.raises(ValueError, match="not below the upper edge"):
        ae.effective_band(100e3, 50e3, 500e3)
    with pytest.raises(ValueError, match="fs must be > 0"):
        ae.effective_band(0.0)


def test_bandpass_is_sosfiltfilt(x: np.ndarray) -> None:
    ref = scipy.signal.sosfiltfilt(
        scipy.signal.butter(6, [50e3, 450e3], "bandpass", fs=FS, output="sos"), x
    )
    np.testing.assert_allclose(ae.bandpass(x, fs=FS), ref, rtol=0, atol=1e-15)
    hp = scipy.signal.sosfiltfilt(scipy.signal.butter(6, 50e3, "highpass", fs=FS, output="sos"), x)
    np.testing.assert_allclose(ae.highpass(x, fs=FS), hp, rtol=0, atol=1e-15)


def test_fft_method_matches_sosfiltfilt_away_from_the_ends(x: np.ndarray) -> None:
    y_ref = ae.bandpass(x, fs=FS)
    y_fft = ae.bandpass(x, fs=FS, method="fft")
    # same |H|^2, same zero phase; only the edge treatment differs (odd padding vs circular).
    # The 50 kHz high-pass rings for ~20 periods (400 us); 1000 samples keep clear of it.
    core = slice(1000, -1000)
    scale = np.std(y_ref)
    np.testing.assert_allclose(y_fft[core], y_ref[core], rtol=0, atol=1e-6 * scale)
    assert y_fft.dtype == x.dtype
    assert ae.bandpass(x.astype(np.float32), fs=FS, method="fft").dtype == np.float32


def test_zero_phase_gain_is_squared_magnitude() -> None:
    g = ae.zero_phase_gain(1024, FS)
    f = np.fft.rfftfreq(1024, 1 / FS)
    assert g[np.argmin(abs(f - 50e3))] == pytest.approx(0.5, abs=0.02)  # -3 dB per pass
    assert g[np.argmin(abs(f - 200e3))] == pytest.approx(1.0, abs=1e-3)
    assert g[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("fs", "lo", "hi", "n"),
    [
        (1e6, 50e3, 500e3, 131072),  # the default band, upper edge clamped to 450 kHz
        (1e6, 50e3, None, 4096),
        (1e6, None, 300e3, 5001),
        (1e7, 50e3, 500e3, 100_001),
        (2e6, 100e3, 900e3, 65536),
    ],
)
@pytest.mark.parametrize("order", [2, 6])
def test_closed_form_gain_equals_sosfreqz_of_the_sections(
    fs: float, lo: float | None, hi: float | None, n: int, order: int
) -> None:
    g = ae.zero_phase_gain(n, fs, lo, hi, order)
    freqs = np.fft.rfftfreq(n, 1 / fs)
    _, h = scipy.signal.sosfreqz(ae.butter_sos(fs, lo, hi, order), worN=freqs, fs=fs)
    np.testing.assert_allclose(g, np.abs(h) ** 2, rtol=0, atol=1e-11)


def test_envelope_of_am_tone_is_its_modulation() -> None:
    t = np.arange(20000) / FS
    mod = 1.0 + 0.5 * np.sin(2 * np.pi * 1e3 * t)
    env = ae.envelope(mod * np.sin(2 * np.pi * 200e3 * t))
    np.testing.assert_allclose(env[500:-500], mod[500:-500], atol=1e-3)
    np.testing.assert_allclose(env, np.abs(scipy.signal.hilbert(mod * np.sin(2e5 * 2 * np.pi * t))))


def test_envelope_peaks_and_nut_position() -> None:
    fs = 100e3
    env = np.full(100_000, 0.01)
    env[[20_000, 50_000]] = [0.2, 0.3]  # at 0.2 s and 0.5 s
    t, v = ae.envelope_peaks(env, fs=fs)
    assert t.tolist() == [0.2, 0.5]
    assert v.tolist() == [0.2, 0.3]
    # 10000 mm/min = 1/6 m/s, Y- from 0.9 m
    x_m = ae.nut_position(t, x_start_m=0.9, direction=-1, feed_m_s=10000 / 60000)
    np.testing.assert_allclose(x_m, [0.9 - 0.2 / 6, 0.9 - 0.5 / 6])
    x_tr = ae.nut_position_from_trace(t, t_trace_s=[0.0, 1.0], x_trace_m=[0.0, 0.5])
    np.testing.assert_allclose(x_tr, [0.1, 0.25])
    with pytest.raises(ValueError, match="outside the position trace"):
        ae.nut_position_from_trace([2.0], t_trace_s=[0.0, 1.0], x_trace_m=[0.0, 0.5])
    with pytest.raises(ValueError, match="direction"):
        ae.nut_position(t, x_start_m=0.0, direction=0, feed_m_s=1.0)


def test_envelope_peak_positions_use_the_envelope_step() -> None:
    fs = 1e6
    env = np.full(10_000, 0.01)
    env[2500] = 0.5  # envelope_step 8: sample 20000 of the record, t = 20 ms
    t, x_m, v = ae.envelope_peak_positions(
        env, fs=fs, envelope_step=8, x_start_m=0.1, direction=1, feed_m_s=0.5
    )
    assert t.tolist() == [0.02] and v.tolist() == [0.5]
    np.testing.assert_allclose(x_m, [0.1 + 0.5 * 0.02])
