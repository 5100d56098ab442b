"""Hit detection: rules, vallenae's feature functions, and the Vallen instrument's own table."""

from pathlib import Path

import numpy as np
import pytest
import vallenae as vae
import vallenae.features as vf

from sim_core import ae

FS = 1e6
DATA = Path(__file__).parents[1] / "data" / "vallen-steel-plate"


def burst(n: int, at: int, amp: float, f_hz: float = 150e3, tau_s: float = 50e-6) -> np.ndarray:
    """A decaying sine burst starting at sample ``at``."""
    x = np.zeros(n)
    t = np.arange(n - at) / FS
    x[at:] = amp * np.exp(-t / tau_s) * np.sin(2 * np.pi * f_hz * t)
    return x


def test_hdt_joins_and_hlt_locks() -> None:
    x = burst(20_000, 1000, 0.1) + burst(20_000, 1400, 0.1) + burst(20_000, 10_000, 0.05)
    # the first burst rings above 1 mV for ~225 us: HDT 100 us gives two hits for the bursts
    # 400 us apart, HDT 600 us joins them
    two = ae.hit_bounds(x, fs=FS, threshold=1e-3, hdt_s=100e-6, hlt_s=0.0)
    assert len(two) == 3
    joined = ae.hit_bounds(x, fs=FS, threshold=1e-3, hdt_s=600e-6, hlt_s=0.0)
    assert len(joined) == 2
    assert joined[0][0] == two[0][0] and joined[0][1] == two[1][1]
    # a lockout from the end (1225 + 100 us) past the second burst's last crossing (1625)
    # swallows that burst: it belongs to no hit
    locked = ae.hit_bounds(x, fs=FS, threshold=1e-3, hdt_s=100e-6, hlt_s=400e-6)
    assert [b[0] for b in locked] == [two[0][0], two[2][0]]


def test_hit_features_match_vallenae() -> None:
    rng = np.random.default_rng(5)
    x = burst(30_000, 2000, 0.08) + burst(30_000, 15_000, 0.02, f_hz=300e3)
    x += rng.standard_normal(x.size) * 1e-4
    thr = 2e-3
    hits = ae.detect_hits(x, fs=FS, threshold=thr, hdt_s=200e-6, hlt_s=200e-6)
    assert hits.start.size == 2
    for k in range(2):
        first, last = hits.start[k], hits.stop[k]
        seg = x[first : last + 1]
        assert first == vf.first_threshold_crossing(x, thr) if k == 0 else True
        assert hits.amplitude_v[k] == pytest.approx(vf.peak_amplitude(seg))
        assert hits.amplitude_db[k] == pytest.approx(vf.amplitude_to_db(vf.peak_amplitude(seg)))
        assert hits.duration_s[k] == pytest.approx(vf.duration(seg, thr, FS))
        assert hits.rise_time_s[k] == pytest.approx(vf.rise_time(seg, thr, FS))
        assert hits.energy_eu[k] == pytest.approx(vf.energy(seg, FS), rel=1e-12)
        assert hits.signal_strength[k] * 1e9 == pytest.approx(vf.signal_strength(seg, FS))
        # our counts include a positive crossing at the first sample: vallenae sees it when
        # the segment starts one sample earlier
        assert hits.counts[k] == vf.counts(x[first - 1 : last + 1], thr)
        peak = hits.peak[k]
        assert hits.counts_to_peak[k] == vf.counts(x[first - 1 : peak + 1], thr)
    assert ae.detect_hits(x * 0, fs=FS, threshold=thr).start.size == 0
    with pytest.raises(ValueError, match="threshold"):
        ae.detect_hits(x, fs=FS, threshold=0.0)


@pytest.fixture(scope="module")
def vallen() -> tuple[object, object]:
    with vae.io.TraDatabase(DATA / "sample.tradb") as tra:
        waves = tra.read()
    with vae.io.PriDatabase(DATA / "sample.pridb") as pri:
        hits = pri.read_hits()
    return waves, hits


def test_features_from_tradb_agree_with_the_instruments_hit_table(vallen) -> None:  # type: ignore[no-untyped-def]
    """Our hit features from the stored waveforms against the Vallen AMSY's own numbers.

    Acquisition (pridb ``acq_setup``): threshold 40 dB_AE = 100 uV, DDT (our HDT) 250 us,
    hit features computed at the AE clock of 10 MHz (``<AE Clock="1E-7">``), waveforms stored
    at 5 MHz (``<TR Clock="2E-7">``) as int16 of 3.04 uV. Tolerances follow from that:

    - energy, signal strength: the same sums over the same first..last crossing interval;
      halving the sample rate of a band-limited burst hardly changes an integral: 1 %.
    - amplitude: the 10 MHz path can catch a peak between two 5 MHz samples; for the
      ~150-300 kHz content a half-sample (0.1 us) miss under-reads by 1 - cos(2 pi f 0.1 us),
      <= 1.8 % at 300 kHz: 2 %, and ours may only be lower (plus one 3 us LSB).
    - duration, rise time: first/last crossing and peak each known to one 5 MHz sample
      (0.2 us) on our side and one 10 MHz tick on the instrument's: 0.4 us.
    - counts: cycles whose peak lies within the amplitude error above of the threshold are
      seen by one path and not the other; in a ~2000-count coda that decays through the
      threshold this moved up to 28 counts here: 2 %.
    - RMS: the instrument's RMS field is the background noise RMS of its continuous RMS
      measurement (``RMSIntegTime``), not of the transient (the transient's own RMS is
      ~4 mV, the field ~5 uV). The only noise we have is the pre-trigger; its second half
      already holds the wave's onset below threshold, so we take the first 250 samples
      (50 us). An RMS estimate of noise of bandwidth B over T scatters by about
      1 / sqrt(2 B T) = 16 % for B ~ 200 kHz: 35 % is 2.2 of those, not "a few percent";
      records 1-3 agree within 5 %, record 4 within 18 %.
    """
    waves, table = vallen
    assert len(waves) == len(table) == 4
    for trai, rec in waves.iterrows():
        ref = table[table.trai == trai].iloc[0]
        x = np.asarray(rec.data, dtype=np.float64)
        fs = float(rec.samplerate)
        hits = ae.detect_hits(x, fs=fs, threshold=float(rec.threshold), hdt_s=250e-6)
        assert hits.start.size == 1, f"TRAI {trai}: the instrument saw one hit"
        assert hits.start[0] in (rec.pretrigger, rec.pretrigger + 1)  # trigger = first crossing
        assert hits.energy_eu[0] == pytest.approx(ref.energy, rel=0.01)
        assert hits.signal_strength[0] * 1e9 == pytest.approx(ref.signal_strength, rel=0.01)
        assert ref.amplitude * 0.98 <= hits.amplitude_v[0] <= ref.amplitude + 3.1e-6
        assert hits.duration_s[0] == pytest.approx(ref.duration, abs=0.4e-6)
        assert hits.rise_time_s[0] == pytest.approx(ref.rise_time, abs=0.4e-6)
        assert hits.counts[0] == pytest.approx(ref.counts, rel=0.02)
        assert ae.rms(x[: rec.pretrigger // 2]) == pytest.approx(ref.rms, rel=0.35)
        # and the fast path gives the same hit as the plain one
        fast = ae.compute_features(x, fs, band_hz=(None, None), threshold=float(rec.threshold))
        assert fast.hits.start.tolist() == hits.start.tolist()
