"""Table 7-3's conventions from AxisWatch's features: MATLAB trapz(x.^2) energy, kurtosis + 3."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, stats

from sim_core.ae import compute_features
from sim_core.ae.thesis_units import (
    FS_THESIS_HZ,
    N_THESIS,
    energy_to_thesis,
    kurtosis_to_thesis,
    to_table_7_3,
)

FEEDS = (10000, 20000, 30000, 40000, 50000)
# Table 7-3 (averaged, gantry): (energy, kurtosis, RMS) per feed, 10000 ... 50000 mm/min
TABLE_7_3 = {
    "slave Y-": (
        (1.793, 5.063, 17.086, 30.016, 54.214),
        (3.158, 5.243, 7.138, 6.921, 5.745),
        (0.004, 0.006, 0.011, 0.014, 0.019),
    ),
    "slave Y+": (
        (1.792, 6.273, 26.768, 57.742, 91.619),
        (3.342, 5.230, 9.710, 7.709, 6.759),
        (0.004, 0.007, 0.014, 0.020, 0.024),
    ),
    "master Y-": (
        (1.747, 5.542, 20.820, 57.507, 82.399),
        (3.014, 7.970, 9.946, 12.407, 6.866),
        (0.004, 0.007, 0.012, 0.020, 0.028),
    ),
    "master Y+": (
        (1.598, 14.341, 68.899, 122.860, 168.48),
        (3.136, 16.729, 10.189, 8.799, 9.542),
        (0.004, 0.0107, 0.022, 0.0286, 0.031),
    ),
}
RAW = (None, None)  # Appendix F takes the features of the unfiltered record


def test_gaussian_captures_at_the_table_rms_give_the_table_energy_and_kurtosis() -> None:
    """A 131072-sample, 1 MHz record at each cell's RMS: its AxisWatch energy (V^2 s) turned
    into trapz(x.^2) lands within 1.5x of Table 7-3 in all 20 cells (the table rounds RMS to
    3 decimals: 0.004 +- 12 %); unconverted it is a million times off. Gaussian noise has
    kurtosis 3 in the thesis's convention: the 10000 mm/min column (3.01-3.34) is that, to 0.4."""
    rng = np.random.default_rng(73)
    for series, (energy, kurt, rms) in TABLE_7_3.items():
        for feed, e_tab, k_tab, r in zip(FEEDS, energy, kurt, rms, strict=True):
            x = rng.normal(0.0, r, N_THESIS)
            f = compute_features(x, FS_THESIS_HZ, band_hz=RAW, keep_envelope=False)
            thesis = to_table_7_3(f)
            assert 1 / 1.5 < thesis["energy"] / e_tab < 1.5, (series, feed, thesis)
            assert f.energy / e_tab < 1e-5  # V^2 s is not the table's unit
            assert thesis["kurtosis"] == pytest.approx(3.0, abs=0.05)
            assert abs(f.kurtosis) < 0.05  # AxisWatch: excess
            if feed == 10000:
                assert abs(thesis["kurtosis"] - k_tab) < 0.4, (series, k_tab)


def test_conversion_equals_matlab_trapz_and_pearson_kurtosis() -> None:
    """Against independent references: scipy's trapezoid with unit spacing (MATLAB trapz)
    and scipy's Pearson kurtosis (MATLAB kurtosis, biased), on an impulsive record whose
    kurtosis is in Table 7-3's upper range (AE bursts on noise)."""
    rng = np.random.default_rng(5)
    x = rng.normal(0.0, 0.004, N_THESIS)
    for start in rng.integers(0, N_THESIS - 400, 12):
        t = np.arange(400)
        x[start : start + 400] += 0.04 * np.exp(-t / 60.0) * np.sin(2 * np.pi * 0.15 * t)
    f = compute_features(x, FS_THESIS_HZ, band_hz=RAW, keep_envelope=False, work_dtype=np.float64)
    y = x - x.mean()  # AxisWatch removes the mean (its gain has no 0 Hz); so does the reference
    assert energy_to_thesis(f.energy, fs=f.fs) == pytest.approx(integrate.trapezoid(y**2), rel=1e-4)
    k_ref = stats.kurtosis(y, fisher=False, bias=True)
    assert kurtosis_to_thesis(f.kurtosis) == pytest.approx(k_ref, rel=1e-4)
    assert 5.0 < k_ref < 17.0  # the range of Table 7-3's higher feeds
    stored = {"fs": f.fs, "energy": f.energy, "kurtosis": f.kurtosis, "rms": f.rms, "skewness": 0.0}
    assert to_table_7_3(stored)["energy"] == pytest.approx(energy_to_thesis(f.energy, fs=f.fs))
    with pytest.raises(ValueError, match="fs"):
        energy_to_thesis(1.0, fs=0.0)
