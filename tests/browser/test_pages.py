"""Every page of the dashboard in real headless Chromium: it loads, draws, stays offline."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from tests.browser.conftest import api_json, wait_for_jobs
from tests.conftest import Server

pytestmark = pytest.mark.browser

PAGES = {
    "#/": "#machine-list table.axes",
    "#/axis/GEISS/Y1": "#trace-chart .scatterlayer .trace",
    "#/params/GEISS/Y1": "#param-table tbody tr[data-param='F_c']",
    "#/ae": "#waveform-chart .main-svg",
    "#/uploads": "#drop-zone",
    "#/alarms": "#alarm-list",
    "#/3d": "#viser-frame",
}


def _open(page: Any, server: Server, hash_: str) -> float:
    wait_for_jobs(page, server)
    t0 = time.monotonic()
    page.goto(f"{server.url}/{hash_}", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)
    return time.monotonic() - t0


def test_every_page_loads_offline_without_errors(server: Server, page: Any) -> None:
    for hash_, selector in PAGES.items():
        seconds = _open(page, server, hash_)
        page.wait_for_selector(selector, timeout=30_000)
        assert page.locator("main .notice.error").count() == 0, (
            f"{hash_}: {page.locator('main .notice.error').all_inner_texts()}"
        )
        print(f"{hash_} ready in {seconds * 1000:.0f} ms")
    # The nav marks where we are, for screen readers too.
    assert page.get_by_role("link", name="3D view").get_attribute("aria-current") == "page"


def test_axis_view_draws_demand_measured_and_model_of_the_demo_trace(
    server: Server, page: Any
) -> None:
    _open(page, server, "#/axis/GEISS/Y1?upload=1")
    page.wait_for_selector("#trace-chart .scatterlayer .trace", timeout=30_000)
    names = page.evaluate("id => document.getElementById(id).data.map(t => t.name)", "trace-chart")
    assert any(n.startswith("demand (mm)") for n in names), names
    assert any(n.startswith("measured") for n in names), names
    # Real points, not an empty frame: the drawn demand is the API's demand, in mm.
    demand = page.evaluate(
        "() => document.getElementById('trace-chart').data.find(t => t.name.startsWith('demand')).y"
    )
    _, api = api_json(page, server, "/api/v1/uploads/1/trace?max_points=2000")
    (setpoint,) = [s for s in api["signals"] if s["kind"] == "position_setpoint"]
    assert min(demand) == pytest.approx(1e3 * min(setpoint["v"]), abs=1e-6)
    assert max(demand) == pytest.approx(1e3 * max(setpoint["v"]), abs=1e-6)
    assert max(demand) - min(demand) > 50.0  # a real move, mm

    page.wait_for_selector("#comparison-chart .scatterlayer .trace", timeout=60_000)
    cmp_names = page.evaluate(
        "() => document.getElementById('comparison-chart').data.map(t => t.name)"
    )
    assert any("model" in n for n in cmp_names) and any("measured" in n for n in cmp_names)
    assert any("residual" in n for n in cmp_names)
    assert page.locator("#metrics table.metrics").count() >= 1
    assert "(m/min)/mm" in page.locator("#loop-settings").inner_text()


def test_zoom_refetches_the_visible_window(server: Server, page: Any) -> None:
    _open(page, server, "#/axis/GEISS/Y1?upload=1")
    page.wait_for_selector("#trace-chart .scatterlayer .trace", timeout=30_000)
    with page.expect_response(lambda r: "/trace?" in r.url and "t_min=" in r.url) as info:
        page.evaluate(
            "Plotly.relayout('trace-chart', {'xaxis.range[0]': 1.0, 'xaxis.range[1]': 2.0})"
        )
    assert info.value.status == 200
    page.wait_for_function(
        "() => document.getElementById('trace-chart').dataset.refetchMs !== undefined"
    )
    xs = page.evaluate("() => document.getElementById('trace-chart').data[0].x")
    assert min(xs) >= 1.0 - 0.01 and max(xs) <= 2.0 + 0.01


def test_csv_export_is_formula_safe(server: Server, page: Any) -> None:
    _open(page, server, "#/")
    cells = page.evaluate(
        """async () => {
            const m = await import('/static/js/charts.js');
            return ['=HYPERLINK("x")', '+1', -0.5, 'ok'].map(m.csvCell);
        }"""
    )
    assert cells == ['"\'=HYPERLINK(""x"")"', '"\'+1"', "-0.5", '"ok"']
    with page.expect_download() as dl:
        page.get_by_role("button", name="Export Uploads over time as CSV").click()
    text = Path(dl.value.path()).read_text(encoding="utf-8")
    assert text.splitlines()[0].startswith('"')


def test_parameter_editor_rerun_changes_the_residual(server: Server, page: Any) -> None:
    status, _ = api_json(page, server, "/api/v1/uploads/1/compare", "POST", {})
    if status in (404, 405):
        pytest.skip("POST /api/v1/uploads/{id}/compare is not in the API yet")
    _open(page, server, "#/params/GEISS/Y1?upload=1")
    page.get_by_label("F_c (N | N m)").fill("100")  # below F_s: a valid Stribeck curve
    page.get_by_role("button", name="Re-run comparison").click()
    page.wait_for_selector("#residual-diff", timeout=60_000)
    change = page.locator("#residual-diff tbody tr").first.locator("td").nth(3).inner_text()
    assert change not in ("–", "0 %"), change
    # Only what differs from the set it started from (a set holds its fitted values; the
    # rest is the preset's): the one edit, not every parameter the set does not name.
    message = page.locator("#params-message").inner_text()
    assert "with 1 changed parameter(s): F_c = 100" in message, message


def test_ae_view_shows_the_trend_with_threshold_bands(server: Server, page: Any) -> None:
    wait_for_jobs(page, server)  # the trend counts processed captures only
    _, uploads = api_json(page, server, "/api/v1/uploads?machine=GEISS&limit=200")
    ae = next(u for u in uploads if not u["kind"].endswith("trace") and u["axis"])
    status, trend = api_json(
        page, server, f"/api/v1/machines/GEISS/axes/{ae['axis']}/trends?feature=rms"
    )
    if status == 404:
        pytest.skip("GET /machines/{m}/axes/{a}/trends is not in the API yet")
    _open(page, server, f"#/ae?upload={ae['id']}")
    page.get_by_label("Direction").select_option("")  # both directions: every point
    page.wait_for_function(
        "n => (document.getElementById('trend-chart').data || [{x: []}])[0].x.length === n",
        arg=len(trend["points"]),
        timeout=30_000,
    )
    labels = page.locator("#trend-chart .annotation-text").all_text_contents()
    if trend["baseline"] is None:
        # Honest about it: no made-up bands while no baseline exists.
        assert any("no baseline established yet" in t for t in labels), labels
    else:
        assert "baseline" in labels
        assert {"2x baseline", "3x baseline", "5x baseline"} <= set(labels)


def test_alarms_page_lists_the_api_alarms_and_acknowledges_one(server: Server, page: Any) -> None:
    wait_for_jobs(page, server)  # the demo's drift alarms come from its calibration jobs
    status, alarms = api_json(page, server, "/api/v1/alarms")
    if status == 404:
        pytest.skip("GET /api/v1/alarms is not in the API yet")
    active = [a for a in alarms if a.get("status") == "active"]
    if not active:
        pytest.skip("the demo data raised no active alarm")
    _open(page, server, "#/alarms")
    rows = page.locator("#alarm-table tbody tr")
    assert rows.count() == len(alarms)
    alarm = active[0]
    row = page.locator(f"#alarm-table tr[data-alarm='{alarm['id']}']")
    assert alarm["message"] in row.inner_text()
    page.get_by_role("button", name=f"Acknowledge alarm {alarm['id']}").click()
    from playwright.sync_api import expect

    expect(row.locator("td").nth(5)).to_contain_text("acknowledged", timeout=30_000)
    _, after = api_json(page, server, f"/api/v1/alarms/{alarm['id']}")
    assert after["status"] == "acknowledged"
