"""The axis view draws the residual limits; the AE view places AE at absolute nut
positions when the record's start position is entered."""

from __future__ import annotations

from typing import Any

import pytest

from tests.browser.conftest import api_json
from tests.browser.test_pages import _open
from tests.conftest import Server

pytestmark = pytest.mark.browser


def test_axis_view_draws_the_residual_rms_limit(server: Server, page: Any) -> None:
    _open(page, server, "#/axis/GEISS/Y1?upload=1")
    page.wait_for_selector("#comparison-chart .scatterlayer .trace", timeout=60_000)
    _, cmp = api_json(page, server, "/api/v1/uploads/1/comparison")
    (signal,) = cmp["limits"]["signals"]  # the demo's reference calibration sets one
    limit = cmp["limits"]["signals"][signal]["rms_limit"]
    lines = page.evaluate(
        """() => document.getElementById('comparison-chart').data
             .filter((t) => t.meta && t.meta.limit)
             .map((t) => ({name: t.name, y: t.y, dash: t.line.dash, yaxis: t.yaxis,
                           unit: t.meta.unit}))"""
    )
    assert len(lines) == 2, lines
    assert sorted(v for line in lines for v in line["y"]) == pytest.approx(
        [-limit, -limit, limit, limit]  # i_q in A: shown in A
    )
    assert all(line["dash"] == "dash" and line["unit"] == "A" for line in lines)
    assert "rms limit" in lines[0]["name"] and "(A)" not in lines[0]["name"]
    assert " A (2× reference rms)" in lines[0]["name"], lines[0]["name"]
    # drawn on the residual panel of that signal, whose axis says residual and the unit
    axis = lines[0]["yaxis"].replace("y", "yaxis")
    title = page.evaluate(
        f"() => document.getElementById('comparison-chart').layout['{axis}'].title.text"
    )
    assert title == "residual (A)"
    header = page.locator("#metrics table.metrics").first.locator("th").all_inner_texts()
    assert "rms limit" in header
    assert "reference calibration" in page.locator("#residual-limit-note").inner_text()


def test_ae_view_maps_the_envelope_to_the_stroke(server: Server, page: Any) -> None:
    _, uploads = api_json(page, server, "/api/v1/uploads?limit=200")
    ae = next(
        u
        for u in uploads
        if not u["kind"].endswith("trace") and u["axis"] and u["direction"] and u["feed_mm_min"]
    )
    _open(page, server, f"#/ae?upload={ae['id']}")
    page.wait_for_selector("#ae-position-chart .scatterlayer .trace", timeout=60_000)
    rel = page.evaluate("() => document.getElementById('ae-position-chart').data[0].x")
    _, api = api_json(page, server, f"/api/v1/uploads/{ae['id']}/ae-position")
    assert rel == pytest.approx([1e3 * x for x in api["x_m"]])  # travel from the start, mm
    box = page.get_by_label("Record start on the stroke (mm)")
    box.fill("250")
    box.dispatch_event("change")
    page.wait_for_function(
        "() => Math.abs(document.getElementById('ae-position-chart')?.data?.[0]?.x?.[0] - 250)"
        " < 50",
        timeout=60_000,
    )
    chart = page.evaluate(
        """() => { const c = document.getElementById('ae-position-chart');
                   return {x: c.data[0].x, title: c.layout.xaxis.title.text}; }"""
    )
    sign = 1 if ae["direction"] == "+" else -1
    assert [a - 250.0 for a in chart["x"]] == pytest.approx(rel, abs=1e-6)
    assert sign * (chart["x"][-1] - chart["x"][0]) > 0  # moving with the travel's sense
    assert chart["title"].startswith("nut position on the stroke (mm), record start 250 mm")
    assert "x0_mm=250" in page.url
