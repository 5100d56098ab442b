"""AE captures through the API: parsed before the 201, features by the job runner,
checked against an independent scipy computation from the raw file."""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest
from scipy import signal

from tests.backend.api.test_uploads import db_counts
from tests.conftest import DATA, Server

TIEPIE = DATA / "tiepie" / "synthetic_Y1_plus_10000.csv"
TRADB = DATA / "vallen-steel-plate" / "sample.tradb"


def wait_done(client: httpx.Client, upload_id: int, timeout_s: float = 90.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        upload = client.get(f"/api/v1/uploads/{upload_id}").json()
        if upload["status"] in ("done", "failed", "stored"):
            return upload
        time.sleep(0.2)
    raise AssertionError(f"upload {upload_id} still {upload['status']} after {timeout_s} s")


def post(client: httpx.Client, path, **fields: str) -> httpx.Response:
    data = {"machine": "GEISS", "axis": "Y1", **fields}
    return client.post("/api/v1/uploads", data=data, files={"file": (path.name, path.read_bytes())})


@pytest.fixture(scope="module")
def tiepie(server: Server) -> dict:
    with server.client() as c:
        response = post(c, TIEPIE, direction="+", feed_mm_min="10000")
        assert response.status_code in (200, 201), response.text
        return wait_done(c, response.json()["id"])


def reference_rms(path) -> float:
    """Independently: numpy reads the CSV, scipy band-passes 50-500 kHz (6th order,
    zero phase) and the RMS is taken by hand."""
    x = np.loadtxt(path, delimiter=";", skiprows=8, usecols=1)
    # 450 kHz: the documented clamp of the upper edge to 0.9 x Nyquist (sim_core.ae.filters)
    sos = signal.butter(6, [50e3, 450e3], btype="bandpass", fs=1e6, output="sos")
    y = signal.sosfiltfilt(sos, x - x.mean())
    return float(np.sqrt(np.mean(y**2)))


def test_tiepie_capture_features_match_scipy(client: httpx.Client, tiepie: dict) -> None:
    assert tiepie["kind"] == "tiepie_csv"
    assert tiepie["status"] == "done", tiepie
    assert tiepie["summary"]["records"] == 1
    body = client.get(f"/api/v1/uploads/{tiepie['id']}/features").json()
    assert body["units"]["rms"] == "V"
    (record,) = body["records"]
    # Ours filters in the FFT domain (record ends treated circularly), scipy with
    # sosfiltfilt (ends padded): they differ only near the ends, well inside 1 %.
    assert record["rms"] == pytest.approx(reference_rms(TIEPIE), rel=0.01)
    energies = sum(b["energy"] for b in record["bands"])
    x = np.loadtxt(TIEPIE, delimiter=";", skiprows=8, usecols=1)
    nf = 1 << (x.size.bit_length() - 1)
    assert energies == pytest.approx(np.sum((x[:nf] - x.mean()) ** 2) / 1e6, rel=0.02)
    assert isinstance(record["hits"], list)


def test_waveform_and_spectrum(client: httpx.Client, tiepie: dict) -> None:
    uid = tiepie["id"]
    wave = client.get(f"/api/v1/uploads/{uid}/waveform", params={"max_points": 500}).json()
    assert wave["fs_hz"] == 1e6
    for name in ("raw", "filtered", "envelope"):
        assert 2 <= len(wave[name]["t"]) <= 500
    assert min(wave["envelope"]["v"]) >= 0
    spec = client.get(f"/api/v1/uploads/{uid}/spectrum", params={"max_points": 1000}).json()
    assert spec["nf"] == 131072
    assert len(spec["bands"]) == 10  # 0..500 kHz in 50 kHz bands
    zoom = client.get(
        f"/api/v1/uploads/{uid}/waveform",
        params={"t_min": 0.01, "t_max": 0.011, "max_points": 100_000},
    ).json()
    assert len(zoom["raw"]["t"]) == pytest.approx(1000, abs=3)  # 1 ms at 1 MHz
    missing = client.get(f"/api/v1/uploads/{uid}/waveform", params={"record": 5})
    assert missing.status_code == 404
    assert "out of range" in missing.json()["detail"]


def test_ae_along_the_screw(client: httpx.Client, tiepie: dict) -> None:
    body = client.get(f"/api/v1/uploads/{tiepie['id']}/ae-position").json()
    # 10000 mm/min for 131 ms: the nut moves ~21.8 mm
    assert body["x_m"][-1] == pytest.approx(10.0 / 60.0 * 0.131072, rel=0.01)
    assert len(body["x_m"]) == len(body["envelope"])


def test_vallen_tradb_alone_is_a_capture(client: httpx.Client) -> None:
    response = post(client, TRADB, axis="Y2")
    assert response.status_code in (200, 201), response.text
    upload = wait_done(client, response.json()["id"])
    assert upload["kind"] == "vallen_tradb"
    assert upload["status"] == "done", upload
    records = client.get(f"/api/v1/uploads/{upload['id']}/features").json()["records"]
    assert len(records) == 4  # the four transients of the steel-plate example
    assert all(r["hits"] for r in records), "each transient triggered the instrument"


@pytest.mark.parametrize(
    ("content", "filename", "status"),
    [
        (
            b"Sample frequency;1000000 Hz\nTime (s);Ch1 (V)\n0;0.1\n0.000001;abc\n0.000002;0.2\n"
            b"0.000003;0.1\n",
            "bad.csv",
            422,
        ),
        (b"MATLAB 5.0 MAT-file, truncated" + b"\x00" * 100, "short.mat", 422),
        (b"TDSm" + b"\xff" * 64, "corrupt.tdms", 422),
    ],
)
def test_malformed_ae_files_are_rejected_with_nothing_stored(
    client: httpx.Client, server: Server, content: bytes, filename: str, status: int
) -> None:
    before = db_counts(server)
    response = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS", "axis": "Y1"},
        files={"file": (filename, content)},
    )
    assert response.status_code == status, response.text
    assert response.json()["detail"]
    assert db_counts(server) == before
