"""Acoustic-emission captures: format sniffing and the one entry point (the record types:
:mod:`backend.ingest.ae_capture`).

Every AE reader turns a file into an :class:`AECapture`: records of samples in volts with
their sample rate, pre-trigger count, time stamp, channel and threshold (where the file knows
them), plus the file's own metadata. Readers raise only
:class:`~backend.ingest.errors.IngestError` (415: not the format claimed or known,
422: the format but invalid content, 413: too large).

Untrusted uploads should go through :func:`backend.ingest.ae_sandbox.read_ae_sandboxed`, which
runs :func:`read_ae` in a child process with size, time and memory limits.
"""

from __future__ import annotations

import importlib
import math
import pathlib

from backend.ingest.ae_capture import AECapture, AERecord, finite_samples, make_record
from backend.ingest.errors import IngestError

__all__ = [
    "HEAD_BYTES",
    "KINDS",
    "AECapture",
    "AERecord",
    "finite_samples",
    "is_text",
    "make_record",
    "read_ae",
    "sniff_ae_kind",
    "table_rows",
]

#: Format names returned by :func:`sniff_ae_kind` and accepted as ``kind=``.
KINDS = ("tiepie_csv", "mat", "tdms", "vallen_tradb", "vallen_pridb", "wav", "npy")
#: Bytes of the file head that :func:`sniff_ae_kind` needs (one SQLite page and more).
HEAD_BYTES = 65536

_READERS = {
    "tiepie_csv": "backend.ingest.ae_tiepie_csv",
    "mat": "backend.ingest.ae_mat",
    "tdms": "backend.ingest.ae_tdms",
    "vallen_tradb": "backend.ingest.ae_vallen",
    "vallen_pridb": "backend.ingest.ae_vallen",
    "wav": "backend.ingest.ae_wav_npy",
    "npy": "backend.ingest.ae_wav_npy",
}


def is_text(head: bytes) -> bool:
    """True when ``head`` reads as text (no NUL; UTF-8, or cp1252 before a cut character)."""
    if not head or b"\x00" in head:
        return False
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as e:
        # a multi-byte character cut by the end of the head is still text
        if e.start < len(head) - 4:
            try:
                head.decode("cp1252")
            except UnicodeDecodeError:
                return False
    return True


def _looks_like_numeric_table(head: bytes) -> bool:
    return table_rows(head) >= 2


def table_rows(head: bytes) -> int:
    """Complete lines of ``head`` that read as rows of a numeric table.

    A row's fields (split at ``;`` ``,`` tab) are all numbers, or at least two are numbers
    and no more are words (a text column, e.g. ``198,0,...,Layer 1 Up``). The last line is
    left out: the head may cut it.
    """
    text = head.decode("utf-8", errors="replace").splitlines()[:-1] or [head.decode("latin-1")]
    rows = 0
    for line in text:
        fields = [f.strip() for f in line.replace(";", "\t").replace(",", "\t").split("\t")]
        cells = [f for f in fields if f]
        numbers = sum(_is_number_token(f) for f in cells)
        if cells and (numbers == len(cells) or (numbers >= 2 and numbers >= len(cells) - numbers)):
            rows += 1
    return rows


def _is_number_token(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def sniff_ae_kind(head: bytes, filename: str | None = None) -> str | None:
    """The AE format of a file from its first bytes (content decides, the name only helps).

    Parameters
    ----------
    head
        The first bytes of the file (:data:`HEAD_BYTES` recommended; SQLite needs its first
        page to show the Vallen table names).
    filename
        The client's file name, used only to choose between formats the content allows.

    Returns
    -------
    str or None
        One of :data:`KINDS`, or ``None`` when no AE format matches.
    """
    name = (filename or "").lower()
    if head.startswith(b"MATLAB 5.0 MAT-file") or head.startswith(b"MATLAB 7.3 MAT-file"):
        return "mat"
    if head[:4] in (b"TDSm", b"TDSh"):
        return "tdms"
    if head.startswith(b"SQLite format 3\x00"):
        if b"tr_data" in head and b"tr_params" in head:
            return "vallen_tradb"
        if b"ae_data" in head and b"ae_params" in head:
            return "vallen_pridb"
        return None
    if head[:4] == b"RIFF" and head[8:12] == b"WAVE":
        return "wav"
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if is_text(head) and _looks_like_numeric_table(head):
        return "tiepie_csv"
    if name.endswith((".csv", ".txt")) and is_text(head):
        return "tiepie_csv"  # text without a readable table: the reader says what is wrong
    return None


def read_ae(
    path: pathlib.Path, *, kind: str | None = None, sample_rate_hz: float | None = None
) -> AECapture:
    """Read an AE file into an :class:`AECapture` (in this process; see the sandbox).

    Parameters
    ----------
    path
        The stored upload.
    kind
        The claimed format (one of :data:`KINDS`); ``None`` sniffs it from the content.
    sample_rate_hz
        Sample rate from the upload's metadata, Hz, for files that may lack one (TiePie CSV
        without time column or header line, ``.npy``, TDMS channels without ``wf_increment``);
        the file's own value wins.

    Raises
    ------
    IngestError
        415 when the content is no known AE format or not the claimed one, 422 when it is
        invalid, 413 when too large. No other exception type leaves this function.
    """
    if kind is not None and kind not in KINDS:
        raise IngestError(f"unknown AE format {kind!r}; known: {', '.join(KINDS)}", 415)
    if sample_rate_hz is not None and not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IngestError(f"sample rate must be a finite number > 0 Hz, got {sample_rate_hz}")
    try:
        with open(path, "rb") as f:
            head = f.read(HEAD_BYTES)
    except OSError as e:
        raise IngestError(f"cannot open the file: {e.strerror}", 422) from e
    if not head:
        raise IngestError("the file is empty", 422)
    found = sniff_ae_kind(head, path.name)
    if found is None:
        claim = f" (claimed {kind})" if kind else ""
        raise IngestError(
            f"not a known AE file format{claim}: content signature not recognised", 415
        )
    if kind is not None and found != kind:
        raise IngestError(f"the content is a {found} file, not the claimed {kind}", 415)
    reader = importlib.import_module(_READERS[found])
    try:
        capture: AECapture = reader.read(path, kind=found, sample_rate_hz=sample_rate_hz)
    except IngestError:
        raise
    except MemoryError as e:
        raise IngestError(f"{found} file needs more memory than allowed to parse", 413) from e
    except Exception as e:  # a parser library's own failure: the file is invalid
        raise IngestError(f"invalid {found} file: {type(e).__name__}: {e}"[:500], 422) from e
    if found != "vallen_pridb" and not capture.records:
        raise IngestError(f"the {found} file holds no AE record", 422)
    return capture
