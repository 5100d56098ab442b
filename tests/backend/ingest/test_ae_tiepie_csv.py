"""TiePie Multi Channel CSV: the sample file, tolerant variants, and malformed files."""

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.ingest.ae_records import read_ae, sniff_ae_kind
from backend.ingest.errors import IngestError

DATA = Path(__file__).parents[2] / "data" / "tiepie"
CSV = DATA / "synthetic_Y1_plus_10000.csv"


def write(tmp_path: Path, text: str, name: str = "capture.csv") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_sample_file() -> None:
    cap = read_ae(CSV)
    assert cap.kind == "tiepie_csv"
    (rec,) = cap.records
    ref = np.loadtxt(CSV, delimiter=";", skiprows=8)
    assert rec.samples.shape == (131072,)
    np.testing.assert_array_equal(rec.samples, ref[:, 1])
    assert rec.sample_rate_hz == 1e6
    assert rec.channel == "Ch1" and rec.pretrigger == 0
    assert rec.timestamp is not None and rec.timestamp.isoformat() == "2026-11-30T08:15:04"
    assert cap.metadata["header"]["Record length"] == "131072"
    assert cap.metadata["time_column"] == "Time (s)"


def test_decimal_comma_tab_sample_numbers_and_channels_in_mv(tmp_path: Path) -> None:
    rows = "\n".join(
        f"{i}\t{i * 2e-6:.6f}".replace(".", ",") + f"\t{i},5\t-{i},25" for i in range(100)
    )
    text = "Sample rate\t2 MHz\nPre samples\t10\n\nSample\tTime (s)\tCh1 (mV)\tCh2 (mV)\n" + rows
    cap = read_ae(write(tmp_path, text))
    assert [r.channel for r in cap.records] == ["Ch1", "Ch2"]
    ch1, ch2 = cap.records
    assert cap.metadata["decimal_comma"] and cap.metadata["separator"] == "\t"
    assert cap.metadata["sample_number_column"] == "Sample"
    np.testing.assert_allclose(ch1.samples, (np.arange(100) + 0.5) * 1e-3)
    np.testing.assert_allclose(ch2.samples, -(np.arange(100) + 0.25) * 1e-3)
    assert ch1.sample_rate_hz == pytest.approx(500e3)  # the time column wins over the header
    assert ch1.pretrigger == 10


def test_comma_separated_without_time_takes_header_rate(tmp_path: Path) -> None:
    text = "Samplerate,1.25e6\n" + "\n".join(f"{v:.5f},{-v:.5f}" for v in np.linspace(0, 1, 50))
    cap = read_ae(write(tmp_path, text))
    assert len(cap.records) == 2
    assert cap.records[0].sample_rate_hz == 1.25e6
    assert cap.metadata["sample_rate_source"] == "header 'Samplerate'"


def test_single_column_uses_upload_rate_and_negative_time_gives_pretrigger(
    tmp_path: Path,
) -> None:
    bare = write(tmp_path, "\n".join(f"{v:.4f}" for v in np.sin(np.arange(64))))
    cap = read_ae(bare, sample_rate_hz=1e6)
    assert cap.records[0].samples.size == 64
    assert cap.metadata["sample_rate_source"] == "upload metadata"
    with pytest.raises(IngestError, match="no sample rate") as e:
        read_ae(bare)
    assert e.value.status_code == 422
    text = "Time;Ch1\n" + "\n".join(f"{(i - 5) * 1e-6:.6f};{i * 1e-3}" for i in range(20))
    rec = read_ae(write(tmp_path, text, "pre.csv")).records[0]
    assert rec.pretrigger == 5 and rec.sample_rate_hz == pytest.approx(1e6)


def _sample_lines() -> list[str]:
    return CSV.read_text().splitlines()[:400]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda ls: ls.__setitem__(300, ls[300].replace(";", ",")), r"line 301: expected 2 fields"),
        (lambda ls: ls.__setitem__(200, "0.000192;abc"), r"line 201, column 'Ch1 \(V\)': 'abc'"),
        (lambda ls: ls.__setitem__(150, "0.000142;0.1;0.2"), r"line 151: expected 2 fields"),
        (lambda ls: ls.__setitem__(100, "0.5;0.1"), r"time column is not evenly spaced"),
    ],
)
def test_malformed_rows_are_named(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    lines = _sample_lines()
    edit(lines)
    with pytest.raises(IngestError, match=message) as e:
        read_ae(write(tmp_path, "\n".join(lines)))
    assert e.value.status_code == 422


@pytest.mark.parametrize(
    ("text", "status", "message"),
    [
        ("", 422, "empty"),
        ("\n\n  \n", 422, "empty"),
        ("Multi Channel export\nDate;today\n", 422, "no table of numbers"),
        ("a;b\nc;d\ne;f\n", 422, "no table of numbers"),
    ],
)
def test_empty_and_tableless_files(tmp_path: Path, text: str, status: int, message: str) -> None:
    with pytest.raises(IngestError, match=message) as e:
        read_ae(write(tmp_path, text))
    assert e.value.status_code == status


def test_sniffing_text() -> None:
    head = CSV.read_bytes()[:65536]
    assert sniff_ae_kind(head, "x.csv") == "tiepie_csv"
    assert sniff_ae_kind(head, None) == "tiepie_csv"
    assert sniff_ae_kind(b"hello world, no numbers here", "notes.md") is None


def test_quotes_trailing_separators_ms_time_and_split_date(tmp_path: Path) -> None:
    rows = "\n".join(f'"{i * 0.002:.3f}";"{i * 1e-3:.4f}";' for i in range(50))
    text = 'Date;30-11-2026\nTime;08:15:04\nRecord length;60\n"Time (ms)";"Ch1 (V)";\n' + rows
    cap = read_ae(write(tmp_path, text))
    (rec,) = cap.records
    assert rec.sample_rate_hz == pytest.approx(500e3)  # 2 us steps written in ms
    assert rec.timestamp is not None and rec.timestamp.isoformat() == "2026-11-30T08:15:04"
    assert cap.metadata["warnings"] == ["header record length 60 but 50 data rows"]
    np.testing.assert_allclose(rec.samples, np.arange(50) * 1e-3)


def test_settings_file_gives_the_rate_for_a_bare_csv(tmp_path: Path) -> None:
    from backend.ingest.ae_tiepie_csv import read_settings, settings_sample_rate

    settings = write(tmp_path, "Instrument;Handyscope HS4\nSample frequency;1,25 MHz\n", "s.txt")
    values = read_settings(settings)
    assert values["Instrument"] == "Handyscope HS4"
    fs = settings_sample_rate(values)
    assert fs == 1.25e6
    bare = write(tmp_path, "\n".join(f"{v:.4f}" for v in np.sin(np.arange(64))))
    assert read_ae(bare, sample_rate_hz=fs).records[0].sample_rate_hz == 1.25e6
    with pytest.raises(IngestError, match="empty"):
        read_settings(write(tmp_path, "\n\n", "e.txt"))


@settings(max_examples=150, deadline=None)
@given(
    edits=st.lists(
        st.tuples(
            st.integers(0, 299),
            st.sampled_from(["drop", "dup", "text", "swap", "blank", "cut"]),
            st.text(alphabet=';,\t.-e0123456789abc "', max_size=12),
        ),
        max_size=6,
    ),
    rate=st.one_of(st.none(), st.just(1e6)),
)
def test_mutated_csv_gives_only_ingest_errors(edits, rate) -> None:  # type: ignore[no-untyped-def]
    lines = _sample_lines()[:300]
    for at, op, text in edits:
        at = min(at, len(lines) - 1)
        if op == "drop" and len(lines) > 1:
            del lines[at]
        elif op == "dup":
            lines.insert(at, lines[at])
        elif op == "text":
            lines[at] = lines[at] + text
        elif op == "swap":
            lines[at] = lines[at].replace(";", text[:1] or ",")
        elif op == "blank":
            lines[at] = ""
        elif op == "cut":
            lines[at] = lines[at][: len(text)]
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "m.csv"
        p.write_text("\n".join(lines))
        try:
            cap = read_ae(p, sample_rate_hz=rate)
        except IngestError as e:
            assert e.status_code in (415, 422) and e.message
            # the parser names the problem itself, not through the catch-all wrapper
            assert not e.message.startswith("invalid tiepie_csv file"), e.message
        else:
            assert cap.records and all(r.samples.size for r in cap.records)
