"""Operations: /metrics (Prometheus text), request ids, JSON logs, liveness vs readiness."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from backend.app import create_app
from backend.settings import get_settings
from tests.backend.api.test_uploads import npy_bytes
from tests.conftest import Server, start_server


def scrape(server: Server) -> dict[str, list]:
    response = httpx.get(server.url + "/metrics", timeout=30)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/plain")
    families = {f.name: f.samples for f in text_string_to_metric_families(response.text)}
    return families


def value(samples: list, name: str, **labels: str) -> float:
    return sum(
        s.value
        for s in samples
        if s.name == name and all(s.labels.get(k) == v for k, v in labels.items())
    )


def test_metrics_cover_requests_jobs_uploads_and_alarms(server: Server) -> None:
    httpx.get(server.url + "/api/v1/health", timeout=30)
    before = scrape(server)
    content = npy_bytes(seed=4242, n=30_000)
    with server.client("engineer") as c:
        r = c.post(
            "/api/v1/uploads",
            data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"},
            files={"file": ("m.npy", content)},
        )
    assert r.status_code == 201, r.text
    after = scrape(server)

    latency = after["axiswatch_http_request_duration_seconds"]
    assert (
        value(latency, "axiswatch_http_request_duration_seconds_count", route="/api/v1/health") >= 1
    )
    # Route templates, not raw paths: label values stay bounded.
    routes = {s.labels["route"] for s in latency}
    assert not any(route.rstrip("/").split("/")[-1].isdigit() for route in routes), routes
    grew = value(
        after["axiswatch_upload_request_bytes"], "axiswatch_upload_request_bytes_total"
    ) - value(before["axiswatch_upload_request_bytes"], "axiswatch_upload_request_bytes_total")
    assert grew >= len(content)  # the multipart body: the file plus its framing
    jobs = after["axiswatch_jobs"]
    assert {s.labels["status"] for s in jobs} == {"queued", "processing", "done", "failed"}
    assert sum(s.value for s in jobs) >= 1
    assert "axiswatch_alarms_raised" in after
    assert "axiswatch_upload_stored_bytes" in after
    assert "axiswatch_job_duration_seconds" in after


def test_request_id_is_echoed_or_made(server: Server) -> None:
    given = httpx.get(
        server.url + "/api/v1/health", headers={"X-Request-ID": "plc-7.42"}, timeout=30
    )
    assert given.headers["x-request-id"] == "plc-7.42"
    made = httpx.get(
        server.url + "/api/v1/health", headers={"X-Request-ID": "bad id!" * 20}, timeout=30
    )
    assert len(made.headers["x-request-id"]) == 32 and made.headers["x-request-id"] != "plc-7.42"
    # Error responses carry it too.
    assert "x-request-id" in httpx.get(server.url + "/api/v1/machines", timeout=30).headers


def test_liveness_and_readiness(server: Server) -> None:
    live = httpx.get(server.url + "/api/v1/health/live", timeout=30)
    assert live.status_code == 200 and live.json()["status"] == "ok"
    ready = httpx.get(server.url + "/api/v1/health/ready", timeout=30)
    assert ready.status_code == 200
    assert ready.json() | {"version": None} == {
        "status": "ok",
        "version": None,
        "database": "ok",
        "queue": "in-process",
    }
    assert (
        httpx.get(server.url + "/api/v1/health", timeout=30).json()["status"] == "ok"
    )  # unchanged


@pytest.fixture()
def remote(tmp_path: Path) -> Iterator[TestClient]:
    """An app whose clients are not loopback (TestClient's client host is "testclient")."""
    settings = get_settings(
        data_dir=tmp_path / "data",
        viewer_enabled=False,
        metrics_token="s3cret-token",
        allowed_hosts="testserver",  # TestClient's Host header
    )
    with TestClient(create_app(settings)) as client:
        yield client


def test_metrics_need_the_token_off_loopback(remote: TestClient) -> None:
    assert remote.get("/metrics").status_code == 404
    assert remote.get("/metrics", headers={"Authorization": "Bearer wrong"}).status_code == 404
    ok = remote.get("/metrics", headers={"Authorization": "Bearer s3cret-token"})
    assert ok.status_code == 200 and "axiswatch_jobs" in ok.text


def test_metrics_refused_off_loopback_without_a_token(tmp_path: Path) -> None:
    settings = get_settings(
        data_dir=tmp_path / "data", viewer_enabled=False, allowed_hosts="testserver"
    )
    with TestClient(create_app(settings)) as client:
        assert client.get("/metrics", headers={"Authorization": "Bearer "}).status_code == 404


def test_json_logs_carry_the_request_id(tmp_path: Path) -> None:
    srv = start_server(
        tmp_path / "data",
        demo=False,
        env={"AXISWATCH_LOG_FORMAT": "json", "AXISWATCH_VIEWER_ENABLED": "false"},
    )
    try:
        httpx.get(srv.url + "/api/v1/health", headers={"X-Request-ID": "trace-me-123"}, timeout=30)
    finally:
        srv.stop()
    lines = [line for line in srv.log().splitlines() if line.startswith("{")]
    records = [json.loads(line) for line in lines]
    assert records, srv.log()
    (access,) = [r for r in records if r.get("request_id") == "trace-me-123"]
    assert access["logger"] == "axiswatch.access"
    assert access["route"] == "/api/v1/health" and access["status"] == 200
    assert access["duration_ms"] >= 0 and access["level"] == "INFO"
