"""The dashboard in real headless Chromium, with every outside request refused."""

from __future__ import annotations

from typing import Any

import pytest

from tests.conftest import Server

pytestmark = pytest.mark.browser


def test_dashboard_lists_the_demo_axes_and_draws_a_plotly_chart(
    server: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    page, outside = page_and_outside_requests
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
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
    assert "demo data" in page.locator("#upload-table").inner_text()
    assert "ok" in page.locator("#health").inner_text()
    assert errors == []
    assert outside == [], f"the page tried to reach other hosts: {outside}"


def test_the_offline_guard_catches_outside_requests(
    server: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    """The route filter above can fail: a request to another host is recorded and refused."""
    page, outside = page_and_outside_requests
    page.goto(server.url + "/", wait_until="load", timeout=60_000)
    refused = page.evaluate(
        "fetch('https://cdn.example.invalid/x.js').then(() => false, () => true)"
    )
    assert refused is True
    assert outside == ["https://cdn.example.invalid/x.js"]
