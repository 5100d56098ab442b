"""SINUMERIK writer: write -> parse round trips, value-on-change and row omission."""

from __future__ import annotations

import io
import re
from datetime import UTC, datetime

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.ingest.sinumerik import parse_sinumerik
from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from backend.ingest.trace import SignalKind

NAMES = [
    "/Nck/!SD/nckServoDataCmdPos2ndEnc64 [u1, {a}]",
    "/Nck/!SD/nckServoDataActPos1stEnc64 [u1, {a}]",
    "/Nck/!SD/nckServoDataActPos2ndEnc32 [u1, {a}]",
    "/Nck/!SD/nckServoDataCmdVelCtrlIn64 [u1, {a}]",
    "/Nck/!SD/nckServoDataActVelMot64 [u1, {a}]",
    "/Nck/!SD/nckServoDataActCurr32 [u1, {a}]",
    "/Nck/!SD/nckServoDataCmdTorque64 [u1, {a}]",
    "/Nck/!SD/nckServoDataDrvLoad64 [u1, {a}]",
    "/Nck/!SEMA/lag [u1, {a}]",
    "/Channel/!SEMA/aaStat [u1, {a}]",
    "/Nck/!GD2/someOemValue",
]


def _roundtrip(signals, **kwargs):
    buf = io.BytesIO()
    write_sinumerik(buf, signals, start_time=datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC), **kwargs)
    return buf.getvalue(), parse_sinumerik(buf.getvalue(), rotary_axes={7})


@st.composite
def signal_sets(draw):
    n_signals = draw(st.integers(1, 5))
    length = draw(st.integers(1, 120))
    out = []
    for _ in range(n_signals):
        name = draw(st.sampled_from(NAMES)).format(a=draw(st.sampled_from([1, 2, 7])))
        interval = draw(st.sampled_from([0.000125, 0.001, 0.002, 0.004, 0.008]))
        n = max(1, length * 2 // round(interval / 0.001 + 1))
        # step-like values with repeats, so value-on-change and row omission happen
        levels = draw(
            st.lists(
                st.floats(-1e4, 1e4, allow_nan=False, allow_subnormal=False), min_size=1, max_size=8
            )
        )
        picks = draw(st.lists(st.integers(0, len(levels) - 1), min_size=n, max_size=n))
        values = np.array([levels[p] for p in picks])
        rotary = "[u1, 7]" in name
        out.append(sinumerik_signal(name, values, interval, rotary=rotary, description="d"))
    return out


@settings(max_examples=80, deadline=None)
@given(signal_sets(), st.sampled_from([None, 6]))
def test_write_parse_round_trip(signals, decimals):
    _, trace = _roundtrip(signals, decimals=decimals)
    assert len(trace) == len(signals)
    for i, (a, b) in enumerate(zip(signals, trace, strict=True), start=1):
        assert b.id == f"f{i}"
        assert (b.name, b.kind, b.unit, b.axis) == (a.name, a.kind, a.unit, a.axis)
        assert b.interval == a.interval
        assert len(b) == len(a)
        np.testing.assert_allclose(b.time, a.time, rtol=0, atol=1e-12)
        if decimals is None:
            # full precision: exact up to the unit conversion's rounding
            np.testing.assert_allclose(b.value, a.value, rtol=1e-14, atol=0)
        else:
            # 6 decimals in the file unit (mm, mm/min, deg, rpm, A ...)
            scale = (
                1.0
                if b.file_unit in ("", "A", "Nm", "%")
                else {
                    "mm": 1e-3,
                    "mm/min": 1e-3 / 60,
                    "deg": np.pi / 180,
                    "deg/min": np.pi / 180 / 60,
                    "rpm": 2 * np.pi / 60,
                }[b.file_unit]
            )
            atol = 0.5e-6 * scale * (1 + 1e-9) + 1e-12 * np.abs(a.value).max()
            np.testing.assert_allclose(b.value, a.value, rtol=0, atol=atol)


def test_value_on_change_and_row_omission():
    pos = sinumerik_signal(
        "/Nck/!SEMA/measPos1 [u1, 1]", [0.0, 0.0, 0.001, 0.001, 0.001, 0.001], 0.002
    )
    cur = sinumerik_signal("/Nck/!SD/nckServoDataActCurr32 [u1, 1]", [1.0, 1.0, 2.0], 0.004)
    text, trace = _roundtrip([pos, cur])
    recs = re.findall(r"<rec [^>]*/>", text.decode())
    # rows at 0 (both), 0.004 (pos changes, cur unchanged -> only f1); all others omitted
    assert recs == [
        '<rec time="0.000000" f1="0.000000" f2="1.000000"/>',
        '<rec time="0.004000" f1="1.000000"/>',
        '<rec time="0.008000" f2="2.000000"/>',
    ]
    assert 'datapointCount="6"' in text.decode() and 'datapointCount="3"' in text.decode()
    p, c = trace
    np.testing.assert_allclose(p.value, pos.value)
    np.testing.assert_allclose(c.time, [0.0, 0.004, 0.008])
    np.testing.assert_allclose(c.value, [1.0, 1.0, 2.0])


def test_integer_types_written_as_integers_and_units():
    stat = sinumerik_signal("/Channel/!SEMA/aaStat [u1, 2]", [0, 4, 4, 0], 0.004)
    stat = type(stat)(**{**stat.__dict__, "data_type": "uword"})
    vel = sinumerik_signal("/Nck/!SD/nckServoDataCmdVelCtrlIn64 [u1, 2]", [0.0, 1 / 6], 0.002)
    text, trace = _roundtrip([stat, vel])
    assert 'f1="4"' in text.decode()
    assert 'f2="10000.000000"' in text.decode()  # 1/6 m/s = 10 m/min = 10000 mm/min
    assert trace.signals[1].kind is SignalKind.VELOCITY_SETPOINT


def test_rewrite_sample_keeps_every_value(tmp_path):
    from pathlib import Path

    root = Path(__file__).parents[3]
    sample = parse_sinumerik(root / "tests/data/sinumerik-trace/synthetic_Y1_trapezoid.xml")
    out = tmp_path / "again.xml"
    n_bytes = write_sinumerik(out, sample)
    assert n_bytes == out.stat().st_size
    again = parse_sinumerik(out)
    assert again.start_time == sample.start_time
    for a, b in zip(sample, again, strict=True):
        assert (a.name, a.interval, a.description) == (b.name, b.interval, b.description)
        np.testing.assert_allclose(b.value, a.value, rtol=0, atol=1e-15)


def test_writer_rejects_unusable_signals():
    with pytest.raises(ValueError, match="at least one"):
        write_sinumerik(io.BytesIO(), [])
    bad = sinumerik_signal("/Nck/!SEMA/measPos1 [u1, 1]", [0.0, np.nan], 0.002)
    with pytest.raises(ValueError, match="finite"):
        write_sinumerik(io.BytesIO(), [bad])


def test_docstring_examples_run(monkeypatch):
    import doctest
    from pathlib import Path

    monkeypatch.chdir(Path(__file__).parents[3])  # the examples use repo-relative paths

    from backend.ingest import sinumerik, sinumerik_writer

    for module in (sinumerik, sinumerik_writer):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__


def test_plain_arrays_mapping():
    _, trace = _roundtrip({"/Nck/!SEMA/measPos1 [u1, 3]": (np.array([0.0, 0.002, 0.002]), 0.004)})
    (sig,) = trace
    assert (sig.kind, sig.axis, sig.unit) == (SignalKind.POSITION_ACTUAL_1, 3, "m")
    np.testing.assert_allclose(sig.time, [0.0, 0.004, 0.008])
    np.testing.assert_allclose(sig.value, [0.0, 0.002, 0.002])


def test_start_time_naive_is_utc_and_milliseconds_kept():
    from datetime import timedelta, timezone

    sig = sinumerik_signal("/Nck/!SEMA/measPos1 [u1, 1]", [0.0], 0.004)
    for given_time in (
        datetime(2026, 5, 6, 7, 8, 9, 123456),
        datetime(2026, 5, 6, 9, 8, 9, 123456, tzinfo=timezone(timedelta(hours=2))),
    ):
        buf = io.BytesIO()
        write_sinumerik(buf, [sig], start_time=given_time)
        assert 'startTime="2026-05-06T07:08:09.123Z"' in buf.getvalue().decode()
        assert parse_sinumerik(buf.getvalue()).start_time == datetime(
            2026, 5, 6, 7, 8, 9, 123000, tzinfo=UTC
        )


def test_csv_trace_written_as_sinumerik_keeps_si_values():
    from backend.ingest.csv_trace import parse_csv_trace

    csv = b"time;x;iq;force\n0;1.5;0.1;10\n0.002;1.5;0.2;11\n0.004;2.5;0.2;12\n"
    trace = parse_csv_trace(csv, units={"x": "mm", "iq": "A", "force": "kN"})
    _, again = _roundtrip(trace, decimals=None)
    for a, b in zip(trace, again, strict=True):
        np.testing.assert_allclose(b.value, a.value, rtol=1e-14)
        np.testing.assert_allclose(b.time, a.time, atol=1e-12)
    assert [s.unit for s in again] == ["m", "A", ""]  # no unitsType for force: SI, unlabeled


def test_writer_refuses_non_uniform_sampling():
    from dataclasses import replace

    sig = sinumerik_signal("/Nck/!SEMA/measPos1 [u1, 1]", [0.0, 1.0, 2.0], 0.002)
    with pytest.raises(ValueError, match=r"not sampled every 0\.002 s"):
        write_sinumerik(io.BytesIO(), [replace(sig, time=np.array([0.0, 0.002, 0.01]))])
