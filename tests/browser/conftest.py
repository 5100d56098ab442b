"""Real headless Chromium (Debian's /usr/bin/chromium) driven by Playwright, offline."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import pytest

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


@pytest.fixture()
def page(page_and_outside_requests: tuple[Any, list[str]]) -> Iterator[Any]:
    """A page whose test fails on page errors, console errors and requests to other hosts."""
    pg, outside = page_and_outside_requests
    watch = PageWatch(pg)
    pg.watch = watch
    yield pg
    watch.assert_clean()
    assert outside == [], f"the page tried to reach other hosts: {outside}"
