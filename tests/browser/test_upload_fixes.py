"""Uploads without dead ends (issue 14), in real Chromium through the real server: a CSV
mapped in the browser before it is sent, a repeated file offered as an update, the full
metadata editable, a delete that asks first, failures and refusals shown where one looks."""

from __future__ import annotations

import io
import re
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from playwright.sync_api import expect

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from tests.backend.machine_traces import create_machine, template_axes
from tests.browser.conftest import api_json, drop_file, wait_for_jobs
from tests.conftest import DATA, PASSWORD, Server

pytestmark = pytest.mark.browser

MILL = DATA / "csv-mill" / "mill_xyz_100ms.csv"


# Machines of these tests only: the demo GEISS's newest traces stay the other tests'.
MACHINES = [
    {"name": "UPLOAD-MILL", "axes": template_axes(("X", "Y", "Z"))},
    {"name": "BROWSER-FIX", "axes": template_axes(("AX1", "AX2"))},
    {"name": "BROWSER-FAIL", "axes": [{"name": "Y1", "kind": "linear", "preset": "GEISS:Y1"}]},
]


@pytest.fixture(scope="module", autouse=True)
def machines(server: Server) -> Iterator[None]:
    with server.client() as c:
        for body in MACHINES:  # its own: another test's would have other axes
            create_machine(c, body["name"], body["axes"])
    yield


def _drop(page: Any, name: str, content: bytes, mime: str = "text/csv") -> None:
    drop_file(page, name, content, mime)


def _open(page: Any, server: Server, hash_: str) -> None:
    # A fresh document: from another page of the app a goto is only a hash change, and the
    # old page's "ready" mark would let the test act before the new page is drawn.
    page.goto("about:blank")
    page.goto(f"{server.url}/{hash_}", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)


def _form_field(body: bytes, name: str) -> str | None:
    """A field's value in a multipart body (None when not sent)."""
    m = re.search(rb'name="' + name.encode() + rb'"\r\n\r\n(.*?)\r\n--', body, re.S)
    return None if m is None else m.group(1).decode()


def _trace_xml(seed: int, duration_s: float = 4.0) -> bytes:
    """A short SINUMERIK trace of axis number 1 (set and actual position, 2 ms), its content
    made unique by ``seed`` (the server knows a file by its hash)."""
    t = np.arange(0.0, duration_s, 2e-3)
    x_ref = -0.5 + 0.1 * np.clip((t - 0.5) / 2.0, 0.0, 1.0) + 1e-6 * seed
    x_act = np.interp(t - 0.02, t, x_ref)
    name = "/Nck/!SD/nckServoData{} [u1, 1]"
    out = io.BytesIO()
    write_sinumerik(
        out,
        [
            sinumerik_signal(name.format("CmdPos1stEnc64"), x_ref, 2e-3),
            sinumerik_signal(name.format("ActPos1stEnc64"), x_act, 2e-3),
        ],
    )
    return out.getvalue()


def _settled(page: Any, server: Server, upload_id: int, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status, upload = api_json(page, server, f"/api/v1/uploads/{upload_id}")
        assert status == 200, upload
        if upload["status"] in ("done", "failed"):
            return upload
        time.sleep(0.5)
    raise AssertionError(f"upload {upload_id} still {upload['status']}")


KINDS = ["position_setpoint", "position_actual", "current", "following_error",
         "velocity_setpoint", "velocity_actual", "torque"]  # fmt: skip
UNITS = {"position_setpoint": "mm", "position_actual": "mm", "current": "A",
         "velocity_setpoint": "mm/s", "velocity_actual": "mm/s"}  # fmt: skip
NAMES = {"position_setpoint": "CommandPosition", "position_actual": "ActualPosition",
         "current": "CurrentFeedback", "velocity_setpoint": "CommandVelocity",
         "velocity_actual": "ActualVelocity"}  # fmt: skip


def _columns(axes: list[str], with_axis: bool, units: dict[str, str] = UNITS) -> str:
    """The `columns` field the panel must build for the mill file (the page's kind order)."""
    return ", ".join(
        f"{k}{f'@{a}' if with_axis else ''}={a}_{NAMES[k]}{f':{units[k]}' if k in units else ''}"
        for a in axes
        for k in KINDS
        if k in NAMES
    )


def test_a_multi_axis_mill_csv_is_mapped_in_the_browser_then_sent(
    server: Server, page: Any
) -> None:
    _open(page, server, "#/uploads")
    page.get_by_label("Machine", exact=True).select_option("UPLOAD-MILL")
    _drop(page, MILL.name, MILL.read_bytes())
    panel = page.get_by_role("group", name=f"Map the columns of {MILL.name}")
    panel.wait_for(timeout=30_000)
    assert "no time column" in panel.inner_text()
    assert "axes in the file: X1, Y1, Z1" in panel.inner_text()

    # Prefilled from the names: all three axes, each on the machine axis of its letter; the
    # feedback current before the output current; no following error or torque in the file.
    assert panel.get_by_label("Axis in file").input_value() == "__all__"
    for fa, ma in (("X1", "X"), ("Y1", "Y"), ("Z1", "Z")):
        assert panel.get_by_label(f"{fa} is axis").input_value() == ma
        for kind, name in NAMES.items():
            text = kind.replace("_", " ").capitalize()
            assert panel.get_by_label(f"{fa} {text} column").input_value() == f"{fa}_{name}"
        assert panel.get_by_label(f"{fa} Following error column").input_value() == ""
        assert panel.get_by_label(f"{fa} Torque column").input_value() == ""
    assert panel.get_by_label("Trace (positions, currents)").is_checked()
    assert panel.get_by_label("Time column in file").input_value() == ""
    assert page.get_by_label("Columns", exact=True).input_value() == _columns(
        ["X1", "Y1", "Z1"], True, {}
    )

    # Units and the sample period typed in the panel reach the form's fields.
    period = panel.get_by_label("No time column: sample period (s)")
    assert period.is_visible()
    period.fill("0.1")
    for kind, unit in UNITS.items():
        panel.get_by_label(f"{kind.replace('_', ' ').capitalize()} unit").fill(unit)
    every = _columns(["X1", "Y1", "Z1"], True)
    assert page.get_by_label("Columns", exact=True).input_value() == every
    assert page.get_by_label("Axis map", exact=True).input_value() == "X1=X, Y1=Y, Z1=Z"
    assert page.get_by_label("Sample period (s)", exact=True).input_value() == "0.1"
    assert page.get_by_label("Time column", exact=True).input_value() == ""

    # One axis of the file: plain kinds, that axis's columns, the form's axis set.
    panel.get_by_label("Axis in file").select_option("Y1")
    assert page.get_by_label("Columns", exact=True).input_value() == _columns(["Y1"], False)
    assert page.get_by_label("Axis map", exact=True).input_value() == "Y1=Y"
    assert page.get_by_label("Axis", exact=True).input_value() == "Y"
    panel.get_by_label("Axis in file").select_option("__all__")
    assert page.get_by_label("Axis", exact=True).input_value() == ""

    with page.expect_request(
        lambda r: r.url.endswith("/api/v1/uploads") and r.method == "POST"
    ) as req:
        panel.get_by_role("button", name="Upload with this mapping").click()
    sent = req.value.post_data_buffer
    assert _form_field(sent, "columns") == every
    assert _form_field(sent, "axis_map") == "X1=X, Y1=Y, Z1=Z"
    assert _form_field(sent, "sample_period_s") == "0.1"
    assert _form_field(sent, "content") == "trace"
    assert _form_field(sent, "time_column") is None and _form_field(sent, "axis") is None
    # The panel is gone and the form holds what it held before.
    assert page.locator("#mapping-box .mapping-panel").count() == 0
    assert page.get_by_label("Columns", exact=True).input_value() == ""
    assert page.get_by_label("Sample period (s)", exact=True).input_value() == ""

    item = page.locator(f"#upload-progress li[data-file='{MILL.name}']")
    item.locator("text=/stored as upload #\\d+/").wait_for(timeout=60_000)
    upload_id = int(item.get_attribute("data-upload-id"))
    _, detail = api_json(page, server, f"/api/v1/uploads/{upload_id}")
    assert detail["options"]["columns"] == every
    assert detail["options"]["sample_period_s"] == "0.1"
    _, uploads = api_json(page, server, "/api/v1/uploads?machine=UPLOAD-MILL&limit=50")
    made = {
        u["axis"]: u for u in uploads if u["id"] == upload_id or u["source_upload_id"] == upload_id
    }
    assert set(made) == {"X", "Y", "Z"}, made

    # Re-mapped later from the stored file: the panel starts from the stored mapping.
    wait_for_jobs(page, server)
    _open(page, server, f"#/uploads?edit={upload_id}")
    form = page.get_by_role("form", name=f"Metadata of upload {upload_id}")
    form.get_by_role("button", name="Map columns from the file…").click()
    again = form.get_by_role("group", name=f"Map the columns of {MILL.name}")
    again.wait_for(timeout=30_000)
    assert again.get_by_label("Axis in file").input_value() == "__all__"
    assert again.get_by_label("Position setpoint unit").input_value() == "mm"
    assert again.get_by_label("No time column: sample period (s)").input_value() == "0.1"
    again.get_by_label("Y1 Current column").select_option("Y1_OutputCurrent")
    again.get_by_role("button", name="Use this mapping").click()
    remapped = every.replace("current@Y1=Y1_CurrentFeedback", "current@Y1=Y1_OutputCurrent")
    assert form.get_by_label("Columns", exact=True).input_value() == remapped
    with page.expect_request(lambda r: r.method == "PATCH") as req:
        form.get_by_role("button", name="Save").click()
    assert req.value.post_data_json == {"columns": remapped}
    page.locator("#upload-flash").get_by_text(f"Upload #{upload_id} saved").wait_for(timeout=60_000)
    _, detail = api_json(page, server, f"/api/v1/uploads/{upload_id}")
    assert detail["options"]["columns"] == remapped


def test_the_same_file_with_other_metadata_is_offered_as_an_update(
    server: Server, page: Any
) -> None:
    xml = _trace_xml(seed=409)
    with server.client() as c:
        r = c.post(
            "/api/v1/uploads",
            data={"machine": "BROWSER-FIX", "axis": "AX1", "label": "first"},
            files={"file": ("repeat.xml", xml)},
        )
    assert r.status_code == 201, r.text
    upload_id = r.json()["id"]
    _settled(page, server, upload_id)

    _open(page, server, "#/uploads")
    page.get_by_label("Machine", exact=True).select_option("BROWSER-FIX")
    page.get_by_label("Axis", exact=True).select_option("AX1")
    page.get_by_label("Label", exact=True).fill("second")
    page.watch.expect_errors_from(r"/api/v1/uploads$")  # the 409 is the point
    _drop(page, "repeat.xml", xml, "text/xml")
    item = page.locator("#upload-progress li[data-file='repeat.xml']")
    item.locator(".warn-text").wait_for(timeout=60_000)
    assert item.locator(".warn-text").inner_text().startswith("not stored (409)")
    assert "label: first (stored) → second (sent)" in item.inner_text()
    item.get_by_role("button", name=f"Update upload #{upload_id} with these values").click()
    item.get_by_text(f"upload #{upload_id} updated").wait_for(timeout=60_000)
    _, detail = api_json(page, server, f"/api/v1/uploads/{upload_id}")
    assert detail["label"] == "second" and detail["axis"] == "AX1"


def test_the_edit_row_changes_label_and_axis_and_delete_asks_first(
    server: Server, page: Any
) -> None:
    with server.client() as c:
        r = c.post(
            "/api/v1/uploads",
            data={"machine": "BROWSER-FIX", "axis": "AX1", "label": "as sent"},
            files={"file": ("edit_me.xml", _trace_xml(seed=14))},
        )
    assert r.status_code == 201, r.text
    upload_id = r.json()["id"]
    _settled(page, server, upload_id)

    # Opened on its edit row, every field prefilled from the upload.
    _open(page, server, f"#/uploads?edit={upload_id}")
    form = page.get_by_role("form", name=f"Metadata of upload {upload_id}")
    form.wait_for(timeout=30_000)
    assert form.get_by_label("Axis", exact=True).input_value() == "AX1"
    assert form.get_by_label("Label", exact=True).input_value() == "as sent"
    for name in (
        "Axis map",
        "Units",
        "Columns",
        "Time column",
        "Sample period (s)",
        "Feed (mm/min)",
    ):
        assert form.get_by_label(name, exact=True).count() == 1, name
    form.get_by_label("Axis", exact=True).select_option("AX2")
    form.get_by_label("Label", exact=True).fill("moved to AX2")
    with page.expect_request(lambda r: r.method == "PATCH") as req:
        form.get_by_role("button", name="Save").click()
    assert req.value.post_data_json == {"axis": "AX2", "label": "moved to AX2"}
    page.locator("#upload-flash").get_by_text(f"Upload #{upload_id} saved").wait_for(timeout=60_000)
    row = page.locator(f"#stored-uploads tr[data-upload='{upload_id}']")
    expect(row).to_contain_text("moved to AX2", timeout=30_000)
    expect(row.locator("td").nth(4)).to_have_text("AX2")
    _, detail = api_json(page, server, f"/api/v1/uploads/{upload_id}")
    assert (detail["axis"], detail["label"]) == ("AX2", "moved to AX2")

    # A refused edit changes nothing and says why, in place.
    _settled(page, server, upload_id)
    page.watch.expect_errors_from(rf"/api/v1/uploads/{upload_id}$")
    row.get_by_role("button", name=f"Edit metadata of upload {upload_id}").click()
    form.get_by_label("Axis map", exact=True).fill("9=AX1")
    form.get_by_role("button", name="Save").click()
    form.locator(".notice.error").wait_for(timeout=30_000)
    assert form.locator(".notice.error").inner_text().startswith("Not saved: 422")
    form.get_by_role("button", name="Cancel").click()

    # Delete: a dialog names the upload and what goes; Cancel keeps it, confirm removes it.
    row.get_by_role("button", name=f"Delete upload {upload_id}").click()
    dialog = page.get_by_role("dialog")
    assert "edit_me.xml" in dialog.inner_text()
    assert "the stored file, its signals and its results" in dialog.inner_text()
    dialog.get_by_role("button", name="Cancel").click()
    assert row.count() == 1
    row.get_by_role("button", name=f"Delete upload {upload_id}").click()
    page.get_by_role("dialog").get_by_role("button", name=f"Delete upload #{upload_id}").click()
    row.wait_for(state="detached", timeout=30_000)
    assert f"deleted upload {upload_id}" in page.locator("#upload-flash").inner_text()
    assert api_json(page, server, f"/api/v1/uploads/{upload_id}")[0] == 404
    page.locator("#audit-table").get_by_text(f"upload {upload_id}").first.wait_for(timeout=30_000)


def _sine_csv(seconds: float = 125.0) -> bytes:
    """A Y1 trace that never stands still for longer than one replay window: stored, and
    its comparison fails (no standstill to start a window at)."""
    t = np.arange(0.0, seconds, 0.01)
    x = 600.0 + 300.0 * np.sin(2 * np.pi * t / 20.0)
    rows = "\n".join(f"{ti:.2f};{xi:.4f};{xi - 0.01:.4f}" for ti, xi in zip(t, x, strict=True))
    return ("time;y_set;y_act\n" + rows + "\n").encode()


def test_a_failed_and_a_refused_upload_show_on_the_overview_and_axis_view(
    server: Server, page: Any
) -> None:
    with server.client() as c:
        r = c.post(
            "/api/v1/uploads",
            data={"machine": "BROWSER-FAIL", "axis": "Y1", "content": "trace",
                  "time_column": "time",
                  "columns": "position_setpoint=y_set:mm, position_actual=y_act:mm"},
            files={"file": ("endless_sine.csv", _sine_csv())},
        )  # fmt: skip
    assert r.status_code == 201, r.text
    upload_id = r.json()["id"]
    failed = _settled(page, server, upload_id)
    assert failed["status"] == "failed", failed

    _open(page, server, "#/")
    cell = page.locator("table.axes[data-machine='BROWSER-FAIL'] tr[data-axis='Y1'] td.last-upload")
    assert "failed" in cell.inner_text() and "no setpoint standstill" in cell.inner_text()
    cell.get_by_role("link", name=f"edit upload {upload_id}").click()
    page.get_by_role("form", name=f"Metadata of upload {upload_id}").wait_for(timeout=60_000)

    _open(page, server, "#/axis/BROWSER-FAIL/Y1")
    banner = page.locator("#axis-problems .banner")
    banner.wait_for(timeout=30_000)
    assert f"Upload #{upload_id} (endless_sine.csv) failed" in banner.inner_text()
    assert (
        banner.get_by_role("link", name=f"edit or re-map upload #{upload_id}").get_attribute("href")
        == f"#/uploads?edit={upload_id}"
    )

    # Then a refused one (no setpoint mapped): newer than the failed upload, it is what shows.
    with server.client() as c:
        r = c.post(
            "/api/v1/uploads",
            data={"machine": "BROWSER-FAIL", "axis": "Y1", "content": "trace",
                  "columns": "position_actual=y_act:mm", "time_column": "time"},
            files={"file": ("no_setpoint.csv", _sine_csv(5.0))},
        )  # fmt: skip
    assert r.status_code == 422, r.text
    _open(page, server, "#/")
    cell = page.locator("table.axes[data-machine='BROWSER-FAIL'] tr[data-axis='Y1'] td.last-upload")
    assert cell.inner_text().startswith("refused: ")
    assert r.json()["detail"] in cell.inner_text()
    assert cell.get_by_role("link", name="upload page").get_attribute("href") == "#/uploads"
    _open(page, server, "#/axis/BROWSER-FAIL/Y1")
    assert "was refused" in page.locator("#axis-problems .banner").inner_text()
    _open(page, server, "#/uploads")
    assert "no_setpoint.csv" in page.locator("#refusals").inner_text()

    # The failed file sent again with other metadata: the server corrects the failed upload.
    page.get_by_label("Machine", exact=True).select_option("BROWSER-FAIL")
    page.get_by_label("Label", exact=True).fill("second try")
    _drop(page, "endless_sine.csv", _sine_csv())
    panel = page.get_by_role("group", name="Map the columns of endless_sine.csv")
    assert panel.get_by_label("Time column in file").input_value() == "time"
    panel.get_by_label("Position setpoint column").select_option("y_set")
    panel.get_by_label("Position actual column").select_option("y_act")
    panel.get_by_label("Position setpoint unit").fill("mm")
    panel.get_by_label("Position actual unit").fill("mm")
    panel.get_by_role("button", name="Upload with this mapping").click()
    item = page.locator("#upload-progress li[data-file='endless_sine.csv']")
    item.get_by_text("the same content had failed before").wait_for(timeout=60_000)
    assert f"stored as upload #{upload_id}" in item.inner_text()
    _, detail = api_json(page, server, f"/api/v1/uploads/{upload_id}")
    assert detail["label"] == "second try"


def test_a_viewer_sees_uploads_but_cannot_change_them(server: Server, page: Any) -> None:
    wait_for_jobs(page, server)
    r = page.request.post(
        f"{server.url}/api/v1/auth/login", data={"username": "viewer", "password": PASSWORD}
    )
    assert r.ok, r.text()
    _open(page, server, "#/uploads")
    assert "needs an engineer login" in page.locator("#stored").inner_text()
    first = page.locator("#stored-uploads tbody tr").first
    for name in ("Edit metadata of upload", "Delete upload"):
        button = first.get_by_role("button", name=re.compile(name))
        assert button.is_disabled() and "engineer" in button.get_attribute("title")
