"""MAT, TDMS, Vallen, WAV and .npy readers on real files and on broken copies of them."""

import datetime as dt
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import soundfile
import vallenae as vae
from nptdms import TdmsFile

from backend.ingest.ae_mat import datenum_to_datetime
from backend.ingest.ae_records import HEAD_BYTES, read_ae, sniff_ae_kind
from backend.ingest.errors import IngestError

DATA = Path(__file__).parents[2] / "data"
MAT = DATA / "tiepie" / "synthetic_tpd_struct.mat"
TRADB = DATA / "vallen-steel-plate" / "sample.tradb"
PRIDB = DATA / "vallen-steel-plate" / "sample.pridb"
TDMS = DATA / "nptdms"


def broken(tmp_path: Path, src: Path, data: bytes, name: str | None = None) -> Path:
    p = tmp_path / (name or src.name)
    p.write_bytes(data)
    return p


@pytest.mark.parametrize(
    ("path", "kind"),
    [
        (MAT, "mat"),
        (TRADB, "vallen_tradb"),
        (PRIDB, "vallen_pridb"),
        (TDMS / "raw1.tdms", "tdms"),
        (DATA / "tiepie" / "synthetic_Y1_plus_10000.csv", "tiepie_csv"),
    ],
)
def test_sniffing_by_content_not_name(path: Path, kind: str) -> None:
    head = path.read_bytes()[:HEAD_BYTES]
    assert sniff_ae_kind(head, path.name) == kind
    assert sniff_ae_kind(head, "renamed.csv") == kind


def test_renamed_binary_is_refused_as_the_claimed_format(tmp_path: Path) -> None:
    p = broken(tmp_path, TRADB, TRADB.read_bytes(), "capture.csv")
    with pytest.raises(IngestError, match="vallen_tradb file, not the claimed tiepie_csv") as e:
        read_ae(p, kind="tiepie_csv")
    assert e.value.status_code == 415
    assert read_ae(p).kind == "vallen_tradb"  # unclaimed, the content decides
    junk = broken(tmp_path, TRADB, bytes(range(256)) * 20, "capture.mat")
    with pytest.raises(IngestError, match="not a known AE file format") as e:
        read_ae(junk)
    assert e.value.status_code == 415
    with pytest.raises(IngestError, match="unknown AE format") as e:
        read_ae(p, kind="xlsx")
    assert e.value.status_code == 415


def test_empty_file(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="empty") as e:
        read_ae(broken(tmp_path, MAT, b"", "empty.mat"))
    assert e.value.status_code == 422


# --- MATLAB tpd struct -------------------------------------------------------------------


def test_mat_tpd_struct_array() -> None:
    cap = read_ae(MAT)
    ref = scipy.io.loadmat(MAT, simplify_cells=True)["tpd"]
    assert cap.kind == "mat" and len(cap.records) == len(ref) == 3
    for i, (rec, el) in enumerate(zip(cap.records, ref, strict=True)):
        np.testing.assert_array_equal(rec.samples, np.ravel(el["Data"]))
        assert rec.sample_rate_hz == el["SampleFrequency"] == 1e6
        assert rec.pretrigger == int(el["PreSampleCount"])
        assert rec.index == i
        assert rec.timestamp == datenum_to_datetime(float(el["DateTime"]))
    # datenum 739951 is 2025-11-30 (MATLAB: datestr(739951) = 30-Nov-2025)
    assert cap.records[0].timestamp is not None
    assert cap.records[0].timestamp.date() == dt.date(2025, 11, 30)
    assert datenum_to_datetime(738000.5) == dt.datetime(2020, 7, 28, 12, 0)


def test_mat_variants(tmp_path: Path) -> None:
    data = np.arange(2000.0).reshape(1000, 2) * 1e-3  # a matrix: one channel per column
    p = tmp_path / "two.mat"
    scipy.io.savemat(p, {"tpd": {"Data": data, "PreSampleCount": 7.0}})
    with pytest.raises(IngestError, match=r"tpd\(1\): no SampleFrequency"):
        read_ae(p)
    cap = read_ae(p, sample_rate_hz=2e6)
    assert [r.channel for r in cap.records] == ["Ch1", "Ch2"]
    np.testing.assert_array_equal(cap.records[1].samples, data[:, 1])
    assert cap.records[0].pretrigger == 7 and cap.records[0].timestamp is None
    q = tmp_path / "other.mat"
    scipy.io.savemat(q, {"x": np.ones(10)})
    with pytest.raises(IngestError, match="no 'tpd' struct"):
        read_ae(q)
    r = tmp_path / "text.mat"
    scipy.io.savemat(r, {"tpd": {"Data": "hello", "SampleFrequency": 1e6}})
    with pytest.raises(IngestError, match="Data must be a numeric"):
        read_ae(r)


@pytest.mark.parametrize("keep", [130, 4000, 1_000_000, 3_000_000])
def test_truncated_mat(tmp_path: Path, keep: int) -> None:
    p = broken(tmp_path, MAT, MAT.read_bytes()[:keep])
    with pytest.raises(IngestError) as e:
        read_ae(p)
    assert e.value.status_code == 422


def test_mat_v73_is_refused_clearly(tmp_path: Path) -> None:
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .".ljust(128, b" ")
    with pytest.raises(IngestError, match=r"v7\.3"):
        read_ae(broken(tmp_path, MAT, head + b"\x89HDF\r\n" + bytes(100)))


# --- NI TDMS -----------------------------------------------------------------------------


def test_tdms_scaling_and_wf_increment() -> None:
    cap = read_ae(TDMS / "raw1.tdms")
    tdms = TdmsFile.read(TDMS / "raw1.tdms")
    ch = tdms["Layer Data"]["First  Channel"]
    rec = cap.records[0]
    assert rec.channel == "Layer Data/First  Channel"
    slope = ch.properties["NI_Scale[1]_Linear_Slope"]
    # DAQmx raw data: int16 ADC codes (raw scaler 0); the record is their linear scaling, V
    codes = ch.read_data(scaled=False)[0]
    assert codes.dtype == np.int16
    np.testing.assert_allclose(rec.samples, codes * slope, rtol=1e-12)
    assert rec.sample_rate_hz == pytest.approx(1 / ch.properties["wf_increment"])
    assert rec.timestamp == dt.datetime(2016, 12, 15, 22, 35, 21, tzinfo=dt.UTC)
    assert len(cap.records) == 7


def test_tdms_big_endian_and_relative_time() -> None:
    cap = read_ae(TDMS / "big_endian.tdms")
    assert [r.channel for r in cap.records] == [
        "Measured Data/Amplitude sweep",
        "Measured Data/Phase sweep",
    ]
    assert cap.records[0].samples.size == 3500 and cap.records[0].sample_rate_hz == 1000.0
    assert cap.records[0].timestamp is None  # 1904-01-01: LabVIEW's "relative time"
    assert read_ae(TDMS / "Digital_Input.tdms").records[0].sample_rate_hz == 2000.0


def test_tdms_with_a_corrupt_segment(tmp_path: Path) -> None:
    raw = bytearray((TDMS / "big_endian.tdms").read_bytes())
    second = raw.find(b"TDSm", 4)
    raw[second + 28 : second + 60] = b"\xab" * 32  # garbage in the 2nd segment's metadata
    with pytest.raises(IngestError, match="corrupt TDMS file") as e:
        read_ae(broken(tmp_path, TDMS / "big_endian.tdms", bytes(raw)))
    assert e.value.status_code == 422
    with pytest.raises(IngestError, match="no numeric channel"):
        read_ae(broken(tmp_path, TDMS / "raw1.tdms", (TDMS / "raw1.tdms").read_bytes()[:40]))


# --- Vallen ------------------------------------------------------------------------------


def test_tradb_alone_is_a_complete_capture() -> None:
    cap = read_ae(TRADB)
    with vae.io.TraDatabase(str(TRADB)) as tra:
        ref = list(tra.iread())
    assert cap.kind == "vallen_tradb" and len(cap.records) == 4
    assert cap.metadata["trai"] == [1, 2, 3, 4]
    for rec, r in zip(cap.records, ref, strict=True):
        np.testing.assert_array_equal(rec.samples, r.data)
        assert rec.sample_rate_hz == 5e6 and rec.pretrigger == 500
        assert rec.channel == str(r.channel) and rec.time_s == pytest.approx(r.time)
        assert rec.threshold_v == pytest.approx(100e-6, rel=0.01)  # 40 dB_AE


def test_pridb_adds_the_instruments_hit_table() -> None:
    cap = read_ae(PRIDB)
    assert cap.kind == "vallen_pridb" and cap.records == ()
    assert cap.instrument_hits is not None and len(cap.instrument_hits) == 4
    first = cap.instrument_hits[0]
    assert first["trai"] == 1 and first["channel"] == "3" and first["counts"] == 2180
    assert first["amplitude_db"] == pytest.approx(93.36, abs=0.01)
    assert cap.metadata["start"] == "2019-09-20 10:54:52"


def test_broken_vallen_files(tmp_path: Path) -> None:
    half = broken(tmp_path, TRADB, TRADB.read_bytes()[:20_000])
    with pytest.raises(IngestError) as e:
        read_ae(half)
    assert e.value.status_code == 422
    # a SQLite file without Vallen's tables is no AE format
    import sqlite3

    other = tmp_path / "other.db"
    with sqlite3.connect(other) as con:
        con.execute("CREATE TABLE t (x)")
    con.close()
    with pytest.raises(IngestError, match="not a known AE file format") as e:
        read_ae(other)
    assert e.value.status_code == 415
    copy = tmp_path / "copy.tradb"
    shutil.copy(TRADB, copy)
    with pytest.raises(IngestError, match="not the claimed vallen_pridb"):
        read_ae(copy, kind="vallen_pridb")


# --- WAV and .npy ------------------------------------------------------------------------


def test_wav_float_and_pcm(tmp_path: Path) -> None:
    x = np.sin(np.arange(4000) * 0.3) * 0.5
    f = tmp_path / "f.wav"
    soundfile.write(f, np.column_stack([x, -x]), 192000, subtype="FLOAT")
    cap = read_ae(f)
    assert cap.kind == "wav" and len(cap.records) == 2
    np.testing.assert_allclose(cap.records[1].samples, -x, atol=1e-7)
    assert cap.records[0].sample_rate_hz == 192000
    p = tmp_path / "p.wav"
    soundfile.write(p, x, 96000, subtype="PCM_16")
    rec = read_ae(p).records[0]
    np.testing.assert_allclose(rec.samples, x, atol=2 / 2**15)  # full scale = 1 V
    with pytest.raises(IngestError, match="unreadable WAV"):
        read_ae(broken(tmp_path, p, p.read_bytes()[:30], "short.wav"))


def test_npy(tmp_path: Path) -> None:
    p = tmp_path / "x.npy"
    np.save(p, np.arange(12, dtype=np.float32).reshape(6, 2))
    with pytest.raises(IngestError, match="carry no sample rate"):
        read_ae(p)
    cap = read_ae(p, sample_rate_hz=1e6)
    assert [r.samples.tolist() for r in cap.records] == [[0, 2, 4, 6, 8, 10], [1, 3, 5, 7, 9, 11]]
    q = tmp_path / "obj.npy"
    np.save(q, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(IngestError, match="object arrays are refused"):
        read_ae(q, sample_rate_hz=1e6)
    nan = tmp_path / "nan.npy"
    np.save(nan, np.array([0.0, np.nan]))
    with pytest.raises(IngestError, match="sample 1 is nan"):
        read_ae(nan, sample_rate_hz=1e6)
    with pytest.raises(IngestError, match="sample rate must be"):
        read_ae(p, sample_rate_hz=-1.0)


def test_pridb_hits_match_tradb_records_by_trai() -> None:
    from backend.ingest.ae_vallen import match_instrument_hits

    tra, pri = read_ae(TRADB), read_ae(PRIDB)
    rows = match_instrument_hits(tra, pri)
    assert [r["trai"] for r in rows if r] == [1, 2, 3, 4]
    assert [r["channel"] for r in rows if r] == [rec.channel for rec in tra.records]
