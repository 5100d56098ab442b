"""Run an AE reader on an untrusted file in a child process with size, time and memory limits.

Parsers of binary formats (``scipy.io.loadmat``, npTDMS, SQLite, libsndfile) are not hardened
against hostile input: a crafted file can make them allocate without bound, loop, or crash.
The child process gets an address-space and CPU-time limit and may not write files; the
parent waits at most ``timeout_s`` and kills it. Every way the child can fail becomes an
:class:`~backend.ingest.errors.IngestError` (413 too large / too much memory, 422 otherwise).
"""

from __future__ import annotations

import datetime as dt
import multiprocessing.connection
import pathlib
import pickle
import resource
import signal
from dataclasses import dataclass
from typing import Any

import numpy as np

from backend import child_processes
from backend.ingest.ae_records import _READERS, AECapture, read_ae
from backend.ingest.errors import IngestError

child_processes.preload("backend.ingest.ae_records", *_READERS.values())


@dataclass(frozen=True)
class SandboxLimits:
    """Limits for one parse.

    Attributes
    ----------
    max_file_bytes
        Largest file accepted, bytes (413 above). 512 MiB: ~500 TiePie records of 131072
        float64 samples, more than a feed-rate series.
    timeout_s
        Wall-clock limit for the child, s (the 2.4 MB sample CSV parses in ~0.15 s).
    memory_bytes
        Address-space limit of the child, bytes (numpy, scipy and their libraries need
        ~1 GiB of address space before reading anything).
    cpu_s
        CPU-time limit of the child, s (a second guard if the wall clock is not enough).
    max_samples_bytes
        Largest samples file :func:`read_ae_spooled` lets the child write, bytes (float32:
        1 Gi samples; a FLAC-compressed .tradb can expand several times).
    """

    max_file_bytes: int = 512 * 2**20
    timeout_s: float = 60.0
    memory_bytes: int = 4 * 2**30
    cpu_s: int = 120
    max_samples_bytes: int = 4 * 2**30


@dataclass(frozen=True)
class SpooledRecord:
    """An :class:`~backend.ingest.ae_records.AERecord` whose samples wait in a file:
    ``n`` float32 values from value ``offset`` of :attr:`SpooledCapture.samples_path`, or
    of the file read itself when ``in_source`` (its samples were stored as they are)."""

    offset: int
    n: int
    sample_rate_hz: float
    pretrigger: int
    channel: str
    index: int
    timestamp: dt.datetime | None
    time_s: float | None
    threshold_v: float | None
    in_source: bool = False


@dataclass(frozen=True)
class SpooledCapture:
    """What :func:`read_ae_spooled` returns: the capture without its samples in memory."""

    kind: str
    records: tuple[SpooledRecord, ...]
    metadata: dict[str, Any]
    instrument_hits: list[dict[str, Any]] | None
    samples_path: pathlib.Path
    source_path: pathlib.Path | None = None

    def samples(self, record: SpooledRecord) -> np.ndarray:
        """One record's samples, V, float32 (read from the file, nothing else loaded)."""
        path = self.source_path if record.in_source else self.samples_path
        if path is None:
            raise ValueError("the record's samples are in the source file, which is not known")
        return np.fromfile(path, dtype="<f4", count=record.n, offset=4 * record.offset)

    @property
    def copied(self) -> bool:
        """Whether any record's samples were written to :attr:`samples_path`."""
        return any(not r.in_source for r in self.records)


def _spool_samples(capture: AECapture, out: str) -> tuple[Any, ...]:
    """Write every record's samples (float32 LE) to ``out``; describe the records."""
    described = []
    offset = 0
    with open(out, "wb") as f:
        for r in capture.records:
            meta = (
                float(r.sample_rate_hz),
                int(r.pretrigger),
                str(r.channel),
                int(r.index),
                r.timestamp,
                r.time_s,
                r.threshold_v,
            )
            at = r.source_byte_offset
            if at is not None and at % 4 == 0:  # float32 in the file as it is: no copy
                described.append(SpooledRecord(at // 4, int(r.samples.size), *meta, True))
                continue
            a = np.ascontiguousarray(r.samples, dtype="<f4")
            a.tofile(f)
            described.append(SpooledRecord(offset, int(a.size), *meta))
            offset += int(a.size)
    return (capture.kind, tuple(described), capture.metadata, capture.instrument_hits)


def _child(
    conn: multiprocessing.connection.Connection,
    path: str,
    kind: str | None,
    sample_rate_hz: float | None,
    limits: SandboxLimits,
    samples_out: str | None = None,
) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (limits.memory_bytes, limits.memory_bytes))
    resource.setrlimit(resource.RLIMIT_CPU, (limits.cpu_s, limits.cpu_s))
    # The parser itself has nothing to write; the samples file, when asked for, is bounded.
    fsize = 0 if samples_out is None else limits.max_samples_bytes
    resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
    result: tuple[str, Any]
    try:
        capture = read_ae(pathlib.Path(path), kind=kind, sample_rate_hz=sample_rate_hz)
        result = ("ok", capture if samples_out is None else _spool_samples(capture, samples_out))
    except IngestError as e:
        result = ("error", (e.message, e.status_code))
    except MemoryError:
        result = ("error", ("the file needs more memory to parse than allowed", 413))
    except BaseException as e:  # the child reports every failure, whatever its type
        result = ("error", (f"the reader failed: {type(e).__name__}: {e}"[:300], 422))
    try:
        conn.send_bytes(pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL))
    except MemoryError:
        conn.send_bytes(pickle.dumps(("error", ("the parsed capture is too large", 413))))
    finally:
        conn.close()


def read_ae_sandboxed(
    path: pathlib.Path,
    *,
    kind: str | None = None,
    sample_rate_hz: float | None = None,
    limits: SandboxLimits | None = None,
) -> AECapture:
    """:func:`~backend.ingest.ae_records.read_ae` in a limited child process.

    Parameters
    ----------
    path
        The stored upload (the child opens it read-only).
    kind, sample_rate_hz
        As for :func:`~backend.ingest.ae_records.read_ae`.
    limits
        Size, time and memory limits (:class:`SandboxLimits` defaults when ``None``).

    Raises
    ------
    IngestError
        The reader's own error, or 413 (file or memory too large), or 422 (time limit, the
        child crashed or was killed).
    """
    capture: AECapture = _run(path, kind, sample_rate_hz, limits or SandboxLimits(), None)
    return capture


def read_ae_spooled(
    path: pathlib.Path,
    samples_path: pathlib.Path,
    *,
    kind: str | None = None,
    sample_rate_hz: float | None = None,
    limits: SandboxLimits | None = None,
) -> SpooledCapture:
    """As :func:`read_ae_sandboxed`, but the child writes the samples to ``samples_path``
    (float32, record after record) and only their description crosses to this process:
    the caller's memory does not grow with the capture. The caller removes the file."""
    kind_, records, metadata, hits = _run(
        path, kind, sample_rate_hz, limits or SandboxLimits(), str(samples_path)
    )
    return SpooledCapture(kind_, records, metadata, hits, samples_path, path)


def _run(
    path: pathlib.Path,
    kind: str | None,
    sample_rate_hz: float | None,
    limits: SandboxLimits,
    samples_out: str | None,
) -> Any:
    try:
        size = path.stat().st_size
    except OSError as e:
        raise IngestError(f"cannot open the file: {e.strerror}", 422) from e
    if size > limits.max_file_bytes:
        raise IngestError(
            f"file of {size} bytes exceeds the limit of {limits.max_file_bytes} bytes", 413
        )
    if size == 0:
        raise IngestError("the file is empty", 422)
    ctx = child_processes.context()
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(  # type: ignore[attr-defined]
        target=_child,
        args=(child, str(path), kind, sample_rate_hz, limits, samples_out),
        daemon=True,
    )
    proc.start()
    child.close()
    try:
        if not parent.poll(limits.timeout_s):
            raise IngestError(f"parsing took longer than {limits.timeout_s:g} s", 422)
        try:
            status, payload = pickle.loads(parent.recv_bytes())
        except (EOFError, OSError) as e:
            proc.join(1.0)
            raise IngestError(_death_message(proc.exitcode), 422) from e
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(5.0)
        parent.close()
    if status == "ok":
        return payload
    message, code = payload
    raise IngestError(message, code)


def _death_message(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        sig = -exitcode
        name = signal.Signals(sig).name if sig in signal.Signals._value2member_map_ else sig
        if sig in (signal.SIGXCPU, signal.SIGKILL):
            return f"the reader was stopped by its resource limits ({name})"
        return f"the reader crashed on this file ({name})"
    return f"the reader ended without a result (exit code {exitcode})"
