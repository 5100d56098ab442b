"""What a new user tripped over in the dashboard (issue 17), checked in real Chromium on the
shared demo server: the two lives named, numbers at their precision, kinds in words, the
parameter history on the traces' recording time with an empty state that says what to do,
chart titles and labels that fit, drop-downs within the window, no stray segment at a
chart's right edge, WebGL contexts within Chromium's budget, no page wider than the window.
"""

from __future__ import annotations

import itertools
import math
import re
from datetime import datetime
from decimal import Decimal
from pathlib import Path
from typing import Any

import pytest

from tests.browser.conftest import api_json, wait_for_jobs
from tests.conftest import Server

pytestmark = pytest.mark.browser

EXPONENT = re.compile(r"\d[eE][+-]?\d")  # "5.41e-8": a number not formatted for a person
RAW_KIND = re.compile(r"\b(tiepie_csv|sinumerik_trace|csv_trace|vallen_[pt]ridb|ae_features)\b")
PAGES = [
    "#/",
    "#/axis/GEISS/Y1",
    "#/params/GEISS/Y1",
    "#/ae",
    "#/uploads",
    "#/alarms",
    "#/machines",
    "#/3d",
]
WEBGL_BUDGET = 16  # Chromium keeps at most 16 WebGL contexts per page; the oldest is lost
CHECKS = Path(__file__).with_name("dashboard_checks.js")  # window.__checks.*, WebGL counter


def _open(pg: Any, server: Server, hash_: str, width: int = 1440) -> None:
    if not getattr(pg, "_checks", False):
        pg.add_init_script(path=str(CHECKS))
        pg._checks = True
    pg.set_viewport_size({"width": width, "height": 900})
    pg.goto(f"{server.url}/{hash_}", wait_until="load", timeout=60_000)
    pg.wait_for_selector("body[data-ready='true']", timeout=60_000)


@pytest.fixture()
def ready(server: Server, page: Any) -> Any:
    wait_for_jobs(page, server)
    return page


# The words for every upload kind (backend.ingest.sniff's KINDS), as a person reads them.
KIND_WORDS = {
    "tiepie_csv": "TiePie CSV",
    "sinumerik_trace": "SINUMERIK trace",
    "csv_trace": "CSV trace",
    "mat": "MATLAB .mat",
    "tdms": "NI TDMS",
    "vallen_tradb": "Vallen waveforms (.tradb)",
    "vallen_pridb": "Vallen hits (.pridb)",
    "wav": "WAV audio",
    "npy": "NumPy .npy",
}


def _kind_words(kind: str) -> str:
    return KIND_WORDS.get(kind, kind)


def test_overview_names_the_two_lives_and_shows_numbers_at_their_precision(
    server: Server, ready: Any
) -> None:
    pg = ready
    status, health = api_json(pg, server, "/api/v1/machines/GEISS/axes/Y1/health")
    assert status == 200, health
    fatigue = health["life"]["fatigue"]
    _open(pg, server, "#/")
    pg.wait_for_selector("#life-legend")
    legend = pg.locator("#life-legend").inner_text()
    assert "Fatigue life (ISO 3408-5, L10)" in legend and "90 %" in legend
    assert "Wear forecast (AE to 5x)" in legend and "calendar time" in legend
    y1 = "table.axes[data-machine='GEISS'] tr[data-axis='Y1']"  # other tests' machines have Y1
    cell = pg.locator(f"{y1} td.fatigue-life").inner_text()
    years = fatigue["L_h"] / (24 * 365.25)
    shown = f"{float(f'{years:.3g}'):,.0f}" if years >= 100 else f"{float(f'{years:.3g}'):g}"
    assert f"≈ {shown} years at 24 h a day" in cell, (cell, years)
    wear = pg.locator(f"{y1} td.wear-forecast").inner_text()
    assert "wear RUL" in wear or "overdue" in wear, wear
    main = pg.locator("main").inner_text()
    assert not EXPONENT.search(main), EXPONENT.findall(main)[:5]


def test_kinds_and_jobs_are_named_in_words(server: Server, ready: Any) -> None:
    pg = ready
    # every upload of the shared server (other tests add theirs: the overview shows them)
    _, uploads = api_json(pg, server, "/api/v1/uploads?limit=1000")
    kinds = {u["kind"] for u in uploads}
    assert {"tiepie_csv", "sinumerik_trace"} <= kinds, kinds
    _open(pg, server, "#/")
    pg.wait_for_selector("#upload-table tbody tr[data-upload]")
    cells = pg.locator("#upload-table tbody tr td:nth-child(7)").all_inner_texts()
    assert set(cells) <= {_kind_words(k) for k in kinds} and "TiePie CSV" in cells, cells
    legend = pg.evaluate("() => document.getElementById('uploads-chart').data.map(t => t.name)")
    assert "TiePie CSV" in legend and set(legend) <= {_kind_words(k) for k in kinds}, legend
    assert not any(RAW_KIND.search(name) for name in legend), legend
    for hash_, wait in (
        ("#/", "#upload-table"),
        ("#/uploads", "#stored-uploads"),
        ("#/ae", "#ae-upload"),
    ):
        _open(pg, server, hash_)
        pg.wait_for_selector(wait)
        text = pg.locator("main").inner_text()
        assert not RAW_KIND.search(text), (hash_, RAW_KIND.findall(text)[:5])
    jobs = pg.locator("table.jobs tbody tr td:nth-child(3)")
    if jobs.count():
        assert "AE features" in jobs.all_inner_texts() or "comparison" in jobs.all_inner_texts()


def test_parameter_inputs_show_four_digits_and_save_the_exact_values(
    server: Server, ready: Any
) -> None:
    pg = ready
    _open(pg, server, "#/params/GEISS/Y1")
    pg.wait_for_selector("#param-table input[data-exact]")
    rows = pg.locator("#param-table input[data-exact]").evaluate_all(
        "els => els.map(e => [e.id.slice(6), e.value, Number(e.dataset.exact)])"
    )
    long_ones = 0
    for name, text, exact in rows:
        digits = len(Decimal(text).normalize().as_tuple().digits)  # significant digits
        assert digits <= 4, (name, text)
        assert float(text) == pytest.approx(exact, rel=5e-4, abs=0), (name, text, exact)
        long_ones += float(text) != exact
    assert long_ones > 0, "no value had more digits than shown: the test cannot fail"
    exact = {n: v for n, _, v in rows}
    sent: list[Any] = []

    def capture(route: Any) -> None:  # the page's request, answered as the server would
        if route.request.method != "POST":
            route.continue_()
            return
        body = route.request.post_data_json
        sent.append(body)
        saved = {"id": 99999, "source": "user", "is_reference": False, "upload_id": None}
        saved |= {"model_version": "x", "created_at": "2026-12-01T00:00:00Z", "recorded_at": None}
        route.fulfill(status=201, json={**saved, **body, "ci95": {}, "fit": {}})

    pg.route("**/api/v1/axes/GEISS/Y1/parameters", capture)
    edited = next(n for n, text, v in rows if float(text) != v)
    pg.fill(f"#param-{edited}", "1.5")
    pg.fill("#set-name", "exact values test")
    pg.click("#save-set")
    pg.wait_for_selector("#params-message >> text=Saved as set #99999")
    (body,) = sent
    assert body["values"][edited] == 1.5
    for name, value in exact.items():
        if name != edited:
            assert body["values"][name] == value, (name, body["values"][name], value)


def _utc(iso: str) -> datetime:
    return datetime.fromisoformat(iso.replace("Z", "+00:00"))


def test_parameter_history_is_on_the_traces_recording_time(server: Server, ready: Any) -> None:
    pg = ready
    status, params = api_json(pg, server, "/api/v1/axes/GEISS/Y1/parameters")
    assert status == 200, params
    _, uploads = api_json(pg, server, "/api/v1/uploads?machine=GEISS&axis=Y1&limit=200")
    recorded = {u["id"]: u["recorded_at"] for u in uploads}
    _open(pg, server, "#/axis/GEISS/Y1")
    pg.wait_for_selector("#history-chart .scatterlayer .trace")
    name = pg.locator("#history-parameter").input_value()
    calibrated = [s for s in params["sets"] if s["upload_id"] is not None and name in s["values"]]
    assert calibrated, params["sets"]
    for s in calibrated:  # the API names each set's trace recording time
        assert _utc(s["recorded_at"]) == _utc(recorded[s["upload_id"]]), s
    # The test can fail: the recording time is not when the calibration job ran.
    assert any(abs(_utc(s["recorded_at"]) - _utc(s["created_at"])).days >= 1 for s in calibrated)
    chart = pg.evaluate(
        """() => { const c = document.getElementById("history-chart");
                   return { x: c.data[0].x, title: c.layout.xaxis.title.text }; }"""
    )
    assert chart["title"] == "trace recorded at"
    assert [_utc(x) for x in chart["x"]] == [_utc(s["recorded_at"]) for s in calibrated]

    fitted = {k for st in params["sets"] for k in st["values"]}
    never = sorted(set(params["preset"]) - fitted)
    if never:  # a parameter no set holds: the empty state says which ones are fitted
        pg.select_option("#history-parameter", never[0])
        pg.wait_for_selector("#history-empty .notice")
        assert f"No parameter set holds {never[0]}" in pg.locator("#history-empty").inner_text()
        assert pg.locator("#history-chart").is_hidden()

    # An axis without any calibration (a machine of its own, whatever the demo holds).
    status, body = api_json(
        pg, server, "/api/v1/machines", "POST",
        {"name": "POLISH17", "axes": [{"name": "AX1", "kind": "linear", "drive": "ballscrew"}]},
    )  # fmt: skip
    assert status in (201, 409), body  # 409: made by an earlier run on this server
    _open(pg, server, "#/axis/POLISH17/AX1")
    pg.wait_for_selector("#history-empty .notice")
    text = pg.locator("#history").inner_text()
    assert "No calibration of AX1 yet" in text and "Calibrate (healthy reference)" in text
    assert "2000" not in text and pg.locator("#history-chart").is_hidden()


def test_stacked_chart_y_titles_do_not_overlap(server: Server, ready: Any) -> None:
    pg = ready
    _open(pg, server, "#/axis/GEISS/Y1?upload=1", width=1024)
    pg.wait_for_selector("#comparison-chart .scatterlayer .trace", timeout=60_000)
    for chart_id in ("trace-chart", "comparison-chart"):
        found = pg.evaluate("id => __checks.titleOverlaps(id)", chart_id)
        assert found["count"] >= 3 and found["hits"] == [], (chart_id, found)
    # A trace with all four groups and three units in one (what the user had): the builder's
    # spec drawn into the page at 1024 px.
    title = pg.evaluate("() => __checks.fourGroups()")
    assert title == "current / torque<br>(A, %, N·m)", title
    found = pg.evaluate("id => __checks.titleOverlaps(id)", "four-groups")
    assert found["count"] == 4 and found["hits"] == [], found


def test_drop_downs_fit_the_window(server: Server, ready: Any) -> None:
    pg = ready
    for width in (1440, 1024):
        for hash_, sel in (
            ("#/3d", "#viewer-trace"),
            ("#/axis/GEISS/Y1", "#trace-select"),
            ("#/ae", "#ae-upload"),
        ):
            _open(pg, server, hash_, width=width)
            pg.wait_for_selector(sel, state="attached", timeout=60_000)
            geo = pg.evaluate("() => __checks.selects()")
            for g in geo:
                assert g["right"] <= min(g["box"], width) + 0.5, (hash_, width, g)
                assert g["title"] == g["text"], g  # the whole text where CSS cuts it
            sw = pg.evaluate("() => document.documentElement.scrollWidth")
            assert sw <= width, (hash_, width, sw)


def test_band_energy_axis_labels_are_inside_the_chart(server: Server, ready: Any) -> None:
    pg = ready
    _open(pg, server, "#/ae")
    pg.wait_for_selector("#spectrum-chart .barlayer .trace")
    geo = pg.evaluate("id => __checks.rightAxis(id)", "spectrum-chart")
    assert geo["n"] >= 3 and geo["maxRight"] <= geo["right"], geo


def test_downsampled_ae_series_reach_their_end_without_a_stray_segment(
    server: Server, ready: Any
) -> None:
    """The min/max downsampler's last bucket held all left-over samples (768 of a 32768-sample
    record): drawn as a long straight segment at the chart's right edge, the record's end
    lost. Each drawn series now ends within one bucket of the record and has no long gap."""
    pg = ready
    _, uploads = api_json(pg, server, "/api/v1/uploads?limit=200")
    ae = next(u for u in uploads if u["kind"] == "tiepie_csv" and u["feed_mm_min"])
    _, wf = api_json(pg, server, f"/api/v1/uploads/{ae['id']}/waveform?record=0&max_points=4000")
    _, sp = api_json(pg, server, f"/api/v1/uploads/{ae['id']}/spectrum?record=0")
    _open(pg, server, f"#/ae?upload={ae['id']}")
    pg.wait_for_selector("#ae-position-chart .scatterlayer .trace", timeout=60_000)
    pg.wait_for_selector("#spectrum-chart .scatterlayer .trace", timeout=60_000)
    charts = ["waveform-chart", "spectrum-chart", "ae-position-chart"]
    data = pg.evaluate("ids => __checks.lineX(ids)", charts)
    n, fs = wf["n"], wf["fs_hz"]
    assert n > 4000, n  # long enough to be downsampled: the test can fail
    bucket_ms = math.ceil(n / 2000) / fs * 1e3  # 4000 points: 2000 min/max buckets
    for x in data["waveform-chart"]:
        gaps = [b - a for a, b in itertools.pairwise(x)]
        assert max(gaps) < 2 * bucket_ms, (max(gaps), bucket_ms)
        # The first drawn point lies in the first bucket, the record's end n - 1 samples on.
        assert x[-1] > x[0] + (n - 1) / fs * 1e3 - 2 * bucket_ms, (x[0], x[-1], n, fs)
    f = data["spectrum-chart"][0]  # kHz, 0 ... fs / 2 in nf bins
    widest_khz = math.ceil(sp["nf"] / 2000) * fs / 2 / (sp["nf"] - 1) / 1e3
    gaps = [b - a for a, b in itertools.pairwise(f)]
    assert max(gaps) < 2 * widest_khz and f[-1] > fs / 2e3 - widest_khz, (
        max(gaps),
        widest_khz,
        f[-1],
    )
    x = data["ae-position-chart"][0]  # mm; the nut moves at most at the feed
    bucket_mm = ae["feed_mm_min"] / 60 * bucket_ms / 1e3
    gaps = [abs(b - a) for a, b in itertools.pairwise(x)]
    assert max(gaps) < 2.2 * bucket_mm, (max(gaps), bucket_mm)


def test_webgl_contexts_stay_within_chromiums_budget(server: Server, ready: Any) -> None:
    """Count the WebGL contexts each page creates (viser's 3D view included) and the
    scattergl traces: the busiest page stays under Chromium's 16, and no chart takes a
    WebGL context for a series short enough for SVG."""
    pg = ready
    counts: dict[str, int] = {}
    for hash_ in PAGES:
        pg.goto("about:blank")
        _open(pg, server, hash_)
        pg.wait_for_timeout(8000 if hash_ == "#/3d" else 1500)  # viser starts its renderer late
        found = pg.evaluate(
            """() => ({ webgl: window.__webgl || 0,
                 gl: [...document.querySelectorAll(".js-plotly-plot")].flatMap((c) => c.data
                   .filter((t) => t.type === "scattergl").map((t) => [c.id, t.x.length])) })"""
        )
        counts[hash_] = found["webgl"]
        for chart_id, points in found["gl"]:
            assert points > 6000, (hash_, chart_id, points)  # SVG for a few thousand points
    busiest = max(counts, key=lambda h: counts[h])
    print(f"WebGL contexts per page: {counts}; busiest {busiest}")
    assert counts[busiest] <= WEBGL_BUDGET, counts
    assert counts["#/3d"] >= 1, counts  # the counter sees viser's renderer: it can fail


@pytest.mark.parametrize("width", [1440, 1024])
def test_every_page_fits_the_window_with_screenshots(
    server: Server, ready: Any, width: int, tmp_path: Path
) -> None:
    pg = ready
    for hash_ in PAGES:
        _open(pg, server, hash_, width=width)
        pg.wait_for_timeout(500)
        name = hash_.strip("#/").replace("/", "_") or "overview"
        shot = tmp_path / f"{name}-{width}.png"
        pg.screenshot(path=str(shot), full_page=True)
        assert shot.stat().st_size > 10_000
        geo = pg.evaluate("() => __checks.overflow()")
        assert geo["scrollWidth"] <= width and geo["outside"] == [], (hash_, width, geo)
        for chart_id in pg.locator(".js-plotly-plot").evaluate_all("cs => cs.map(c => c.id)"):
            found = pg.evaluate("id => __checks.titleOverlaps(id)", chart_id)
            assert found["hits"] == [], (hash_, width, chart_id, found)
    print(f"screenshots in {tmp_path}")
