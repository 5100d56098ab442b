"""Following a demo alarm the way a person does: the overview's alarm count of X, the alarms
page's "raised by" link, and the axis view opened on the trace that raised it."""

from __future__ import annotations

import re
from typing import Any

import pytest

from tests.browser.conftest import api_json
from tests.browser.test_pages import _open
from tests.conftest import Server

pytestmark = pytest.mark.browser


def test_drift_alarm_leads_from_the_overview_to_its_trace(server: Server, page: Any) -> None:
    _, alarms = api_json(page, server, "/api/v1/alarms")
    (drift,) = [
        a for a in alarms if (a["machine"], a["axis"], a["source"]) == ("GEISS", "X", "drift:F_c")
    ]
    raising = drift["explanation"]["uploads"][-1]
    _, upload = api_json(page, server, f"/api/v1/uploads/{raising}")

    _open(page, server, "#/")
    row = page.locator("table.axes[data-machine='GEISS'] tr[data-axis='X']")
    open_on_x = [a for a in alarms if (a["machine"], a["axis"]) == ("GEISS", "X")]
    row.get_by_role("link", name=str(len(open_on_x)), exact=True).click()
    page.wait_for_url(re.compile(r"#/alarms$"), timeout=30_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)

    alarm_row = page.locator(f"#alarm-table tr[data-alarm='{drift['id']}']")
    raised_by = alarm_row.locator("li.raised-by a")
    text = raised_by.inner_text()
    assert f"upload {raising}" in text and upload["original_filename"] in text, text
    raised_by.click()

    page.wait_for_url(re.compile(rf"#/axis/GEISS/X\?upload={raising}$"), timeout=30_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)
    assert page.locator("#trace-select").input_value() == str(raising)
    # the trace that raised it is drawn: measured against the model
    page.wait_for_selector("#comparison-chart .scatterlayer .trace", timeout=60_000)
