"""The upload page in real Chromium: drag and drop, per-file progress, parser messages."""

from __future__ import annotations

from typing import Any

import pytest

from tests.browser.conftest import api_json, drop_file
from tests.conftest import DATA, Server

pytestmark = pytest.mark.browser

TRACE = DATA / "sinumerik-trace" / "synthetic_Y1_trapezoid.xml"
# A copy of its own: the same content sent earlier with other metadata (by the API tests on
# the shared server) would be answered with the offer to update that upload instead.
TRACE_COPY = TRACE.read_bytes() + b"\n<!-- the upload page's own copy -->\n"


def _drop(page: Any, name: str, content: bytes, mime: str) -> None:
    drop_file(page, name, content, mime)


def test_upload_a_trace_by_drag_and_drop_then_see_it_processed(server: Server, page: Any) -> None:
    page.goto(f"{server.url}/#/uploads", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)
    page.get_by_label("Machine").select_option("GEISS")
    page.get_by_label("Axis", exact=True).select_option("Y1")
    page.get_by_label("Direction").select_option("+")
    page.get_by_label("Feed (mm/min)").fill("10000")
    page.get_by_label("Label").fill("browser test")

    # A trace by drag and drop, and a malformed one through the file chooser (its 4xx is
    # the point, so Chromium's console line for it is expected).
    page.watch.expect_errors_from(r"/api/v1/uploads$")
    _drop(page, TRACE.name, TRACE_COPY, "text/xml")
    page.locator("#file-input").set_input_files(
        files=[{"name": "broken_trace.xml", "mimeType": "text/xml", "buffer": b"<not-a-trace"}]
    )

    good = page.locator(f"#upload-progress li[data-file='{TRACE.name}']")
    bad = page.locator("#upload-progress li[data-file='broken_trace.xml']")
    good.locator("text=/stored as upload #\\d+/").wait_for(timeout=60_000)
    assert good.locator("progress").get_attribute("value") == "1"
    upload_id = int(good.get_attribute("data-upload-id"))

    bad.locator("[role=alert]").wait_for(timeout=60_000)
    message = bad.locator("[role=alert]").inner_text()
    assert message.startswith("rejected (4"), message
    # The parser's own words reach the page (not a generic "upload failed").
    assert "[file]" in message and len(message) > len("rejected (422) [file]: ") + 10, message

    # The stored row appears, then its processing finishes (the page polls the queue).
    row = page.locator(f"#stored-uploads tr[data-upload='{upload_id}']")
    row.wait_for(timeout=30_000)
    row.locator(".status-done").wait_for(timeout=90_000)
    assert page.locator("#job-queue table.jobs").count() == 1

    # Metadata editing: correct the feed of the stored upload.
    page.get_by_role("button", name=f"Edit metadata of upload {upload_id}").click()
    form = page.get_by_role("form", name=f"Metadata of upload {upload_id}")
    form.get_by_label("Feed (mm/min)").fill("12000")
    form.get_by_role("button", name="Save").click()
    page.wait_for_function(
        """id => [...document.querySelectorAll(`#stored-uploads tr[data-upload='${id}'] td`)]
                 .some(td => td.textContent === '12000')""",
        arg=upload_id,
        timeout=30_000,
    )
    _, detail = api_json(page, server, f"/api/v1/uploads/{upload_id}")
    assert detail["feed_mm_min"] == 12000
    row.locator(".status-done").wait_for(timeout=90_000)  # processed again with the new feed

    # Its axis view shows the measured and model overlays.
    page.goto(f"{server.url}/#/axis/GEISS/Y1?upload={upload_id}", wait_until="load")
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)
    page.wait_for_selector("#comparison-chart .scatterlayer .trace", timeout=60_000)
    names = page.evaluate("() => document.getElementById('comparison-chart').data.map(t => t.name)")
    assert any("measured" in n for n in names) and any("model" in n for n in names), names
