"""The AE features of a capture's samples file, computed in a child process.

The server keeps no high-water mark of a big record: the child (forked from the AE
sandbox's forkserver, which has ``sim_core.ae`` imported) reads one record at a time from
the samples file, sends each record's small result back (feature payload and a reduced
envelope), and exits, returning all it allocated to the OS.
"""

from __future__ import annotations

import multiprocessing.connection
import pickle
from collections.abc import Callable, Sequence

import numpy as np

from backend import child_processes
from backend.services.ae_record_features import (
    RecordSpec,
    Reduced,
    compute_options,
    record_features,
    reduced,
)
from sim_core import ae


class FeaturesProcessError(RuntimeError):
    """The child ended without finishing (killed, out of memory, a bug)."""


def compute_in_child(
    specs: Sequence[RecordSpec], progress: Callable[[int], None] | None = None
) -> list[Reduced]:
    """:func:`~backend.services.ae_record_features.record_features` of each record (``spec.n``
    float32 values from ``spec.offset`` of ``spec.path``), in a child process, in order.

    ``progress(done)`` is called after each record. Raises :class:`FeaturesProcessError`
    if the child dies, or the child's own exception (``ValueError`` for bad samples).
    """
    ctx = child_processes.context()
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, list(specs)), daemon=True)  # type: ignore[attr-defined]
    proc.start()
    child.close()
    results: list[Reduced] = []
    try:
        while len(results) < len(specs):
            try:
                kind, value = pickle.loads(parent.recv_bytes())
            except (EOFError, OSError) as e:
                proc.join(5.0)
                raise FeaturesProcessError(
                    f"the AE features process ended after {len(results)} of {len(specs)} "
                    f"records (exit code {proc.exitcode})"
                ) from e
            if kind == "error":
                raise value
            results.append(value)
            if progress is not None:
                progress(len(results))
    finally:
        if proc.is_alive() and len(results) < len(specs):
            proc.kill()
        proc.join(10.0)
        parent.close()
    return results


class _Samples(Sequence[np.ndarray]):
    """The records of ``specs`` read from their samples file when asked for, one at a time
    (a batch holds only the records in flight)."""

    def __init__(self, specs: list[RecordSpec]) -> None:
        self.specs = specs

    def __len__(self) -> int:
        return len(self.specs)

    def __getitem__(self, i: int) -> np.ndarray:  # type: ignore[override]
        spec = self.specs[i]
        x = np.fromfile(spec.path, dtype="<f4", count=spec.n, offset=4 * spec.offset)
        if x.size != spec.n:
            raise ValueError(f"the samples file {spec.path} is short")
        return x


def _child(conn: multiprocessing.connection.Connection, specs: list[RecordSpec]) -> None:
    """Every record on every core (``sim_core.ae.iter_features``) when the records share
    their sample rate and options, as a capture's do; else one after another."""
    try:
        first = specs[0] if specs else None
        same = first is not None and all(
            (s.fs, s.band, s.threshold_v) == (first.fs, first.band, first.threshold_v)
            for s in specs
        )
        if same and first is not None:
            batch = ae.iter_features(
                _Samples(specs), first.fs, workers=None, **compute_options(first)
            )
            for spec, f in zip(specs, batch, strict=True):
                conn.send_bytes(pickle.dumps(("record", reduced(f, spec))))
        else:
            samples = _Samples(specs)
            for i, spec in enumerate(specs):
                conn.send_bytes(pickle.dumps(("record", record_features(samples[i], spec))))
    except Exception as e:  # the parent re-raises it
        conn.send_bytes(pickle.dumps(("error", e)))
    finally:
        conn.close()


def _warm_up() -> None:
    """Load the compiled kernels once where this module is imported: in the forkserver its
    children inherit them (each would otherwise load them again, ~0.3 s per job)."""
    x = np.random.default_rng(0).standard_normal(8192).astype("<f4")
    record_features(x, RecordSpec(1e6, ae.BAND_HZ, None, 256, 0, x.size))


_warm_up()
child_processes.preload(__name__)  # its children then start with the kernels loaded
