"""Dashboard speed in real Chromium on the demo data plus a 1-hour trace and a
10-million-sample AE capture.

Prints ``RESULT overview_ms=<ms> axis_view_ms=<ms> zoom_refetch_ms=<ms>`` (medians of time
to a fully drawn page, fresh page each time, browser cache warm; zoom: Plotly relayout to
the re-fetched, redrawn chart), targets 1500 / 2000 / 300 ms. Baseline in the same run:
fetching the 1-hour trace at full resolution (what a chart without server-side
downsampling would need) and the axis view of the short demo trace.

    .venv/bin/python benchmarks/ui_speed.py [--hours 1.0] [--ae-samples 10000000]
"""

from __future__ import annotations

import argparse
import io
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from playwright.sync_api import sync_playwright

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from tests.browser.conftest import ARGS, CHROMIUM  # the same Chromium, flags as the tests

PASSWORD = "benchmark-password-123"
T_SERVO = 0.002


def long_trace(hours: float) -> bytes:
    """Y1 moving back and forth for ``hours``: setpoint and actual at the servo rate."""
    t = np.arange(0.0, hours * 3600.0, T_SERVO)
    x_ref = 0.6 + 0.4 * np.sin(2 * np.pi * t / 20.0)  # one stroke each 20 s
    x_act = (
        x_ref
        - 0.004 * np.cos(2 * np.pi * t / 20.0)
        + np.random.default_rng(0).normal(0, 1e-6, t.size)
    )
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--ae-samples", type=int, default=10_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = start(Path(tmp) / "data")
        try:
            run(url, args)
        finally:
            proc.terminate()
            proc.wait(30)


def run(url: str, args: argparse.Namespace) -> None:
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
    capture = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1e6"},
        files={"file": ("big.npy", big_capture(args.ae_samples))},
    ).json()
    print(f"{args.ae_samples / 1e6:.0f} M-sample capture: {capture}", flush=True)
    t0 = time.perf_counter()
    full = client.get(f"/api/v1/uploads/{trace['id']}/trace", params={"max_points": 200_000})
    baseline_full_ms = (time.perf_counter() - t0) * 1e3
    n_full = len(full.json()["signals"][0]["t"])
    print(
        f"baseline: one trace fetch of {n_full} points per signal {baseline_full_ms:.0f} ms "
        "(the full 1.8 M would be 9x that)"
    )

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
        ctx.request.post(
            url + "/api/v1/auth/login", data={"username": "bench", "password": PASSWORD}
        )
        page = ctx.new_page()

        def drawn(path: str) -> float:
            page.goto("about:blank")
            t0 = time.monotonic()
            page.goto(url + "/#" + path)
            page.wait_for_selector("body[data-ready='true']", timeout=120_000)
            return (time.monotonic() - t0) * 1e3

        drawn("/")  # warm the browser cache (Plotly)
        overview = [drawn("/") for _ in range(args.repeats)]
        axis_long = [drawn(f"/axis/GEISS/Y1?upload={trace['id']}") for _ in range(args.repeats)]
        axis_demo = [drawn("/axis/GEISS/Y1?upload=1") for _ in range(args.repeats)]
        ae_big = [drawn(f"/ae?upload={capture['id']}") for _ in range(args.repeats)]
        drawn(f"/axis/GEISS/Y1?upload={trace['id']}")
        zooms = []
        for lo in (600.0, 1200.0, 1800.0, 2400.0, 3000.0):
            page.evaluate("() => delete document.getElementById('trace-chart').dataset.refetchMs")
            t0 = time.monotonic()
            page.evaluate(
                f"Plotly.relayout('trace-chart', {{'xaxis.range[0]': {lo}, "
                f"'xaxis.range[1]': {lo + 30}}})"
            )
            page.wait_for_function(
                "() => document.getElementById('trace-chart').dataset.refetchMs !== undefined"
            )
            zooms.append((time.monotonic() - t0) * 1e3)
        browser.close()
    med = statistics.median
    print(
        f"overview {med(overview):.0f} ms; axis view 1 h trace {med(axis_long):.0f} ms, "
        f"demo trace {med(axis_demo):.0f} ms; AE view of the big capture {med(ae_big):.0f} ms;"
        f" zoom re-fetch {[round(z) for z in zooms]} ms"
    )
    print(
        f"RESULT overview_ms={med(overview):.0f} axis_view_ms={med(axis_long):.0f} "
        f"zoom_refetch_ms={med(zooms):.0f}"
    )


if __name__ == "__main__":
    main()
