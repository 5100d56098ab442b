"""The 3D view in real Chromium: viser reaches "Connected" through the app's own origin
(websocket proxied with the viser-v subprotocol), the gantry is drawn, and it moves."""

from __future__ import annotations

import time
from typing import Any

import pytest

from tests.browser.conftest import api_json
from tests.conftest import Server

pytestmark = pytest.mark.browser


def test_3d_view_connects_through_the_app_and_the_gantry_moves(server: Server, page: Any) -> None:
    page.set_viewport_size({"width": 1400, "height": 900})
    t0 = time.monotonic()
    page.goto(f"{server.url}/#/3d", wait_until="load", timeout=60_000)
    frame = page.frame_locator("#viser-frame")
    frame.get_by_text("Connected", exact=True).wait_for(timeout=90_000)
    print(f"viser connected {time.monotonic() - t0:.1f} s after navigation")

    # The websocket went to the app's origin, not to viser's own port.
    _, state = api_json(page, server, "/api/v1/viewer")
    assert state["running"] and state["port"] != int(server.url.rsplit(":", 1)[1])
    assert set(state["gantry_nodes"]) <= set(state["nodes"])
    for node in ("/machine/screw_Y1", "/machine/screw_Y2", "/machine/gantry/screw_X"):
        assert node in state["nodes"]

    page.wait_for_selector("body[data-ready='true']", timeout=60_000)
    page.get_by_role("button", name="Show trace").click()
    page.locator("#viewer-message").get_by_text("Trace loaded").wait_for(timeout=60_000)
    page.wait_for_function(
        "() => document.getElementById('viewer-play').getAttribute('aria-pressed') === 'true'"
    )
    canvas = page.locator("#viser-frame")
    time.sleep(2.0)  # let software WebGL settle on the first frames
    first = canvas.screenshot()
    time.sleep(1.0)
    second = canvas.screenshot()
    assert first != second, "the gantry did not move while the trace played"

    # Pause holds the pose: the clock stops.
    page.get_by_role("button", name="Pause").click()
    t_paused = api_json(page, server, "/api/v1/viewer")[1]["playback"]["t_s"]
    time.sleep(0.5)
    assert api_json(page, server, "/api/v1/viewer")[1]["playback"]["t_s"] == t_paused

    # The load was recorded; the recording is served and listed with its player URL.
    _, recs = api_json(page, server, "/api/v1/viewer/recordings")
    assert recs and recs[0]["player_url"].startswith("/viser/?playbackPath=/api/v1/viewer/")
    blob = page.request.get(server.url + recs[0]["url"])
    assert blob.status == 200 and len(blob.body()) == recs[0]["size_bytes"] > 1000
    page.locator("#recordings").get_by_role("button").first.wait_for(timeout=30_000)

    # The same client plays the recording with no live socket.
    with page.expect_console_message(lambda m: "File loaded" in m.text, timeout=90_000):
        page.goto(server.url + recs[0]["player_url"], wait_until="load", timeout=60_000)
    # Leaving the live page closed its proxied socket without an error in the app.
    time.sleep(1.0)
    assert "viser_socket" not in server.log(), server.log()[-4000:]
