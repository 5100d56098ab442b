"""features_batch on several threads gives what compute_features gives one record at a time."""

import threading
from typing import Any

import numpy as np
import pytest

from sim_core import ae

FS = 1e6


def records(n_records: int, n: int = 131072) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = []
    t = np.arange(400)
    for _ in range(n_records):
        x = rng.standard_normal(n) * 5e-3
        for at in rng.integers(0, n - 400, 8):
            x[at : at + 400] += 0.05 * np.exp(-t / 60) * np.sin(2 * np.pi * 0.25 * t)
        out.append(x)
    return out


def assert_same(a: ae.AEFeatures, b: ae.AEFeatures) -> None:
    """Every field equal, arrays bit for bit (the same code on its own buffers)."""
    for name, u, v in zip(a._fields, a, b, strict=True):
        if isinstance(u, ae.Hits):
            assert isinstance(v, ae.Hits)
            for col_u, col_v in zip(u, v, strict=True):
                np.testing.assert_array_equal(col_u, col_v, err_msg=f"hits.{name}")
        elif isinstance(u, np.ndarray) or u is None:
            np.testing.assert_array_equal(u, v, err_msg=name)
        else:
            assert u == v or (u != u and v != v), name  # NaN == NaN here


@pytest.mark.parametrize("workers", [None, 2, 3])
def test_batch_equals_one_by_one(workers: int | None) -> None:
    batch = records(7)
    # a mixed batch: other lengths, float32 input, a short record
    batch[2] = batch[2][:77_777]
    batch[4] = batch[4].astype(np.float32)
    batch[5] = batch[5][:3000]
    kwargs: dict[str, Any] = {"threshold": 0.02, "keep_filtered": True, "spike_kurtosis_limit": 20}
    expected = [ae.compute_features(x, FS, **kwargs) for x in batch]
    calls: list[tuple[int, int, str]] = []

    def progress(done: int, total: int) -> None:
        calls.append((done, total, threading.current_thread().name))

    got = ae.features_batch(batch, FS, workers=workers, progress=progress, **kwargs)
    assert len(got) == len(expected)
    for a, b in zip(got, expected, strict=True):
        assert_same(a, b)
    assert sum(f.hits.start.size for f in got) > 0
    assert [(d, t) for d, t, _ in calls] == [(i + 1, 7) for i in range(7)]
    assert {name for *_, name in calls} == {threading.current_thread().name}


def test_batch_runs_on_several_threads() -> None:
    seen: set[str] = set()
    original = ae.batch.compute_features

    def spy(x: np.ndarray, fs: float, **kwargs: Any) -> ae.AEFeatures:
        seen.add(threading.current_thread().name)
        return original(x, fs, **kwargs)

    ae.batch.compute_features = spy  # type: ignore[assignment]
    try:
        ae.features_batch(records(8, 16384), FS, workers=2)
    finally:
        ae.batch.compute_features = original
    assert len(seen) == 2 and all(name.startswith("ae-features") for name in seen)


def test_iter_features_is_lazy_and_can_stop_early() -> None:
    batch = records(40, 8192)
    it = ae.iter_features(batch, FS, workers=2, keep_envelope=False)
    first = next(it)
    assert first.rms == ae.compute_features(batch[0], FS, keep_envelope=False).rms
    it.close()  # the queued records are dropped, the pool shut down
    assert ae.compute_features_many(batch[:3], FS)[2].rms == ae.compute_features(batch[2], FS).rms


def test_batch_errors_name_the_record() -> None:
    batch = records(4, 4096)
    batch[2] = np.full(4096, np.nan)
    for workers in (1, 2):
        with pytest.raises(ValueError, match="record 2: x holds NaN"):
            ae.features_batch(batch, FS, workers=workers)
    with pytest.raises(ValueError, match="workers must be >= 1"):
        ae.features_batch(batch, FS, workers=0)
    assert ae.features_batch([], FS) == []
    assert ae.available_cores() >= 1
