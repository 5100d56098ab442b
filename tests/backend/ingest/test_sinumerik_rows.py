"""The SINUMERIK parser's jitted row reader against expat's callbacks, value for value.

Each file is parsed twice: with the row scanner (``FAST_ROWS``) and with expat's
callbacks reading every row (the reference, the path the parser took before the
scanner). Small chunks put chunk boundaries inside rows, attributes and numbers.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.ingest import _sinumerik_recs as recs
from backend.ingest import sinumerik_xml
from backend.ingest.errors import IngestError
from backend.ingest.sinumerik import parse_sinumerik
from backend.ingest.trace import Trace

HEAD = """<?xml version="1.0" encoding="utf-8" ?>
<traceSession version="01.00.03.02">
<traceData dataFrames="1">
 <dataFrame>
  <frameHeader dropOuts="0" startTime="2026-11-30T08:15:02.250Z" stopInc="{stop}"/>
  <dataSignal id="f1" name="/Nck/!SD/nckServoDataCmdPos1stEnc64 [u1, 2]" interval="0.002"/>
  <dataSignal id="f2" name="/Nck/!SD/nckServoDataActCurr32 [u1, 2]" interval="0.004"/>
"""
TAIL = """ </dataFrame>
</traceData>
</traceSession>
"""


def _rows(n: int, seed: int = 0) -> list[str]:
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        attrs = [f'time="{k * 0.002:.6f}"', f'f1="{rng.normal(0, 100):.6f}"']
        if k % 2 == 0:
            attrs.append(f'f2="{rng.normal(0, 3):.6f}"')
        rows.append(f"  <rec {' '.join(attrs)}/>\n")
    return rows


def _doc(rows: list[str]) -> bytes:
    stop = f"{(len(rows) - 1) * 0.002:.6f}"
    return (HEAD.format(stop=stop) + "".join(rows) + TAIL).encode()


def _both(data: bytes, chunk: int, monkeypatch: pytest.MonkeyPatch) -> tuple[Trace, Trace]:
    monkeypatch.setattr(sinumerik_xml, "CHUNK_BYTES", chunk)
    monkeypatch.setattr(sinumerik_xml, "FAST_ROWS", True)
    fast = parse_sinumerik(data)
    monkeypatch.setattr(sinumerik_xml, "FAST_ROWS", False)
    slow = parse_sinumerik(data)
    return fast, slow


def _assert_same(fast: Trace, slow: Trace) -> None:
    assert [s.id for s in fast] == [s.id for s in slow]
    for a, b in zip(fast, slow, strict=True):
        assert a.time.tobytes() == b.time.tobytes(), a.id  # bit for bit, -0.0 included
        assert a.value.tobytes() == b.value.tobytes(), a.id


def _variants() -> dict[str, list[str]]:
    base = _rows(400)
    out = {"plain": base}
    odd = list(base)
    odd[50] = "  <!-- a comment between rows -->\n"
    odd[52] = odd[52].replace('f1="', "f1 = '").replace('" f2', "' f2", 1)
    odd[120] = odd[120].replace("/>", "></rec>")
    odd[121] = odd[121].replace("/>", ">\n  </rec >")
    odd[130] = odd[130].replace("/>", "> text inside </rec>")
    odd[200] = re.sub(r'f1="([^"]*)"', r'f1="\g<1>1234567891"', odd[200])  # 17+ digits
    odd[201] = re.sub(r'f1="-?([^"]*)"', 'f1="+1.5E+02"', odd[201])
    odd[202] = re.sub(r'f1="[^"]*"', 'f1="-0.000000"', odd[202])
    odd[203] = re.sub(r'f1="[^"]*"', 'f1="&#49;2.5"', odd[203])  # a character reference
    odd[204] = re.sub(r'f1="[^"]*"', 'f1=" 7.25 "', odd[204])  # float() strips blanks
    odd[205] = re.sub(r'f1="[^"]*"', 'f1="1e-30"', odd[205])  # exponent beyond 10**22
    odd[206] = re.sub(r'f1="[^"]*"', 'f1=".5"', odd[206])
    odd[207] = odd[207].replace("<rec ", "<rec\n\t")
    odd[300] = "  <marker/>\n"  # an element the scanner does not read, then rows again
    out["odd"] = odd
    return out


@pytest.mark.parametrize("chunk", [7, 64, 333, 4096, 1 << 16])
@pytest.mark.parametrize("variant", ["plain", "odd"])
def test_scanner_reads_what_the_callbacks_read(variant, chunk, monkeypatch):
    data = _doc(_variants()[variant])
    fast, slow = _both(data, chunk, monkeypatch)
    _assert_same(fast, slow)
    setpoint = fast.find("position_setpoint", axis=2)
    assert setpoint is not None and len(setpoint) == 400


def test_scanner_really_reads_rows(monkeypatch):
    """Guard against a scanner that always hands back: most rows must come through it."""
    seen = []
    real = recs.scan_recs

    def counting(*args):
        out = real(*args)
        seen.append(out[2])
        return out

    monkeypatch.setattr(recs, "scan_recs", counting)
    monkeypatch.setattr(sinumerik_xml, "CHUNK_BYTES", 4096)
    parse_sinumerik(_doc(_rows(2000)))
    assert sum(seen) > 1900, sum(seen)


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        ('f1="oops"', ["rec #301", "value 'oops' is not a number", "line "]),
        ('f9="1.0"', ["rec #301", "f9='1.0' names no declared dataSignal"]),
        ("", ["rec #301", "no time attribute"]),
    ],
)
def test_errors_in_scanned_rows_name_the_row(change, needles, monkeypatch):
    rows = _rows(400)
    if change:
        rows[300] = re.sub(r'f1="[^"]*"', change, rows[300])
    else:
        rows[300] = re.sub(r'time="[^"]*" ', "", rows[300])
    monkeypatch.setattr(sinumerik_xml, "CHUNK_BYTES", 2048)
    for fast in (True, False):
        monkeypatch.setattr(sinumerik_xml, "FAST_ROWS", fast)
        with pytest.raises(IngestError) as info:
            parse_sinumerik(_doc(rows))
        for needle in needles:
            assert needle in info.value.message, info.value.message


def test_malformed_xml_inside_scanned_rows_is_expats_error(monkeypatch):
    rows = _rows(400)
    rows[300] = rows[300].replace('" f1', '"f1')  # no blank between attributes
    dup = _rows(400)
    dup[310] = dup[310].replace("/>", ' f1="2.0"/>')  # an attribute twice
    monkeypatch.setattr(sinumerik_xml, "CHUNK_BYTES", 2048)
    first_row_line = HEAD.count("\n") + 1
    for data, row in ((_doc(rows), 300), (_doc(dup), 310)):
        with pytest.raises(IngestError) as info:
            parse_sinumerik(data)
        assert info.value.status_code == 422
        line = first_row_line + row
        assert f"not well-formed at line {line}," in info.value.message, info.value.message


_DECIMAL = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(lambda x: f"{x:.6f}"),
    st.from_regex(r"\A[+-]?([0-9]{1,20}(\.[0-9]{0,20})?|\.[0-9]{1,20})([eE][+-]?[0-9]{1,4})?\Z"),
)


@settings(max_examples=400, deadline=None)
@given(_DECIMAL)
def test_number_conversion_is_floats(text):
    """The scanner's numbers equal float()'s, bit for bit (Clinger's fast path or float())."""
    row = f'<rec time="0" f1="{text}"/>'.encode()
    buf = np.frombuffer(row, np.uint8)
    keys = np.frombuffer(b"timef1", np.uint8)
    key_off = np.array([0, 4, 6], dtype=np.int64)
    n = buf.size // 4 + 1
    out_rec, out_key = np.empty(n, np.int32), np.empty(n, np.int32)
    out_val, out_slow = np.empty(n, np.float64), np.empty(3 * n, np.int32)
    status, consumed, n_rec, n_val, n_slow, _ = recs.scan_recs(
        buf, keys, key_off, False, out_rec, out_key, out_val, out_slow, recs.POW10
    )
    assert (status, consumed, n_rec, n_val) == (recs.NEED_MORE, buf.size, 1, 2)
    slow = {
        int(out_slow[3 * j]): bytes(row[out_slow[3 * j + 1] : out_slow[3 * j + 2]])
        for j in range(n_slow)
    }
    got = float(slow[1]) if 1 in slow else float(out_val[1])
    assert np.float64(got).tobytes() == np.float64(float(text)).tobytes(), (text, got)
