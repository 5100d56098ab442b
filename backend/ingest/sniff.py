"""Recognise an uploaded file's kind from its first bytes (never from its name)."""

from __future__ import annotations

from backend.ingest.sinumerik import is_sinumerik_trace

# The kinds the product accepts, with what a user would call them.
KINDS: dict[str, str] = {
    "sinumerik_trace": "SINUMERIK Operate trace session (XML)",
    "csv": "CSV text (TiePie Multi Channel export or generic trace)",
    "matlab": "MATLAB v5 .mat",
    "tdms": "NI TDMS",
    "vallen_tradb": "Vallen transient database (.tradb)",
    "vallen_pridb": "Vallen primary database (.pridb)",
    "vallen_trfdb": "Vallen feature database (.trfdb)",
    "wav": "WAV audio",
    "npy": "NumPy .npy array",
}

HEAD_BYTES = 64 * 1024


def sniff_kind(head: bytes) -> str | None:
    """Return the kind of a file from its first :data:`HEAD_BYTES` bytes, or None.

    Signatures: MATLAB v5 ("MATLAB 5.0 MAT-file" text header), TDMS lead-in "TDSm",
    SQLite header (Vallen .pridb/.tradb/.trfdb, told apart by their table names),
    RIFF....WAVE, the NumPy magic b"\\x93NUMPY", XML with a ``traceSession`` root, and
    delimited text for CSV.
    """
    if head.startswith(b"MATLAB 5.0 MAT-file"):
        return "matlab"
    if head.startswith(b"TDSm"):
        return "tdms"
    if head.startswith(b"\x93NUMPY"):
        return "npy"
    if head[:4] == b"RIFF" and head[8:12] == b"WAVE":
        return "wav"
    if head.startswith(b"SQLite format 3\x00"):
        return _sniff_vallen(head)
    if is_sinumerik_trace(head):
        return "sinumerik_trace"
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    return None if text.startswith(b"<") else _sniff_csv(text)


def _sniff_vallen(head: bytes) -> str | None:
    # The schema (CREATE TABLE statements) sits in the first pages of the file.
    if b"tr_data" in head:
        return "vallen_tradb"
    if b"trf_data" in head or b"trfdb" in head:
        return "vallen_trfdb"
    if b"ae_data" in head or b"view_ae_data" in head:
        return "vallen_pridb"
    return None


def _sniff_csv(text: bytes) -> str | None:
    if b"\x00" in text[:4096]:
        return None
    try:
        sample = text[:HEAD_BYTES].decode("utf-8")
    except UnicodeDecodeError as exc:
        # A multi-byte character cut at the end of the head is fine; anything else is not text.
        if exc.start < len(text[:HEAD_BYTES]) - 4:
            try:
                sample = text[:HEAD_BYTES].decode("latin-1")
            except UnicodeDecodeError:
                return None
        else:
            sample = text[: exc.start].decode("utf-8")
    lines = [line for line in sample.splitlines() if line.strip()][:50]
    if len(lines) < 2:
        return None
    delimited = sum(1 for line in lines if any(d in line for d in (";", ",", "\t")))
    return "csv" if delimited >= len(lines) // 2 + 1 else None
