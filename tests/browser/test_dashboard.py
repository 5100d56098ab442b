"""The dashboard in real headless Chromium, with every outside request refused."""

from __future__ import annotations

from typing import Any

import pytest

from tests.browser.conftest import ENGINEER, _server_has_logins, log_in
from tests.conftest import Server

pytestmark = pytest.mark.browser


def test_dashboard_lists_the_demo_axes_and_draws_a_plotly_chart(server: Server, page: Any) -> None:
    """The overview (logged in when the server has logins; the `page` fixture also fails the
    test on page errors, console errors and requests to other hosts)."""
    page.goto(server.url + "/", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)

    rows = page.locator("table.axes[data-machine='GEISS'] tbody tr")
    assert rows.count() == 6
    assert [rows.nth(i).get_attribute("data-axis") for i in range(6)] == [
        "X",
        "Y1",
        "Y2",
        "Z",
        "B",
        "C",
    ]
    assert page.locator(".machine h3 .badge.demo").inner_text() == "demo data"

    assert page.evaluate("typeof Plotly.version") == "string"
    assert int(page.evaluate("Plotly.version.split('.')[0]")) >= 2
    # A trace really drawn: Plotly renders one scatter layer per trace, with point paths.
    assert page.locator("#uploads-chart .scatterlayer .trace").count() >= 1
    assert page.locator("#uploads-chart .scatterlayer .trace path.point").count() >= 1

    uploads = page.locator("#upload-table tbody tr")
    assert uploads.count() >= 1
    # (the table shows the newest uploads; the session server has test uploads on top)
    assert "demo data" in page.locator("#view").inner_text()
    assert "ok" in page.locator("#health").inner_text()


def test_the_dashboard_asks_for_a_login_and_logs_in(
    server: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    page, outside = page_and_outside_requests
    if not _server_has_logins(server.url):
        pytest.skip("this server has no logins")
    log_in(page, server)  # makes the engineer (once per server)
    page.context.clear_cookies()
    page.goto(server.url + "/#/axis/GEISS/Y1", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-page='login'][data-ready='true']", timeout=60_000)
    page.get_by_label("Username").fill(ENGINEER[0])
    page.get_by_label("Password").fill("wrong password, certainly")
    page.get_by_role("button", name="Log in").click()
    page.locator("#login-message [role=alert]").wait_for(timeout=30_000)
    page.get_by_label("Password").fill(ENGINEER[1])
    page.get_by_role("button", name="Log in").click()
    # Back on the page that was asked for, as the engineer.
    page.wait_for_selector("body[data-page='axis'][data-ready='true']", timeout=60_000)
    assert ENGINEER[0] in page.locator("#user").inner_text()
    assert outside == []


def test_the_offline_guard_catches_outside_requests(
    server: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    """The route filter above can fail: a request to another host is recorded and refused."""
    page, outside = page_and_outside_requests
    page.goto(server.url + "/", wait_until="load", timeout=60_000)
    # The app's Content-Security-Policy (when it sends one) refuses it inside the page
    # before any request leaves, so prove the guard from a page without the app's CSP.
    page.goto("about:blank")
    refused = page.evaluate(
        "fetch('https://cdn.example.invalid/x.js').then(() => false, () => true)"
    )
    assert refused is True
    assert outside == ["https://cdn.example.invalid/x.js"]
