"""Features of a batch of AE records: one after another, or on every core at once.

:func:`features_batch` (and :func:`iter_features` with ``workers``) runs
:func:`~sim_core.ae.compute_features` in a pool of threads, not processes. Threads suffice
because nearly all of a record's time is spent without the interpreter lock: pyFFTW
releases it while a transform runs, and the numba passes are compiled ``nogil``; each
thread has its own FFT plans and buffers (:mod:`~sim_core.ae._fft`). Only the Python glue
around them (~5-10 % of a record's time) takes turns. A process pool would pickle every
1 MB record to a worker and its 0.5 MB envelope back (about a third of the work again),
and each worker would first load the compiled kernels.

The results are the same as :func:`~sim_core.ae.compute_features` one record at a time,
bit for bit (each record is computed by the same code on its own buffers), and come back
in the order of ``records``.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from numpy.typing import ArrayLike

from sim_core.ae.features import compute_features
from sim_core.ae.results import AEFeatures

Progress = Callable[[int, int], None]


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return os.cpu_count() or 1


def iter_features(
    records: Sequence[ArrayLike],
    fs: float,
    *,
    workers: int | None = 1,
    progress: Progress | None = None,
    **kwargs: Any,
) -> Generator[AEFeatures, None, None]:
    """:func:`~sim_core.ae.compute_features` of each record of a batch, in order.

    A generator: a long batch need not hold every envelope at once (1,000 full-rate
    envelopes of 131072 float32 samples are 0.5 GB); with several workers at most
    ``2 * workers`` records are in flight or waiting to be taken.

    Parameters
    ----------
    records
        Records, V, all at sample rate ``fs`` (Hz).
    workers
        Threads computing records at once; ``None`` means one per available core, 1 (the
        default) computes them in the calling thread.
    progress
        Called as ``progress(done, total)`` in the calling thread after each record is
        yielded (a progress bar, a job row).
    **kwargs
        Passed to :func:`~sim_core.ae.compute_features`.

    Raises
    ------
    ValueError
        If a record is bad (the message names its index), or ``workers < 1``.
    """
    total = len(records)
    n_workers = _n_workers(workers, total)
    if n_workers == 1:
        for i, x in enumerate(records):
            yield _one(i, x, fs, kwargs)
            if progress is not None:
                progress(i + 1, total)
        return
    pool = ThreadPoolExecutor(n_workers, thread_name_prefix="ae-features")
    pending: deque[Future[AEFeatures]] = deque()
    try:
        for i in range(min(2 * n_workers, total)):
            pending.append(pool.submit(_one, i, records[i], fs, kwargs))
        done = 0
        while pending:
            f = pending.popleft().result()
            nxt = done + len(pending) + 1
            if nxt < total:
                pending.append(pool.submit(_one, nxt, records[nxt], fs, kwargs))
            done += 1
            yield f
            if progress is not None:
                progress(done, total)
    finally:  # also when the caller stops early or a record fails: drop what is queued
        pool.shutdown(wait=True, cancel_futures=True)


def features_batch(
    records: Sequence[ArrayLike],
    fs: float,
    *,
    workers: int | None = None,
    progress: Progress | None = None,
    **kwargs: Any,
) -> list[AEFeatures]:
    """:func:`~sim_core.ae.compute_features` of every record, on every core, in order.

    Parameters
    ----------
    records
        Records, V, all at sample rate ``fs`` (Hz).
    workers
        Threads; ``None`` (the default): one per available core (:func:`available_cores`).
    progress
        ``progress(done, total)``, called in the calling thread after each record.
    **kwargs
        Passed to :func:`~sim_core.ae.compute_features` (``threshold``, ``band_hz``, ...).

    Returns
    -------
    list of AEFeatures
        One per record, equal to ``compute_features(record, fs, **kwargs)``.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> records = [rng.standard_normal(8192) * 1e-3 for _ in range(4)]
    >>> out = features_batch(records, 1e6, workers=2, keep_envelope=False)
    >>> [f.rms == compute_features(x, 1e6, keep_envelope=False).rms for f, x in zip(out, records)]
    [True, True, True, True]
    """
    return list(iter_features(records, fs, workers=workers, progress=progress, **kwargs))


def compute_features_many(
    records: Sequence[ArrayLike],
    fs: float,
    *,
    progress: Progress | None = None,
    **kwargs: Any,
) -> list[AEFeatures]:
    """The list of :func:`iter_features` in the calling thread (``records``, ``fs`` in Hz,
    ``progress``, ``kwargs``); :func:`features_batch` uses every core."""
    return list(iter_features(records, fs, workers=1, progress=progress, **kwargs))


def _n_workers(workers: int | None, total: int) -> int:
    if workers is None:
        workers = available_cores()
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return max(1, min(workers, total))


def _one(i: int, x: ArrayLike, fs: float, kwargs: dict[str, Any]) -> AEFeatures:
    try:
        return compute_features(x, fs, **kwargs)
    except ValueError as e:
        raise ValueError(f"record {i}: {e}") from e
