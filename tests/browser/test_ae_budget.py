"""The AE view shows the load factor's uncertainty budget and the "normal work" rule."""

from __future__ import annotations

from typing import Any

import pytest

from tests.browser.conftest import api_json, wait_for_jobs
from tests.browser.test_pages import _open
from tests.conftest import Server

pytestmark = pytest.mark.browser


def test_ae_view_shows_the_load_factor_budget_and_normal_work(server: Server, page: Any) -> None:
    """The demo's Y1 captures have a baseline: the table lists the API's budget rows in
    order, with their sources, and the total and the normal-work state are the API's."""
    wait_for_jobs(page, server)
    _, uploads = api_json(page, server, "/api/v1/uploads?limit=200")
    ae = next(u for u in uploads if u["axis"] == "Y1" and not u["kind"].endswith("trace"))
    status, health = api_json(page, server, "/api/v1/machines/GEISS/axes/Y1/health")
    assert status == 200 and health["load_factor"] is not None, health
    budget, work = health["load_factor"]["budget"], health["normal_work"]
    _open(page, server, f"#/ae?upload={ae['id']}")
    page.wait_for_selector("#lf-budget tbody tr", timeout=30_000)
    symbols = page.locator("#lf-budget tbody tr").evaluate_all(
        "rows => rows.map(r => r.dataset.symbol)"
    )
    assert symbols == [r["symbol"] for r in budget["rows"]]
    text = page.locator("#lf-budget").inner_text()
    assert "eq. 6-10" in text and "Table 7-3 fit" in text and "Table 6-5" in text
    total = page.locator("#lf-budget-total").inner_text()
    assert "ν_eff" in total and "95 % interval" in total
    assert page.locator("#normal-work").get_attribute("data-state") == work["state"]
    assert "30000 mm/min" in page.locator("#normal-work").inner_text()
