"""A machine that is not the GEISS, end to end through the real server.

A 3-axis machine is created through the API with nothing but drive templates; its traces
are made by the full drive model from parameter sets unlike the GEISS (10 mm lead, direct
coupling, Kv 2.0 (m/min)/mm with speed feedforward, other inertia and friction, a rotary
torque-motor axis) and written as SINUMERIK XML in machine coordinates (negative
positions, 2 and 4 ms signals, the axis on its own number). A trace of an axis without a
reference is stored and plotted, and its comparison says how to make one; the reference
identified from a healthy trace explains the following error of a fresh trace; the same
machine with 30 % more friction shows the drift and raises the alarm.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from sim_core import templates
from sim_core.control import kv_from_siemens
from tests.backend.api.test_ae_api import wait_done
from tests.backend.api.test_calibration_api import wait_job
from tests.backend.machine_traces import create_machine, template_axes, trace_xml
from tests.conftest import Server

DATA = Path(__file__).resolve().parents[2] / "data"

MACHINE = "MILL-3"
KV = kv_from_siemens(2.0)  # 33.3 1/s: the machine's Kv, unlike the GEISS's 1.5
LINEAR = {"kv": KV, "speed_feedforward": 1.0, "m_L": 150.0, "F_c": 90.0, "sigma": 300.0}
ROTARY = {"kv": KV, "speed_feedforward": 1.0}
HEALTHY_LEGS = [(0.30, 10 / 60), (-0.30, 10 / 60), (0.30, 20 / 60), (-0.30, 20 / 60)]
FRESH_LEGS = [(-0.25, 15 / 60), (0.25, 15 / 60), (-0.20, 25 / 60), (0.20, 25 / 60)]
ROTARY_LEGS = [(math.pi, 2.0), (-math.pi, 2.0), (math.pi, 4.0), (-math.pi, 4.0)]


def linear_model(overrides: dict[str, float] | None = None):  # type: ignore[no-untyped-def]
    return templates.TEMPLATES["ballscrew"].build("AX1", {**LINEAR, **(overrides or {})})


def rotary_model():  # type: ignore[no-untyped-def]
    return templates.TEMPLATES["rotary-direct"].build("C", ROTARY)


def upload(client: httpx.Client, xml: bytes, axis: str, name: str, number: int) -> int:
    response = client.post(
        "/api/v1/uploads",
        data={"machine": MACHINE, "axis": axis, "axis_map": f"{number}={axis}"},
        files={"file": (name, xml)},
    )
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


def comparison(client: httpx.Client, upload_id: int) -> dict:
    wait_done(client, upload_id)
    response = client.get(f"/api/v1/uploads/{upload_id}/comparison")
    assert response.status_code == 200, response.text
    return response.json()["metrics"]


def identify(client: httpx.Client, axis: str, upload_id: int, reference: bool) -> dict:
    response = client.post(
        f"/api/v1/axes/{MACHINE}/{axis}/calibrate",
        json={"upload_id": upload_id, "reference": reference, "name": f"fit of {upload_id}"},
    )
    assert response.status_code == 202, response.text
    job = wait_job(client, response.json()["job_id"], timeout_s=180.0)
    assert job["status"] == "done", job
    sets = client.get(f"/api/v1/axes/{MACHINE}/{axis}/parameters").json()["sets"]
    (fit,) = [s for s in sets if s["name"] == f"fit of {upload_id}"]
    return fit


@pytest.fixture(scope="module")
def machine(server: Server) -> Iterator[httpx.Client]:
    with server.client() as client:
        axes = [*template_axes(("AX1",)), *template_axes(("X1",), ("C",), "belt-ballscrew")]
        create_machine(client, MACHINE, axes, "3-axis mill, not a GEISS (test machine)")
        yield client


def test_linear_axis_identified_explains_fresh_trace_and_shows_friction_drift(
    machine: httpx.Client,
) -> None:
    client = machine
    healthy = upload(
        client,
        trace_xml(linear_model(), axis_number=1, x0=-0.8, legs=HEALTHY_LEGS, accel=2.0, seed=1),
        "AX1",
        "AX1_healthy.xml",
        1,
    )
    # No reference yet: stored, plotted, and the comparison says what to do.
    first = comparison(client, healthy)
    assert first["status"] == "no_reference", first
    assert "identify one from a healthy trace" in first["message"]
    assert first["action"]["path"] == f"/api/v1/axes/{MACHINE}/AX1/calibrate"
    assert client.get(f"/api/v1/uploads/{healthy}").json()["status"] == "done"
    trace = client.get(f"/api/v1/uploads/{healthy}/trace", params={"max_points": 500})
    assert trace.status_code == 200, trace.text

    # the machine learned its travel from the trace (none was given)
    ax1 = next(
        a for a in client.get(f"/api/v1/machines/{MACHINE}").json()["axes"] if a["name"] == "AX1"
    )
    assert ax1["travel_source"] == "learned"
    assert ax1["travel_min"] == pytest.approx(-800.0, abs=1.0)

    # The axis's machine data give Kv and the feedforward (with full feedforward a trace
    # alone cannot tell Kv from the speed loop's integral action: see the rotary axis).
    md = (DATA / "sinumerik-machine-data" / "AX1_AX7.txt").read_bytes()
    attached = client.post(
        f"/api/v1/machines/{MACHINE}/axes/AX1/machine-data",
        params={"md_axis": "AX1"},
        content=md,
        headers={"Content-Type": "text/plain"},
    )
    assert attached.status_code == 200, attached.text
    sources = attached.json()["parameter_sources"]
    assert "MD32200" in sources["kv"] and "MD32620" in sources["speed_feedforward"]
    assert "MD31030" in sources["lead"]

    ref = identify(client, "AX1", healthy, reference=True)
    assert ref["model_version"].startswith("axiswatch-reduced")
    assert ref["values"]["kv"] == pytest.approx(KV, rel=1e-9)  # given, not fitted
    assert ref["fit"]["fixed"]["kv"] == "given by machine data"
    assert "MD32200" in ref["fit"]["given"]["kv"]
    assert {"F_c", "m_eq", "sigma", "T_v"} <= set(ref["fit"]["identified"])
    assert ref["fit"]["model_order"]
    assert "r" in ref["fit"]["fixed"] and "k_T" in ref["fit"]["fixed"]
    m_eq = linear_model().params.two_mass()
    assert ref["values"]["m_eq"] == pytest.approx(m_eq.J_1 / m_eq.r**2 + m_eq.m_2, rel=0.1)
    fresh = upload(
        client,
        trace_xml(linear_model(), axis_number=1, x0=-0.6, legs=FRESH_LEGS, accel=2.5, seed=2),
        "AX1",
        "AX1_fresh.xml",
        1,
    )
    metrics = comparison(client, fresh)
    assert metrics["status"] == "done" and metrics["model"] == "reduced"
    # the machine data's software limits (MD36100/36110) do not hold machine coordinates
    # of -600 mm: the comparison warns, it does not refuse
    assert any("outside the travel" in w and "mm" in w for w in metrics["warnings"])
    assert metrics["metrics"]["e"]["explained"] >= 0.95, metrics["metrics"]["e"]

    worn = upload(
        client,
        trace_xml(
            linear_model({"F_c": 1.3 * LINEAR["F_c"]}),
            axis_number=1,
            x0=-0.8,
            legs=HEALTHY_LEGS,
            accel=2.0,
            seed=3,
        ),
        "AX1",
        "AX1_worn.xml",
        1,
    )
    wait_done(client, worn)
    drift = identify(client, "AX1", worn, reference=False)
    assert drift["values"]["F_c"] / ref["values"]["F_c"] == pytest.approx(1.3, abs=0.1)
    alarms = client.get("/api/v1/alarms").json()
    raised = [a for a in alarms if a["machine"] == MACHINE and a["source"] == "drift:F_c"]
    assert raised, alarms


def test_rotary_axis_in_degrees_modulo(machine: httpx.Client) -> None:
    client = machine
    xml = trace_xml(
        rotary_model(), axis_number=7, x0=0.5, legs=ROTARY_LEGS, accel=20.0, seed=4, modulo=True
    )
    healthy = upload(client, xml, "C", "C_healthy.xml", 7)
    wait_done(client, healthy)
    ref = identify(client, "C", healthy, reference=True)
    # No machine data, full feedforward: two (Kv, integral action) pairs explain the trace
    # alike; both are reported, the true Kv is one of them, and the message says what decides.
    alternatives = [a["kv"] for a in ref["fit"]["order_selection"]["kv_alternatives"]]
    assert min(abs(k / KV - 1.0) for k in alternatives) < 0.05, alternatives
    assert "kv" not in ref["fit"]["identified"]
    assert any("MD32200" in m for m in ref["fit"]["missing"])
    fresh = upload(
        client,
        trace_xml(
            rotary_model(),
            axis_number=7,
            x0=5.5,
            legs=ROTARY_LEGS[::-1],
            accel=15.0,
            seed=5,
            modulo=True,
        ),
        "C",
        "C_fresh.xml",
        7,
    )
    metrics = comparison(client, fresh)
    assert metrics["kind"] == "rotary" and metrics["units"]["e"] == "rad"
    assert metrics["metrics"]["e"]["explained"] >= 0.95, metrics["metrics"]["e"]


def test_a_trace_that_excites_too_little_is_refused_with_the_move_to_record(
    machine: httpx.Client,
) -> None:
    client = machine
    model = templates.TEMPLATES["belt-ballscrew"].build("X1")
    xml = trace_xml(model, axis_number=2, x0=-1.1, legs=[(0.002, 0.01)], accel=0.5, seed=6)
    still = upload(client, xml, "X1", "X1_standstill.xml", 2)
    assert comparison(client, still)["status"] == "no_reference"
    response = client.post(
        f"/api/v1/axes/{MACHINE}/X1/calibrate", json={"upload_id": still, "reference": True}
    )
    assert response.status_code == 202, response.text
    job = wait_job(client, response.json()["job_id"])
    assert job["status"] == "failed"
    assert "record constant-speed passes in both directions at two feeds" in job["error"]
    # the calibration failed, not the upload: its data stay stored and plotted
    assert client.get(f"/api/v1/uploads/{still}").json()["status"] == "done"
