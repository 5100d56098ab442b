"""Uploads without dead ends, through the real server: refused before storing with the
remedy, corrected and re-processed, deleted, and the same file sent again.

The files are as real exports are: a SINUMERIK trace whose signals are on axis 7 (and one
with two axes), a CSV of a 3-axis mill whose columns are ``X1_CommandPosition`` ... with a
text column and no time column (sampled every 100 ms), negative machine positions.
"""

from __future__ import annotations

import io
import sqlite3
import time
from collections.abc import Iterator

import httpx
import numpy as np
import pytest

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from tests.backend.api.test_ae_api import wait_done
from tests.backend.machine_traces import create_machine, template_axes
from tests.conftest import Server

MACHINE = "FIX-4"
T_SERVO = 0.002


@pytest.fixture(scope="module")
def machine(server: Server) -> Iterator[httpx.Client]:
    with server.client() as client:
        axes = template_axes(("X", "Y", "Z"), ("C",))
        create_machine(client, MACHINE, axes, "3-axis mill and a rotary table (test machine)")
        yield client


def move(x0: float, seconds: float = 2.0, lag: float = 2e-4) -> tuple[np.ndarray, np.ndarray]:
    """A set position out and back from ``x0`` (m) and an actual lagging it."""
    t = np.arange(0.0, seconds, T_SERVO)
    x_ref = x0 + 0.05 * np.sin(np.pi * t / seconds) ** 2
    return x_ref, x_ref - lag * np.gradient(x_ref, T_SERVO) / 0.1


def sinumerik(*numbers: int, x0: float = -0.3, seed: int = 0) -> bytes:
    """A trace with set and actual position and current of each axis ``number``."""
    signals = []
    rng = np.random.default_rng(seed)
    for number in numbers:
        x_ref, x = move(x0 - 0.01 * number)
        name = f"/Nck/!SD/nckServoData{{}} [u1, {number}]"
        signals += [
            sinumerik_signal(name.format("CmdPos1stEnc64"), x_ref, T_SERVO),
            sinumerik_signal(name.format("ActPos1stEnc64"), x, T_SERVO),
            sinumerik_signal(name.format("ActCurr32"), rng.normal(1.0, 0.05, x.size), T_SERVO),
        ]
    out = io.BytesIO()
    write_sinumerik(out, signals, decimals=9)
    return out.getvalue()


def mill_csv(rows: int = 200, *, setpoints: bool = True) -> bytes:
    """A mill export: per axis X1/Y1/Z1 and the spindle S1, mm and mm/s, no time column,
    the process as text."""
    t = 0.1 * np.arange(rows)
    head, cols = [], []
    for i, prefix in enumerate(("X1", "Y1", "Z1", "S1")):
        x_ref = -150.0 + 10 * i + 20.0 * np.sin(t / 3.0)
        x = x_ref - 0.05
        kinds = {"ActualPosition": x, "ActualVelocity": np.gradient(x, 0.1)}
        if setpoints:
            kinds |= {"CommandPosition": x_ref, "CommandVelocity": np.gradient(x_ref, 0.1)}
        kinds["CurrentFeedback"] = 1.0 + 0.1 * np.cos(t)
        for name, values in kinds.items():
            head.append(f"{prefix}_{name}")
            cols.append(values)
    head += ["M1_CURRENT_FEEDRATE", "Machining_Process"]
    lines = [",".join(head)]
    for r in range(rows):
        process = "Prep" if r < 20 else f"Layer {r // 50 + 1} Up"
        lines.append(",".join([*(f"{c[r]:.4f}" for c in cols), "50", process]))
    return ("\n".join(lines) + "\n").encode()


def post(client: httpx.Client, content: bytes, name: str, **fields: str) -> httpx.Response:
    return client.post(
        "/api/v1/uploads", data={"machine": MACHINE, **fields}, files={"file": (name, content)}
    )


def remove(client: httpx.Client, upload_id: int) -> None:
    """Delete an upload once its processing is done (a busy one is a 409)."""
    wait_done(client, upload_id)
    response = client.delete(f"/api/v1/uploads/{upload_id}")
    assert response.status_code == 200, response.text


def refusals(client: httpx.Client) -> list[dict]:
    response = client.get("/api/v1/uploads/refusals", params={"machine": MACHINE})
    assert response.status_code == 200, response.text
    return response.json()


def test_a_trace_on_axis_7_is_refused_with_the_axis_map_then_stored_with_it(
    machine: httpx.Client,
) -> None:
    xml = sinumerik(7, seed=1)
    bare = post(machine, xml, "axis7.xml")
    assert bare.status_code == 422, bare.text
    body = bare.json()
    assert body["field"] == "axis_map"
    assert "holds axes 7" in body["detail"] and "axis_map=7=<axis>" in body["detail"]
    assert "X, Y, Z, C" in body["detail"] or "C, X, Y, Z" in body["detail"]
    assert refusals(machine)[0]["message"] == body["detail"]
    uploads = machine.get("/api/v1/uploads", params={"machine": MACHINE}).json()
    assert not [u for u in uploads if u["original_filename"] == "axis7.xml"]  # nothing stored

    # The form's axis alone is enough when the file holds one axis: it is that axis.
    ok = post(machine, xml, "axis7.xml", axis="C")
    assert ok.status_code == 201, ok.text
    done = wait_done(machine, ok.json()["id"])
    assert done["status"] == "done", done
    assert done["axis"] == "C" and done["summary"]["file_axes"] == ["7"]


def test_a_two_axis_trace_needs_the_map_and_gives_one_upload_per_axis(
    machine: httpx.Client,
) -> None:
    xml = sinumerik(2, 3, seed=2)
    wrong = post(machine, xml, "two.xml", axis="Y")
    assert wrong.status_code == 422
    assert "holds axes 2, 3, not Y" in wrong.json()["detail"]
    assert "axis_map=2=Y" in wrong.json()["detail"]
    ok = post(machine, xml, "two.xml", axis="Y", axis_map="2=Y,3=Z")
    assert ok.status_code == 201, ok.text
    created = ok.json()
    assert created["axes"] == ["Y", "Z"] and len(created["parts"]) == 1
    first, second = wait_done(machine, created["id"]), wait_done(machine, created["parts"][0])
    assert (first["axis"], second["axis"]) == ("Y", "Z")
    assert second["source_upload_id"] == created["id"]
    assert first["status"] == second["status"] == "done"
    for upload in (first, second):  # both axes compared: here, no reference yet
        comparison = machine.get(f"/api/v1/uploads/{upload['id']}/comparison").json()
        assert comparison["metrics"]["status"] == "no_reference"
        assert comparison["metrics"]["axis"] == upload["axis"]
    # the further axis's download is the file itself
    assert machine.get(f"/api/v1/uploads/{second['id']}/content").content == xml
    # deleting the upload that holds the file removes both
    gone = machine.delete(f"/api/v1/uploads/{created['id']}")
    assert gone.status_code == 200, gone.text
    assert sorted(gone.json()["deleted"]) == sorted([created["id"], second["id"]])
    assert machine.get(f"/api/v1/uploads/{second['id']}").status_code == 404


def test_a_mill_csv_without_time_column_is_mapped_and_split_per_axis(
    machine: httpx.Client,
) -> None:
    csv = mill_csv()
    unmapped = post(machine, csv, "mill.csv", sample_period_s="0.1")
    assert unmapped.status_code == 422, unmapped.text
    detail = unmapped.json()["detail"]
    assert "X1, Y1, Z1, S1" in detail and "axis_map=X1=<axis>" in detail
    no_period = post(machine, csv, "mill.csv", axis_map="X1=X,Y1=Y,Z1=Z")
    assert no_period.status_code == 422
    assert "sample_period_s" in no_period.json()["detail"]
    units = ",".join(f"{a}1_{k}=mm" for a in "XYZS" for k in ("ActualPosition", "CommandPosition"))
    ok = post(
        machine, csv, "mill.csv", axis_map="X1=X,Y1=Y,Z1=Z", sample_period_s="0.1", units=units
    )
    assert ok.status_code == 201, ok.text
    created = ok.json()
    assert created["axes"] == ["X", "Y", "Z"] and len(created["parts"]) == 2
    upload = wait_done(machine, created["id"])
    assert upload["kind"] == "csv_trace" and upload["status"] == "done", upload
    notes = " ".join(upload["summary"].get("notes", []))
    assert "S1" in notes and "Machining_Process" in notes
    trace = machine.get(f"/api/v1/uploads/{created['id']}/trace").json()["signals"]
    (setpoint,) = [s for s in trace if s["id"] == "X1_CommandPosition"]
    assert setpoint["kind"] == "position_setpoint" and setpoint["axis"] == "X"
    assert setpoint["interval_s"] == pytest.approx(0.1)
    assert min(setpoint["v"]) == pytest.approx(-0.170, abs=2e-4)  # -170 mm, in m
    remove(machine, created["id"])


def test_a_csv_without_setpoint_names_its_columns_and_the_columns_syntax(
    machine: httpx.Client,
) -> None:
    csv = mill_csv(setpoints=False)
    refused = post(machine, csv, "nosetpoint.csv", axis_map="X1=X", sample_period_s="0.1")
    assert refused.status_code == 422
    body = refused.json()
    assert body["field"] == "columns"
    assert "no position setpoint of axis X" in body["detail"]
    assert "X1_ActualPosition" in body["detail"] and "position_setpoint@X=" in body["detail"]
    # Naming a column as the set position makes it processable.
    ok = post(
        machine,
        csv,
        "nosetpoint.csv",
        axis_map="X1=X",
        sample_period_s="0.1",
        columns="position_setpoint@X=X1_ActualPosition:mm",
    )
    assert ok.status_code == 201, ok.text
    remove(machine, ok.json()["id"])


def test_patch_re_reads_the_file_and_a_bad_correction_changes_nothing(
    machine: httpx.Client,
) -> None:
    xml = sinumerik(7, seed=3)
    created = post(machine, xml, "remap.xml", axis="X")
    assert created.status_code == 201, created.text
    upload_id = created.json()["id"]
    wait_done(machine, upload_id)
    bad = machine.patch(f"/api/v1/uploads/{upload_id}", json={"axis_map": "9=C"})
    assert bad.status_code == 422
    assert "file axis 9" in bad.json()["detail"] and "axes in the file: 7" in bad.json()["detail"]
    still = machine.get(f"/api/v1/uploads/{upload_id}").json()
    assert still["axis"] == "X" and still["options"] == {}
    fixed = machine.patch(
        f"/api/v1/uploads/{upload_id}", json={"axis": "C", "axis_map": "7=C", "label": "table"}
    )
    assert fixed.status_code == 200, fixed.text
    after = wait_done(machine, upload_id)
    assert after["axis"] == "C" and after["label"] == "table"
    assert after["options"] == {"axis_map": "7=C"} and after["status"] == "done"
    assert {s["axis"] for s in after["signals"]} == {"C"}  # re-read: the signals are C's
    audit = machine.get("/api/v1/audit").json()
    assert audit[0]["action"] == "edit_upload" and audit[0]["subject"] == f"upload {upload_id}"
    assert audit[0]["detail"]["changes"]["axis_map"] == "7=C"


def test_the_same_content_updates_a_failed_upload_and_offers_otherwise(
    machine: httpx.Client, server: Server
) -> None:
    xml = sinumerik(7, seed=4)
    first = post(machine, xml, "again.xml", axis="Z")
    upload_id = first.json()["id"]
    wait_done(machine, upload_id)
    offer = post(machine, xml, "again.xml", axis="X", label="second try")
    assert offer.status_code == 409
    assert offer.json()["upload_id"] == upload_id
    assert offer.json()["differs"]["axis"] == ["Z", "X"]
    # An earlier upload that failed (as before this version: stored, then "names no axis")
    with sqlite3.connect(server.data_dir / "axiswatch.db") as db:
        db.execute(
            "UPDATE uploads SET status='failed', error='names no axis' WHERE id=?", (upload_id,)
        )
    updated = post(machine, xml, "again.xml", axis="X", label="second try")
    assert updated.status_code == 200, updated.text
    assert updated.json()["updated"] is True and updated.json()["id"] == upload_id
    after = wait_done(machine, upload_id)
    assert (after["axis"], after["label"], after["status"]) == ("X", "second try", "done")


def test_delete_removes_everything_and_the_file_can_come_again(
    machine: httpx.Client, server: Server
) -> None:
    xml = sinumerik(7, seed=5)
    created = post(machine, xml, "delete-me.xml", axis="Y")
    upload_id = created.json()["id"]
    wait_done(machine, upload_id)
    with server.client("viewer") as viewer:
        assert viewer.delete(f"/api/v1/uploads/{upload_id}").status_code == 403
    gone = machine.delete(f"/api/v1/uploads/{upload_id}")
    assert gone.status_code == 200 and gone.json()["deleted"] == [upload_id]
    assert machine.get(f"/api/v1/uploads/{upload_id}").status_code == 404
    with sqlite3.connect(server.data_dir / "axiswatch.db") as db:
        for table in ("signals", "results", "jobs", "upload_chunks"):
            left = db.execute(f"SELECT count(*) FROM {table} WHERE upload_id=?", (upload_id,))
            assert left.fetchone()[0] == 0, table
        sha = created.json()["sha256"]
    blobs = list((server.data_dir / "blobs").rglob(f"*{sha}*"))
    assert blobs == [], blobs  # the content file went after the commit
    entry = machine.get("/api/v1/audit").json()[0]
    assert entry["action"] == "delete_upload" and entry["detail"]["sha256"] == sha
    again = post(machine, xml, "delete-me.xml", axis="Y")
    assert again.status_code == 201, again.text
    wait_done(machine, again.json()["id"])
    assert machine.delete(f"/api/v1/uploads/{again.json()['id']}").status_code == 200


def test_an_idempotency_key_is_scoped_to_its_client(machine: httpx.Client, server: Server) -> None:
    key = {"Idempotency-Key": f"shared-key-{time.time_ns()}"}
    files = [("k1.xml", sinumerik(7, seed=6)), ("k2.xml", sinumerik(7, seed=7))]
    with server.client("engineer") as one, server.client("admin") as other:
        a = one.post("/api/v1/uploads", data={"machine": MACHINE, "axis": "X"},
                     files={"file": files[0]}, headers=key)  # fmt: skip
        assert a.status_code == 201, a.text
        # Another client with the same key and other content: its own upload, never a's.
        b = other.post("/api/v1/uploads", data={"machine": MACHINE, "axis": "X"},
                       files={"file": files[1]}, headers=key)  # fmt: skip
        assert b.status_code == 201 and b.json()["id"] != a.json()["id"]
        # The same client reusing its key for other content: a 409, not the earlier upload.
        c = one.post("/api/v1/uploads", data={"machine": MACHINE, "axis": "X"},
                     files={"file": files[1]}, headers=key)  # fmt: skip
        assert c.status_code == 409 and c.json()["field"] == "Idempotency-Key"
        # A retry (same key, same content) is the earlier upload.
        d = one.post("/api/v1/uploads", data={"machine": MACHINE, "axis": "X"},
                     files={"file": files[0]}, headers=key)  # fmt: skip
        assert d.status_code == 200 and d.json()["id"] == a.json()["id"]
        for upload in (a, b):
            remove(one, upload.json()["id"])


def test_a_csv_header_longer_than_the_sniffing_window_says_so(machine: httpx.Client) -> None:
    names = [f"Channel_{i:05d}_ActualPosition_of_a_very_long_export" for i in range(2000)]
    content = (",".join(names) + "\n" + ",".join("1.0" for _ in names) + "\n").encode()
    assert len(content.split(b"\n")[0]) > 65536
    refused = post(machine, content, "wide.csv", axis="X")
    assert refused.status_code == 415
    assert "longer than the 64 KiB" in refused.json()["detail"]
