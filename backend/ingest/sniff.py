"""Recognise an uploaded file's kind from its first bytes (never from its name).

A composition of the format modules' own signature checks: the SINUMERIK trace parser's
and the AE readers'. A delimited-text table is reported as ``csv``; whether it is a
TiePie AE export or a generic trace is decided at ingest from the upload's fields.
"""

from __future__ import annotations

from backend.ingest.ae_records import HEAD_BYTES, sniff_ae_kind
from backend.ingest.sinumerik import is_sinumerik_trace

__all__ = ["HEAD_BYTES", "KINDS", "sniff_kind"]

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
