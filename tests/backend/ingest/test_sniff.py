"""Kinds recognised from content, on files written by the real libraries."""

from __future__ import annotations

import io
import wave

import numpy as np
import pytest
import scipy.io

from backend.ingest.sniff import HEAD_BYTES, sniff_kind
from tests.conftest import DATA


def _mat() -> bytes:
    buf = io.BytesIO()
    scipy.io.savemat(buf, {"tpd": {"Data": np.zeros(8), "SampleFrequency": 1e6}})
    return buf.getvalue()


def _wav() -> bytes:
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(8000)
        w.writeframes(b"\x00\x00" * 100)
    return buf.getvalue()


def _npy() -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.arange(10.0))
    return buf.getvalue()


@pytest.mark.parametrize(
    ("content", "kind"),
    [
        (_mat(), "mat"),
        (_wav(), "wav"),
        (_npy(), "npy"),
        (b"Sample frequency;1000000\nTime;Ch1\n0;0,001\n1e-6;0,002\n2e-6;0,003\n", "csv"),
        (b"t_s,x_mm\n0,1\n0.002,1.5\n0.004,2.0\n", "csv"),
        (b"TDSm\x00\x00\x00\x00", "tdms"),
        ((DATA / "sinumerik-trace" / "synthetic_Y1_trapezoid.xml").read_bytes(), "sinumerik_trace"),
    ],
)
def test_known_kinds(content: bytes, kind: str) -> None:
    assert sniff_kind(content[:HEAD_BYTES]) == kind


@pytest.mark.parametrize(
    "content",
    [
        bytes(range(256)) * 4,  # binary noise
        b"<html><body>not a trace</body></html>",
        b"just one line of text",
        b"SQLite format 3\x00" + b"\x00" * 200,  # SQLite, but not a Vallen database
    ],
)
def test_unknown_content(content: bytes) -> None:
    assert sniff_kind(content) is None
