"""Sensor and coupling health: a Bayesian estimate that the AE reading is faulty (eq. 6-11/6-12).

The pencil-lead-break (Hsu-Nielsen) checks of one mounting, the record's SNR (eq. 6-8) and its
electromagnetic spikes (sec. 6.4.1.5) update the probability that the sensor or its coupling
is faulty; alarms raised while that probability is high are flagged doubtful. Split from
:mod:`sim_core.health` (issue 16), which keeps the AE load factor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from scipy import stats

from ._fields import param, positive, require


@dataclass(frozen=True)
class PLBCheck:
    """One pencil-lead-break (Hsu-Nielsen) check on the nut housing (SPEC sec. 4).

    ``amplitude`` peak amplitude of the burst, V; ``duration`` burst duration, s.
    """

    amplitude: float = param("V", "peak amplitude of the burst")
    duration: float = param("s", "burst duration over the hit threshold")

    def __post_init__(self) -> None:
        positive(self, "amplitude", "duration")


@dataclass(frozen=True)
class SensorHealthConfig:
    """Priors and likelihood models of the sensor-health estimate (all chosen, see fields).

    Two states, sound (S) and faulty sensor or coupling (F); observations are conditionally
    independent given the state (a two-state dynamic Bayesian network, the thesis's Fig. 6-14
    reduced to its observation nodes). PLB amplitude and duration enter as log ratios to the
    first check after mounting: normal on the log scale, centred on 0 when sound and on a loss
    when faulty. SNR: lognormal per state. EM spikes: Poisson counts per state.
    """

    prior: float = param("1", "P(F) right after mounting; chosen 0.05 (1 in 20 bad mounts)", 0.05)
    hazard: float = param("1", "P(S -> F) between checks; chosen 0.01 (couplant ageing)", 0.01)
    # sound: Table 6-5 temperature 8.1 % and couplant 1.6 %, plus ~8 % lead-break repeatability
    # (chosen): rss = 0.115 -> 0.12
    sigma_amplitude_ok: float = param("1", "ln-scale spread of A/A_0, sound", 0.12)
    # faulty: chosen -6 dB (half amplitude), wide: a 3 dB drop is the usual re-check trigger
    amplitude_ratio_faulty: float = param("1", "median A/A_0, faulty", 0.5)
    sigma_amplitude_faulty: float = param("1", "ln-scale spread of A/A_0, faulty", 0.5)
    sigma_duration_ok: float = param("1", "ln-scale spread of D/D_0, sound (chosen)", 0.15)
    duration_ratio_faulty: float = param("1", "median D/D_0, faulty (chosen)", 0.6)
    sigma_duration_faulty: float = param("1", "ln-scale spread of D/D_0, faulty", 0.5)
    # SNR (eq. 6-8, RMS ratio): chosen 10 (20 dB) sound vs 2 (6 dB) faulty; the thesis reports
    # envelope peaks well above a ~100 mV noise baseline at 10000-30000 mm/min (sec. 7.3)
    snr_ok: float = param("1", "median SNR, sound", 10.0)
    snr_faulty: float = param("1", "median SNR, faulty", 2.0)
    sigma_snr: float = param("1", "ln-scale spread of SNR, both states", 0.5)
    # EM spikes (sec. 6.4.1.5) per second of record: chosen 1/s sound, 20/s with a loose cable
    spike_rate_ok: float = param("1/s", "EM spike rate, sound", 1.0)
    spike_rate_faulty: float = param("1/s", "EM spike rate, faulty", 20.0)
    doubtful: float = param("1", "P(F) above which alarms are flagged doubtful; chosen", 0.2)

    def __post_init__(self) -> None:
        positive(self, *(n for n in self.__dataclass_fields__ if n not in ("prior", "hazard")))
        for name in ("prior", "hazard", "doubtful"):
            v = getattr(self, name)
            require(0.0 <= v < 1.0, self, name, "in [0, 1)")
        require(self.prior > 0.0, self, "prior", "> 0")


def _log_normal_llr(x: float, mu_f: float, s_f: float, mu_ok: float, s_ok: float) -> float:
    """``ln N(x; mu_f, s_f) - ln N(x; mu_ok, s_ok)`` (log-likelihood ratio, F vs S)."""
    return float(stats.norm.logpdf(x, mu_f, s_f) - stats.norm.logpdf(x, mu_ok, s_ok))


def plb_log_likelihood_ratio(
    check: PLBCheck, reference: PLBCheck, cfg: SensorHealthConfig | None = None
) -> float:
    """``ln [P(check | F) / P(check | S)]`` from amplitude and duration vs the reference, 1."""
    c = SensorHealthConfig() if cfg is None else cfg
    la = math.log(check.amplitude / reference.amplitude)
    ld = math.log(check.duration / reference.duration)
    return _log_normal_llr(
        la, math.log(c.amplitude_ratio_faulty), c.sigma_amplitude_faulty, 0.0, c.sigma_amplitude_ok
    ) + _log_normal_llr(
        ld, math.log(c.duration_ratio_faulty), c.sigma_duration_faulty, 0.0, c.sigma_duration_ok
    )


def snr_log_likelihood_ratio(snr: float, cfg: SensorHealthConfig | None = None) -> float:
    """Log-likelihood ratio F vs S of a record's SNR (RMS ratio, eq. 6-8, > 0), 1."""
    c = SensorHealthConfig() if cfg is None else cfg
    if not snr > 0:
        raise ValueError(f"snr = {snr!r}: must be > 0 (an RMS ratio, not dB)")
    x = math.log(snr)
    return _log_normal_llr(x, math.log(c.snr_faulty), c.sigma_snr, math.log(c.snr_ok), c.sigma_snr)


def spike_log_likelihood_ratio(
    n_spikes: int, duration_s: float, cfg: SensorHealthConfig | None = None
) -> float:
    """Poisson log-likelihood ratio F vs S of ``n_spikes`` EM spikes in ``duration_s`` s, 1.

    ``n ln(lambda_F / lambda_S) - (lambda_F - lambda_S) T``.
    """
    c = SensorHealthConfig() if cfg is None else cfg
    if n_spikes < 0 or not duration_s > 0:
        raise ValueError("need n_spikes >= 0 and duration_s > 0")
    lf, lo = c.spike_rate_faulty, c.spike_rate_ok
    return n_spikes * math.log(lf / lo) - (lf - lo) * duration_s


def bayes_update(p: float, llr: float) -> float:
    """Posterior ``P(F | B)`` from prior ``p`` and ``ln [P(B|F)/P(B|S)]`` (eq. 6-11, 6-12).

    Eq. 6-12 with the two states as the whole parameter space: the integral in the
    denominator is the sum ``P(B|F) p + P(B|S) (1 - p)``; computed in log-odds for range.
    """
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p = {p!r}: must be in [0, 1]")
    if p in (0.0, 1.0):
        return p
    z = math.log(p / (1.0 - p)) + llr
    return float(1.0 / (1.0 + math.exp(-z))) if z > -700 else 0.0


@dataclass(frozen=True)
class SensorHealth:
    """``p_faulty`` P(sensor or coupling faulty), ``doubtful`` (p above the threshold),
    ``history`` P(F) after each PLB check (the first is the reference: the prior), and the
    log-likelihood ratios used (``llr_checks`` per later check, ``llr_snr``, ``llr_spikes``)."""

    p_faulty: float
    doubtful: bool
    history: tuple[float, ...]
    llr_checks: tuple[float, ...]
    llr_snr: float
    llr_spikes: float


def sensor_health(
    checks: Sequence[PLBCheck],
    *,
    snr: float | None = None,
    spikes: tuple[int, float] | None = None,
    cfg: SensorHealthConfig | None = None,
) -> SensorHealth:
    """P(sensor or coupling faulty) from the PLB history of one mounting, SNR and spikes.

    Forward filter of the two-state network: the first check after mounting is the reference
    (P = ``prior``); before each later check the state may turn faulty with ``hazard``
    (``p <- p + (1 - p) hazard``), then eq. 6-11 updates with the check's likelihood ratio.
    The current record's ``snr`` (RMS ratio) and ``spikes`` = (count, record duration s) are
    applied last.
    """
    c = SensorHealthConfig() if cfg is None else cfg
    if not checks:
        raise ValueError("need at least the reference PLB check of this mounting")
    ref, p = checks[0], c.prior
    history, llrs = [p], []
    for check in checks[1:]:
        llr = plb_log_likelihood_ratio(check, ref, c)
        p = bayes_update(p + (1.0 - p) * c.hazard, llr)
        history.append(p)
        llrs.append(llr)
    l_snr = 0.0 if snr is None else snr_log_likelihood_ratio(snr, c)
    l_spk = 0.0 if spikes is None else spike_log_likelihood_ratio(spikes[0], spikes[1], c)
    p = bayes_update(p, l_snr + l_spk)
    return SensorHealth(p, p > c.doubtful, tuple(history), tuple(llrs), l_snr, l_spk)
