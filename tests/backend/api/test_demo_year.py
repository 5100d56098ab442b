"""The demo machine's year, read back through the API of the shared demo server: every
axis has a health state, the gantry's AE sides have baselines and a trend (one side
wearing), X's friction drift shows in its calibrations and raised an alarm that names the
upload and recording time that raised it, and rotary traces arrive in radians."""

from __future__ import annotations

from datetime import datetime

import httpx
import numpy as np
import pytest

from backend.demo import DEMO_LABEL
from backend.demo_plan import (
    AE_MONTHS,
    ROTARY_DISTANCE,
    X_FRICTION,
    Y1_WEAR_END,
    Y2_WEAR_END,
    expected_uploads,
)
from sim_core.machines import GEISS_AXES

AXES = ("X", "Y1", "Y2", "Z", "B", "C")


def _demo_uploads(client: httpx.Client) -> list[dict]:
    rows = client.get("/api/v1/uploads", params={"machine": "GEISS", "limit": 1000}).json()
    return [u for u in rows if u["is_demo"]]


def test_every_axis_has_a_health_state_and_the_year_is_labelled(client: httpx.Client) -> None:
    demo = _demo_uploads(client)
    assert len(demo) == expected_uploads()
    failed = [
        j
        for j in client.get("/api/v1/jobs", params={"limit": 1000}).json()
        if j["status"] == "failed"
    ]
    assert {u["status"] for u in demo} == {"done"}, (
        [u for u in demo if u["status"] != "done"],
        failed,
    )
    assert all(
        u["label"] == DEMO_LABEL and u["original_filename"].startswith("DEMO-") for u in demo
    )
    assert {u["axis"] for u in demo} == set(AXES)
    # recorded over months, as dates: the year's first and last recordings ~10 months apart
    times = sorted(datetime.fromisoformat(u["recorded_at"]) for u in demo)
    assert (times[-1] - times[0]).days > 300
    for axis in AXES:
        health = client.get(f"/api/v1/machines/GEISS/axes/{axis}/health").json()
        assert health["class"] != "unknown", (axis, health)
        assert health["records_assessed"] >= 5, (axis, health["records_assessed"])


@pytest.mark.parametrize("axis", ["Y1", "Y2"])
def test_gantry_sides_have_a_baseline_and_a_trend(client: httpx.Client, axis: str) -> None:
    baselines = client.get(f"/api/v1/machines/GEISS/axes/{axis}/baselines").json()
    demo_ids = {u["id"] for u in _demo_uploads(client) if u["axis"] == axis}
    (base,) = [b for b in baselines if set(b["upload_ids"]) <= demo_ids]
    assert base["n"] == 3 and base["active"]
    trend = client.get(
        f"/api/v1/machines/GEISS/axes/{axis}/trends", params={"feature": "a", "direction": "+"}
    ).json()
    assert trend["baseline"]["id"] == base["id"]
    points = [p for p in trend["points"] if p["upload_id"] in demo_ids]
    assert len(points) == 3 + len(AE_MONTHS)
    a = [p["a"] for p in points]
    assert a[:3] == pytest.approx([1.0, 1.0, 1.0], abs=0.05)  # the baseline's own records
    # the planted wear comes back as the load factor (the bursts add a few per cent)
    end = Y1_WEAR_END if axis == "Y1" else Y2_WEAR_END
    assert a[-1] == pytest.approx(end, rel=0.1)


def test_the_worn_gantry_side_raised_the_ae_warning_with_its_records(client: httpx.Client) -> None:
    alarms = [a for a in client.get("/api/v1/alarms").json() if a["machine"] == "GEISS"]
    (ae,) = [a for a in alarms if a["axis"] == "Y1" and a["source"] == "ae_elevated"]
    assert not [a for a in alarms if a["axis"] == "Y2"]  # the healthy side stays quiet
    records = ae["explanation"]["records"]
    assert len(records) == 3
    for ref in records:
        upload = client.get(f"/api/v1/uploads/{ref['upload_id']}").json()
        assert upload["axis"] == "Y1" and upload["is_demo"]
        assert datetime.fromisoformat(ref["time"]) == datetime.fromisoformat(upload["recorded_at"])
        assert ref["a"] > 3.0
        samples = client.get(
            f"/api/v1/uploads/{ref['upload_id']}/waveform", params={"record": ref["record"]}
        )
        assert samples.status_code == 200, samples.text


def test_x_friction_drift_in_the_calibrations_and_its_alarm(client: httpx.Client) -> None:
    history = client.get("/api/v1/axes/GEISS/X/parameters").json()
    sets = [s for s in history["sets"] if "demo data" in s["name"]]
    assert len(sets) == len(X_FRICTION)
    months = [datetime.fromisoformat(s["recorded_at"]).month for s in sets]
    assert months == list(X_FRICTION)  # calibration time stamps are the traces' dates
    truth = history["preset"]["F_c"]["value"]
    fitted = [s["values"]["F_c"] / truth for s in sets]
    assert fitted == pytest.approx(list(X_FRICTION.values()), rel=0.03)
    assert sets[0]["is_reference"] and not any(s["is_reference"] for s in sets[1:])

    alarms = client.get("/api/v1/alarms").json()
    (drift,) = [
        a for a in alarms if (a["machine"], a["axis"], a["source"]) == ("GEISS", "X", "drift:F_c")
    ]
    reference_upload, raising_upload = drift["explanation"]["uploads"]
    assert drift["explanation"]["parameter_sets"] == [
        sets[0]["id"],
        drift["explanation"]["parameter_sets"][1],
    ]
    raised_by = client.get(f"/api/v1/uploads/{raising_upload}").json()
    # the first fit beyond the rule's 20 %: July's trace
    first_over = next(m for m, f in X_FRICTION.items() if f - 1 > 0.2)
    assert datetime.fromisoformat(raised_by["recorded_at"]).month == first_over
    assert raised_by["axis"] == "X" and raised_by["kind"] == "sinumerik_trace"
    assert reference_upload == sets[0]["upload_id"]
    trace = client.get(f"/api/v1/uploads/{raising_upload}/trace", params={"max_points": 200})
    assert trace.status_code == 200 and trace.json()["signals"]

    # the comparison against the January reference shows the wear as a growing i_q residual
    # (above the current noise floor, 0.05 A rms = 0.071 A as i_q peak, that the reference
    # trace's own residual is; +40 % friction adds about a third on top of it)
    rms = [
        client.get(f"/api/v1/uploads/{s['upload_id']}/comparison").json()["metrics"]["metrics"][
            "i_q"
        ]["rms"]
        for s in sets
    ]
    assert rms == sorted(rms) and rms[-1] > 1.25 * rms[0], rms


@pytest.mark.parametrize("axis", ["B", "C"])
def test_rotary_traces_written_in_degrees_arrive_in_radians(
    client: httpx.Client, axis: str
) -> None:
    trace_uploads = [
        u for u in _demo_uploads(client) if u["axis"] == axis and u["kind"] == "sinumerik_trace"
    ]
    assert len(trace_uploads) == 3
    body = client.get(
        f"/api/v1/uploads/{trace_uploads[0]['id']}/trace", params={"max_points": 100000}
    )
    (cmd,) = [s for s in body.json()["signals"] if "CmdPos" in s["name"]]
    assert cmd["unit"] == "rad"
    x = np.asarray(cmd["v"])
    start = GEISS_AXES[axis].x_min + 0.1
    assert x.min() == pytest.approx(start, abs=1e-6)
    assert x.max() - x.min() == pytest.approx(ROTARY_DISTANCE, abs=1e-6)


def test_gantry_traces_hold_both_sides_and_their_skew(client: httpx.Client) -> None:
    gantry = [
        u for u in _demo_uploads(client) if "gantry" in u["original_filename"] and u["axis"] == "Y1"
    ]
    assert len(gantry) == 3
    body = client.get(f"/api/v1/uploads/{gantry[0]['id']}/comparison").json()
    metrics = body["metrics"]
    assert metrics["skew_partner"] == "Y2" and "skew" in metrics["signals"]
    # alike healthy sides through the coupled model: the skew is explained to within noise
    assert metrics["metrics"]["skew"]["measured_rms"] < 1e-5  # m
