"""AxisWatch's AE features in the conventions of the thesis's Table 7-3 (sec. 7.3, App. F).

The thesis's MATLAB code (Appendix F) computes, per record ``data``::

    Energy = trapz(data.^2);  rmss = rms(data);  kurt = kurtosis(data);

- ``trapz`` with no abscissa integrates over the sample *index* (spacing 1), so the energy is
  ``sum x_i^2 - (x_0^2 + x_(N-1)^2) / 2`` in V^2 "per sample", without the ``1 / fs`` of
  AxisWatch's ``energy`` (V^2 s, EN 1330-9). Converted: ``E_thesis = E fs``; the two end
  half-samples differ by ~1e-5 of a 131072-sample record (leave them out).
- MATLAB's ``kurtosis`` is the plain fourth standardised moment (3 for Gaussian noise, biased
  estimator by default); AxisWatch reports the *excess* kurtosis: ``kurt_thesis = kurt + 3``.
- ``rms`` and ``skewness`` (biased, MATLAB's default) are the same definitions.

Table 7-3 took 131072-sample records at 1 MHz (sec. 6.1.2: "1MHz", "131k"), so its energy at
10000 mm/min (1.6-1.8) is ``N RMS^2`` = 131072 x 0.004^2 = 2.1 to the table's rounding, and
1.8e-6 V^2 s in AxisWatch. Appendix F computes the features of the raw record (its Butterworth
high-pass is designed but not applied in the listing); AxisWatch's are of the band-passed
record, so compare with ``band_hz=(None, None)`` features or expect the pass band's share.
This module converts conventions only.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Sample rate of the thesis's records (sec. 6.1.2: "Sensor provides signals of 1Mhz"), Hz.
FS_THESIS_HZ = 1e6
#: Samples per record of the thesis (sec. 6.1.2: "Data length ... 131k"; 2^17).
N_THESIS = 131072


def energy_to_thesis(energy: float, *, fs: float) -> float:
    """Energy in the Table 7-3 convention, MATLAB ``trapz(x.^2)``: ``E fs``, V^2 (per sample).

    Parameters
    ----------
    energy
        AxisWatch energy ``sum x_i^2 / fs``, V^2 s.
    fs
        Sample rate of the record, Hz.

    Examples
    --------
    >>> round(energy_to_thesis(1.8e-6, fs=FS_THESIS_HZ), 3)
    1.8
    """
    if not fs > 0:
        raise ValueError(f"fs = {fs!r}: must be > 0 Hz")
    return energy * fs


def kurtosis_to_thesis(excess_kurtosis: float) -> float:
    """Kurtosis in the Table 7-3 convention (MATLAB ``kurtosis``): ``excess_kurtosis`` + 3, 1.

    >>> kurtosis_to_thesis(0.0)  # Gaussian noise
    3.0
    """
    return excess_kurtosis + 3.0


def to_table_7_3(features: Mapping[str, Any] | Any) -> dict[str, float]:
    """Energy, kurtosis, RMS and skewness of one record as Table 7-3 reports them.

    Parameters
    ----------
    features
        :class:`~sim_core.ae.AEFeatures` or a stored feature record (a mapping with ``fs``,
        ``energy`` in V^2 s, ``kurtosis`` excess, ``rms`` V, ``skewness``).

    Returns
    -------
    dict
        ``energy`` (V^2 per sample, ``trapz(x.^2)``), ``kurtosis`` (not excess), ``rms`` (V),
        ``skewness`` (1).
    """

    def get(name: str) -> Any:
        return features[name] if isinstance(features, Mapping) else getattr(features, name)

    return {
        "energy": energy_to_thesis(float(get("energy")), fs=float(get("fs"))),
        "kurtosis": kurtosis_to_thesis(float(get("kurtosis"))),
        "rms": float(get("rms")),
        "skewness": float(get("skewness")),
    }
