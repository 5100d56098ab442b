"""SINUMERIK trace parser: the synthetic sample, format variants and malformed files.

Expected values are read from the XML text with regular expressions and forward-filled
here in plain Python, independently of the parser's iterparse/numpy path.
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.ingest.errors import IngestError
from backend.ingest.sinumerik import (
    VARIABLES,
    base_variable,
    is_sinumerik_trace,
    parse_sinumerik,
    split_name,
    variable_info,
)
from backend.ingest.trace import SignalKind

DATA = Path(__file__).parents[2] / "data" / "sinumerik-trace"
SAMPLE = DATA / "synthetic_Y1_trapezoid.xml"
SAMPLE_TEXT = SAMPLE.read_text(encoding="utf-8")

_ATTR = re.compile(r'(\w+)="([^"]*)"')
_MM = 1e-3
_MM_MIN = 1e-3 / 60.0


def _independent_signals(text: str) -> dict[str, dict[str, object]]:
    """Read dataSignals and forward-fill their rec values with plain Python."""
    signals: dict[str, dict[str, object]] = {}
    for line in re.findall(r"<dataSignal [^>]*/>", text):
        attrs = dict(_ATTR.findall(line))
        signals[attrs["id"]] = {
            "name": attrs["name"],
            "interval": float(attrs["interval"]),
            "count": int(attrs["datapointCount"]),
            "writes": [],
        }
    for line in re.findall(r"<rec [^>]*/>", text):
        attrs = dict(_ATTR.findall(line))
        t = float(attrs.pop("time"))
        for key, value in attrs.items():
            signals[key]["writes"].append((t, float(value)))  # type: ignore[attr-defined]
    for sig in signals.values():
        writes: list[tuple[float, float]] = sig["writes"]  # type: ignore[assignment]
        interval: float = sig["interval"]  # type: ignore[assignment]
        filled = []
        w = 0
        last = math.nan
        for j in range(sig["count"]):  # type: ignore[call-overload]
            t_j = j * interval
            while w < len(writes) and writes[w][0] <= t_j + 1e-9:
                last = writes[w][1]
                w += 1
            filled.append(last)
        sig["filled"] = filled
        sig["n_writes"] = len(writes)
    return signals


EXPECTED = {
    # id: (kind, SI unit, scale file -> SI, interval s, datapointCount)
    "f1": (SignalKind.POSITION_SETPOINT, "m", _MM, 0.002, 1500),
    "f2": (SignalKind.POSITION_ACTUAL_1, "m", _MM, 0.002, 1500),
    "f3": (SignalKind.VELOCITY_SETPOINT, "m/s", _MM_MIN, 0.002, 1500),
    "f4": (SignalKind.CONTROL_DEVIATION, "m", _MM, 0.002, 1500),
    "f5": (SignalKind.IQ, "A", 1.0, 0.002, 1500),
    "f6": (SignalKind.POSITION_ACTUAL_1, "m", _MM, 0.004, 750),
    "f7": (SignalKind.UNKNOWN, "", 1.0, 0.004, 750),
}


@pytest.fixture(scope="module")
def sample():
    return parse_sinumerik(SAMPLE, axis_names={2: "Y1"})


def test_sample_signals_kinds_units_intervals_counts(sample):
    assert sample.format == "sinumerik"
    assert sample.version == "01.00.03.02"
    assert [s.id for s in sample] == list(EXPECTED)
    for sig in sample:
        kind, unit, _, interval, count = EXPECTED[sig.id]
        assert sig.kind is kind, sig.id
        assert sig.unit == unit, sig.id
        assert sig.interval == pytest.approx(interval)
        assert len(sig) == count
        assert sig.axis == 2
        assert sig.axis_name == "Y1"
        assert sig.time.dtype == np.float64 and sig.value.dtype == np.float64
        np.testing.assert_allclose(sig.time, np.arange(count) * interval, atol=1e-12)
    assert sample.by_id("f7").name == "/Channel/!SEMA/aaStat [u1, 2]"
    assert sample.by_id("f7").variable == "aaStat"
    assert sample.by_id("f5").description == "Torque-prod. Current act. Val. i(q) (32 bit)"
    assert sample.by_id("f5").data_type == "float"
    assert sample.axes == [2]


def test_sample_forward_filled_values_match_independent_reading(sample):
    ref = _independent_signals(SAMPLE_TEXT)
    for sig in sample:
        scale = EXPECTED[sig.id][2]
        expected = np.array(ref[sig.id]["filled"]) * scale
        assert not np.isnan(expected).any()
        np.testing.assert_allclose(sig.value, expected, rtol=0, atol=1e-15, err_msg=sig.id)
        # value-on-change really happened in this file: fewer writes than samples
        assert ref[sig.id]["n_writes"] <= len(sig)
    # the file really omits rows and writes values only on change
    assert ref["f6"]["n_writes"] < 750
    assert ref["f1"]["n_writes"] < 1500


def test_sample_physical_values(sample):
    assert sample.find(SignalKind.POSITION_SETPOINT).value[-1] == pytest.approx(0.1)  # 100 mm
    v = sample.find(SignalKind.VELOCITY_SETPOINT).value
    assert v.max() == pytest.approx(10000 * _MM_MIN)  # 10 m/min
    assert set(np.unique(sample.by_id("f7").value)) == {0.0, 4.0}
    header = sample.frames[0]
    assert header.start_time is not None and header.start_time.isoformat().startswith(
        "2026-11-30T08:15:02.250"
    )
    assert header.stop_inc == pytest.approx(2.998)
    assert header.drop_outs == 0
    assert sample.sample_rates["servoSampleRate"] == pytest.approx(0.002)
    assert sample.sample_rates["ipo1SampleRate"] == pytest.approx(0.004)


def test_sources_path_bytes_and_stream_agree(sample):
    raw = SAMPLE.read_bytes()
    for other in (
        parse_sinumerik(raw),
        parse_sinumerik(io.BytesIO(raw)),
        parse_sinumerik(str(SAMPLE)),
    ):
        for a, b in zip(sample, other, strict=True):
            np.testing.assert_array_equal(a.value, b.value)


def test_sniff():
    assert is_sinumerik_trace(SAMPLE.read_bytes()[:4096])
    assert not is_sinumerik_trace(b"time;x\n0;1\n")
    assert not is_sinumerik_trace(b"<?xml version='1.0'?><other/>")


def test_variable_table():
    assert split_name("/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 7]") == (
        "nckServoDataActPos1stEnc64",
        7,
    )
    assert split_name("/Nck/!SD/nckServoDataActCurr32 [u1; 3]") == ("nckServoDataActCurr32", 3)
    assert split_name("/Nck/!SEMA/measPos1") == ("measPos1", None)
    assert base_variable("nckServoDataCtrlDev32") == "nckServoDataCtrlDev"
    assert base_variable("measPos1") == "measPos1"
    speed = variable_info("/Nck/!SD/nckServoDataActVelMot64 [u1, 1]")
    assert speed.kind is SignalKind.MOTOR_SPEED and speed.rule.unit == "rad/s"
    assert speed.rule.scale == pytest.approx(2 * math.pi / 60)
    rot = variable_info("/Nck/!SEMA/measPos1 [u1, 7]", rotary=True)
    assert rot.rule.unit == "rad" and rot.rule.scale == pytest.approx(math.pi / 180)
    assert variable_info("/Nck/!SD/nckServoDataCmdTorque64 [u1, 1]").rule.unit == "N*m"
    assert variable_info("/Nck/!SD/nckServoDataDrvLoad32 [u1, 1]").rule.unit == "%"
    assert variable_info("/Nck/!SEMA/lag [u1, 1]").kind is SignalKind.FOLLOWING_ERROR
    assert variable_info("/Nck/!SD/nckServoDataContDev64 [u1, 1]").kind is (
        SignalKind.CONTOUR_DEVIATION
    )
    # unknown variable: kind unknown, unit from unitsType
    unknown = variable_info("/Nck/!SD/somethingNew [u1, 1]", "posn")
    assert unknown.kind is SignalKind.UNKNOWN and unknown.rule.unit == "m"
    assert all(not k.endswith(("32", "64")) for k in VARIABLES)


# --- format variants -------------------------------------------------------------------

HEAD = """<?xml version="1.0" encoding="utf-8" ?>
<traceSession version="01.00.03.02">
<traceCaptureSetup_V20>
 <sampleRateSettings servoSampleRate="0.002" ipo1SampleRate="0.004"/>
</traceCaptureSetup_V20>
<traceData dataFrames="1">
 <dataFrame>
  <frameHeader dropOuts="0" startTime="2026-01-01T00:00:00.000Z" stopInc="0.010000"/>
"""
TAIL = """ </dataFrame>
</traceData>
</traceSession>
"""


def _signal(sid: str, name: str, interval: float, count: int, dtype: str = "double") -> str:
    return (
        f'  <dataSignal key="s{sid[1:]}" unitsType="posn" name="{name}" datapointCount="{count}" '
        f'description="" interval="{interval:.6f}" dataType="{dtype}" id="{sid}"/>\n'
    )


def test_multi_axis_file_linear_and_rotary():
    text = (
        HEAD
        + _signal("f1", "/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 1]", 0.002, 6)
        + _signal("f2", "/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 7]", 0.002, 6)
        + _signal("f3", "/Nck/!SD/nckServoDataActCurr32 [u1, 7]", 0.004, 3, "float")
        + '  <rec time="0.000000" f1="1.000000" f2="90.000000" f3="0.5"/>\n'
        + '  <rec time="0.002000" f1="2.000000"/>\n'
        + '  <rec time="0.006000" f2="180.000000"/>\n'
        + '  <rec time="0.008000" f3="-0.5"/>\n'
        + TAIL
    )
    trace = parse_sinumerik(text.encode(), rotary_axes={7}, axis_names={1: "X1", 7: "C1"})
    assert trace.axes == [1, 7]
    x, c, ic = trace.signals
    assert (x.axis, x.axis_name, x.unit) == (1, "X1", "m")
    assert (c.axis, c.axis_name, c.unit) == (7, "C1", "rad")
    np.testing.assert_allclose(x.value, [1e-3, 2e-3, 2e-3, 2e-3, 2e-3, 2e-3])
    np.testing.assert_allclose(c.value, np.deg2rad([90, 90, 90, 180, 180, 180]))
    np.testing.assert_allclose(ic.time, [0.0, 0.004, 0.008])
    np.testing.assert_allclose(ic.value, [0.5, 0.5, -0.5])
    assert [s.id for s in trace.select(axis=7)] == ["f2", "f3"]
    assert trace.find(SignalKind.IQ, axis=7) is ic
    assert trace.find(SignalKind.IQ, axis=1) is None


def test_32_and_64_bit_variants_same_kind_and_scale():
    text = (
        HEAD
        + _signal("f1", "/Nck/!SD/nckServoDataActPos1stEnc32 [u1, 1]", 0.002, 2, "float")
        + _signal("f2", "/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 1]", 0.002, 2, "double")
        + _signal("f3", "/Nck/!SD/nckServoDataCtrlDev32 [u1, 1]", 0.002, 2, "float")
        + _signal("f4", "/Nck/!SD/nckServoDataCtrlDev64 [u1, 1]", 0.002, 2, "double")
        + '  <rec time="0.000000" f1="12.5" f2="12.500000000001" f3="0.25" f4="0.25"/>\n'
        + '  <rec time="0.002000" f1="13"/>\n'
        + TAIL
    )
    a32, a64, d32, d64 = parse_sinumerik(text.encode())
    assert a32.kind is a64.kind is SignalKind.POSITION_ACTUAL_1
    assert d32.kind is d64.kind is SignalKind.CONTROL_DEVIATION
    assert (a32.data_type, a64.data_type) == ("float", "double")
    np.testing.assert_allclose(a32.value, [0.0125, 0.013])
    np.testing.assert_allclose(a64.value, [0.0125, 0.0125], rtol=1e-12)
    np.testing.assert_array_equal(d32.value, d64.value)


def test_extra_setup_blocks_are_ignored(sample):
    extra = """<traceDisplaySetup_V20>
 <chart id="c1"><signal key="s1" color="red"/><axis min="0" max="1"/></chart>
 <rec time="99" f1="junk"/>
</traceDisplaySetup_V20>
<traceCaptureSetup>
 <sampleRateSettings servoSampleRate="0.999" ipo1SampleRate="0.999"/>
 <signalSettings><signal key="s1" name="/Nck/!SD/old [u1, 9]" unitsType="posn"/></signalSettings>
 <dataSignal id="f99" name="/Nck/!SD/notInAFrame" interval="1"/>
</traceCaptureSetup>
"""
    trigger = """ <triggerSettings><startTrigger type="none" value="0"/></triggerSettings>
</traceCaptureSetup_V20>"""
    text = SAMPLE_TEXT.replace("</traceCaptureSetup_V20>", trigger, 1)
    text = text.replace('<traceData dataFrames="1">', extra + '<traceData dataFrames="1">', 1)
    trace = parse_sinumerik(text.encode())
    assert [s.id for s in trace] == [s.id for s in sample]
    for a, b in zip(sample, trace, strict=True):
        np.testing.assert_array_equal(a.value, b.value)
    assert trace.sample_rates["servoSampleRate"] == pytest.approx(0.002)


def test_two_frames():
    frame = re.search(r" <dataFrame>.*</dataFrame>\n", SAMPLE_TEXT, re.S)
    assert frame is not None
    text = SAMPLE_TEXT.replace(frame.group(0), frame.group(0) * 2)
    trace = parse_sinumerik(text.encode())
    assert len(trace.frames) == 2 and len(trace) == 14
    assert [s.frame for s in trace] == [0] * 7 + [1] * 7


def test_missing_datapoint_count_extends_to_stop_inc():
    text = (
        HEAD
        + '  <dataSignal name="/Nck/!SEMA/measPos1 [u1, 1]" interval="0.002" id="f1"/>\n'
        + '  <rec time="0.000000" f1="1"/>\n  <rec time="0.004000" f1="2"/>\n'
        + TAIL
    )
    (sig,) = parse_sinumerik(text.encode())
    np.testing.assert_allclose(sig.time, [0, 0.002, 0.004, 0.006, 0.008, 0.010])
    np.testing.assert_allclose(sig.value, [1e-3, 1e-3, 2e-3, 2e-3, 2e-3, 2e-3])


# --- malformed files: each an IngestError with status and a message naming the problem --


def _write(tmp_path: Path, data: bytes | str, name: str = "bad.xml") -> Path:
    path = tmp_path / name
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def _fails(path_or_bytes, status: int, *needles: str) -> IngestError:
    with pytest.raises(IngestError) as info:
        parse_sinumerik(path_or_bytes)
    err = info.value
    assert err.status_code == status, err.message
    for needle in needles:
        assert needle in err.message, err.message
    return err


def test_truncated_xml(tmp_path):
    raw = SAMPLE.read_bytes()
    cut = raw[: len(raw) // 2]
    line = cut.count(b"\n") + 1
    _fails(_write(tmp_path, cut), 422, "not well-formed", f"line {line}", "truncated")


def test_unknown_schema_version(tmp_path):
    text = SAMPLE_TEXT.replace('version="01.00.03.02"', 'version="02.01.00.00"', 1)
    _fails(_write(tmp_path, text), 415, "schema version", "02.01.00.00")


def test_missing_schema_version(tmp_path):
    text = SAMPLE_TEXT.replace(' version="01.00.03.02"', "", 1)
    _fails(_write(tmp_path, text), 415, "no version")


def test_non_numeric_rec_value(tmp_path):
    lines = SAMPLE_TEXT.splitlines(keepends=True)
    rec_lines = [i for i, line in enumerate(lines) if "<rec " in line]
    target = rec_lines[100]
    lines[target] = re.sub(r'f5="[^"]*"', 'f5="12,5x"', lines[target])
    err = _fails(
        _write(tmp_path, "".join(lines)), 422, f"line {target + 1}", "rec #101", "f5", "'12,5x'"
    )
    assert "nckServoDataActCurr32" in err.message
    assert "time=0.200000" in err.message


def test_non_numeric_time(tmp_path):
    text = SAMPLE_TEXT.replace('<rec time="0.004000"', '<rec time="soon"', 1)
    _fails(_write(tmp_path, text), 422, "rec #3", "'soon'")


def test_empty_frame_without_recs(tmp_path):
    text = re.sub(r"  <rec [^>]*/>\n", "", SAMPLE_TEXT)
    _fails(_write(tmp_path, text), 422, "dataFrame 1", "no rec")


def test_empty_frame_element(tmp_path):
    text = re.sub(r"<dataFrame>.*</dataFrame>", "<dataFrame></dataFrame>", SAMPLE_TEXT, flags=re.S)
    _fails(_write(tmp_path, text), 422, "dataFrame 1", "no dataSignal")


def test_no_trace_data(tmp_path):
    text = re.sub(r"<traceData.*</traceData>\n", "", SAMPLE_TEXT, flags=re.S)
    _fails(_write(tmp_path, text), 422, "no <traceData>")


def test_zero_byte_file(tmp_path):
    _fails(_write(tmp_path, b""), 415, "0 bytes")


@pytest.mark.parametrize(
    "data",
    [b"time;x\n0;1\n", b"PK\x03\x04\x14\x00\x00\x00", b"\x00\x01\x02\xff" * 100, "é,ü\n".encode()],
)
def test_not_xml(tmp_path, data):
    _fails(_write(tmp_path, data), 415, "not XML")


def test_other_xml_root(tmp_path):
    _fails(_write(tmp_path, b"<?xml version='1.0'?>\n<svg><g/></svg>"), 415, "<svg>")


def test_entity_declarations_refused(tmp_path):
    text = SAMPLE_TEXT.replace(
        "<traceSession", '<!DOCTYPE t [<!ENTITY a "aaaa">]>\n<traceSession', 1
    )
    _fails(_write(tmp_path, text), 415, "DTD")


def test_rec_names_undeclared_signal(tmp_path):
    text = SAMPLE_TEXT.replace('f7="4"/>', 'f7="4" f9="1.0"/>', 1)
    err = _fails(_write(tmp_path, text), 422, "rec #3", "f9", "no declared dataSignal")
    assert err.message.startswith("line 28, ")
    # from a stream that cannot seek, the same error without the line
    stream = io.BufferedReader(io.BytesIO(text.encode()))  # type: ignore[arg-type]
    stream.seekable = lambda: False  # type: ignore[method-assign]
    with pytest.raises(IngestError, match=r"^dataFrame 1, rec #3"):
        parse_sinumerik(stream)


def test_time_going_backwards(tmp_path):
    text = SAMPLE_TEXT.replace('<rec time="0.006000"', '<rec time="0.001000"', 1)
    _fails(_write(tmp_path, text), 422, "line 29,", "rec #4", "backwards")


def test_value_beyond_datapoint_count(tmp_path):
    text = SAMPLE_TEXT.replace('datapointCount="750"', 'datapointCount="10"', 1)
    _fails(_write(tmp_path, text), 422, "f6", "datapointCount=10")


def test_value_off_the_signal_grid(tmp_path):
    text = SAMPLE_TEXT.replace('<rec time="0.006000" ', '<rec time="0.006000" f6="1.0" ', 1)
    _fails(_write(tmp_path, text), 422, "f6", "off its 0.004 s sampling grid")


def test_bad_interval_and_missing_id(tmp_path):
    text = SAMPLE_TEXT.replace('interval="0.004000"', 'interval="fast"', 1)
    _fails(_write(tmp_path, text), 422, "f6", "interval", "'fast'")
    text = SAMPLE_TEXT.replace(' id="f3"', "", 1)
    _fails(_write(tmp_path, text), 422, "dataSignal #3", "no id")


def test_signal_never_written(tmp_path):
    text = re.sub(r' f7="[^"]*"', "", SAMPLE_TEXT)
    _fails(_write(tmp_path, text), 422, "f7", "no value")


def test_non_finite_value(tmp_path):
    text = SAMPLE_TEXT.replace('f5="2.794517"', 'f5="nan"', 1)
    _fails(_write(tmp_path, text), 422, "f5", "not finite")


def test_bad_start_time(tmp_path):
    text = SAMPLE_TEXT.replace('startTime="2026-11-30T08:15:02.250Z"', 'startTime="monday"', 1)
    _fails(_write(tmp_path, text), 422, "startTime", "'monday'")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    cut=st.integers(min_value=0, max_value=len(SAMPLE_TEXT.encode())),
    flips=st.lists(
        st.tuples(st.integers(0, len(SAMPLE_TEXT.encode()) - 1), st.integers(0, 255)),
        max_size=4,
    ),
)
def test_damaged_files_raise_only_ingest_error(cut, flips):
    raw = bytearray(SAMPLE.read_bytes()[:cut])
    for pos, byte in flips:
        if pos < len(raw):
            raw[pos] = byte
    try:
        trace = parse_sinumerik(bytes(raw))
    except IngestError as err:
        assert err.status_code in (415, 422)
        assert err.message
    else:
        assert len(trace) > 0


def test_streaming_keeps_memory_near_the_result_size(tmp_path):
    """A whole-document parse needs ~12x the file on the heap; streaming stays < 3x."""
    import tracemalloc

    from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik

    rng = np.random.default_rng(3)
    n = 20_000
    signals = [
        sinumerik_signal("/Nck/!SD/nckServoDataActPos1stEnc64 [u1, 1]", rng.normal(size=n), 0.002),
        sinumerik_signal("/Nck/!SD/nckServoDataActCurr32 [u1, 1]", rng.normal(size=n), 0.002),
        sinumerik_signal("/Nck/!SEMA/measPos1 [u1, 1]", rng.normal(size=n // 2), 0.004),
    ]
    path = tmp_path / "big.xml"
    size = write_sinumerik(path, signals)
    assert size > 1_000_000
    tracemalloc.start()
    try:
        trace = parse_sinumerik(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    result = sum(s.time.nbytes + s.value.nbytes for s in trace)
    # measured here: peak ~1.6x file (result arrays 0.6x); a whole-tree parse ~12x
    assert peak < 3.0 * size, (peak, result, size)


def test_forged_counts_and_intervals_are_refused(tmp_path):
    text = SAMPLE_TEXT.replace('datapointCount="750"', 'datapointCount="99999999999"', 1)
    _fails(_write(tmp_path, text), 422, "f6", "does not fit the frame")
    text = SAMPLE_TEXT.replace('interval="0.004000"', 'interval="1e-300"', 1)
    _fails(_write(tmp_path, text), 422, "f6", "interval", "outside")
    text = SAMPLE_TEXT.replace('<rec time="2.998000"', '<rec time="1e300"', 1)
    _fails(_write(tmp_path, text), 422, "f2", "samples")


def test_trace_signal_validates_its_arrays(sample):
    from dataclasses import replace

    sig = sample.by_id("f1")
    with pytest.raises(ValueError, match="equal length"):
        replace(sig, value=sig.value[:-1])
    with pytest.raises(ValueError, match="interval"):
        replace(sig, interval=0.0)
    with pytest.raises(KeyError):
        sample.by_id("f99")
    assert [s.id for s in sample.select(SignalKind.POSITION_ACTUAL_1)] == ["f2", "f6"]
