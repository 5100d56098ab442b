"""The FFT plans of the AE features: FFTW and scipy agree, plans are per thread, wisdom keeps."""

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import scipy.fft

from sim_core import ae
from sim_core.ae import _fft

FS = 1e6
BACKENDS = ["scipy"] + (["fftw"] if _fft.pyfftw is not None else [])


def test_fftw_is_installed_for_the_test_suite() -> None:
    # the dev extra installs it; without it the FFTW half of this file would not run
    assert "fftw" in BACKENDS


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n", [1024, 1000, 131072])
def test_real_fft_matches_scipy(backend: str, n: int) -> None:
    x = np.random.default_rng(n).standard_normal(n).astype(np.float32)
    with _fft.use_backend(backend):
        plan = _fft.real_fft(n, np.float32)
        plan.samples[:] = x
        spec = plan.forward()
        ref = scipy.fft.rfft(x.astype(np.float64))
        assert np.max(np.abs(spec - ref)) < 2e-6 * np.max(np.abs(ref))
        spec[:] = ref
        back = plan.backward()  # unnormalised: n times the record
        np.testing.assert_allclose(back / n, x, atol=5e-6)


def record(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n) * 2e-3
    t = np.arange(400)
    for at in rng.integers(0, n - 400, 12):
        x[at : at + 400] += 0.05 * np.exp(-t / 60) * np.sin(2 * np.pi * 0.25 * t)
    return x


@pytest.mark.parametrize("n", [131072, 77_777])
def test_features_agree_across_backends(n: int) -> None:
    x = record(5, n)
    out = {}
    for backend in BACKENDS:
        with _fft.use_backend(backend):
            out[backend] = ae.compute_features(x, FS, threshold=0.01, keep_filtered=True)
    ref = out["scipy"]
    for f in out.values():
        for key in ("rms", "energy", "variance", "kurtosis", "skewness", "max", "min"):
            assert getattr(f, key) == pytest.approx(getattr(ref, key), rel=1e-5), key
        np.testing.assert_allclose(f.band_energies, ref.band_energies, rtol=1e-5, atol=1e-16)
        np.testing.assert_allclose(f.envelope, ref.envelope, atol=1e-6)
        np.testing.assert_array_equal(f.hits.start, ref.hits.start)


def test_results_do_not_alias_the_reused_buffers() -> None:
    a = ae.compute_features(record(1, 131072), FS, threshold=0.01, keep_filtered=True)
    env, filtered = a.envelope.copy(), a.filtered.copy()
    ae.compute_features(record(2, 131072), FS, threshold=0.01, keep_filtered=True)
    np.testing.assert_array_equal(a.envelope, env)
    np.testing.assert_array_equal(a.filtered, filtered)


def test_threads_each_get_their_own_plans() -> None:
    records = [record(s, 131072) for s in range(6)]
    expected = [ae.compute_features(x, FS, threshold=0.01).rms for x in records]
    got: dict[int, float] = {}

    def work(i: int) -> None:
        for _ in range(5):
            got[i] = ae.compute_features(records[i], FS, threshold=0.01).rms

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(records))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [got[i] for i in range(len(records))] == expected


WISDOM_ONLY = """
import numpy as np, pyfftw
from sim_core.ae import _fft
a = pyfftw.empty_aligned(2 * (4096 // 2 + 1), dtype="float32")
flags = (*_fft._FLAGS, "FFTW_WISDOM_ONLY")
try:
    pyfftw.FFTW(a[:4096], a.view(np.complex64), flags=flags, threads=1)
    print("measured plan")
except RuntimeError:
    print("no wisdom")
"""


@pytest.mark.skipif("fftw" not in BACKENDS, reason="pyFFTW is not installed")
def test_measured_plans_are_kept_for_later_processes(tmp_path: Path) -> None:
    path = tmp_path / "wisdom.bin"
    env = {**os.environ, "AXISWATCH_FFTW_WISDOM": str(path)}

    def fresh_process() -> str:
        run = subprocess.run(
            [sys.executable, "-c", WISDOM_ONLY], env=env, capture_output=True, text=True
        )
        assert run.returncode == 0, run.stderr
        return run.stdout.strip()

    assert fresh_process() == "no wisdom"  # the check can fail
    _fft.measure([4096], path=path)
    assert path.stat().st_size > 0
    assert fresh_process() == "measured plan"
