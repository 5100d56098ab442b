"""The dashboard on its partial Plotly bundle (scatter, scattergl, bar) in real Chromium:
every chart drawn with no error or Plotly warning, every trace type the frontend asks for
registered, and the first load's assets gzipped under content-hashed, immutable names."""

from __future__ import annotations

import re
from typing import Any

import pytest

from tests.browser.conftest import wait_for_jobs
from tests.conftest import REPO, Server

pytestmark = pytest.mark.browser

HASHED = re.compile(r"/static/(app|vendor/plotly-axiswatch)\.[0-9a-f]{12}\.(css|min\.js)$")
IMMUTABLE = "public, max-age=31536000, immutable"
# plotly.js 4's trace types (its lib/ folder): a string literal of one of these as a `type`
# in the frontend's code is a trace the bundle must hold.
# fmt: off
PLOTLY_TRACE_TYPES = {
    "bar", "barpolar", "box", "candlestick", "carpet", "choropleth", "choroplethmap", "cone",
    "contour", "contourcarpet", "densitymap", "funnel", "funnelarea", "heatmap", "histogram",
    "histogram2d", "histogram2dcontour", "icicle", "image", "indicator", "isosurface", "mesh3d",
    "ohlc", "parcats", "parcoords", "pie", "quiver", "sankey", "scatter", "scatter3d",
    "scattercarpet", "scattergeo", "scattergl", "scattermap", "scatterpolar", "scatterpolargl",
    "scattersmith", "scatterternary", "splom", "streamtube", "sunburst", "surface", "table",
    "treemap", "violin", "volume", "waterfall",
}
# fmt: on

# Every chart of the view: its traces' types, and whether each trace was really drawn (an
# SVG trace group with content, or the WebGL canvas for scattergl).
CHARTS_JS = """() => [...document.querySelectorAll('#view .js-plotly-plot')].map((div) => {
  const types = (div._fullData || []).filter((t) => t.visible !== false).map((t) => t.type);
  const svgTraces = div.querySelectorAll('.cartesianlayer .trace').length;
  const gl = div.querySelector('canvas.gl-canvas-context') !== null;
  return { id: div.id, n: (div.data || []).length, types, svgTraces, gl };
})"""


def _frontend_trace_types() -> set[str]:
    found: set[str] = set()
    for path in (REPO / "frontend" / "js").rglob("*.js"):
        text = path.read_text(encoding="utf-8")
        found |= set(re.findall(r'\btype:\s*"(\w+)"', text))
        found |= set(re.findall(r'"(scatter\w*)"', text))  # lineType(n): "scattergl" : "scatter"
    return found & PLOTLY_TRACE_TYPES


def _watch(page: Any) -> tuple[list[Any], list[str]]:
    responses: list[Any] = []
    warnings: list[str] = []
    page.on("response", responses.append)
    page.on("console", lambda m: warnings.append(m.text) if m.type == "warning" else None)
    return responses, warnings


def _drawn(page: Any, server: Server, hash_: str, charts: int) -> list[dict[str, Any]]:
    page.goto(f"{server.url}/{hash_}", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=90_000)
    page.wait_for_function(
        "n => document.querySelectorAll('#view .js-plotly-plot').length >= n",
        arg=charts,
        timeout=60_000,
    )
    assert page.locator("main .notice.error").count() == 0, page.locator(
        "main .notice.error"
    ).all_inner_texts()
    drawn = page.evaluate(CHARTS_JS)
    for c in drawn:
        assert c["n"] >= 1 and c["types"], f"{hash_}: chart {c['id']} has no data: {c}"
        svg = [t for t in c["types"] if t != "scattergl"]
        assert c["svgTraces"] >= len(svg), f"{hash_}: chart {c['id']} not drawn: {c}"
        assert c["gl"] == ("scattergl" in c["types"]), f"{hash_}: {c['id']} WebGL: {c}"
    return drawn


def test_overview_draws_on_the_partial_bundle_from_hashed_gzipped_assets(
    server: Server, page: Any
) -> None:
    wait_for_jobs(page, server)
    responses, warnings = _watch(page)
    drawn = _drawn(page, server, "#/", charts=1)
    assert [c["id"] for c in drawn] == ["uploads-chart"]

    registered = page.evaluate("Object.keys(Plotly.PlotSchema.get().traces).sort()")
    assert registered == ["bar", "scatter", "scattergl"]  # the partial bundle, not the full one
    wanted = _frontend_trace_types()
    assert {"scatter", "scattergl", "bar"} <= wanted  # the scan finds what charts.js draws
    assert wanted <= set(registered), f"the frontend draws {wanted - set(registered)}: rebuild"

    by_path = {re.sub(r"^https?://[^/]+", "", r.url): r for r in responses}
    hashed = sorted(p for p in by_path if HASHED.search(p))
    assert len(hashed) == 2, sorted(by_path)  # app.<hash>.css, plotly-axiswatch.<hash>.min.js
    for path in hashed:
        headers = by_path[path].all_headers()
        assert by_path[path].status == 200, path
        assert headers["cache-control"] == IMMUTABLE, (path, headers)
        assert headers["content-encoding"] == "gzip", (path, headers)
    # The script plot.js added is the preloaded, hashed bundle (one download, not two).
    script = page.evaluate("document.getElementById('plotly-script').getAttribute('src')")
    assert HASHED.search(script), script
    assert sum("plotly-axiswatch" in r.url for r in responses) == 1, [r.url for r in responses]
    page_headers = by_path["/"].all_headers()
    assert page_headers["cache-control"] == "no-cache"
    assert by_path["/static/js/app.js"].all_headers()["cache-control"] == "no-cache"
    assert not [w for w in warnings if "plotly" in w.lower() or "trace type" in w.lower()]
    # The version the bundle's header names is the one running (after the count above: this
    # fetch is a second request for the bundle).
    assert page.evaluate("Plotly.version") == page.evaluate(
        "fetch(document.getElementById('plotly-bundle').href).then(r => r.text())"
        ".then(t => t.match(/plotly\\.js v([0-9.]+),/)[1])"
    )


def test_axis_and_ae_views_draw_every_chart_on_the_partial_bundle(
    server: Server, page: Any
) -> None:
    wait_for_jobs(page, server)
    _, warnings = _watch(page)
    types: set[str] = set()
    for hash_, charts in (("#/axis/GEISS/Y1?upload=1", 3), ("#/ae", 3)):
        drawn = _drawn(page, server, hash_, charts)
        types |= {t for c in drawn for t in c["types"]}
    assert {"scatter", "bar"} <= types, types

    # scattergl (traces over 6000 points) and bar drawn directly, whatever the demo data's
    # lengths: a WebGL line of 20 000 points next to bars, in a chart of its own.
    page.evaluate(
        """async () => {
          const div = document.createElement('div');
          div.id = 'gl-check';
          div.style.cssText = 'width:600px;height:300px';
          document.getElementById('view').append(div);
          const x = Array.from({ length: 20000 }, (_, i) => i / 100);
          await Plotly.newPlot(div, [
            { type: 'scattergl', mode: 'lines', x, y: x.map(Math.sin) },
            { type: 'bar', x: [10, 50, 90], y: [0.5, -0.5, 0.25], yaxis: 'y' },
          ]);
        }"""
    )
    check = [c for c in page.evaluate(CHARTS_JS) if c["id"] == "gl-check"]
    assert check and check[0]["types"] == ["scattergl", "bar"] and check[0]["gl"], check
    # The line's pixels on the WebGL canvases (Plotly's regl keeps the drawing buffer).
    lit = page.evaluate(
        """() => [...document.querySelectorAll('#gl-check canvas.gl-canvas')].map((c) => {
          const copy = document.createElement('canvas');
          copy.width = c.width;
          copy.height = c.height;
          const ctx = copy.getContext('2d');
          ctx.drawImage(c, 0, 0);
          const px = ctx.getImageData(0, 0, c.width, c.height).data;
          let n = 0;
          for (let i = 3; i < px.length; i += 4) if (px[i] > 0) n += 1;
          return n;
        }).reduce((a, b) => a + b, 0)"""
    )
    assert lit > 500, f"the scattergl line lit {lit} pixels"
    assert not [w for w in warnings if "plotly" in w.lower() or "trace type" in w.lower()]
