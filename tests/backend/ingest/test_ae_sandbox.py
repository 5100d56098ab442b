"""The sandbox: limits hold, and every failure of a hostile file is an IngestError."""

import signal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from backend.ingest.ae_records import AECapture, read_ae
from backend.ingest.ae_sandbox import SandboxLimits, _death_message, read_ae_sandboxed
from backend.ingest.errors import IngestError

DATA = Path(__file__).parents[2] / "data"
FILES = [
    DATA / "tiepie" / "synthetic_tpd_struct.mat",
    DATA / "vallen-steel-plate" / "sample.tradb",
    DATA / "vallen-steel-plate" / "sample.pridb",
    DATA / "nptdms" / "raw1.tdms",
    DATA / "nptdms" / "big_endian.tdms",
]


def test_same_capture_as_in_process() -> None:
    path = DATA / "vallen-steel-plate" / "sample.tradb"
    boxed = read_ae_sandboxed(path)
    local = read_ae(path)
    assert boxed.kind == local.kind and len(boxed.records) == len(local.records)
    for a, b in zip(boxed.records, local.records, strict=True):
        np.testing.assert_array_equal(a.samples, b.samples)
        assert (a.sample_rate_hz, a.channel, a.threshold_v) == (
            b.sample_rate_hz,
            b.channel,
            b.threshold_v,
        )


def test_reader_errors_come_back_unchanged(tmp_path: Path) -> None:
    p = tmp_path / "x.csv"
    p.write_text("a\n1\n2\n3\n")
    with pytest.raises(IngestError, match="no sample rate") as e:
        read_ae_sandboxed(p)
    assert e.value.status_code == 422


def test_size_time_and_memory_limits(tmp_path: Path) -> None:
    csv = DATA / "tiepie" / "synthetic_Y1_plus_10000.csv"
    with pytest.raises(IngestError, match="exceeds the limit") as e:
        read_ae_sandboxed(csv, limits=SandboxLimits(max_file_bytes=1_000_000))
    assert e.value.status_code == 413
    with pytest.raises(IngestError, match="longer than") as e:
        read_ae_sandboxed(csv, limits=SandboxLimits(timeout_s=0.001))
    assert e.value.status_code == 422
    # an address space smaller than the interpreter already uses: every allocation fails
    with pytest.raises(IngestError) as e:
        read_ae_sandboxed(csv, limits=SandboxLimits(memory_bytes=32 * 2**20))
    assert e.value.status_code in (413, 422)
    empty = tmp_path / "empty.tdms"
    empty.write_bytes(b"")
    with pytest.raises(IngestError, match="empty"):
        read_ae_sandboxed(empty)


def test_death_messages() -> None:
    assert "resource limits (SIGXCPU)" in _death_message(-signal.SIGXCPU)
    assert "crashed on this file (SIGSEGV)" in _death_message(-signal.SIGSEGV)
    assert "exit code 1" in _death_message(1)


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    which=st.integers(0, len(FILES) - 1),
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=8),
)
def test_mutated_real_files_give_only_ingest_errors(
    tmp_path: Path, which: int, cut: float, flips: list[tuple[float, int]]
) -> None:
    src = FILES[which]
    data = bytearray(src.read_bytes())
    for pos, byte in flips:
        data[int(pos * (len(data) - 1))] = byte
    data = data[: max(1, int(cut * len(data)))] if cut < 0.9 else data
    p = tmp_path / ("fuzz" + src.suffix)
    p.write_bytes(bytes(data))
    try:
        result = read_ae_sandboxed(p, limits=SandboxLimits(timeout_s=20.0))
    except IngestError as e:
        assert e.status_code in (413, 415, 422)
        assert e.message
    else:
        assert isinstance(result, AECapture)


def test_stored_uploads_without_their_suffix(tmp_path: Path) -> None:
    # the upload store names files by id; vallenae insists on .tradb/.pridb, and the child
    # may write no file data, so the reader links rather than copies
    for src, kind in [
        (DATA / "vallen-steel-plate" / "sample.tradb", "vallen_tradb"),
        (DATA / "vallen-steel-plate" / "sample.pridb", "vallen_pridb"),
        (DATA / "tiepie" / "synthetic_Y1_plus_10000.csv", "tiepie_csv"),
    ]:
        stored = tmp_path / f"upload-{kind}"
        stored.write_bytes(src.read_bytes())
        assert read_ae_sandboxed(stored, kind=kind).kind == kind
