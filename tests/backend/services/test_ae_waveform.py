"""The AE waveform view computed once per record: the filtered record against scipy, the
index window against ``downsample.window``, the cache's bound and single computation, and
the API (waveform zoom, absolute nut position ``x0_m``)."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np
import pytest
from scipy import signal

from backend.services import ae_waveform
from backend.services.ae_waveform import Filtered, FilteredCache, filtered_record, index_window
from backend.services.downsample import window
from tests.backend.api.test_ae_api import TIEPIE, post, wait_done
from tests.conftest import Server

FS = 1e6


def _reference(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Independently: scipy's 6th-order Butterworth 50-450 kHz (the upper edge clamped to
    0.9 x Nyquist, as documented in sim_core.ae.filters), zero phase, and |hilbert|."""
    sos = signal.butter(6, [50e3, 450e3], btype="bandpass", fs=FS, output="sos")
    y = signal.sosfiltfilt(sos, x)
    return y, np.abs(signal.hilbert(y))


def test_filtered_record_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(50_000) / FS
    x = (0.01 * np.sin(2 * np.pi * 150e3 * t) + rng.normal(0, 2e-3, t.size) + 0.05).astype(
        np.float32
    )
    rec = filtered_record(x, fs=FS, pretrigger=100, band_hz=(50e3, 500e3))
    y, env = _reference(x.astype(np.float64))
    scale = float(np.max(np.abs(y)))
    assert rec.raw.dtype == rec.filtered.dtype == rec.envelope.dtype == np.float32
    np.testing.assert_array_equal(rec.raw, x)
    # float32 storage: agreement to ~1e-6 of the signal's amplitude
    np.testing.assert_allclose(rec.filtered, y, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(rec.envelope, env, rtol=0, atol=1e-5 * scale)
    assert abs(float(np.mean(rec.filtered))) < 1e-4 * scale  # the 50 mV offset is gone
    # No band (Vallen transients): only the mean removed.
    plain = filtered_record(x, fs=FS, pretrigger=0, band_hz=(None, None))
    np.testing.assert_allclose(plain.filtered, x - x.astype(np.float64).mean(), atol=1e-7)


@pytest.mark.parametrize("pretrigger", [0, 37, 1000])
def test_index_window_is_downsample_window_on_the_grid(pretrigger: int) -> None:
    n, fs = 1000, 2e5
    t = (np.arange(n) - pretrigger) / fs
    rng = np.random.default_rng(pretrigger)
    edges = [None, -1.0, 1.0, t[0], t[-1], t[500], t[500] + 0.5 / fs]
    edges += list(rng.uniform(t[0] - 1e-3, t[-1] + 1e-3, 30))
    for lo in edges:
        for hi in edges:
            assert index_window(n, fs, pretrigger, lo, hi) == window(t, lo, hi), (lo, hi)


def _fake(n_samples: int, tag: float = 0.0) -> Filtered:
    a = np.full(n_samples, tag, dtype=np.float32)
    return Filtered(FS, 0, (None, None), a, a.copy(), a.copy())


def test_cache_keeps_recent_records_under_its_byte_budget() -> None:
    one = _fake(1000).nbytes  # 12 kB
    cache = FilteredCache(max_bytes=int(2.5 * one))
    calls: list[str] = []

    def make(key: str) -> Filtered:
        calls.append(key)
        return _fake(1000)

    for key in ("a", "b", "a", "c"):  # c pushes out the least recently used: b
        cache.get(key, lambda key=key: make(key))
    assert calls == ["a", "b", "c"]
    assert len(cache) == 2 and cache.nbytes <= cache.max_bytes
    cache.get("a", lambda: make("a"))
    cache.get("b", lambda: make("b"))
    assert calls == ["a", "b", "c", "b"]  # a was kept, b computed again
    huge = cache.get("huge", lambda: _fake(10_000))  # larger than the budget: not kept
    assert huge.raw.size == 10_000 and cache.nbytes <= cache.max_bytes
    cache.get("huge", lambda: make("huge"))
    assert calls[-1] == "huge"


def test_concurrent_requests_compute_a_record_once() -> None:
    cache = FilteredCache()
    calls = []

    def slow() -> Filtered:
        calls.append(1)
        time.sleep(0.2)
        return _fake(100, 1.0)

    got: list[Filtered] = []
    threads = [threading.Thread(target=lambda: got.append(cache.get("k", slow))) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(calls) == 1 and len(got) == 4 and all(g is got[0] for g in got)
    assert (cache.hits, cache.misses) == (3, 1)


def test_waveform_payload_keeps_each_windows_extremes() -> None:
    rng = np.random.default_rng(5)
    x = rng.normal(0, 1e-3, 200_000).astype(np.float32)
    x[123_456] = 0.5  # a burst inside the zoom window below
    rec = filtered_record(x, fs=FS, pretrigger=20_000, band_hz=(50e3, 500e3))
    t_all = (np.arange(x.size) - 20_000) / FS
    lo, hi = 0.1, 0.11
    body = ae_waveform.waveform_payload(rec, record=0, max_points=500, t_min=lo, t_max=hi)
    inside = (t_all >= lo) & (t_all <= hi)
    for name, y in (("raw", rec.raw), ("filtered", rec.filtered), ("envelope", rec.envelope)):
        t, v = np.array(body[name]["t"]), np.array(body[name]["v"])
        assert 2 <= t.size <= 500
        assert t.min() >= lo - 1 / FS and t.max() <= hi + 1 / FS
        assert v.max() == pytest.approx(float(y[inside].max()), rel=1e-6)
        assert v.min() == pytest.approx(float(y[inside].min()), rel=1e-6)
    assert max(body["raw"]["v"]) == pytest.approx(0.5)


@pytest.fixture(scope="module")
def capture(server: Server) -> dict:
    """The TiePie capture as test_ae_api uploads it (the same file is one upload)."""
    with server.client() as c:
        response = post(c, TIEPIE, direction="+", feed_mm_min="10000")
        assert response.status_code in (200, 201), response.text
        upload = wait_done(c, response.json()["id"])
        assert upload["direction"] == "+", upload
        return upload


def test_zoomed_waveform_is_the_scipy_filtered_record(client: httpx.Client, capture: dict) -> None:
    uid = capture["id"]
    x = np.loadtxt(TIEPIE, delimiter=";", skiprows=8, usecols=1).astype(np.float32)
    y, env = _reference(x.astype(np.float64))
    for _ in range(2):  # computed once, then from the cache: the same answer
        zoom = client.get(
            f"/api/v1/uploads/{uid}/waveform",
            params={"t_min": 0.05, "t_max": 0.0505, "max_points": 10_000},
        ).json()
        assert zoom["n"] == x.size
        t = np.array(zoom["filtered"]["t"])
        k = np.rint(t * FS).astype(int)  # no pre-trigger in a TiePie CSV
        assert k[0] == 49_999 and k[-1] == 50_501  # one sample beyond each edge
        scale = float(np.max(np.abs(y)))
        np.testing.assert_allclose(zoom["filtered"]["v"], y[k], atol=1e-5 * scale)
        np.testing.assert_allclose(zoom["envelope"]["v"], env[k], atol=1e-5 * scale)
        np.testing.assert_array_equal(np.array(zoom["raw"]["v"], dtype=np.float32), x[k])


def test_ae_position_from_the_record_start_on_the_stroke(
    client: httpx.Client, capture: dict
) -> None:
    uid = capture["id"]
    rel = client.get(f"/api/v1/uploads/{uid}/ae-position").json()
    assert rel["x0_m"] is None and rel["x_m"][0] == pytest.approx(0.0, abs=1e-4)
    body = client.get(f"/api/v1/uploads/{uid}/ae-position", params={"x0_m": 0.2}).json()
    assert body["x0_m"] == 0.2
    assert body["travel_m"][0] <= 0.2 <= body["travel_m"][1]
    feed = 10.0 / 60.0  # 10000 mm/min in m/s, travelling in "+"
    t = np.array(body["t"])
    np.testing.assert_allclose(body["x_m"], 0.2 + feed * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(body["x_m"]) - np.array(rel["x_m"]), 0.2, atol=1e-12)
    outside = client.get(f"/api/v1/uploads/{uid}/ae-position", params={"x0_m": 99.0})
    assert outside.status_code == 422
    assert "outside the travel of axis Y1" in outside.json()["detail"]
    bad = client.get(f"/api/v1/uploads/{uid}/ae-position", params={"x0_m": "nan"})
    assert bad.status_code == 422
