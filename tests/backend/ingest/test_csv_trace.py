"""Generic CSV trace import: detection, units, forward-fill and clear errors."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from backend.ingest.csv_trace import UNITS, parse_csv_trace
from backend.ingest.errors import IngestError
from backend.ingest.trace import SignalKind


def test_semicolon_decimal_comma_header_units_and_metadata():
    text = (
        "Device;Scope 1\n"
        "Sample rate;1000 Hz\n"
        "\n"
        "time [ms];x (mm);iq\n"
        "0;1,5;0,1\n"
        "1;;0,2\n"
        "2;2,5;\n"
        "3;2,5;0,3\n"
    )
    trace = parse_csv_trace(text.encode("latin-1"), units={"iq": "A"})
    assert trace.format == "csv"
    assert trace.metadata["Device"] == "Scope 1"
    assert trace.metadata["Sample rate"] == "1000 Hz"
    assert (trace.metadata["delimiter"], trace.metadata["decimal"]) == (";", ",")
    x, iq = trace.signals
    assert (x.id, x.unit, x.file_unit, iq.unit) == ("x", "m", "mm", "A")
    np.testing.assert_allclose(x.time, [0.0, 0.001, 0.002, 0.003])
    assert x.interval == pytest.approx(0.001)
    np.testing.assert_allclose(x.value, [1.5e-3, 1.5e-3, 2.5e-3, 2.5e-3])  # forward-filled
    np.testing.assert_allclose(iq.value, [0.1, 0.2, 0.2, 0.3])


def test_comma_delimited_with_unit_mapping_and_kinds():
    text = "t,pos,speed\n0,0,0\n0.002,1,1500\n0.004,2,3000\n"
    trace = parse_csv_trace(
        text.encode(),
        units={"t": "s", "pos": "mm", "speed": "rpm"},
        kinds={"pos": "position_actual_1", "speed": SignalKind.MOTOR_SPEED},
        axis=2,
        axis_name="Y1",
    )
    pos, speed = trace.signals
    assert pos.kind is SignalKind.POSITION_ACTUAL_1 and speed.kind is SignalKind.MOTOR_SPEED
    assert (pos.axis, pos.axis_name) == (2, "Y1")
    np.testing.assert_allclose(pos.value, [0.0, 1e-3, 2e-3])
    np.testing.assert_allclose(speed.value, np.array([0, 1500, 3000]) * 2 * math.pi / 60)
    assert speed.unit == "rad/s"


def test_sinumerik_csv_export_columns_get_kind_unit_and_axis():
    text = (
        "time,+/Nck/!SD/nckServoDataActCurr32 [u1; 2],"
        "+/Nck/!SD/nckServoDataActPos1stEnc32 [u1; 2]\n"
        "0,1.5,10\n0.002,1.6,10.5\n"
    )
    iq, pos = parse_csv_trace(text.encode()).signals
    assert (iq.kind, iq.unit, iq.axis) == (SignalKind.IQ, "A", 2)
    assert (pos.kind, pos.unit, pos.file_unit) == (SignalKind.POSITION_ACTUAL_1, "m", "mm")
    np.testing.assert_allclose(pos.value, [0.010, 0.0105])


def test_tab_delimited_units_row_bom_and_trailing_delimiter():
    text = "\ufeffTime\tForce\tLoad\t\n[s]\t[kN]\t[%]\t\n0\t1\t50\t\n0.5\t2\t60\t\n1.0\t3\t70\t\n"
    force, load = parse_csv_trace(text.encode("utf-8")).signals
    assert (force.id, force.unit, load.unit) == ("Force", "N", "%")
    np.testing.assert_allclose(force.value, [1e3, 2e3, 3e3])
    assert force.interval == pytest.approx(0.5)


def test_leading_empty_cells_start_the_signal_later():
    text = "time;a;b\n0;1;\n1;2;\n2;3;7\n3;4;\n"
    a, b = parse_csv_trace(text.encode()).signals
    np.testing.assert_allclose(b.time, [2.0, 3.0])
    np.testing.assert_allclose(b.value, [7.0, 7.0])
    assert len(a) == 4


def test_no_header_needs_time_column():
    text = "0;1\n1;2\n2;3\n"
    with pytest.raises(IngestError, match=r"no time column found.*col1, col2"):
        parse_csv_trace(text.encode())
    (sig,) = parse_csv_trace(text.encode(), time_column="col1").signals
    assert sig.id == "col2"


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=40),
    st.sampled_from([(",", "."), (";", "."), (";", ","), ("\t", ","), ("|", ".")]),
)
def test_detection_round_trip(values, fmt):
    delim, dec = fmt
    lines = ["time" + delim + "v"]
    for i, v in enumerate(values):
        lines.append(f"{i * 0.001!r}{delim}{v!r}".replace(".", dec) if dec == "," else
                     f"{i * 0.001!r}{delim}{v!r}")  # fmt: skip
    trace = parse_csv_trace("\n".join(lines).encode(), units={"v": "mm"})
    np.testing.assert_allclose(trace.signals[0].value, np.array(values) * 1e-3, rtol=1e-15)


def _fails(data: bytes, status: int, *needles: str, **kwargs) -> None:
    with pytest.raises(IngestError) as info:
        parse_csv_trace(data, **kwargs)
    assert info.value.status_code == status, info.value.message
    for needle in needles:
        assert needle in info.value.message, info.value.message


def test_errors_name_the_problem():
    _fails(b"", 422, "0 bytes")
    _fails(b"\n\n  \n", 422, "blank")
    _fails(b"\x00\x01binary\x00", 415, "binary")
    _fails(b"just some words\nand more words\n", 422, "no column delimiter")
    _fails(b"time;x\nsome;words\n", 422, "no numeric data rows")
    _fails(b"time;x\n0;1\n1;abc\n2;3\n", 422, "line 3", "'abc'")
    text = b"time;x\n" + b"".join(b"%d;%d\n" % (i, i) for i in range(10)) + b"10;1.2.3\n"
    _fails(text, 422, "line 12", "'x'", "'1.2.3'")
    _fails(b"time;x\n0;1\n0;2\n1;3\n2;4\n3;5\n", 422, "line 3", "does not increase")
    _fails(b"time;x\n0;1\n1;2\n2;3\n", 422, "unknown unit 'furlong'", "'x'", units={"x": "furlong"})
    _fails(b"time;x\n0;1\n1;2\n2;3\n", 422, "'y'", "does not have", units={"y": "mm"})
    _fails(b"time;x\n0;1\n1;2\n2;3\n", 422, "unknown kind", kinds={"x": "banana"})
    _fails(
        b"time;x\n0;1\n1;2\n2;3\n",
        422,
        "time column 'time'",
        "unit must be a time",
        units={"time": "mm"},
    )
    _fails(b"time;x;y\n0;1;\n1;2;\n2;3;\n", 422, "column 'y' has no values")
    _fails(b"time;x\n0;1\n1;2\n2;3;4\n3;4\n4;5\n5;6\n", 422, "line 4", "3 fields")
    _fails(b"time;x\n0;1\n1;inf\n2;3\n3;4\n4;5\n", 422, "line 3", "not finite")
    _fails(b"time;time\n0;1\n1;2\n2;3\n", 422, "duplicate column")
    _fails(b"time\n0\n1\n2\n", 422, "no column delimiter")
    _fails(b"a;b\n0;1\n1;2\n", 422, "time column 'zz'", time_column="zz")


def test_stream_and_path_sources(tmp_path):
    data = b"time;x\n0;1\n1;2\n"
    path = tmp_path / "t.csv"
    path.write_bytes(data)
    for src in (data, io.BytesIO(data), path, str(path)):
        assert parse_csv_trace(src).signals[0].value.tolist() == [1.0, 2.0]


def test_unit_table_is_consistent():
    si = {"s", "m", "rad", "m/s", "rad/s", "m/s^2", "A", "V", "W", "N", "N*m", "%", ""}
    assert {unit for unit, _ in UNITS.values()} <= si
    assert UNITS["mm/min"][1] == pytest.approx(1 / 60_000)


def test_csv_module_errors_are_mapped():
    _fails(b"time;x\n0;1\n" + b"x" * 5000 + b'\n1;"a\x00"\n', 415, "NUL")
    _fails(b'time;x\n0;1\n1;"' + b"9" * 200_000 + b'"\n', 422, "unreadable CSV line")


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.lists(st.none() | st.floats(-1e9, 1e9, allow_nan=False), min_size=3, max_size=3),
        min_size=2,
        max_size=30,
    ),
    st.sampled_from([(";", ","), (",", "."), ("\t", ".")]),
)
def test_reader_agrees_with_cell_by_cell_reference(rows, fmt):
    """pandas' reader against Python's float() of every cell, forward-filled by hand.

    (Was: the np.loadtxt fast path against the cell-by-cell reader; both are gone.)
    """
    assume(all(any(r[j] is not None for r in rows) for j in range(3)))  # empty: an error
    delim, dec = fmt

    def cell(v: float | None) -> str:
        return "" if v is None else repr(v).replace(".", dec)

    lines = ["time" + delim + delim.join("abc")]
    lines += [delim.join([str(i), *map(cell, row)]) for i, row in enumerate(rows)]
    trace = parse_csv_trace(("\n".join(lines) + "\n").encode(), units=dict.fromkeys("abc", "1"))
    signals = {s.id: s for s in trace}
    for j, name in enumerate("abc"):
        written = [float(cell(r[j]).replace(",", ".")) if r[j] is not None else None for r in rows]
        present = [i for i, v in enumerate(written) if v is not None]
        expected, last = [], None
        for v in written[present[0] :]:
            last = v if v is not None else last
            expected.append(last)
        np.testing.assert_array_equal(signals[name].value, expected)
        np.testing.assert_array_equal(signals[name].time, np.arange(present[0], len(rows)))
