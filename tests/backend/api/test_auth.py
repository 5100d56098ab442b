"""Authentication and roles through the real server: sessions, CSRF, tokens, lockout."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from tests.backend.agent_support import cli_token
from tests.backend.api.test_uploads import npy_bytes
from tests.conftest import PASSWORD, Server, start_server


def test_nothing_is_readable_without_a_login(server: Server) -> None:
    assert httpx.get(server.url + "/api/v1/health").status_code == 200
    for path in (
        "/api/v1/machines",
        "/api/v1/uploads",
        "/api/v1/alarms",
        "/api/v1/jobs",
        "/api/v1/machines/GEISS/axes/Y1/health",
        "/api/v1/uploads/1/trace",
    ):
        response = httpx.get(server.url + path)
        assert response.status_code == 401, path
        assert "log in" in response.json()["detail"]
    assert (
        httpx.post(server.url + "/api/v1/uploads", files={"file": ("x", b"1")}).status_code == 401
    )


def test_session_cookie_attributes(server: Server) -> None:
    response = httpx.post(
        server.url + "/api/v1/auth/login", json={"username": "viewer", "password": PASSWORD}
    )
    assert response.status_code == 200
    cookie = response.headers["set-cookie"].lower()
    assert "axiswatch_session=" in cookie
    assert "httponly" in cookie and "samesite=strict" in cookie and "path=/" in cookie
    assert "secure" not in cookie  # plain http on loopback; TLS (behind a proxy) adds it
    assert response.json()["role"] == "viewer" and response.json()["csrf_token"]


def test_csrf_is_required_for_state_changes_by_a_session(server: Server) -> None:
    with server.client("engineer") as c:
        alarm_free_path = "/api/v1/machines/GEISS/axes/X/sensor-checks"
        body = {"amplitude_v": 1.0, "duration_s": 1e-3}
        no_token = c.post(alarm_free_path, json=body, headers={"X-CSRF-Token": ""})
        assert no_token.status_code == 403 and "CSRF" in no_token.json()["detail"]
        cross = c.post(alarm_free_path, json=body, headers={"Origin": "https://evil.example"})
        assert cross.status_code == 403 and "cross-site" in cross.json()["detail"]
        assert c.post(alarm_free_path, json=body).status_code == 201


def test_viewer_reads_but_cannot_change(server: Server) -> None:
    with server.client("viewer") as c:
        assert c.get("/api/v1/machines").status_code == 200
        assert c.post("/api/v1/alarms/1/ack").status_code == 403
        assert (
            c.post("/api/v1/machines/GEISS/axes/X/baselines", json={"upload_ids": [1]}).status_code
            == 403
        )
        upload = c.post(
            "/api/v1/uploads", data={"machine": "GEISS"}, files={"file": ("a.npy", npy_bytes(901))}
        )
        assert upload.status_code == 403
        assert c.get("/api/v1/users").status_code == 403


def test_uploader_token_scope_and_revocation(server: Server) -> None:
    token = cli_token(server.data_dir, role="uploader", machine="GEISS", name="PC-7")
    assert token.startswith("aw_") and len(token) >= 40  # >= 128 bits of randomness
    bearer = {"Authorization": f"Bearer {token}"}
    ok = httpx.post(
        server.url + "/api/v1/uploads",
        headers=bearer,
        data={"machine": "GEISS", "sample_rate_hz": "1e6"},
        files={"file": ("t.npy", npy_bytes(902))},
    )
    assert ok.status_code == 201, ok.text
    other = httpx.post(
        server.url + "/api/v1/uploads",
        headers=bearer,
        data={"machine": "HERMLE", "sample_rate_hz": "1e6"},
        files={"file": ("t.npy", npy_bytes(903))},
    )
    assert other.status_code == 403 and "HERMLE" in other.json()["detail"]
    assert httpx.get(server.url + "/api/v1/machines", headers=bearer).status_code == 403

    with server.client() as admin:
        tokens = admin.get("/api/v1/tokens").json()
        (row,) = [t for t in tokens if t["name"] == "PC-7"]
        assert "token" not in row and row["last_used_at"] is not None
        assert admin.delete(f"/api/v1/tokens/{row['id']}").json()["revoked_at"]
    revoked = httpx.post(
        server.url + "/api/v1/uploads",
        headers=bearer,
        data={"machine": "GEISS"},
        files={"file": ("t.npy", npy_bytes(904))},
    )
    assert revoked.status_code == 401


def test_lockout_after_repeated_bad_logins(server: Server) -> None:
    with server.client() as admin:
        made = admin.post(
            "/api/v1/users", json={"username": "mallory", "password": PASSWORD, "role": "viewer"}
        )
        assert made.status_code == 201, made.text
        short = admin.post(
            "/api/v1/users", json={"username": "eve", "password": "short", "role": "viewer"}
        )
        assert short.status_code == 422
    bad = {"username": "mallory", "password": "wrong password!"}
    statuses = [
        httpx.post(server.url + "/api/v1/auth/login", json=bad).status_code for _ in range(5)
    ]
    assert statuses == [401] * 5
    # Locked: even the right password is refused, and alike an unknown name (issue 14).
    locked = httpx.post(
        server.url + "/api/v1/auth/login", json={"username": "mallory", "password": PASSWORD}
    )
    assert locked.status_code == 401 and "locked" in locked.json()["detail"]
    nobody = httpx.post(
        server.url + "/api/v1/auth/login", json={"username": "nobody", "password": PASSWORD}
    )
    assert nobody.status_code == 401
    assert nobody.json()["detail"].startswith("invalid username or password")
    assert locked.json() == nobody.json()


def test_security_headers(server: Server) -> None:
    for path in ("/", "/api/v1/health"):
        headers = httpx.get(server.url + path).headers
        csp = headers["content-security-policy"]
        assert "script-src 'self'" in csp and "'unsafe-inline'" not in csp.split("style-src")[0]
        assert "frame-ancestors 'self'" in csp
        assert headers["x-content-type-options"] == "nosniff"


@pytest.fixture(scope="module")
def strict_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(
        tmp_path_factory.mktemp("strict") / "data",
        demo=False,
        env={"AXISWATCH_LOGIN_RATE_PER_MINUTE": "3", "AXISWATCH_LOCAL_VIEWER": "1"},
    )
    yield srv
    srv.stop()


def test_logins_are_rate_limited(strict_server: Server) -> None:
    bad = {"username": "engineer", "password": "nope nope nope"}
    codes = [
        httpx.post(strict_server.url + "/api/v1/auth/login", json=bad).status_code for _ in range(4)
    ]
    assert codes[:3] == [401] * 3 and codes[3] == 429


def test_local_viewer_reads_from_loopback_only(strict_server: Server) -> None:
    assert httpx.get(strict_server.url + "/api/v1/machines").status_code == 200
    me = httpx.get(strict_server.url + "/api/v1/auth/me").json()
    assert me["role"] == "viewer" and me["kind"] == "local"
    assert httpx.post(strict_server.url + "/api/v1/alarms/1/ack").status_code == 403
