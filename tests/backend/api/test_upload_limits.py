"""Body-size limit, flat memory for big uploads, and the start-up spool sweep."""

from __future__ import annotations

import hashlib
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.backend.api.test_ae_api import wait_done
from tests.conftest import Server, start_server

LIMIT = 4 * 1024 * 1024


@pytest.fixture(scope="module")
def small_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data_dir = tmp_path_factory.mktemp("limits") / "data"
    (data_dir / "spool").mkdir(parents=True)
    # What a crash mid-upload leaves behind: never acknowledged, so swept at start.
    (data_dir / "spool" / "deadbeef.part").write_bytes(b"half an upload")
    srv = start_server(data_dir, env={"AXISWATCH_MAX_UPLOAD_BYTES": str(LIMIT)})
    yield srv
    srv.stop()


def npy_file(path: Path, n_float32: int, channels: int = 1) -> Path:
    """A valid .npy of ``n_float32`` random float32 values as ``(samples, channels)``
    (1-D when ``channels == 1``), written in pieces."""
    shape = (n_float32,) if channels == 1 else (n_float32 // channels, channels)
    with path.open("wb") as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": "<f4", "fortran_order": False, "shape": shape}
        )
        rng = np.random.default_rng(0)
        step = 1 << 20
        total = int(np.prod(shape))
        for start in range(0, total, step):
            f.write(rng.normal(0, 0.01, min(step, total - start)).astype("<f4").tobytes())
    return path


def test_leftover_spool_files_are_swept_at_start(small_server: Server) -> None:
    assert not (small_server.spool_dir / "deadbeef.part").exists()
    assert "unacknowledged spool file" in small_server.log()


def test_oversize_declared_body_is_413_before_reading(small_server: Server, tmp_path: Path) -> None:
    big = npy_file(tmp_path / "big.npy", LIMIT // 4 + 1000)
    with small_server.client() as c, big.open("rb") as f:
        response = c.post(
            "/api/v1/uploads", data={"machine": "GEISS"}, files={"file": ("big.npy", f)}
        )
    assert response.status_code == 413
    assert str(LIMIT) in response.json()["detail"]
    assert list(small_server.spool_dir.glob("*.part")) == []


def test_oversize_chunked_body_is_413(small_server: Server, tmp_path: Path) -> None:
    big = npy_file(tmp_path / "big.npy", LIMIT // 4 + 1000).read_bytes()
    boundary = "axiswatchtest"

    def body() -> Iterator[bytes]:  # no Content-Length: Transfer-Encoding chunked
        yield (
            f'--{boundary}\r\nContent-Disposition: form-data; name="machine"\r\n\r\n'
            f'GEISS\r\n--{boundary}\r\nContent-Disposition: form-data; name="file"; '
            f'filename="big.npy"\r\n\r\n'
        ).encode()
        for i in range(0, len(big), 65536):
            yield big[i : i + 65536]
        yield f"\r\n--{boundary}--\r\n".encode()

    with small_server.client() as c:
        response = c.post(
            "/api/v1/uploads",
            content=body(),
            headers={"content-type": f"multipart/form-data; boundary={boundary}"},
        )
    assert response.status_code == 413
    con = sqlite3.connect(f"file:{small_server.db_path}?mode=ro", uri=True)
    assert con.execute("SELECT count(*) FROM uploads WHERE is_demo = 0").fetchone()[0] == 0
    con.close()
    assert list(small_server.spool_dir.glob("*.part")) == []


def _kib(status: str, key: str) -> int:
    for line in status.splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(key)


def _upload_capture(server: Server, path: Path) -> dict:
    with server.client(timeout=300) as c, path.open("rb") as f:
        response = c.post(
            "/api/v1/uploads",
            data={"machine": "GEISS", "axis": "X", "sample_rate_hz": "1000000"},
            files={"file": (path.name, f)},
        )
        assert response.status_code == 201, response.text
        done = wait_done(c, response.json()["id"], timeout_s=300)
    assert done["status"] == "done", done
    return done


def test_large_upload_keeps_server_memory_flat(server: Server, tmp_path: Path) -> None:
    """A 96 MiB AE capture of 768 records: the body is spooled, the records go from the
    parser's child process to the database one at a time through a samples file, and the
    features job reads them back one at a time.

    A small capture first pays the one-time costs (FFT plans, thread pools, allocator
    arenas: ~65 MiB whatever the size); then the peak is reset (``clear_refs`` 5) and the
    big capture, parsed, stored and processed, must not raise it by more than 40 MiB.
    """
    _upload_capture(server, npy_file(tmp_path / "warm.npy", 2 * 1024 * 1024, channels=64))
    size_mib = 96
    big = npy_file(tmp_path / "big.npy", size_mib * 1024 * 1024 // 4, channels=768)
    pid = server.process.pid
    Path(f"/proc/{pid}/clear_refs").write_text("5")  # VmHWM := current RSS
    status = Path(f"/proc/{pid}/status")
    before = _kib(status.read_text(), "VmHWM")
    done = _upload_capture(server, big)
    growth_mib = (_kib(status.read_text(), "VmHWM") - before) / 1024
    print(f"server peak memory growth {growth_mib:.0f} MiB for a {size_mib} MiB upload")
    # Holding the body or the parsed samples in memory even once would add ~96 MiB.
    assert growth_mib < 40, f"peak memory grew {growth_mib:.0f} MiB for {size_mib} MiB"
    assert done["sha256"] == hashlib.sha256(big.read_bytes()).hexdigest()
