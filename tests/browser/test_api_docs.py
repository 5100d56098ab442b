"""Issue 17: /docs (Swagger UI) and /redoc render offline, inside the app's CSP.

FastAPI's default pages load their scripts from a CDN, which the app's CSP blocked (a blank
/docs) and which a shop-floor network cannot reach. Here every request that leaves
127.0.0.1 is aborted and recorded, and every CSP violation is collected in the page.
"""

from __future__ import annotations

from typing import Any

import pytest

from tests.browser.conftest import PageWatch
from tests.conftest import Server

pytestmark = pytest.mark.browser

# Runs before the page's own scripts: collects what the CSP refused (and, in the console,
# Chromium logs each refusal as an error, which PageWatch fails on too).
COLLECT_VIOLATIONS = """
window.__cspViolations = [];
document.addEventListener("securitypolicyviolation", (e) => {
  window.__cspViolations.push(`${e.violatedDirective} ${e.blockedURI}`);
});
"""


def _open_docs(page: Any, server: Server, path: str) -> PageWatch:
    watch = PageWatch(page)
    page.add_init_script(COLLECT_VIOLATIONS)
    response = page.goto(f"{server.url}{path}", wait_until="load", timeout=60_000)
    assert response is not None and response.ok, path
    return watch


def _assert_offline_and_clean(page: Any, watch: PageWatch, outside: list[str]) -> None:
    assert page.evaluate("window.__cspViolations") == []
    watch.assert_clean()
    assert outside == [], f"the docs tried to reach other hosts: {outside}"


def test_swagger_ui_lists_the_operations_offline(
    server: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    page, outside = page_and_outside_requests
    watch = _open_docs(page, server, "/docs")
    page.wait_for_selector("#swagger-ui .opblock", timeout=60_000)
    paths = page.locator("#swagger-ui .opblock-summary-path").all_inner_texts()
    spec = page.request.get(f"{server.url}/openapi.json").json()
    expected = {(m.upper(), p) for p, ops in spec["paths"].items() for m in ops}
    methods = page.locator("#swagger-ui .opblock-summary-method").all_inner_texts()
    assert len(methods) == len(paths)
    pairs = zip(methods, paths, strict=True)
    shown = {(m.strip(), p.strip().replace("\u200b", "")) for m, p in pairs}
    assert len(expected) > 20 and shown == expected, expected ^ shown
    assert "AxisWatch" in page.locator("#swagger-ui .info .title").inner_text()
    # Its stylesheet applied (from this origin): the operations are laid out as blocks.
    border = "getComputedStyle(document.querySelector('#swagger-ui .opblock')).borderStyle"
    assert page.evaluate(border) == "solid"
    # No online validator badge (it would send the spec to validator.swagger.io).
    assert page.locator("#swagger-ui .validator-badge, img[src*='validator']").count() == 0
    _assert_offline_and_clean(page, watch, outside)


def test_redoc_renders_offline(
    server: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    from playwright.sync_api import expect

    page, outside = page_and_outside_requests
    watch = _open_docs(page, server, "/redoc")
    page.wait_for_selector(".api-info h1", timeout=60_000)
    assert page.locator(".api-info h1").inner_text().startswith("AxisWatch")
    spec = page.request.get(f"{server.url}/openapi.json").json()
    expected = {op["operationId"] for ops in spec["paths"].values() for op in ops.values()}
    # A section per operation, its id ending "operation/<operationId>" (with its tag too).
    section_ids = page.evaluate(
        "() => [...document.querySelectorAll('[data-section-id]')].map(e => e.dataset.sectionId)"
    )
    shown = {i.rsplit("operation/", 1)[1] for i in section_ids if "operation/" in i}
    assert len(expected) > 20 and shown == expected, expected ^ shown
    # FastAPI names an operation without a summary after its function: login -> "Login".
    login = page.locator(
        "h2", has=page.locator("a[href$='/operation/login_api_v1_auth_login_post']")
    )
    assert login.inner_text().strip() == "Login"
    # The side menu's vendor logo (a CDN image in the bundle) is gone: its <img> removes
    # itself once its (empty, local) source fails, and nothing was asked of the CDN.
    expect(page.get_by_text("API docs by Redocly")).to_be_visible()
    expect(page.locator("img[alt='redocly logo']")).to_have_count(0)
    _assert_offline_and_clean(page, watch, outside)
