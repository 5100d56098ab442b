"""Dashboard speed in real Chromium on the demo data plus a 1-hour trace and a
10-million-sample AE capture.

Time to a fully drawn page: from navigation to ``body[data-ready=true]`` with every chart
of the page drawn (a page showing an error notice, or a chart without data, aborts the
run). Measured after every upload's jobs are done, so the axis view draws the comparison.

- ``COLD``: a fresh browser profile per load (empty HTTP and code cache: a first visit).
- ``WARM``: one profile that has seen each page three times before (a returning user: HTTP
  cache and Chromium's V8 code cache for the immutable, content-hashed Plotly bundle).

Prints ``COLD ...`` and ``WARM ...`` medians, then ``RESULT overview_ms=<ms>
axis_view_ms=<ms> zoom_refetch_ms=<ms>`` from the COLD medians (axis view: the slower of
the 1-hour trace, replayed in windows from its standstills, and the demo trace, each with
its comparison; zoom: Plotly relayout to the re-fetched, redrawn chart of the 1-hour trace,
in the warm profile), targets 1000 / 1500 / 200 ms. Per page it prints what the time went
on (API responses, Plotly download and execution), and the machine's load average.

Baselines in the same run: the cold overview with the full 4.8 MB Plotly bundle of the
``plotly`` wheel against the app's partial bundle, both handed to the browser by the same
Playwright route (so only the bundle differs); a zoom window's trace fetch with and without
gzip; a 200 000-point trace fetch; the axis view of the short demo trace.

    .venv/bin/python benchmarks/ui_speed.py [--hours 1.0] [--ae-samples 10000000]
"""

from __future__ import annotations

import argparse
import gzip
import io
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
from playwright.sync_api import BrowserContext, Page, Playwright, sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run as a script

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from tests.browser.conftest import ARGS, CHROMIUM  # the same Chromium, flags as the tests

PASSWORD = "benchmark-password-123"
PARTIAL_BUNDLE = Path(__file__).resolve().parent.parent / "frontend/vendor/plotly-axiswatch.min.js"
T_SERVO = 0.002


def long_trace(hours: float) -> bytes:
    """Y1 moving back and forth for ``hours``, 2 s at rest between 8 s strokes (as between
    cuts; the replay starts its windows at these standstills): setpoint and actual at the
    servo rate."""
    t = np.arange(0.0, hours * 3600.0, T_SERVO)
    phase = np.mod(t, 10.0)
    stroke = 0.5 - 0.5 * np.cos(np.pi * np.clip(phase / 8.0, 0.0, 1.0))  # 0 -> 1 in 8 s
    forward = np.mod(np.floor(t / 10.0), 2) == 0
    x_ref = 0.2 + 0.8 * np.where(forward, stroke, 1.0 - stroke)
    x_act = np.interp(t - 0.03, t, x_ref) + np.random.default_rng(0).normal(0, 1e-6, t.size)
    name = "/Nck/!SD/nckServoData{} [u1, 2]"
    out = io.BytesIO()
    write_sinumerik(
        out,
        [
            sinumerik_signal(name.format("CmdPos2ndEnc64"), x_ref, T_SERVO),
            sinumerik_signal(name.format("ActPos2ndEnc64"), x_act, T_SERVO),
        ],
    )
    return out.getvalue()


def big_capture(n: int) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.random.default_rng(1).normal(0, 0.004, n).astype(np.float32))
    return buf.getvalue()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(data: Path) -> tuple[subprocess.Popen[bytes], str]:
    cli = [sys.executable, "-m", "backend.cli"]
    subprocess.run(
        [
            *cli,
            "user",
            "create",
            "--data-dir",
            str(data),
            "--username",
            "bench",
            "--role",
            "engineer",
            "--password-stdin",
        ],
        input=PASSWORD.encode(),
        check=True,
        capture_output=True,
    )
    port = free_port()
    proc = subprocess.Popen(
        [*cli, "serve", "--demo", "--port", str(port), "--data-dir", str(data)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "AXISWATCH_MAX_UPLOAD_BYTES": str(2**31)},
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(600):
        try:
            if httpx.get(url + "/api/v1/health", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise SystemExit("server did not start")


TARGETS = {"overview": 1000.0, "axis": 1500.0, "zoom": 200.0}
PLOTLY_ROUTE = "**/static/vendor/plotly-axiswatch.*.min.js"


def full_plotly_bundle() -> bytes | None:
    """The full plotly.js bundle shipped in the ``plotly`` wheel (the app's bundle before
    the partial one), or None without that package."""
    try:
        from importlib import resources

        return resources.files("plotly").joinpath("package_data", "plotly.min.js").read_bytes()
    except (ImportError, FileNotFoundError):
        return None


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"


# What a drawn page spent its time on, from the page's own performance entries (ms from
# navigation start): API responses, the Plotly bundle's download and its execution.
BREAKDOWN_JS = """() => {
  const res = performance.getEntriesByType("resource");
  const api = res.filter((r) => r.name.includes("/api/v1/"))
    .map((r) => ({ path: new URL(r.name).pathname.replace("/api/v1", ""), start: r.startTime,
                   end: r.responseEnd }));
  const plotly = res.find((r) => r.name.includes("/vendor/plotly"));
  const mark = (n) => performance.getEntriesByName(n)[0]?.startTime ?? null;
  const nav = performance.getEntriesByType("navigation")[0];
  return { api, html_end: nav.responseEnd, plotly_requested: mark("plotly:requested"),
           plotly_fetched: plotly ? plotly.responseEnd : null,
           plotly_transfer: plotly ? plotly.transferSize : null,
           plotly_ready: mark("plotly:ready"), first_chart: mark("chart:first-drawn"),
           ready: performance.now() };
}"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--ae-samples", type=int, default=10_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--skip-ae",
        action="store_true",
        help="no AE capture and no AE view (the overview, "
        "axis view and zoom figures do not need them)",
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start(Path(tmp) / "data")
        try:
            run(url, args, Path(tmp))
        finally:
            proc.terminate()
            proc.wait(30)


def wait_for_jobs(client: httpx.Client, timeout_s: float = 900.0) -> None:
    """Block until no job is queued or running; fail on a failed upload."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout_s:
        jobs = client.get("/api/v1/jobs", params={"limit": 200}).json()
        if not any(j["status"] in ("queued", "processing") for j in jobs):
            uploads = client.get("/api/v1/uploads").json()
            failed = [u for u in uploads if u["status"] == "failed"]
            if failed:
                raise SystemExit(f"uploads failed: {failed}")
            print(f"all jobs done after {time.perf_counter() - t0:.1f} s", flush=True)
            return
        time.sleep(0.5)
    raise SystemExit(f"jobs still running after {timeout_s} s")


class Pages:
    """Loads dashboard pages in one browser profile and times them."""

    def __init__(
        self,
        pw: Playwright,
        profile: Path,
        url: str,
        cookies: list[Any],
        plotly_body: bytes | None = None,
    ) -> None:
        """``plotly_body``: hand the browser these bytes for the Plotly bundle (from a
        Playwright route, uncompressed, not cached) instead of the server's."""
        self.url = url
        self.ctx: BrowserContext = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            args=ARGS,
            viewport={"width": 1400, "height": 1000},
        )
        self.ctx.add_cookies(cookies)
        if plotly_body is not None:
            body = plotly_body
            self.ctx.route(
                PLOTLY_ROUTE,
                lambda route: route.fulfill(
                    status=200, body=body, headers={"Content-Type": "text/javascript"}
                ),
            )
        self.page: Page = self.ctx.pages[0] if self.ctx.pages else self.ctx.new_page()
        self.errors: list[str] = []
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))

    def close(self) -> None:
        self.ctx.close()

    def drawn(
        self, path: str, charts: tuple[str, ...], allowed: str = "^$"
    ) -> tuple[float, dict[str, Any]]:
        """Time to a fully drawn ``path``: ``charts`` must each hold drawn data, and the page
        show no error notice but one matching the regex ``allowed``."""
        page = self.page
        page.goto("about:blank")
        t0 = time.monotonic()
        page.goto(self.url + "/#" + path)
        page.wait_for_selector("body[data-ready='true']", timeout=120_000)
        ms = (time.monotonic() - t0) * 1e3
        problems = page.evaluate(
            """([charts, allowed]) => [
              ...[...document.querySelectorAll('.notice.error')].map((n) => n.textContent)
                .filter((text) => !new RegExp(allowed).test(text)),
              ...charts.filter((id) => !(document.getElementById(id)?.data?.length))
                .map((id) => `chart ${id} not drawn`)]""",
            [list(charts), allowed],
        )
        if problems or self.errors:
            raise SystemExit(f"{path}: the page is not fully drawn: {problems} {self.errors}")
        return ms, page.evaluate(BREAKDOWN_JS)

    def zoom(self, chart: str, lo: float, hi: float) -> float:
        page = self.page
        page.evaluate(f"() => delete document.getElementById('{chart}').dataset.refetchMs")
        t0 = time.monotonic()
        page.evaluate(
            f"Plotly.relayout('{chart}', {{'xaxis.range[0]': {lo}, 'xaxis.range[1]': {hi}}})"
        )
        page.wait_for_function(
            f"() => document.getElementById('{chart}').dataset.refetchMs !== undefined"
        )
        return (time.monotonic() - t0) * 1e3


def describe(b: dict[str, Any]) -> str:
    """One line: where a page's time went (ms from navigation start)."""
    parts = [f"html {b['html_end']:.0f}"]
    if b["api"]:
        slow = max(b["api"], key=lambda r: r["end"] - r["start"])
        last = max(b["api"], key=lambda r: r["end"])
        parts.append(
            f"{len(b['api'])} API calls {min(r['start'] for r in b['api']):.0f}-"
            f"{last['end']:.0f} (slowest {slow['path']} {slow['end'] - slow['start']:.0f})"
        )
    if b["plotly_requested"] is not None:
        cached = (
            "from cache" if not b["plotly_transfer"] else f"{b['plotly_transfer'] / 1e6:.1f} MB"
        )
        fetched = b["plotly_fetched"] or b["plotly_requested"]
        parts.append(
            f"Plotly requested {b['plotly_requested']:.0f}, fetched {fetched:.0f} ({cached}), "
            f"executed {b['plotly_ready']:.0f} (+{b['plotly_ready'] - fetched:.0f})"
        )
    if b["first_chart"] is not None:
        parts.append(f"first chart {b['first_chart']:.0f}")
    parts.append(f"ready {b['ready']:.0f}")
    return "; ".join(parts)


def run(url: str, args: argparse.Namespace, tmp: Path) -> None:
    client = httpx.Client(base_url=url, timeout=600)
    login = client.post("/api/v1/auth/login", json={"username": "bench", "password": PASSWORD})
    client.headers["X-CSRF-Token"] = login.json()["csrf_token"]
    t0 = time.perf_counter()
    xml = long_trace(args.hours)
    print(
        f"1-hour trace: {len(xml) / 1e6:.0f} MB of XML written in {time.perf_counter() - t0:.1f} s",
        flush=True,
    )
    t0 = time.perf_counter()
    trace = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS", "axis": "Y1"},
        files={"file": ("long.xml", xml)},
    ).json()
    print(f"uploaded and parsed in {time.perf_counter() - t0:.1f} s: {trace}", flush=True)
    capture = None
    if not args.skip_ae:
        capture = client.post(
            "/api/v1/uploads",
            data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1e6"},
            files={"file": ("big.npy", big_capture(args.ae_samples))},
        ).json()
        print(f"{args.ae_samples / 1e6:.0f} M-sample capture: {capture}", flush=True)
    wait_for_jobs(client)
    t0 = time.perf_counter()
    full = client.get(f"/api/v1/uploads/{trace['id']}/trace", params={"max_points": 200_000})
    baseline_full_ms = (time.perf_counter() - t0) * 1e3
    n_full = len(full.json()["signals"][0]["t"])
    print(
        f"baseline: one trace fetch of {n_full} points per signal {baseline_full_ms:.0f} ms "
        "(the full 1.8 M would be 9x that)"
    )
    axis_charts = ("trace-chart", "comparison-chart", "history-chart")
    pages: dict[str, tuple[str, tuple[str, ...], str]] = {
        "overview": ("/", ("uploads-chart",), "^$"),
        "axis": (f"/axis/GEISS/Y1?upload={trace['id']}", axis_charts, "^$"),
        "axis_demo": ("/axis/GEISS/Y1?upload=1", axis_charts, "^$"),
    }
    if capture is not None:
        ae_charts = ("waveform-chart", "spectrum-chart", "trend-chart")
        pages["ae"] = (f"/ae?upload={capture['id']}", ae_charts, "^$")
    cookies = login_cookies(url)
    cold: dict[str, list[float]] = {k: [] for k in pages}
    warm: dict[str, list[float]] = {k: [] for k in pages}
    how: dict[str, dict[str, Any]] = {}
    with sync_playwright() as pw:
        for i in range(args.repeats):
            for name, (path, charts, allowed) in pages.items():
                p = Pages(pw, tmp / f"cold-{name}-{i}", url, cookies)
                try:
                    ms, b = p.drawn(path, charts, allowed)
                finally:
                    p.close()
                cold[name].append(ms)
                how[f"cold {name}"] = b
        # Baseline: the cold overview on the full bundle against the partial one, each from
        # the same Playwright route, interleaved so both see the same load.
        routed: dict[str, list[float]] = {"full": [], "partial": []}
        full_js = full_plotly_bundle()
        bundles: dict[str, bytes] = {}
        if full_js is not None:
            bundles = {"full": full_js, "partial": PARTIAL_BUNDLE.read_bytes()}
        if bundles:
            path, charts, allowed = pages["overview"]
            for i in range(args.repeats):
                for variant, body in bundles.items():
                    p = Pages(pw, tmp / f"routed-{variant}-{i}", url, cookies, body)
                    try:
                        ms, how[f"cold overview {variant} bundle (routed)"] = p.drawn(
                            path, charts, allowed
                        )
                    finally:
                        p.close()
                    routed[variant].append(ms)
        p = Pages(pw, tmp / "warm", url, cookies)
        for _ in range(3):  # V8 caches a script's code on its 2nd load, uses it from the 3rd
            for path, charts, allowed in pages.values():
                p.drawn(path, charts, allowed)
        for _ in range(args.repeats):
            for name, (path, charts, allowed) in pages.items():
                ms, how[f"warm {name}"] = p.drawn(path, charts, allowed)
                warm[name].append(ms)
        p.drawn(*pages["axis"])
        zooms = [
            p.zoom("trace-chart", lo, lo + 30) for lo in (600.0, 1200.0, 1800.0, 2400.0, 3000.0)
        ]
        ae_zooms: list[float] = []
        if "ae" in pages:
            p.drawn(*pages["ae"])
            ae_ms = 1e3 * args.ae_samples / 1e6  # the capture's length in ms at 1 MHz
            ae_zooms = [
                p.zoom("waveform-chart", f * ae_ms, f * ae_ms + 20)
                for f in (0.1, 0.3, 0.5, 0.7, 0.9)
            ]
        p.close()
    med = statistics.median
    print(load())
    for k, b in how.items():
        print(f"{k:14s} {describe(b)}")
    if routed["full"]:
        print(
            f"baseline: cold overview, bundle from a Playwright route: full "
            f"{len(bundles['full']) / 1e6:.1f} MB {[round(x) for x in routed['full']]} ms"
            f" (median {med(routed['full']):.0f}), partial {len(bundles['partial']) / 1e6:.1f} MB"
            f" {[round(x) for x in routed['partial']]} ms (median {med(routed['partial']):.0f})"
        )
    else:
        print("baseline: no full bundle to compare (the plotly package is not installed)")
    zoom_fetch(client, trace["id"])
    # The axis view's figure is the slower of the 1-hour trace and the demo trace.
    axis_warm = max(med(warm["axis"]), med(warm["axis_demo"]))
    for label, runs in (("COLD", cold), ("WARM", warm)):
        print(
            f"{label}: overview {[round(x) for x in runs['overview']]} ms; axis view 1 h trace "
            f"{[round(x) for x in runs['axis']]} ms, demo trace "
            f"{[round(x) for x in runs['axis_demo']]} ms; AE view of the big capture "
            f"{[round(x) for x in runs.get('ae', [])]} ms"
        )
    print(
        f"zoom re-fetch: 1 h trace {[round(z) for z in zooms]} ms, "
        f"AE waveform {[round(z) for z in ae_zooms]} ms"
    )
    if "ae" in pages:
        print(
            "(the first cold AE view is the first after processing: it computes the filter and"
            " the spectrum the later views take from the server's cache)"
        )
    ae_cold = f" ae_view_ms={med(cold['ae']):.0f}" if "ae" in pages else ""
    ae_warm = (
        f" ae_view_ms={med(warm['ae']):.0f} ae_zoom_refetch_ms={med(ae_zooms):.0f}"
        if "ae" in pages
        else ""
    )
    print(
        f"COLD overview_ms={med(cold['overview']):.0f} "
        f"axis_view_ms={max(med(cold['axis']), med(cold['axis_demo'])):.0f}{ae_cold}"
    )
    print(f"WARM overview_ms={med(warm['overview']):.0f} axis_view_ms={axis_warm:.0f}{ae_warm}")
    axis_cold = max(med(cold["axis"]), med(cold["axis_demo"]))
    result = {"overview": med(cold["overview"]), "axis": axis_cold, "zoom": med(zooms)}
    missed = [f"{k} {v:.0f} > {TARGETS[k]:.0f} ms" for k, v in result.items() if v > TARGETS[k]]
    print(load())
    print(
        f"RESULT overview_ms={result['overview']:.0f} axis_view_ms={result['axis']:.0f} "
        f"zoom_refetch_ms={result['zoom']:.0f}"
    )
    print("targets met (cold)" if not missed else f"targets MISSED (cold): {', '.join(missed)}")


def zoom_fetch(client: httpx.Client, upload_id: int, repeats: int = 5) -> None:
    """Baseline for the compression: a zoom window's trace fetch (as the axis view asks for
    it) gzipped and not, medians of wall time and bytes on the wire."""
    params = {"max_points": 2000, "t_min": 1200.0, "t_max": 1230.0}
    out = {}
    for encoding in ("gzip", "identity"):
        times, sizes = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            with client.stream(
                "GET",
                f"/api/v1/uploads/{upload_id}/trace",
                params=params,
                headers={"Accept-Encoding": encoding},
            ) as r:
                wire = b"".join(r.iter_raw())
            times.append((time.perf_counter() - t0) * 1e3)
            sizes.append(len(wire))
            body = gzip.decompress(wire) if r.headers.get("content-encoding") == "gzip" else wire
        out[encoding] = (statistics.median(times), statistics.median(sizes), len(body))
    (gz_ms, gz_bytes, raw_bytes), (id_ms, id_bytes, _) = out["gzip"], out["identity"]
    print(
        f"baseline: zoom-window trace fetch gzip {gz_ms:.1f} ms {gz_bytes / 1e3:.0f} kB on "
        f"the wire, identity {id_ms:.1f} ms {id_bytes / 1e3:.0f} kB (JSON {raw_bytes / 1e3:.0f} kB)"
    )


def login_cookies(url: str) -> list[Any]:
    """One browser login (the login endpoint is rate-limited): its cookies for every profile."""
    r = httpx.post(url + "/api/v1/auth/login", json={"username": "bench", "password": PASSWORD})
    r.raise_for_status()
    host = httpx.URL(url).host
    return [
        {"name": c.name, "value": c.value, "domain": host, "path": c.path or "/"}
        for c in r.cookies.jar
    ]


if __name__ == "__main__":
    main()
