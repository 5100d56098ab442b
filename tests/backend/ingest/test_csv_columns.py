"""CSV traces of other controls: the ``columns`` spec, names that say what a column is,
several axes per file, text columns, a fixed sample period, assumed units.

Every value read is checked against the text written (Python's ``float()`` of the cell,
through the ``csv`` module for the files in ``tests/data/csv``) times the exact SI factor.
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np
import pytest

from backend.ingest.csv_columns import KIND_ALIASES, ColumnSpec, parse_columns
from backend.ingest.csv_trace import parse_csv_trace
from backend.ingest.errors import IngestError
from backend.ingest.sniff import HEAD_BYTES, refusal_reason, sniff_kind
from backend.ingest.trace import SignalKind, file_axes
from tests.backend.ingest.mill_columns import AXES, MILL_COLUMNS
from tests.conftest import DATA

MM = 1e-3  # m per mm
MM_MIN = 1e-3 / 60.0  # m/s per mm/min
DEG = math.pi / 180.0  # rad per deg


def mill_csv(n: int = 50, seed: int = 3) -> tuple[bytes, dict[str, list[str]]]:
    """A mill-style export (the exact column names, no time column, negative positions,
    a text column) and the cells written, by column."""
    rng = np.random.default_rng(seed)
    cells: dict[str, list[str]] = {}
    for name in MILL_COLUMNS[:-1]:
        values = rng.normal(-150.0 if "Position" in name else 0.0, 40.0, n)
        cells[name] = [repr(round(float(v), int(rng.integers(0, 6)))) for v in values]
    cells["M1_sequence_number"] = [str(i) for i in range(n)]
    cells["Machining_Process"] = ["Prep" if i < 5 else f"Layer {i // 20 + 1} Up" for i in range(n)]
    lines = [",".join(MILL_COLUMNS)]
    lines += [",".join(cells[c][i] for c in MILL_COLUMNS) for i in range(n)]
    return ("\n".join(lines) + "\n").encode(), cells


def _fails(data: bytes, *needles: str, **kwargs) -> str:
    with pytest.raises(IngestError) as info:
        parse_csv_trace(data, **kwargs)
    assert info.value.status_code == 422, info.value.message
    for needle in needles:
        assert needle in info.value.message, info.value.message
    return info.value.message


# -- the columns spec ---------------------------------------------------------------------


def test_parse_columns_kinds_aliases_axes_and_units():
    spec = parse_columns(
        "position_setpoint=X1_CommandPosition:mm, position_actual@X=X1_ActualPosition,"
        " following_error=lag:um, velocity_setpoint=v_cmd:mm/min, velocity_actual=v:m/min,"
        " current@Y2=I:mA, torque=M:Nm, MOTOR_SPEED=n:rpm, iq=ratio:thing:%,"
        " load=/Nck/!SD/nckServoDataDrvLoad32 [u1, 2]"
    )
    assert spec["X1_CommandPosition"] == ColumnSpec(
        SignalKind.POSITION_SETPOINT, "X1_CommandPosition", "mm", None,
        "position_setpoint=X1_CommandPosition:mm",
    )  # fmt: skip
    got = {c: (s.kind.value, s.unit, s.axis_name) for c, s in spec.items()}
    assert got == {
        "X1_CommandPosition": ("position_setpoint", "mm", None),
        "X1_ActualPosition": ("position_actual_1", None, "X"),
        "lag": ("following_error", "um", None),
        "v_cmd": ("velocity_setpoint", "mm/min", None),
        "v": ("velocity_actual", "m/min", None),
        "I": ("iq", "mA", "Y2"),
        "M": ("torque_setpoint", "Nm", None),
        "n": ("motor_speed", "rpm", None),
        "ratio:thing": ("iq", "%", None),  # ':' inside the name stays, the unit is split off
        "/Nck/!SD/nckServoDataDrvLoad32 [u1, 2]": ("load", None, None),  # comma in brackets
    }
    assert parse_columns("") == {} and parse_columns(" , ") == {}
    assert KIND_ALIASES["current"] is SignalKind.IQ


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("X1_ActualPosition", "is not KIND=COLUMN"),
        ("=X1_ActualPosition", "is not KIND=COLUMN"),
        ("position_actual=", "is not KIND=COLUMN"),
        ("position_actual@=x", "is not KIND=COLUMN"),
        ("banana=x", "unknown kind 'banana'"),
        ("iq=x, current=x:A", "column 'x' is named twice"),
    ],
)
def test_parse_columns_errors_name_item_and_known_kinds(text, needle):
    with pytest.raises(IngestError) as info:
        parse_columns(text)
    message = info.value.message
    assert info.value.status_code == 422
    assert needle in message and "known kinds:" in message, message
    assert "position_actual_1" in message and "torque" in message  # values and aliases
    assert repr(text.split(",")[-1].strip()) in message or "named twice" in message


def test_columns_spec_checked_against_the_file():
    data, _ = mill_csv(10)
    spec = parse_columns("current@X1=X1_Current")
    message = _fails(data, "'current@X1=X1_Current'", "no column 'X1_Current'",
                     "X1_CurrentFeedback, X1_DCBusVoltage", "known kinds:",
                     columns=spec, sample_period_s=0.1)  # fmt: skip
    assert "Machining_Process" in message  # the file's columns, all of them
    _fails(data, "unknown unit 'furlong'", "'position_actual=X1_ActualPosition:furlong'",
           "mm/min", "known kinds:",
           columns=parse_columns("position_actual=X1_ActualPosition:furlong"),
           sample_period_s=0.1)  # fmt: skip
    _fails(data, "unit given twice", columns=parse_columns("position_actual=X1_ActualPosition:m"),
           units={"X1_ActualPosition": "mm"}, sample_period_s=0.1)  # fmt: skip
    # a text column named by the caller must be numbers: the line-level error
    _fails(data, "line 2, column 'Machining_Process': 'Prep' is not a number",
           columns=parse_columns("iq=Machining_Process"), sample_period_s=0.1)  # fmt: skip


def test_a_column_whose_name_ends_in_a_unit_is_still_found():
    data = b"t;Ch:1;Ch:2\n0;1;2\n1;3;4\n"
    trace = parse_csv_trace(data, columns=parse_columns("current=Ch:1, current@B=Ch:2:mA"))
    a, b = trace.signals
    assert (a.id, a.kind, a.unit, a.file_unit) == ("Ch:1", SignalKind.IQ, "A", "A")
    np.testing.assert_array_equal(b.value, [2e-3, 4e-3])
    assert trace.metadata["assumed_units"] == "t=s; Ch:1=A"


# -- mill-style exports: several axes, no time column, a text column ----------------------


def test_mill_export_needs_a_period_or_a_time_column():
    data, _ = mill_csv(10)
    message = _fails(data, "no time column found", "give sample_period_s (e.g. 0.1) or time_column")
    assert "X1_ActualPosition, X1_ActualVelocity" in message
    _fails(data, "time column 'time'", "not in the file", "X1_ActualPosition",
           time_column="time", sample_period_s=0.1)  # fmt: skip
    for bad in (0.0, -0.1, math.nan, math.inf):
        _fails(data, "sample_period_s must be a finite number > 0", sample_period_s=bad)


def test_mill_export_kinds_axes_units_and_values():
    data, cells = mill_csv(50)
    trace = parse_csv_trace(data, sample_period_s=0.1, axis_name="X", axis=7)
    assert file_axes(trace) == ["X1", "Y1", "Z1", "S1"]
    assert [s.id for s in trace] == MILL_COLUMNS[:-1]
    assert trace.metadata["ignored_columns"] == "Machining_Process"
    assert trace.metadata["sample_period_s"] == "0.1"
    named = {
        "ActualPosition": (SignalKind.POSITION_ACTUAL_1, "mm", MM),
        "CommandPosition": (SignalKind.POSITION_SETPOINT, "mm", MM),
        "ActualVelocity": (SignalKind.VELOCITY_ACTUAL, "mm/min", MM_MIN),
        "CommandVelocity": (SignalKind.VELOCITY_SETPOINT, "mm/min", MM_MIN),
        "CurrentFeedback": (SignalKind.IQ, "A", 1.0),
    }
    time = np.arange(50) * 0.1
    for s in trace:
        axis, _, what = s.id.partition("_")
        kind, unit, scale = named.get(what, (SignalKind.UNKNOWN, "", 1.0))
        assert (s.kind, s.file_unit) == (kind, unit), s.id
        # the axis is the file's own name; the upload's axis is not pushed onto it
        assert (s.axis, s.axis_name) == (None, axis if axis != "M1" else None), s.id
        written = np.array([float(c) for c in cells[s.id]])
        np.testing.assert_array_equal(s.value, written * scale if scale != 1.0 else written)
        np.testing.assert_array_equal(s.time, time)
        assert s.interval == pytest.approx(0.1, rel=1e-12)
    assert trace.by_id("X1_ActualPosition").value.min() < 0.0  # negative positions kept
    assumed = trace.metadata["assumed_units"].split("; ")
    assert assumed[:5] == [
        "X1_ActualPosition=mm",
        "X1_ActualVelocity=mm/min",
        "X1_CommandPosition=mm",
        "X1_CommandVelocity=mm/min",
        "X1_CurrentFeedback=A",
    ]
    assert len(assumed) == 20 and not any("Output" in a or "M1_" in a for a in assumed)


def test_mill_export_units_given_rotary_spindle_and_spec_override():
    data, cells = mill_csv(20)
    velocities = {f"{a}_{q}Velocity": "mm/s" for a in AXES for q in ("Actual", "Command")}
    trace = parse_csv_trace(
        data,
        sample_period_s=0.1,
        units={**velocities, "X1_DCBusVoltage": "V"},
        rotary_axes={"S1"},
        columns=parse_columns("current@X=X1_OutputCurrent, position_actual@X=X1_ActualPosition"),
    )
    assumed = trace.metadata["assumed_units"].split("; ")
    assert "S1_ActualPosition=deg" in assumed and "Y1_ActualPosition=mm" in assumed
    assert not any("Velocity" in a for a in assumed)

    def written(name: str) -> np.ndarray:
        return np.array([float(c) for c in cells[name]])

    v = trace.by_id("Y1_ActualVelocity")
    assert (v.unit, v.file_unit) == ("m/s", "mm/s")
    np.testing.assert_array_equal(v.value, written("Y1_ActualVelocity") * MM)
    s_pos = trace.by_id("S1_ActualPosition")
    assert (s_pos.unit, s_pos.file_unit) == ("rad", "deg")
    np.testing.assert_array_equal(s_pos.value, written("S1_ActualPosition") * DEG)
    np.testing.assert_array_equal(trace.by_id("X1_DCBusVoltage").value, written("X1_DCBusVoltage"))
    # the spec: OutputCurrent is the current of axis "X" now; CurrentFeedback of X1 stays X1's
    out, fb = trace.by_id("X1_OutputCurrent"), trace.by_id("X1_CurrentFeedback")
    assert (out.kind, out.axis_name, out.unit) == (SignalKind.IQ, "X", "A")
    assert (fb.kind, fb.axis_name) == (SignalKind.IQ, "X1")
    pos = trace.by_id("X1_ActualPosition")
    assert (pos.kind, pos.axis_name) == (SignalKind.POSITION_ACTUAL_1, "X")
    assert file_axes(trace) == ["X", "X1", "Y1", "Z1", "S1"]


def test_spec_kind_on_an_axis_replaces_the_kind_taken_from_a_name():
    data, _ = mill_csv(10)
    trace = parse_csv_trace(data, sample_period_s=0.1, columns=parse_columns("iq=X1_OutputCurrent"))
    out, fb = trace.by_id("X1_OutputCurrent"), trace.by_id("X1_CurrentFeedback")
    assert (out.kind, out.axis_name, out.file_unit) == (SignalKind.IQ, "X1", "A")
    # the user said which column is X1's current: CurrentFeedback is no longer taken as it
    assert (fb.kind, fb.file_unit, fb.unit) == (SignalKind.UNKNOWN, "", "")
    assert trace.find(SignalKind.IQ) is out
    assert "X1_CurrentFeedback" not in trace.metadata["assumed_units"]


def test_output_current_is_the_current_only_without_current_feedback():
    data = b"A1_OutputCurrent,A1_CurrentFeedback,B2_OutputCurrent\n1,2,3\n4,5,6\n"
    trace = parse_csv_trace(data, sample_period_s=0.5)
    kinds = {s.id: (s.kind, s.axis_name) for s in trace}
    assert kinds == {
        "A1_OutputCurrent": (SignalKind.UNKNOWN, "A1"),
        "A1_CurrentFeedback": (SignalKind.IQ, "A1"),
        "B2_OutputCurrent": (SignalKind.IQ, "B2"),
    }
    np.testing.assert_array_equal(trace.by_id("B2_OutputCurrent").time, [0.0, 0.5])


@pytest.mark.parametrize(
    "name", ["X1_CommandPosition", "X1 CommandPosition", "X1.CommandPosition",
             "x1_commandposition", "X1-Command_Position"],
)  # fmt: skip
def test_names_recognised_with_any_separator_and_case(name):
    data = f"time;{name};Other\n0;-1,5;1\n1;-2,5;2\n".encode()
    sig, other = parse_csv_trace(data, axis_name="Y").signals
    assert (sig.kind, sig.axis_name, sig.axis, sig.unit) == (
        SignalKind.POSITION_SETPOINT, name[:2], None, "m",
    )  # fmt: skip
    np.testing.assert_array_equal(sig.value, [-1.5 * MM, -2.5 * MM])
    assert (other.kind, other.axis_name) == (SignalKind.UNKNOWN, None)  # the file names axes


def test_without_axis_names_in_the_file_the_upload_axis_holds():
    data = b"time,pos,x_cmd\n0,1,1\n0.002,2,2\n"
    trace = parse_csv_trace(
        data, axis=2, axis_name="Y1", kinds={"pos": "position_actual"},
        columns=parse_columns("position_setpoint=x_cmd:um"),
    )  # fmt: skip
    pos, cmd = trace.signals
    assert (pos.axis, pos.axis_name, pos.kind) == (2, "Y1", SignalKind.POSITION_ACTUAL_1)
    assert (cmd.axis, cmd.axis_name, cmd.file_unit) == (2, "Y1", "um")
    # a kind given without a unit: the usual unit is assumed, and said
    assert pos.file_unit == "mm" and trace.metadata["assumed_units"] == "time=s; pos=mm"
    np.testing.assert_array_equal(cmd.value, [1e-6, 2e-6])


def test_spec_column_without_axis_in_a_multi_axis_file_takes_the_upload_axis():
    data = b"X1_ActualPosition,Y1_ActualPosition,Spindle power\n1,2,3\n4,5,6\n"
    trace = parse_csv_trace(
        data, sample_period_s=1.0, axis_name="Z", columns=parse_columns("load=Spindle power:%")
    )
    assert [s.axis_name for s in trace] == ["X1", "Y1", "Z"]
    assert trace.by_id("Spindle power").kind is SignalKind.LOAD


# -- text columns -------------------------------------------------------------------------


def test_text_column_rule_first_non_empty_cell_decides():
    data = b"time;x;phase;note\n0;1;;\n1;2;Prep;1\n2;3;Cut;oops\n3;4;;2\n"
    # 'phase' starts with a word: text, ignored; 'note' starts with a number: a stray word
    _fails(data, "line 4, column 'note': 'oops' is not a number")
    trace = parse_csv_trace(data.replace(b"oops", b"5"))
    assert [s.id for s in trace] == ["x", "note"]
    assert trace.metadata["ignored_columns"] == "phase"
    np.testing.assert_array_equal(trace.by_id("note").value, [1.0, 5.0, 2.0])
    # a text column of booleans, and a date column named like time while a period is given
    trace = parse_csv_trace(
        b"Timestamp,ok,v,w\n2024-05-01 10:00,True,1,3\n2024-05-01 10:01,False,2,4\n",
        sample_period_s=60,
    )
    assert [s.id for s in trace] == ["v", "w"]
    assert trace.metadata["ignored_columns"] == "Timestamp; ok"
    np.testing.assert_array_equal(trace.signals[0].time, [0.0, 60.0])
    _fails(b"Timestamp,v,w\n2024-05-01 10:00,1,3\n2024-05-01 10:01,2,4\n",
           "line 2, column 'Timestamp': '2024-05-01 10:00' is not a number",
           "give sample_period_s (e.g. 0.1) or time_column")  # fmt: skip
    _fails(b"a,b\nx,y\nz,w\n", "no numeric data rows")


# -- the sample files ---------------------------------------------------------------------


def _reference(path, delimiter: str, encoding: str) -> tuple[list[str], list[list[str]]]:
    with open(path, encoding=encoding, newline="") as f:
        rows = [r for r in csv.reader(f, delimiter=delimiter) if any(c.strip() for c in r)]
    return rows[0], rows[1:]


def test_mill_style_sample_file_against_the_csv_module():
    path = DATA / "csv" / "mill_style_synthetic.csv"
    header, rows = _reference(path, ",", "utf-8")
    assert header == MILL_COLUMNS
    trace = parse_csv_trace(path, sample_period_s=0.1, units={"X1_ActualVelocity": "mm/s"})
    assert file_axes(trace) == ["X1", "Y1", "Z1", "S1"]
    assert trace.metadata["ignored_columns"] == "Machining_Process"
    for j, name in enumerate(header[:-1]):
        s = trace.by_id(name)
        scale = {"m": MM, "m/s": MM if name == "X1_ActualVelocity" else MM_MIN}.get(s.unit, 1.0)
        np.testing.assert_array_equal(s.value, [float(r[j]) * scale for r in rows], err_msg=name)
    assert trace.by_id("Z1_CommandPosition").value.max() < 0.0
    assert len(trace.by_id("M1_sequence_number")) == len(rows) == 30


def test_mixed_sample_file_against_the_csv_module():
    path = DATA / "csv" / "mixed_synthetic.csv"
    with open(path, encoding="latin-1", newline="") as f:
        all_rows = [r for r in csv.reader(f, delimiter=";") if r]
    header, rows = all_rows[2], all_rows[3:]
    trace = parse_csv_trace(path)
    assert trace.metadata["Maschine"] == "Fräse 1"  # Latin-1 text above the header
    assert (trace.metadata["delimiter"], trace.metadata["decimal"]) == (";", ",")
    assert trace.metadata["ignored_columns"] == "Status"
    assert trace.metadata["assumed_units"] == (
        "/Nck/!SD/nckServoDataActPos1stEnc32 [u1; 2]=mm; "
        "/Nck/!SD/nckServoDataActCurr32 [u1; 2]=A; Y1 ActualPosition=mm"
    )
    time = np.array([float(r[0]) for r in rows]) * 1e-3
    expect = {
        header[1]: (SignalKind.POSITION_ACTUAL_1, 2, "AX2", MM),
        header[2]: (SignalKind.IQ, 2, "AX2", 1.0),
        "Y1_CommandPosition": (SignalKind.POSITION_SETPOINT, None, "Y1", MM),
        "Y1 ActualPosition": (SignalKind.POSITION_ACTUAL_1, None, "Y1", MM),
        "Spannung": (SignalKind.UNKNOWN, None, None, 1.0),
    }
    assert [s.id for s in trace] == list(expect)
    for j, (name, (kind, axis, axis_name, scale)) in enumerate(expect.items(), start=1):
        s = trace.by_id(name)
        assert (s.kind, s.axis, s.axis_name) == (kind, axis, axis_name), name
        cells = [r[j].replace(",", ".") for r in rows]
        values, last = [], None
        for c in cells:
            last = float(c) if c else last  # value on change: the last value holds
            values.append(last)
        np.testing.assert_array_equal(s.value, np.array(values) * scale, err_msg=name)
        np.testing.assert_array_equal(s.time, time)
    assert trace.by_id(header[1]).variable == "nckServoDataActPos1stEnc32"
    # the upload names one axis and the NC columns are of one: they are that axis
    one = parse_csv_trace(path, axis_name="Y1", rotary_axes={"Y1"})
    assert file_axes(one) == ["Y1"]
    assert one.signals[0].file_unit == "deg"  # rotary: the NC position is in degrees


def test_nc_columns_of_two_axes_keep_their_numbers():
    data = (
        b"time,/Nck/!SD/nckServoDataActPos1stEnc32 [u1; 2],/Nck/!SD/nckServoDataActPos1stEnc32"
        b" [u1; 3]\n0,1,2\n0.002,1.5,2.5\n"
    )
    trace = parse_csv_trace(data, axis_name="Y1")
    assert [(s.axis, s.axis_name) for s in trace] == [(2, "AX2"), (3, "AX3")]
    assert file_axes(trace) == ["AX2", "AX3"]


# -- reading details: encodings, blank lines, ragged rows, wide headers -------------------


def test_utf8_bom_and_non_ascii_header_start_the_data_at_the_right_byte():
    text = "\ufeffGerät;Fräse\nZeit;Weg °;Zustand\n0;1,5;läuft\n1;2,5;hält\n"
    trace = parse_csv_trace(text.encode("utf-8"), units={"Weg °": "deg"})
    (sig,) = trace.signals
    np.testing.assert_array_equal(sig.value, [1.5 * DEG, 2.5 * DEG])
    assert trace.metadata["Gerät"] == "Fräse"
    latin = parse_csv_trace(text[1:].encode("latin-1"), units={"Weg °": "deg"})
    np.testing.assert_array_equal(latin.signals[0].value, sig.value)


def test_line_numbers_count_blank_lines_and_crlf():
    data = b"meta;1 Hz\r\n\r\ntime;x\r\n0;1\r\n\r\n  \r\n1;2\r\n2;abc\r\n"
    _fails(data, "line 8, column 'x': 'abc' is not a number")
    _fails(b"time;x\n0;1\n\n1;2\n1;3\n", "line 5", "does not increase")
    _fails(b"time;x\n0;1\n1;2\n\n2;\n;4\n", "line 6, time column 'time': empty time")
    _fails(b"time;x\n0;1\n1;2\n\n2;-inf\n", "line 5, column 'x': '-inf' is not finite")


def test_trailing_delimiters_on_some_rows_are_tolerated():
    trace = parse_csv_trace(b"time;x\n0;1\n1;2;\n2;3;;\n3;4\n")
    np.testing.assert_array_equal(trace.signals[0].value, [1.0, 2.0, 3.0, 4.0])
    _fails(b"time;x\n0;1\n1;2;\n2;3;7\n", "line 4: 3 fields, but the header has 2 columns")
    _fails(b'time;x\n0;1\n1;"2\n2;3\n', "unreadable CSV data")


def test_quoted_cells_and_mixed_decimal_marks():
    data = b'"time";"x [mm]";"tag"\n"0";"1,5";"a;b"\n"1";"2,5";"c"\n2;3.5;d\n'
    trace = parse_csv_trace(data)
    assert trace.metadata["decimal"] == ","  # the majority: a dot is read too
    np.testing.assert_array_equal(trace.signals[0].value, [1.5 * MM, 2.5 * MM, 3.5 * MM])
    assert trace.metadata["ignored_columns"] == "tag"


def test_header_longer_than_the_sniffing_window():
    names = [f"Channel_{i:05d}_ActualPosition_filtered" for i in range(2000)]
    header = ",".join(names).encode()
    assert len(header) > HEAD_BYTES
    data = (
        header
        + b"\n"
        + b"\n".join(b",".join(b"%d" % (i + j) for j in range(2000)) for i in range(3))
    )
    assert sniff_kind(data[:HEAD_BYTES]) is None
    reason = refusal_reason(data[:HEAD_BYTES])
    assert reason is not None and "first line is longer than the 64 KiB (65536 bytes)" in reason
    # the parser itself reads it whole
    trace = parse_csv_trace(data, sample_period_s=0.01)
    assert len(trace) == 2000 and trace.signals[-1].value.tolist() == [1999.0, 2000.0, 2001.0]
    assert file_axes(trace) == []


def test_refusal_reason_only_for_wide_text_tables():
    wide_row = b",".join(b"1.25" for _ in range(20_000))
    data = b"a,b\n" + wide_row + b"\n" + wide_row + b"\n" + wide_row + b"\n"
    reason = refusal_reason(data[:HEAD_BYTES])
    assert reason is not None and "line 2 is at least" in reason and "64 KiB" in reason
    wide = b"a,b\n" + wide_row[:40_000] + b"\n" + wide_row + b"\n"
    reason = refusal_reason(wide[:HEAD_BYTES])
    assert reason is not None and "line 2 is 40000 bytes long" in reason
    assert refusal_reason(b"line, of text\n" * 10_000) is None  # fills the window, short lines
    assert refusal_reason(b'[{"a": 1, "b": 2}, ' * 10_000) is None  # JSON on one line
    assert refusal_reason(b"<html>" + b"x, " * 30_000) is None
    assert refusal_reason(bytes(range(256)) * 512) is None  # binary
    assert refusal_reason(b"t,x\n" + wide_row[:9_999]) is None  # less than the window: all


def test_mill_export_is_sniffed_as_csv():
    data, _ = mill_csv(400)
    assert sniff_kind(data[:HEAD_BYTES]) == "csv"
    sample = (DATA / "csv" / "mill_style_synthetic.csv").read_bytes()
    assert sniff_kind(sample[:HEAD_BYTES]) == "csv"
    assert sniff_kind((DATA / "csv" / "mixed_synthetic.csv").read_bytes()) == "csv"
    assert sniff_kind(b"Prices are 10, 20 or 30 and more\nno table here, 1 number\n") is None


def test_stream_source_and_io_bytes():
    data, cells = mill_csv(5)
    trace = parse_csv_trace(io.BytesIO(data), sample_period_s=0.1)
    assert trace.by_id("M1_CURRENT_FEEDRATE").value.tolist() == [
        float(c) for c in cells["M1_CURRENT_FEEDRATE"]
    ]
