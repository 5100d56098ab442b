"""Recognise an uploaded file's kind from its first bytes (never from its name).

A composition of the format modules' own signature checks: the SINUMERIK trace parser's
and the AE readers'. A delimited-text table is reported as ``csv``; whether it is a
TiePie AE export or a generic trace is decided at ingest from the upload's fields.
"""

from __future__ import annotations

import re

from backend.ingest.ae_records import HEAD_BYTES, is_text, sniff_ae_kind, table_rows
from backend.ingest.sinumerik import is_sinumerik_trace

__all__ = ["HEAD_BYTES", "KINDS", "refusal_reason", "sniff_kind"]

_EOL = re.compile(rb"\r\n|\r|\n")

# The kinds the product accepts, with what a user would call them.
KINDS: dict[str, str] = {
    "sinumerik_trace": "SINUMERIK Operate trace session (XML)",
    "csv": "CSV text (TiePie Multi Channel export or generic trace)",
    "mat": "MATLAB v5 .mat (TiePie tpd struct)",
    "tdms": "NI TDMS",
    "vallen_tradb": "Vallen transient database (.tradb)",
    "vallen_pridb": "Vallen primary database (.pridb)",
    "wav": "WAV audio",
    "npy": "NumPy .npy array",
}


def sniff_kind(head: bytes) -> str | None:
    """Return the kind of a file (a key of :data:`KINDS`) from its first bytes, or None."""
    if is_sinumerik_trace(head):
        return "sinumerik_trace"
    kind = sniff_ae_kind(head)
    return "csv" if kind == "tiepie_csv" else kind


def refusal_reason(head: bytes) -> str | None:
    """Why a file whose kind :func:`sniff_kind` did not find is refused, when it is not
    simply an unsupported format; else None.

    The kind is decided from the first :data:`HEAD_BYTES` (64 KiB) of an upload. A text
    file that fills them without two complete table rows, because a line is longer than
    the window, is likely a CSV too wide to be recognised: that is said, not "unsupported".
    """
    if len(head) < HEAD_BYTES or not is_text(head) or table_rows(head) >= 2:
        return None
    if head.lstrip()[:1] in (b"<", b"{", b"[") or not any(d in head for d in b",;\t|"):
        return None  # markup or JSON on one line, or prose: not a table
    window = f"{HEAD_BYTES // 1024} KiB ({HEAD_BYTES} bytes)"
    lengths = [len(line) for line in _EOL.split(head)]  # the last one cut by the window
    if len(lengths) == 1:
        return (
            f"the first line is longer than the {window} the file format is recognised "
            "from: a CSV file's header line and first two data rows must fit in its first "
            f"{HEAD_BYTES // 1024} KiB (fewer or shorter column names)"
        )
    i = max(range(len(lengths)), key=lengths.__getitem__)
    if lengths[i] < HEAD_BYTES // 4:
        return None  # short lines: the text is no table, not a too wide one
    size = f"at least {lengths[i]}" if i == len(lengths) - 1 else str(lengths[i])
    return (
        f"line {i + 1} is {size} bytes long: the file format is recognised from its first "
        f"{window}, which must hold a CSV file's header line and first two data rows "
        "(fewer or shorter columns)"
    )
