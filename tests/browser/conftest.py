"""Real headless Chromium (Debian's /usr/bin/chromium) driven by Playwright, offline."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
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
