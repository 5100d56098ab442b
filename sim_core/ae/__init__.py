"""Acoustic-emission features (SPEC section 4; thesis ch. 6-7; EN 1330-9 hit terms).

One small pure function per feature, SI units (V, s, Hz, V^2 s), sample rate as ``fs=``;
dB_AE (re 1 uV) and Vallen eu (1e-14 V^2 s) only in names that say so.

- :mod:`~sim_core.ae.filters`: mean removal, zero-phase Butterworth band-/high-pass;
- :mod:`~sim_core.ae.statistics`: RMS (record, windows), energy, moments, extremes, ASL,
  SNR, electromagnetic-spike windows;
- :mod:`~sim_core.ae.spectrum`: ``nf``, amplitude spectrum, 50 kHz band energies;
- :mod:`~sim_core.ae.hits`: hits with HDT/HLT and their features (the plain definition);
- :mod:`~sim_core.ae.envelope`, :mod:`~sim_core.ae.position`: envelope, its peaks, nut
  position along the screw;
- :mod:`~sim_core.ae.features`: :func:`compute_features`, all of the above for one record
  in one fast call (one forward and one inverse FFT, numba passes in the private
  ``_passes`` and ``_kernels``), equal to the small functions within stated tolerances
  (``tests/sim_core/test_ae_kernels.py``, ``test_ae_passes.py``); its result
  :class:`AEFeatures` is in :mod:`~sim_core.ae.results`;
- :mod:`~sim_core.ae.batch`: :func:`features_batch`, many records on every core (threads),
  with ``progress(done, total)``; :func:`iter_features` as a generator;
- :mod:`~sim_core.ae.thesis_units`: the features in Table 7-3's conventions (MATLAB
  ``trapz(x.^2)`` energy without ``1/fs``, kurtosis not excess).
"""

from sim_core.ae.batch import (
    available_cores,
    compute_features_many,
    features_batch,
    iter_features,
)
from sim_core.ae.envelope import envelope, envelope_peaks
from sim_core.ae.features import compute_features, warm_up
from sim_core.ae.filters import (
    BAND_HZ,
    NYQUIST_FRACTION,
    ORDER,
    bandpass,
    butter_sos,
    effective_band,
    highpass,
    zero_phase_gain,
)
from sim_core.ae.hits import HDT_S, HLT_S, Hits, counts, detect_hits, empty_hits, hit_bounds
from sim_core.ae.position import (
    envelope_peak_positions,
    nut_position,
    nut_position_from_trace,
)
from sim_core.ae.results import UNITS, AEFeatures
from sim_core.ae.spectrum import (
    BAND_WIDTH_HZ,
    amplitude_spectrum,
    band_edges,
    band_energies,
    band_energies_from_rfft,
    fft_length,
)
from sim_core.ae.statistics import (
    EU_V2S,
    V_REF_DB_AE,
    amplitude_db,
    asl,
    em_spike_windows,
    energy,
    energy_eu,
    excess_kurtosis,
    max_rate_of_change,
    mean,
    peak_max,
    peak_min,
    peak_to_peak,
    remove_mean,
    rms,
    rms_windowed,
    signal_strength,
    skewness,
    snr,
    std,
    variance,
    window_samples,
)
from sim_core.ae.thesis_units import energy_to_thesis, kurtosis_to_thesis, to_table_7_3

__all__ = [
    "BAND_HZ",
    "BAND_WIDTH_HZ",
    "EU_V2S",
    "HDT_S",
    "HLT_S",
    "NYQUIST_FRACTION",
    "ORDER",
    "UNITS",
    "V_REF_DB_AE",
    "AEFeatures",
    "Hits",
    "amplitude_db",
    "amplitude_spectrum",
    "asl",
    "available_cores",
    "band_edges",
    "band_energies",
    "band_energies_from_rfft",
    "bandpass",
    "butter_sos",
    "compute_features",
    "compute_features_many",
    "counts",
    "detect_hits",
    "effective_band",
    "em_spike_windows",
    "empty_hits",
    "energy",
    "energy_eu",
    "energy_to_thesis",
    "envelope",
    "envelope_peak_positions",
    "envelope_peaks",
    "excess_kurtosis",
    "features_batch",
    "fft_length",
    "highpass",
    "hit_bounds",
    "iter_features",
    "kurtosis_to_thesis",
    "max_rate_of_change",
    "mean",
    "nut_position",
    "nut_position_from_trace",
    "peak_max",
    "peak_min",
    "peak_to_peak",
    "remove_mean",
    "rms",
    "rms_windowed",
    "signal_strength",
    "skewness",
    "snr",
    "std",
    "to_table_7_3",
    "variance",
    "warm_up",
    "window_samples",
    "zero_phase_gain",
]
