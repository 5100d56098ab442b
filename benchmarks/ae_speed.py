"""AE feature speed on 131072-sample 1 MHz captures, in multiples of real time (one core).

The full set per record: zero-phase band-pass (50-450 kHz, order 6), envelope, all record
statistics, 10 ms RMS, 50 kHz FFT band energies and hits. Three pipelines on the same records
in the same process, interleaved so machine load hits them alike:

- ``full``: :func:`sim_core.ae.compute_features` (FFT-domain zero-phase filter, numba passes;
  FFTW when the ``fftw`` extra is installed, and then also shown on scipy's FFT);
- ``scipy_baseline``: the straightforward pipeline: ``sosfiltfilt``, ``hilbert``,
  ``scipy.stats``, numpy windowed RMS and FFT bands, the plain :func:`sim_core.ae.detect_hits`;
- ``vallenae_baseline``: the same filter, envelope and FFT, with vallenae's feature functions
  for RMS, energy, signal strength and per-hit amplitude, duration, rise time, counts.

Prints medians, how far ``full`` lies from ``scipy_baseline`` (the FFT filter is circular
where ``sosfiltfilt`` pads: the record ends differ, see :mod:`sim_core.ae.features`), then a
1,000-capture batch through :func:`sim_core.ae.features_batch` on every core with a progress
line on stderr, and, last, ``RESULT xrt_full=<x> xrt_batch=<x> xrt_scipy_baseline=<x>
xrt_vallenae_baseline=<x> cores=<n> load=<1-min load average>``. x real time: record
duration / CPU time per record of this single-threaded process (one core) for the
pipelines; for ``xrt_batch`` the batch's total record duration / its wall-clock time on all
cores, which on a shared machine also counts the time other processes held the cores (the
load average printed beside it says how many did).

Run: ``.venv/bin/python benchmarks/ae_speed.py [--records 20] [--repeats 7] [--batch 1000]``
"""

from __future__ import annotations

import argparse
import functools
import itertools
import os
import statistics
import sys
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, whatever the BLAS / FFT libraries do

import numpy as np
import scipy.signal
import scipy.stats
import vallenae.features as vf

from sim_core import ae
from sim_core.ae import _fft

FS = 1e6
N = 131072
THRESHOLD = 0.02  # V; ~4 sigma of the filtered noise below: hits on the bursts only


def make_records(n_records: int, seed: int = 1) -> list[np.ndarray]:
    """Noise of 5 mV with 20 decaying bursts per record (150-350 kHz, 10-100 mV)."""
    rng = np.random.default_rng(seed)
    out = []
    t = np.arange(400) / FS
    for _ in range(n_records):
        x = rng.standard_normal(N) * 5e-3
        for at in rng.integers(0, N - 400, 20):
            f = rng.uniform(150e3, 350e3)
            x[at : at + 400] += (
                rng.uniform(0.01, 0.1) * np.exp(-t / 60e-6) * np.sin(2 * np.pi * f * t)
            )
        out.append(x)
    return out


def full(x: np.ndarray) -> object:
    return ae.compute_features(x, FS, threshold=THRESHOLD)


def scipy_fft_full(x: np.ndarray) -> object:
    with _fft.use_backend("scipy"):
        return full(x)


def _bands_numpy(x: np.ndarray) -> np.ndarray:
    nf = ae.fft_length(x.size)
    p = np.abs(np.fft.rfft(x[:nf] - x[:nf].mean())) ** 2
    f = np.fft.rfftfreq(nf, 1 / FS)
    w = np.where((f == 0) | (f == FS / 2), 1.0, 2.0) / (nf * FS)
    edges = ae.band_edges(FS)
    return np.array([np.sum((p * w)[(f >= lo) & (f < hi)]) for lo, hi in itertools.pairwise(edges)])


def scipy_baseline(x: np.ndarray) -> object:
    sos = ae.butter_sos(FS).copy()
    y = scipy.signal.sosfiltfilt(sos, x - x.mean())
    env = np.abs(scipy.signal.hilbert(y))
    stats = (
        np.sqrt(np.mean(y**2)),
        np.sum(y**2) / FS,
        y.max(),
        y.min(),
        np.ptp(y),
        y.mean(),
        y.var(),
        y.std(),
        scipy.stats.skew(y),
        scipy.stats.kurtosis(y),
        np.max(np.abs(np.diff(y))) * FS,
    )
    w = round(10e-3 * FS)
    n_win = y.size // w
    rms10 = np.sqrt(np.mean(y[: n_win * w].reshape(n_win, w) ** 2, axis=1))
    bands = _bands_numpy(x)
    hits = ae.detect_hits(y, fs=FS, threshold=THRESHOLD)
    return stats, rms10, bands, hits, env


def vallenae_baseline(x: np.ndarray) -> object:
    sos = ae.butter_sos(FS).copy()
    y = scipy.signal.sosfiltfilt(sos, x - x.mean())
    env = np.abs(scipy.signal.hilbert(y))
    stats = (
        vf.rms(y),
        vf.energy(y, FS),
        vf.signal_strength(y, FS),
        vf.peak_amplitude(y),
        scipy.stats.skew(y),
        scipy.stats.kurtosis(y),
        np.var(y),
    )
    w = round(10e-3 * FS)
    rms10 = [vf.rms(y[k : k + w]) for k in range(0, y.size - w + 1, w)]
    bands = _bands_numpy(x)
    hits = []
    for first, last in ae.hit_bounds(y, fs=FS, threshold=THRESHOLD):
        seg = y[first : last + 1]
        peak = vf.peak_amplitude_index(seg)
        hits.append(
            (
                vf.peak_amplitude(seg),
                vf.duration(seg, THRESHOLD, FS),
                vf.rise_time(seg, THRESHOLD, FS, 0, peak),
                vf.counts(seg, THRESHOLD),
                vf.energy(seg, FS),
                vf.signal_strength(seg, FS),
            )
        )
    return stats, rms10, bands, hits, env


def time_per_record(
    fn: Callable[[np.ndarray], object], records: list[np.ndarray]
) -> tuple[float, float]:
    """Wall-clock and CPU seconds per record (CPU: this process only, i.e. one core)."""
    t0, c0 = time.perf_counter(), time.process_time()
    for x in records:
        fn(x)
    return (time.perf_counter() - t0) / len(records), (time.process_time() - c0) / len(records)


def progress_line(done: int, total: int, t0: float) -> None:
    if done % max(1, total // 100) and done != total:
        return  # redraw once per percent
    frac = done / total
    bar = "#" * int(30 * frac)
    rate = done / max(time.perf_counter() - t0, 1e-9)
    sys.stderr.write(f"\r[{bar:<30}] {done}/{total} captures  {rate:.0f}/s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--records", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--batch", type=int, default=1000)
    parser.add_argument(
        "--fftw-patient",
        action="store_true",
        help="plan the FFTs with FFTW_PATIENT first (minutes, once per wisdom file: set "
        "AXISWATCH_FFTW_WISDOM to keep it apart from the default one)",
    )
    args = parser.parse_args()
    if args.fftw_patient:
        spent = _fft.measure(ae.features.MEASURED_LENGTHS, patient=True)
        print(f"FFTW_PATIENT planning {spent:.0f} s into {_fft.wisdom_path()}")

    records = make_records(args.records)
    t_plan = time.perf_counter()
    ae.warm_up()  # numba kernels from the disk cache; FFTW plans measured once per machine
    t_plan = time.perf_counter() - t_plan
    print(
        f"FFT backend {_fft.BACKEND} (AXISWATCH_FFT=scipy for the other); warm-up "
        f"{t_plan:.1f} s (FFTW planning, once per machine: {_fft.wisdom_path()})"
    )
    pipelines = {
        "full": full,
        "scipy_baseline": scipy_baseline,
        "vallenae_baseline": vallenae_baseline,
    }
    variants: dict[str, Callable[[np.ndarray], object]] = {
        "full, envelope_step=8": lambda x: ae.compute_features(
            x, FS, threshold=THRESHOLD, envelope_step=8
        ),
        "full, float64 work": lambda x: ae.compute_features(
            x, FS, threshold=THRESHOLD, work_dtype=np.float64
        ),
        "full, no envelope": lambda x: ae.compute_features(
            x, FS, threshold=THRESHOLD, keep_envelope=False
        ),
    }
    if _fft.BACKEND == "fftw":
        variants["full, scipy FFT"] = scipy_fft_full
    runs = {**pipelines, **variants}
    for fn in runs.values():
        fn(records[0])
    wall: dict[str, list[float]] = {k: [] for k in runs}
    cpu: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.repeats):  # interleaved: a load spike hits every pipeline alike
        for name, fn in runs.items():
            w, c = time_per_record(fn, records)
            wall[name].append(w)
            cpu[name].append(c)
    duration = N / FS
    # CPU time of this single-threaded process is the one-core cost; on a shared machine
    # the wall clock also counts the time other processes held the core
    xrt = {k: duration / statistics.median(v) for k, v in cpu.items()}
    xrt_wall = {k: duration / statistics.median(v) for k, v in wall.items()}
    print(
        f"{len(records)} records of {N} samples at {FS / 1e6:g} MHz ({1e3 * duration:.1f} ms),"
        f" median of {args.repeats} interleaved rounds in one process:"
    )
    print(f"  {'':24s} {'CPU ms':>8s} {'x real time':>12s} {'wall ms':>8s} {'x (wall)':>9s}")
    for k in runs:
        print(
            f"  {k:24s} {1e3 * statistics.median(cpu[k]):8.3f} {xrt[k]:12.1f}"
            f" {1e3 * statistics.median(wall[k]):8.3f} {xrt_wall[k]:9.1f}"
        )
    print(f"full / scipy_baseline speed ratio {xrt['full'] / xrt['scipy_baseline']:.1f}")

    print_agreement(records)

    cores = ae.available_cores()
    xrt_batch = float("nan")
    if args.batch:
        batch = [records[i % len(records)] for i in range(args.batch)]
        for workers in (1, cores) if cores > 1 else (1,):
            t0, c0 = time.perf_counter(), time.process_time()
            n_hits = 0
            for f in ae.iter_features(
                batch,
                FS,
                workers=workers,
                threshold=THRESHOLD,
                progress=functools.partial(progress_line, t0=t0),
            ):
                n_hits += f.hits.start.size  # results are stored, then dropped, as a job would
            elapsed, cpu_s = time.perf_counter() - t0, time.process_time() - c0
            x_wall = len(batch) * duration / elapsed
            print(
                f"batch of {len(batch)} captures on {workers} thread(s) ({n_hits} hits): "
                f"{elapsed:.2f} s wall, {cpu_s:.2f} s CPU (all threads), {x_wall:.1f}x real "
                f"time (wall), load average {os.getloadavg()[0]:.1f} on {cores} cores"
            )
        xrt_batch = x_wall
    print(
        f"RESULT xrt_full={xrt['full']:.1f} xrt_batch={xrt_batch:.1f} "
        f"xrt_scipy_baseline={xrt['scipy_baseline']:.1f} "
        f"xrt_vallenae_baseline={xrt['vallenae_baseline']:.1f} cores={cores} "
        f"load={os.getloadavg()[0]:.1f}"
    )


def print_agreement(records: list[np.ndarray]) -> None:
    """Largest relative difference of ``full`` from ``scipy_baseline`` over the records: the
    whole-record statistics, the filtered record and envelope away from the ends (1 ms) and
    at them, and the hits."""
    worst: dict[str, float] = {}
    same_hits = 0
    core = slice(1000, -1000)

    def keep(name: str, value: float) -> None:
        worst[name] = max(worst.get(name, 0.0), value)

    for x in records:
        f = ae.compute_features(x, FS, threshold=THRESHOLD, keep_filtered=True)
        y = scipy.signal.sosfiltfilt(ae.butter_sos(FS).copy(), x - x.mean())
        env = np.abs(scipy.signal.hilbert(y))
        for name, got, ref in [
            ("rms", f.rms, np.sqrt(np.mean(y**2))),
            ("energy", f.energy, np.sum(y**2) / FS),
            ("kurtosis", f.kurtosis, scipy.stats.kurtosis(y)),
            ("max", f.max, y.max()),
            ("max_rate", f.max_rate, np.max(np.abs(np.diff(y))) * FS),
        ]:
            keep(name, abs(got / ref - 1))
        scale = np.std(y)
        assert f.filtered is not None and f.envelope is not None
        keep("filtered_interior", np.max(np.abs(f.filtered[core] - y[core])) / scale)
        keep("envelope_interior", np.max(np.abs(f.envelope[core] - env[core])) / scale)
        keep("filtered_ends", np.max(np.abs(f.filtered - y)) / scale)
        hits = ae.detect_hits(y, fs=FS, threshold=THRESHOLD)
        same_hits += int(np.array_equal(hits.start, f.hits.start))
    text = ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
    print(
        f"full vs scipy_baseline, largest relative difference over {len(records)} records: "
        f"{text} (filtered/envelope relative to the record's std); hits identical in "
        f"{same_hits}/{len(records)} records"
    )


if __name__ == "__main__":
    main()
