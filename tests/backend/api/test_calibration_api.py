"""Calibration through the API: a model-made SINUMERIK trace of known parameters is fitted,
becomes the reference, and a later trace with 30 % more friction shows the drift."""

from __future__ import annotations

import time

import httpx
import pytest

from backend.demo_traces import simulated_trace_xml
from tests.backend.api.test_ae_api import wait_done
from tests.conftest import Server

X_FRICTION = {"F_c": 40.0, "F_s": 52.0, "sigma": 200.0}  # the X preset (sim_core.machines)


def upload_trace(client: httpx.Client, overrides: dict[str, float], seed: int) -> int:
    xml = simulated_trace_xml("X", overrides=overrides, seed=seed, axis_number=1)
    response = client.post(
        "/api/v1/uploads",
        data={"machine": "GEISS", "axis": "X", "direction": "+", "feed_mm_min": "10000"},
        files={"file": (f"x_{seed}.xml", xml)},
    )
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


def wait_job(client: httpx.Client, job_id: int, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        jobs = {j["id"]: j for j in client.get("/api/v1/jobs", params={"limit": 1000}).json()}
        if jobs[job_id]["status"] in ("done", "failed"):
            return jobs[job_id]
        time.sleep(0.3)
    raise AssertionError(f"job {job_id} not finished in {timeout_s} s")


def iq_residual_rms(client: httpx.Client, upload_id: int) -> float:
    wait_done(client, upload_id)
    body = client.get(f"/api/v1/uploads/{upload_id}/comparison").json()
    return float(body["metrics"]["metrics"]["i_q"]["rms"])


def test_reference_calibration_then_drift(client: httpx.Client, server: Server) -> None:
    healthy = upload_trace(client, X_FRICTION, seed=11)
    wait_done(client, healthy)
    response = client.post(
        "/api/v1/axes/GEISS/X/calibrate",
        json={"upload_id": healthy, "reference": True, "name": "X healthy"},
    )
    assert response.status_code == 202, response.text
    job = wait_job(client, response.json()["job_id"])
    assert job["status"] == "done", job

    history = client.get("/api/v1/axes/GEISS/X/parameters").json()
    (reference,) = [s for s in history["sets"] if s["name"] == "X healthy"]
    assert reference["is_reference"] and reference["upload_id"] == healthy
    assert reference["model_version"]
    assert reference["values"]["F_c"] == pytest.approx(40.0, rel=0.05)
    lo, hi = reference["ci95"]["F_c"]
    assert lo < reference["values"]["F_c"] < hi
    assert history["preset"]["F_c"]["unit"].startswith("N")
    # the fit says it converged, what it could not inform, and the whole inertia it fixed
    fit = reference["fit"]
    assert fit["converged"] is True and fit["convergence"]["hit_cap"] is False
    assert fit["combined"]["J_total"]["of"][0] == "J_M"
    assert "J_total" in reference["ci95"]
    assert all(entry["why"] for entry in fit["fixed"].values())

    worn = upload_trace(client, {k: 1.3 * v for k, v in X_FRICTION.items()}, seed=12)
    # Friction shows in the torque-producing current: the healthy trace (re-compared
    # against its own calibration) leaves only noise, the worn one a clear residual.
    healthy_rms = iq_residual_rms(client, healthy)
    worn_rms = iq_residual_rms(client, worn)
    # 30 % of X's 40 N Coulomb friction is ~0.04 A of peak i_q against 0.07 A (peak) of
    # measurement noise: the worn rms is clearly above the noise-only one; the rms of 4000
    # noisy samples is known to ~1 %, so 1.15x cannot come from noise.
    # demo_traces.NOISE_I is rms current noise in the file; compared as peak (x sqrt 2)
    assert healthy_rms == pytest.approx(0.05 * 2**0.5, rel=0.15)
    assert worn_rms > 1.15 * healthy_rms, (worn_rms, healthy_rms)

    response = client.post(
        "/api/v1/axes/GEISS/X/calibrate",
        json={"upload_id": worn, "reference": False, "name": "X later"},
    )
    assert wait_job(client, response.json()["job_id"])["status"] == "done"
    sets = {s["name"]: s for s in client.get("/api/v1/axes/GEISS/X/parameters").json()["sets"]}
    assert sets["X later"]["values"]["F_c"] == pytest.approx(52.0, rel=0.05)
    assert sets["X later"]["is_reference"] is False
    # drift: friction moved beyond both calibrations' uncertainties; the inertia, whose
    # truth did not change, is not reported drifted
    alarms = [
        a
        for a in client.get("/api/v1/alarms").json()
        if a["machine"] == "GEISS" and a["axis"] == "X" and a["source"].startswith("drift:")
    ]
    sources = {a["source"] for a in alarms}
    assert "drift:F_c" in sources, alarms
    assert not sources & {"drift:J_total", "drift:m_L"}, alarms
    (f_c,) = [a for a in alarms if a["source"] == "drift:F_c"]
    assert "combined standard uncertainty" in f_c["message"]


def test_calibrate_rejects_bad_requests(client: httpx.Client) -> None:
    assert client.post("/api/v1/axes/GEISS/Q/calibrate", json={"upload_id": 1}).status_code == 404
    missing = client.post("/api/v1/axes/GEISS/X/calibrate", json={"upload_id": 99999})
    assert missing.status_code == 422
    assert "99999" in missing.json()["detail"]
    demo_y1 = next(
        u
        for u in client.get("/api/v1/uploads").json()
        if u["machine"] == "GEISS" and u["axis"] == "Y1" and u["kind"] == "sinumerik_trace"
    )  # other test machines have a Y1 too (test_gantry_skew)
    wrong_axis = client.post("/api/v1/axes/GEISS/X/calibrate", json={"upload_id": demo_y1["id"]})
    assert wrong_axis.status_code == 422
    unknown = client.post(
        "/api/v1/axes/GEISS/Y1/calibrate",
        json={"upload_id": demo_y1["id"], "params": ["F_c", "flux_capacitor"]},
    )
    assert unknown.status_code == 422
    assert "flux_capacitor" in unknown.json()["detail"]
