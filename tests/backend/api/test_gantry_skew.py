"""A trace holding both sides of a gantry gets the skew between them as a residual.

A gantry on the GEISS presets (Y1 master, Y2 slave: Y2's ``master_axis`` names Y1), made
through the API, is simulated coupled
through its beam, with a force on the slave carriage only, so the beam skews; both sides'
set and actual positions and currents go into one SINUMERIK trace (axes 2 and 3, as
``axis_map=2=Y1,3=Y2`` maps them). The comparison of the Y1 upload holds a ``skew``
signal: measured skew (Y1 - Y2) against the two replayed sides.
"""

from __future__ import annotations

import io
import math

import httpx
import numpy as np
import pytest

from backend.ingest.sinumerik_writer import sinumerik_signal, write_sinumerik
from sim_core import GEISS_AXES, GEISS_GANTRY, G01Moves, LoadTable, simulate, templates
from sim_core.control import kv_from_siemens
from sim_core.machines import Axis
from tests.backend.api.test_ae_api import wait_done
from tests.backend.api.test_calibration_api import wait_job

T_SERVO = 0.002


def gantry_trace(
    axes: tuple[Axis, Axis] = (GEISS_AXES["Y1"], GEISS_AXES["Y2"]),
    drag_n: float = 3000.0,
    seed: int = 0,
) -> tuple[bytes, float]:
    """The XML and the largest measured skew (m) of a move out and back with a drag of
    ``drag_n`` on the slave carriage from 0.5 s; sides on trace axes 2 and 3."""
    master, slave = (a.name for a in axes)
    prof = G01Moves(((0.5, 0.2), (0.0, 0.1)), 1.5, 0.0, 0.3)
    load = {slave: [LoadTable.steps((0.5,), (drag_n,), at="load")]}
    res = simulate(
        list(axes), prof, prof.t_end + 0.5, loads=load, gantry=GEISS_GANTRY,
        gantry_pair=(master, slave), check_travel=False,
    )  # fmt: skip
    t = np.arange(T_SERVO, res.t[-1], T_SERVO)
    rng = np.random.default_rng(seed)
    signals = []
    for number, side in ((2, master), (3, slave)):
        name = f"/Nck/!SD/nckServoData{{}} [u1, {number}]"

        def on_grid(sig: str, side: str = side) -> np.ndarray:
            return np.interp(t, res.t, res.signal(sig, side))

        i_q = on_grid("i_q") / math.sqrt(2.0) + rng.normal(0.0, 0.02, t.size)
        signals += [
            sinumerik_signal(name.format("CmdPos2ndEnc64"), on_grid("x_ref"), T_SERVO),
            sinumerik_signal(name.format("ActPos2ndEnc64"), on_grid("x_L"), T_SERVO),
            sinumerik_signal(name.format("ActPos1stEnc64"), on_grid("x_M"), T_SERVO),
            sinumerik_signal(name.format("ActCurr32"), i_q, T_SERVO),
        ]
    skew = np.interp(t, res.t, res.signal("x_L", master) - res.signal("x_L", slave))
    out = io.BytesIO()
    write_sinumerik(out, signals, decimals=9)
    return out.getvalue(), float(np.max(np.abs(skew)))


def test_both_sides_in_one_trace_give_the_skew_residual(client: httpx.Client) -> None:
    xml, skew_max = gantry_trace()
    assert skew_max > 1e-6  # the drag on one side really skews the beam
    # a gantry machine of its own (the GEISS presets), so the demo machine's traces stay
    machine = client.post(
        "/api/v1/machines",
        json={
            "name": "GANTRY-2",
            "description": "gantry pair on the GEISS presets (test machine)",
            "axes": [
                {"name": "Y1", "kind": "linear", "preset": "GEISS:Y1"},
                {"name": "Y2", "kind": "linear", "preset": "GEISS:Y2", "master_axis": "Y1"},
            ],
        },
    )
    assert machine.status_code == 201, machine.text
    response = client.post(
        "/api/v1/uploads",
        data={"machine": "GANTRY-2", "axis": "Y1", "axis_map": "2=Y1,3=Y2"},
        files={"file": ("gantry_Y1_Y2.xml", xml)},
    )
    assert response.status_code == 201, response.text
    upload_id = response.json()["id"]
    wait_done(client, upload_id, timeout_s=180)
    body = client.get(f"/api/v1/uploads/{upload_id}/comparison").json()
    metrics = body["metrics"]
    assert metrics["skew_partner"] == "Y2" and "skew" in metrics["signals"]
    assert metrics["skew_model"] == "coupled gantry model"
    skew = metrics["metrics"]["skew"]
    # the measured skew is the simulated one's: its rms below its peak, of its order
    assert 0.2 * skew_max < skew["measured_rms"] <= skew_max * 1.001
    # the coupled model of two alike sides does not skew: the drag shows as the residual
    assert skew["rms"] == pytest.approx(skew["measured_rms"], rel=0.2)
    assert set(body["signals"]["skew"]) == {"measured", "model", "residual"}


def test_a_gantry_of_identified_reduced_models_is_replayed_coupled(client: httpx.Client) -> None:
    """Two template axes (no preset) whose references are identified from their own
    traces: a later trace of both sides goes through the coupled reduced gantry."""
    sides = tuple(
        templates.TEMPLATES["ballscrew"].build(n, {"kv": kv_from_siemens(2.0), "m_L": 300.0})
        for n in ("G1", "G2")
    )
    machine = client.post(
        "/api/v1/machines",
        json={
            "name": "GANTRY-3",
            "description": "gantry of two ballscrew sides (test machine)",
            "axes": [
                {"name": "G1", "kind": "linear", "drive": "ballscrew"},
                {"name": "G2", "kind": "linear", "drive": "ballscrew", "master_axis": "G1"},
            ],
        },
    )
    assert machine.status_code == 201, machine.text

    def send(axis: str, drag_n: float, seed: int) -> int:
        xml, _ = gantry_trace(sides, drag_n, seed)  # type: ignore[arg-type]
        r = client.post(
            "/api/v1/uploads",
            data={"machine": "GANTRY-3", "axis": axis, "axis_map": "2=G1,3=G2"},
            files={"file": (f"gantry_{axis}_{seed}.xml", xml)},
        )
        assert r.status_code == 201, r.text
        uid = int(r.json()["id"])
        wait_done(client, uid, timeout_s=180)
        return uid

    for axis, seed in (("G1", 1), ("G2", 2)):  # healthy: each side's reference
        uid = send(axis, 0.0, seed)
        r = client.post(
            f"/api/v1/axes/GANTRY-3/{axis}/calibrate", json={"upload_id": uid, "reference": True}
        )
        assert r.status_code == 202, r.text
        assert wait_job(client, r.json()["job_id"])["status"] == "done"
    later = send("G1", 3000.0, 3)
    metrics = client.get(f"/api/v1/uploads/{later}/comparison").json()["metrics"]
    assert metrics["model"] == "reduced" and metrics["skew_model"] == "coupled gantry model"
    skew = metrics["metrics"]["skew"]
    assert skew["measured_rms"] > 1e-7 and skew["rms"] > 0.5 * skew["measured_rms"], skew
