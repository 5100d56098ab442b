"""The two lives in the dashboard: fatigue life (ISO 3408-5) and the wear forecast (AE trend
to 5x), each named with its band and basis, numbers at their precision (never "5.41e-8 %"),
empty states that say what to do; what is shown follows the API's status for each axis."""

from __future__ import annotations

import re
from datetime import datetime
from typing import Any

import pytest

from tests.browser.conftest import api_json, wait_for_jobs
from tests.conftest import Server

pytestmark = pytest.mark.browser

EXPONENT = re.compile(r"\d[eE][+-]?\d")  # 5.41e-8: a number not formatted to its precision


def day(iso: str) -> str:
    return datetime.fromisoformat(iso).strftime("%Y-%m-%d")  # the API's times are UTC


def expected_fatigue(f: dict[str, Any]) -> str:
    if f["status"] == "not_applicable":
        return "n/a (no ballscrew)"
    if f["status"] == "no_duty":
        return "no duty yet: upload a trace"
    return f"from {f['records']} duty record"


def expected_wear(w: dict[str, Any]) -> str:
    if w["status"] == "overdue":
        return f"overdue: 5x forecast for {day(w['crossing_date'])}"
    if w["status"] == "ahead":
        return f"5x on {day(w['crossing_date'])}"
    if w["status"] == "no_upward_trend":
        return "no rise toward 5x"
    return "needs 3 AE captures"


def test_overview_and_axis_view_name_the_two_lives(server: Server, page: Any) -> None:
    wait_for_jobs(page, server)
    lives = {}
    for axis in ("X", "Y1", "Y2", "Z", "B", "C"):
        status, body = api_json(page, server, f"/api/v1/machines/GEISS/axes/{axis}/health")
        assert status == 200, body
        lives[axis] = body["life"]
    assert lives["Y1"]["fatigue"]["status"] == "ok"  # the demo's two Y1 traces
    assert lives["B"]["fatigue"]["status"] == "not_applicable"  # rotary: no ballscrew

    page.goto(server.url + "/", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)
    table = page.locator("table.axes[data-machine='GEISS']")
    headers = table.locator("thead th").all_inner_texts()
    assert "Fatigue life (ISO 3408-5)" in headers and "Wear forecast (AE to 5x)" in headers
    for axis, life in lives.items():
        row = table.locator(f"tr[data-axis='{axis}']")
        fatigue = row.locator("td.fatigue-life").inner_text()
        wear = row.locator("td.wear-forecast").inner_text()
        assert expected_fatigue(life["fatigue"]) in fatigue, (axis, fatigue)
        assert expected_wear(life["wear_forecast"]) in wear, (axis, wear)
        assert not EXPONENT.search(fatigue + wear), (axis, fatigue, wear)
    y1 = table.locator("tr[data-axis='Y1'] td.fatigue-life").inner_text()
    assert "< 0.001 % of L_h" in y1  # seconds of traced motion on a 10^7 h life

    page.goto(server.url + "/#/axis/GEISS/Y1", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-page='axis'][data-ready='true']", timeout=60_000)
    fatigue_box = page.locator("#life-fatigue")
    text = fatigue_box.inner_text()
    assert "Fatigue life (ISO 3408-5)" in text and "Fatigue life (ISO 3408-5) from" in text
    assert "Life consumed\t< 0.001 % of the rating life" in text
    assert "of operating at the recorded duty (band" in text
    history = lives["Y1"]["fatigue"]["history"]
    assert page.locator("#duty-records tbody tr").count() == len(history)
    if any(r["f_w_from"] is None for r in history):  # the January trace, before any capture
        assert "no AE class yet (1.0)" in text
    wear_box = page.locator("#life-wear")
    wear = lives["Y1"]["wear_forecast"]
    assert wear_box.get_attribute("data-status") == wear["status"]
    wear_text = wear_box.inner_text()
    assert f"AE trend of {wear['captures']} captures to the 5x class" in wear_text
    if wear["status"] == "overdue":
        assert f"Overdue: the AE trend reached 5x on {day(wear['crossing_date'])}" in wear_text
        assert "take a new AE capture of Y1" in wear_text
    else:
        assert "from now (band" in wear_text
    assert not EXPONENT.search(page.locator("#life").inner_text())

    page.goto(server.url + "/#/axis/GEISS/B", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-page='axis'][data-ready='true']", timeout=60_000)
    assert "B is a rotary axis" in page.locator("#life-fatigue").inner_text()
    if lives["B"]["wear_forecast"]["status"] == "too_few_captures":
        assert "Upload AE captures of this axis" in page.locator("#life-wear").inner_text()
