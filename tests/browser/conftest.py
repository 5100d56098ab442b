"""Real headless Chromium (Debian's /usr/bin/chromium) driven by Playwright, offline."""

from __future__ import annotations

import base64
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import pytest

from tests.conftest import REPO, Server

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]
LOCAL_SCHEMES = ("data", "blob", "about")


def _require_browser() -> None:
    if CHROMIUM.exists():
        return
    reason = f"{CHROMIUM} not found (Debian package 'chromium'; .ci/run installs it)"
    if os.environ.get("AXISWATCH_REQUIRE_BROWSER") == "1":
        pytest.fail(reason + " and AXISWATCH_REQUIRE_BROWSER=1")
    pytest.skip(reason)


@pytest.fixture()
def page_and_outside_requests() -> Iterator[tuple[object, list[str]]]:
    """A fresh browser profile; every request to a host other than 127.0.0.1 is aborted
    and recorded, so a test can prove the page works offline."""
    _require_browser()
    from playwright.sync_api import Route, sync_playwright

    outside: list[str] = []

    def only_loopback(route: Route) -> None:
        url = urlparse(route.request.url)
        if url.scheme in LOCAL_SCHEMES or url.hostname == "127.0.0.1":
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    profile = tempfile.mkdtemp(prefix="axiswatch-chromium-")
    try:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile, executable_path=str(CHROMIUM), headless=True, args=ARGS
            )
            context.route("**/*", only_loopback)
            page = context.pages[0] if context.pages else context.new_page()
            yield page, outside
            context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


# Endpoints the lead is still building (issue 6): until they land they answer 404, the page
# shows "not available yet", and Chromium logs the 404 as a console error. Only these may.
PENDING_ENDPOINTS = re.compile(
    r"/api/v1/(machines/[^/]+/axes/[^/]+/(health|trends)|alarms|uploads/\d+/compare)\b"
)


class PageWatch:
    """Page errors and console errors of one page, with the pending-endpoint 404s set aside."""

    def __init__(self, page: Any) -> None:
        self.errors: list[str] = []
        self.console: list[str] = []
        self.pending_404: list[str] = []
        self.expected: list[re.Pattern[str]] = []
        page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        page.on("console", self._console)

    def _console(self, msg: Any) -> None:
        if msg.type != "error":
            return
        url = (msg.location or {}).get("url", "")
        if "404" in msg.text and PENDING_ENDPOINTS.search(url):
            self.pending_404.append(url)
        elif any(p.search(url) for p in self.expected):
            pass
        else:
            self.console.append(f"{msg.text} ({url})")

    def expect_errors_from(self, url_pattern: str) -> None:
        """A test that provokes an HTTP error on purpose (a rejected upload) declares it."""
        self.expected.append(re.compile(url_pattern))

    def assert_clean(self) -> None:
        assert self.errors == [], f"page errors: {self.errors}"
        assert self.console == [], f"console errors: {self.console}"


# An engineer for the browser tests when the server has logins: made once per server with
# the CLI, logged in once (the login endpoint is rate-limited), the session cookie reused.
ENGINEER = ("browser-engineer", "browser-engineer-password-1")
_sessions: dict[tuple[str, str], list[Any]] = {}


def _server_has_logins(url: str) -> bool:
    import httpx

    return httpx.get(f"{url}/api/v1/auth/me", timeout=30).status_code != 404


def log_in(pg: Any, server: Server) -> None:
    """Give ``pg``'s browser context a logged-in engineer session (no-op without logins)."""
    if not _server_has_logins(server.url):
        return
    key = (server.url, str(server.data_dir))  # a later server may reuse a stopped one's port
    if key not in _sessions:
        subprocess.run(
            [sys.executable, "-m", "backend.cli", "user", "create", "--data-dir",
             str(server.data_dir), "--username", ENGINEER[0], "--role", "engineer",
             "--password-stdin"],
            input=ENGINEER[1] + "\n", text=True, capture_output=True, cwd=REPO, timeout=60,
        )  # fmt: skip
        r = pg.request.post(
            f"{server.url}/api/v1/auth/login",
            data={"username": ENGINEER[0], "password": ENGINEER[1]},
        )
        assert r.ok, f"log in as {ENGINEER[0]}: {r.status} {r.text()}"
        _sessions[key] = pg.context.cookies()
    else:
        pg.context.add_cookies(_sessions[key])


def api_json(pg: Any, server: Server, path: str, method: str = "GET", body: Any = None) -> Any:
    """Call the API with the page's session (and its CSRF token for writes); (status, json)."""
    headers = {}
    if method != "GET":
        me = pg.request.get(f"{server.url}/api/v1/auth/me")
        if me.ok and me.json().get("csrf_token"):
            headers["X-CSRF-Token"] = me.json()["csrf_token"]
    r = pg.request.fetch(f"{server.url}{path}", method=method, data=body, headers=headers)
    try:
        return r.status, r.json()
    except Exception:
        return r.status, None


@pytest.fixture()
def page(page_and_outside_requests: tuple[Any, list[str]], server: Server) -> Iterator[Any]:
    """A logged-in page whose test fails on page errors, console errors and requests to
    other hosts."""
    pg, outside = page_and_outside_requests
    watch = PageWatch(pg)
    pg.watch = watch
    log_in(pg, server)
    yield pg
    watch.assert_clean()
    assert outside == [], f"the page tried to reach other hosts: {outside}"


def wait_for_jobs(pg: Any, server: Server, timeout_s: float = 120.0) -> None:
    """Block until the server's job queue is idle (the demo data is processed), so a page
    shows finished results instead of racing the job runner."""
    deadline = time.monotonic() + timeout_s
    jobs: Any = None
    while time.monotonic() < deadline:
        status, jobs = api_json(pg, server, "/api/v1/jobs?limit=200")
        assert status == 200, (status, jobs)
        if not any(j["status"] in ("queued", "processing") for j in jobs):
            return
        time.sleep(0.5)
    raise AssertionError(f"jobs still running after {timeout_s} s: {jobs}")


def drop_file(pg: Any, name: str, content: bytes, mime: str) -> None:
    """Drop a file on the upload page's drop zone the way a person does (a DataTransfer
    holding a File)."""
    pg.evaluate(
        """([name, b64, mime]) => {
            const bytes = Uint8Array.from(atob(b64), c => c.charCodeAt(0));
            const dt = new DataTransfer();
            dt.items.add(new File([bytes], name, { type: mime }));
            const zone = document.getElementById('drop-zone');
            const init = { dataTransfer: dt, bubbles: true, cancelable: true };
            zone.dispatchEvent(new DragEvent('dragover', init));
            zone.dispatchEvent(new DragEvent('drop', init));
        }""",
        [name, base64.b64encode(content).decode(), mime],
    )
