"""FFT length, amplitude spectrum and 50 kHz band energies."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core import ae

FS = 1e6


@pytest.mark.parametrize(("n", "nf"), [(1, 1), (2, 2), (3, 2), (131072, 131072), (131071, 65536)])
def test_fft_length_is_largest_power_of_two(n: int, nf: int) -> None:
    assert ae.fft_length(n) == nf


def test_amplitude_spectrum_shows_sine_amplitude() -> None:
    nf = 4096
    k = 300  # on a bin: no leakage
    t = np.arange(nf + 100) / FS  # 100 extra samples: only the first nf are used
    freqs, amp = ae.amplitude_spectrum(0.02 * np.cos(2 * np.pi * k * FS / nf * t) + 0.5, fs=FS)
    assert freqs[1] == pytest.approx(FS / nf)
    assert amp[k] == pytest.approx(0.02, rel=1e-9)
    assert amp[0] == pytest.approx(0.5, rel=1e-9)


def test_band_of_a_tone() -> None:
    t = np.arange(8192) / FS
    bands = ae.band_energies(np.sin(2 * np.pi * 160e3 * t), fs=FS)
    assert ae.band_edges(FS).tolist() == [i * 50e3 for i in range(11)]
    assert int(np.argmax(bands)) == 3  # 150-200 kHz
    assert bands[3] / bands.sum() > 0.99


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 5000),
    fs=st.sampled_from([1e6, 1.25e6, 2e6, 5e6]),
    seed=st.integers(0, 1000),
)
def test_band_energies_sum_to_total_energy(n: int, fs: float, seed: int) -> None:
    x = np.random.default_rng(seed).standard_normal(n)
    nf = ae.fft_length(n)
    bands = ae.band_energies(x, fs=fs)
    assert bands.size == ae.band_edges(fs).size - 1
    assert bands.sum() == pytest.approx(ae.energy(x[:nf], fs=fs), rel=1e-9)
    assert (bands >= 0).all()
