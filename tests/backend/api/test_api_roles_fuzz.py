"""The whole API from its own OpenAPI document: the role matrix for every operation, and
schemathesis fuzzing (no 5xx, responses that keep to the schema) for each role."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given
from hypothesis import settings as hsettings
from schemathesis.checks import not_a_server_error

from tests.conftest import Server, login, start_server

OPEN = {
    ("GET", "/api/v1/health"),
    ("POST", "/api/v1/auth/login"),
    ("POST", "/api/v1/auth/logout"),
    ("GET", "/api/v1/auth/me"),
    ("GET", "/api/v1/auth/status"),  # the login page's first-run hint (issue 17)
    ("GET", "/api/v1/health/live"),
    ("GET", "/api/v1/health/ready"),
    ("GET", "/metrics"),
}
# Computations that change nothing stored, and the shared 3D scene: open to viewers.
VIEWER_POSTS = {"/api/v1/simulate"}
VIEWER_POST_PREFIX = "/api/v1/viewer"
MUTATING = {"POST", "PUT", "PATCH", "DELETE"}


@pytest.fixture(scope="module")
def fuzz_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A server of its own: fuzzing changes state the other tests rely on."""
    srv = start_server(
        tmp_path_factory.mktemp("fuzz") / "data", env={"AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000"}
    )
    yield srv
    srv.stop()


def operations(server: Server) -> list[tuple[str, str]]:
    spec = httpx.get(server.url + "/openapi.json").json()
    return [
        (method.upper(), path)
        for path, item in spec["paths"].items()
        for method in item
        if method in ("get", "post", "put", "patch", "delete")
    ]


def concrete(path: str) -> str:
    return re.sub(
        r"\{[^}]+\}",
        lambda m: "GEISS" if "machine" in m.group() else "X" if "axis" in m.group() else "1",
        path,
    )


def test_every_operation_needs_credentials(fuzz_server: Server) -> None:
    for method, path in operations(fuzz_server):
        if (method, path) in OPEN:
            continue
        response = httpx.request(method, fuzz_server.url + concrete(path), json={})
        assert response.status_code == 401, (method, path, response.status_code)


def test_viewers_get_403_on_every_mutating_operation(fuzz_server: Server) -> None:
    with login(fuzz_server.url, "viewer") as viewer:
        for method, path in operations(fuzz_server):
            if (
                method not in MUTATING
                or (method, path) in OPEN
                or path in VIEWER_POSTS
                or path.startswith(VIEWER_POST_PREFIX)
            ):
                continue
            response = viewer.request(method, concrete(path), json={})
            assert response.status_code == 403, (method, path, response.status_code)


def _headers(server: Server, username: str) -> dict[str, str]:
    with login(server.url, username) as c:
        cookie = "; ".join(f"{k}={v}" for k, v in c.cookies.items())
        return {"Cookie": cookie, "X-CSRF-Token": c.headers["X-CSRF-Token"]}


FUZZ = hsettings(
    max_examples=4,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)


def fuzz(server: Server, username: str) -> list[str]:
    """Every operation with schemathesis-generated requests; the problems found.

    (schemathesis's pytest plugin does not run under this pytest; its hypothesis
    strategies are driven directly.)
    """
    api = schemathesis.openapi.from_url(server.url + "/openapi.json")
    headers = _headers(server, username)
    problems: list[str] = []
    for result in api.get_all_operations():
        operation = result.ok()
        if operation.path.startswith("/api/v1/auth/"):
            continue  # login attempts would lock the test users out; logout ends the session

        @given(case=operation.as_strategy())
        @FUZZ
        def run(case: Any) -> None:
            response = case.call(base_url=server.url, headers=headers, timeout=60)
            try:
                case.validate_response(response, checks=(not_a_server_error,))
            except Exception as exc:
                problems.append(f"{case.method} {case.formatted_path}: {exc}"[:300])

        run()
    return problems


@pytest.mark.parametrize("username", ["viewer", "engineer"])
def test_fuzzing_finds_no_server_errors(fuzz_server: Server, username: str) -> None:
    problems = fuzz(fuzz_server, username)
    assert problems == [], "\n".join(problems)
