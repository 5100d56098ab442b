"""The parameter editor's API: re-run a comparison with edits, save sets, edit metadata."""

from __future__ import annotations

import httpx
import pytest

from tests.backend.api.test_ae_api import wait_done
from tests.conftest import Server


@pytest.fixture()
def reference_trace(client: httpx.Client) -> dict:
    uploads = client.get("/api/v1/uploads", params={"axis": "Y1", "limit": 1000}).json()
    trace = min(
        (u for u in uploads if u["kind"] == "sinumerik_trace" and u["is_demo"]),
        key=lambda u: u["id"],
    )
    return wait_done(client, trace["id"], timeout_s=180)


def iq_rms(body: dict) -> float:
    return float(body["metrics"]["metrics"]["i_q"]["rms"])


def test_rerun_with_edited_friction_changes_the_residual(
    client: httpx.Client, reference_trace: dict
) -> None:
    uid = reference_trace["id"]
    stored = client.get(f"/api/v1/uploads/{uid}/comparison").json()
    same = client.post(f"/api/v1/uploads/{uid}/compare", json={})
    assert same.status_code == 200, same.text
    # No edit: the same model as the stored comparison, the same residual.
    assert iq_rms(same.json()) == pytest.approx(iq_rms(stored), rel=1e-6)
    edited = client.post(
        f"/api/v1/uploads/{uid}/compare",
        json={"overrides": {"F_c": 300.0, "F_s": 390.0}, "max_points": 300},
    ).json()
    assert iq_rms(edited) > 2 * iq_rms(stored)
    assert edited["metrics"]["overrides"] == {"F_c": 300.0, "F_s": 390.0}
    assert len(edited["signals"]["i_q"]["model"]["t"]) <= 300
    bad = client.post(f"/api/v1/uploads/{uid}/compare", json={"overrides": {"warp": 9.0}})
    assert bad.status_code == 422 and "warp" in bad.json()["detail"]


def test_saved_sets_appear_in_the_history(client: httpx.Client) -> None:
    saved = client.post(
        "/api/v1/axes/GEISS/Y1/parameters",
        json={"name": "Y1 friction guess", "values": {"F_c": 180.0}},
    )
    assert saved.status_code == 201, saved.text
    assert saved.json()["source"] == "user"
    history = client.get("/api/v1/axes/GEISS/Y1/parameters").json()
    assert any(s["name"] == "Y1 friction guess" for s in history["sets"])
    bad = client.post(
        "/api/v1/axes/GEISS/Y1/parameters", json={"name": "x", "values": {"flux": 1.0}}
    )
    assert bad.status_code == 422 and "flux" in bad.json()["detail"]


def test_metadata_edit(client: httpx.Client, server: Server) -> None:
    ae = next(
        u
        for u in client.get("/api/v1/uploads", params={"limit": 1000}).json()
        if u["kind"] == "tiepie_csv"
    )
    edited = client.patch(
        f"/api/v1/uploads/{ae['id']}", json={"label": "demo data (re-labelled)", "direction": "-"}
    )
    assert edited.status_code == 200, edited.text
    assert edited.json()["label"] == "demo data (re-labelled)"
    assert edited.json()["direction"] == "-"
    assert wait_done(client, ae["id"])["status"] == "done"  # processed again
    unknown = client.patch(f"/api/v1/uploads/{ae['id']}", json={"axis": "W"})
    assert unknown.status_code == 422 and "W" in unknown.json()["detail"]
    with server.client("viewer") as viewer:
        assert viewer.patch(f"/api/v1/uploads/{ae['id']}", json={"label": "x"}).status_code == 403
