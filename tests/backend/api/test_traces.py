"""SINUMERIK and CSV traces: parsed before the 201, stored columnar, served downsampled."""

from __future__ import annotations

import re
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.backend.api.test_uploads import db_counts
from tests.conftest import DATA, Server, start_server

SAMPLE = DATA / "sinumerik-trace" / "synthetic_Y1_trapezoid.xml"


def post_trace(
    client: httpx.Client, content: bytes, filename: str = "trace.xml", **fields: str
) -> httpx.Response:
    data = {"machine": "GEISS", "axis": "Y1", **fields}
    return client.post("/api/v1/uploads", data=data, files={"file": (filename, content)})


@pytest.fixture(scope="module")
def sample_upload(server: Server) -> dict:
    with server.client() as c:
        response = post_trace(
            c, SAMPLE.read_bytes(), "synthetic_Y1_trapezoid.xml", direction="+", feed_mm_min="10000"
        )
        assert response.status_code in (200, 201), response.text
        return c.get(f"/api/v1/uploads/{response.json()['id']}").json()


def test_sample_trace_is_parsed_and_its_comparison_queued(sample_upload: dict) -> None:
    assert sample_upload["kind"] == "sinumerik_trace"
    assert [j["kind"] for j in sample_upload["jobs"]] == ["compare"]
    kinds = {s["kind"] for s in sample_upload["signals"]}
    assert {"position_setpoint", "position_actual_1", "control_deviation", "iq"} <= kinds
    axes = {s["axis"] for s in sample_upload["signals"] if s["axis"]}
    assert axes == {"Y1"}  # the file's axis 2 is the upload's axis
    assert sample_upload["summary"]["signals"] == len(sample_upload["signals"])


def test_signal_intervals_counts_and_units(sample_upload: dict) -> None:
    """Compare with the dataSignal declarations read from the XML text itself."""
    declared = {}
    for tag in re.findall(r"<dataSignal [^>]*>", SAMPLE.read_text()):
        attrs = dict(re.findall(r'(\w+)="([^"]*)"', tag))
        declared[attrs["id"]] = attrs
    assert len(declared) == len(sample_upload["signals"])
    for sig in sample_upload["signals"]:
        attrs = declared[sig["id"]]
        assert sig["interval_s"] == pytest.approx(float(attrs["interval"]), rel=1e-9)
        assert sig["n"] == int(attrs["datapointCount"])
        if attrs["unitsType"] == "posn":
            assert sig["unit"] == "m"


def test_trace_endpoint_downsamples_keeping_extremes(
    client: httpx.Client, sample_upload: dict
) -> None:
    uid = sample_upload["id"]
    setpoint = next(s for s in sample_upload["signals"] if s["kind"] == "position_setpoint")
    full = client.get(
        f"/api/v1/uploads/{uid}/trace", params={"signals": setpoint["id"], "max_points": 200_000}
    ).json()
    (full_sig,) = full["signals"]
    assert len(full_sig["t"]) == setpoint["n"]
    assert full_sig["downsampled"] is False
    small = client.get(
        f"/api/v1/uploads/{uid}/trace", params={"signals": setpoint["id"], "max_points": 50}
    ).json()
    (small_sig,) = small["signals"]
    assert len(small_sig["t"]) <= 50
    assert small_sig["downsampled"] is True
    assert max(small_sig["v"]) == max(full_sig["v"])
    assert min(small_sig["v"]) == min(full_sig["v"])
    assert np.all(np.diff(small_sig["t"]) > 0)


def test_trace_window_zooms(client: httpx.Client, sample_upload: dict) -> None:
    uid = sample_upload["id"]
    body = client.get(
        f"/api/v1/uploads/{uid}/trace", params={"t_min": 0.5, "t_max": 0.6, "max_points": 100_000}
    ).json()
    for sig in body["signals"]:
        inside = [t for t in sig["t"] if 0.5 <= t <= 0.6]
        assert len(sig["t"]) - len(inside) <= 2  # one sample beyond each edge
        assert inside


def test_unknown_signal_is_422_naming_it(client: httpx.Client, sample_upload: dict) -> None:
    response = client.get(
        f"/api/v1/uploads/{sample_upload['id']}/trace", params={"signals": "f1,f99"}
    )
    assert response.status_code == 422
    assert "f99" in response.json()["detail"]


def _variant(kind: str) -> bytes:
    xml = SAMPLE.read_text()
    if kind == "truncated":
        return xml[: len(xml) // 2].encode()
    if kind == "unknown_version":
        return xml.replace('version="01.00.03.02"', 'version="99.00.00.00"', 1).encode()
    if kind == "non_numeric":
        return re.sub(r'(<rec time="[^"]*" f1=")[^"]*"', r'\1abc"', xml, count=1).encode()
    if kind == "empty_frame":
        return re.sub(r"<rec [^>]*/>\s*", "", xml).encode()
    raise AssertionError(kind)


@pytest.mark.parametrize(
    ("variant", "status", "words"),
    [
        ("truncated", 422, "truncated"),
        ("unknown_version", 415, "99.00.00.00"),
        ("non_numeric", 422, "abc"),
        ("empty_frame", 422, ""),
    ],
)
def test_malformed_traces_are_rejected_and_nothing_is_stored(
    client: httpx.Client, server: Server, variant: str, status: int, words: str
) -> None:
    before = db_counts(server)
    response = post_trace(client, _variant(variant))
    assert response.status_code == status, response.text
    assert words in response.json()["detail"]
    assert response.json()["field"] == "file"
    assert db_counts(server) == before


def test_text_that_is_not_xml_is_415(client: httpx.Client, server: Server) -> None:
    before = db_counts(server)
    response = post_trace(client, b"Hello, this is not a trace file at all.\n")
    assert response.status_code == 415
    assert db_counts(server) == before


def test_csv_trace_with_units_is_parsed(client: httpx.Client) -> None:
    t = np.arange(0, 1, 0.002)
    x = 0.1 * np.minimum(t, 0.5)
    rows = "\n".join(
        f"{ti:.3f};{xi * 1e3:.6f};{xi * 1e3 - 0.01:.6f}" for ti, xi in zip(t, x, strict=True)
    )
    content = ("time;x_set;x_act\n" + rows + "\n").encode()
    # Names that say nothing of what the columns are: refused, naming them and the syntax,
    # before anything is stored (it used to be stored and then fail: a dead end).
    unnamed = post_trace(client, content, "trace.csv", units="time=s,x_set=mm,x_act=mm", axis="X")
    assert unnamed.status_code == 422
    assert "x_set, x_act" in unnamed.json()["detail"] and "columns=" in unnamed.json()["detail"]
    response = post_trace(
        client,
        content,
        "trace.csv",
        units="time=s",
        columns="position_setpoint=x_set:mm,position_actual=x_act:mm",
        axis="X",
    )
    assert response.status_code == 201, response.text
    upload = client.get(f"/api/v1/uploads/{response.json()['id']}").json()
    assert upload["kind"] == "csv_trace"
    sigs = {s["id"]: s for s in upload["signals"]}
    assert sigs["x_set"]["unit"] == "m"
    body = client.get(
        f"/api/v1/uploads/{upload['id']}/trace", params={"signals": "x_set", "max_points": 10_000}
    ).json()
    assert body["signals"][0]["v"][-1] == pytest.approx(0.05, abs=1e-9)


def _long_trace(duration_s: float, rests: bool) -> bytes:
    """Y1 strokes for ``duration_s`` at 2 ms: with 2 s at rest between 8 s strokes, or a
    sine that never stops."""
    import io

    from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik

    t = np.arange(0.0, duration_s, 2e-3)
    if rests:
        stroke = 0.5 - 0.5 * np.cos(np.pi * np.clip(np.mod(t, 10.0) / 8.0, 0.0, 1.0))
        forward = np.mod(np.floor(t / 10.0), 2) == 0
        x_ref = 0.2 + 0.6 * np.where(forward, stroke, 1.0 - stroke)
    else:
        x_ref = 0.6 + 0.3 * np.sin(2 * np.pi * t / 20.0)
    x_act = np.interp(t - 0.02, t, x_ref)
    name = "/Nck/!SD/nckServoData{} [u1, 2]"
    out = io.BytesIO()
    write_sinumerik(
        out,
        [
            sinumerik_signal(name.format("CmdPos2ndEnc64"), x_ref, 2e-3),
            sinumerik_signal(name.format("ActPos2ndEnc64"), x_act, 2e-3),
        ],
    )
    return out.getvalue()


def _settled(client: httpx.Client, upload_id: int) -> dict:
    import time

    for _ in range(240):
        upload = client.get(f"/api/v1/uploads/{upload_id}").json()
        if upload["status"] in ("done", "failed"):
            return upload
        time.sleep(0.5)
    raise AssertionError(f"upload {upload_id} still {upload['status']}")


def test_a_trace_longer_than_one_replay_is_compared_window_by_window(tmp_path: Path) -> None:
    # its own server: the refused trace below must not become the shared server's newest
    # Y1 trace, whose comparison the browser tests' axis view asks for
    server = start_server(tmp_path / "data")
    try:
        _compare_long_traces(server)
    finally:
        server.stop()


def _compare_long_traces(server: Server) -> None:
    with server.client() as c:
        r = post_trace(c, _long_trace(250.0, rests=True), "long.xml")
        assert r.status_code == 201, r.text
        upload = _settled(c, r.json()["id"])
        assert upload["status"] == "done", upload
        comparison = c.get(f"/api/v1/uploads/{upload['id']}/comparison").json()
        assert comparison["metrics"]["duration_s"] == pytest.approx(250.0, abs=0.01)
        model = comparison["signals"]["x_L"]["model"]
        assert model["t"][-1] > 245.0  # to the end of the trace (min/max-reduced series)
        assert max(abs(v) for v in comparison["signals"]["x_L"]["residual"]["v"]) < 5e-3
        # and refused, with the reason, when the axis never stands still long enough
        r = post_trace(c, _long_trace(200.0, rests=False), "sine.xml")
        assert r.status_code == 201, r.text
        upload = _settled(c, r.json()["id"])
        assert upload["status"] == "failed" and "no setpoint standstill" in upload["error"]
