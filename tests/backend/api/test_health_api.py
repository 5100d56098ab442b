"""Baselines, load factor with uncertainty, alarms with debounce, trends, sensor checks."""

from __future__ import annotations

import io
from datetime import UTC, datetime, timedelta

import httpx
import numpy as np
import pytest

from sim_core.health import f_w_from_load_factor
from tests.backend.api.test_ae_api import wait_done


def capture_csv(noise_rms: float, seed: int, n: int = 32768, fs: float = 1e6) -> bytes:
    """A TiePie-layout AE record of white noise with the given RMS, V."""
    x = np.random.default_rng(seed).normal(0.0, noise_rms, n)
    out = io.StringIO()
    out.write(f"Sample frequency;{fs:.0f} Hz\nRecord length;{n}\n\nTime (s);Ch1 (V)\n")
    for i, v in enumerate(x):
        out.write(f"{i / fs:.7f};{v:.6e}\n")
    return out.getvalue().encode()


# Z of a machine of its own (the GEISS preset): the demo machine's Z has a history already.
MACHINE = "HEALTH-Z"


def upload(client: httpx.Client, content: bytes, when: str, feed: int = 10000) -> int:
    response = client.post(
        "/api/v1/uploads",
        data={
            "machine": MACHINE,
            "axis": "Z",
            "direction": "+",
            "feed_mm_min": str(feed),
            "recorded_at": when,
        },
        files={"file": (f"z_{when}.csv", content)},
    )
    assert response.status_code == 201, response.text
    uid = int(response.json()["id"])
    assert wait_done(client, uid)["status"] == "done"
    return uid


@pytest.fixture(scope="module")
def z_history(server) -> dict:
    """Three healthy Z records make the baseline; then five at ~6x (high wear)."""
    with server.client() as c:
        machine = c.post(
            "/api/v1/machines",
            json={
                "name": MACHINE,
                "description": "one Z axis on the GEISS preset (test machine)",
                "axes": [{"name": "Z", "kind": "linear", "preset": "GEISS:Z"}],
            },
        )
        assert machine.status_code == 201, machine.text
        healthy = [upload(c, capture_csv(0.004, s), f"2026-03-0{s}T08:00:00Z") for s in (1, 2, 3)]
        base = c.post(f"/api/v1/machines/{MACHINE}/axes/Z/baselines", json={"upload_ids": healthy})
        assert base.status_code == 201, base.text
        before = c.get(f"/api/v1/machines/{MACHINE}/axes/Z/health").json()
        worn = [
            upload(c, capture_csv(0.024, 10 + s), f"2026-09-0{s}T08:00:00Z")
            for s in (1, 2, 3, 4, 5)
        ]
        return {"healthy": healthy, "worn": worn, "baseline": base.json(), "before": before}


def test_baseline_mean_and_uncertainty_of_the_mean(z_history: dict) -> None:
    base = z_history["baseline"]
    assert base["n"] == 3 and base["direction"] == "+"
    assert base["feed_mm_min"] == pytest.approx(10000)
    # White noise 0-500 kHz through the 50-450 kHz band pass: sqrt(0.8) of its RMS.
    assert base["value"] == pytest.approx(0.004 * np.sqrt(0.8), rel=0.03)
    assert 0 < base["u"] < 0.01 * base["value"]  # s / sqrt(3) of three near-equal records
    assert z_history["before"]["class"] == "smooth"


def test_worn_records_are_high_wear_with_confident_exceedance(
    client: httpx.Client, z_history: dict
) -> None:
    health = client.get(f"/api/v1/machines/{MACHINE}/axes/Z/health").json()
    assert health["class"] == "high_wear"
    lf = health["load_factor"]
    assert lf["value"] == pytest.approx(6.0, rel=0.05)
    assert lf["p_exceed"]["5x"] > 0.95
    assert lf["upload_id"] == z_history["worn"][-1]


def test_load_factor_budget_and_normal_work_in_the_health_payload(
    client: httpx.Client, z_history: dict
) -> None:
    """The budget table adds up to the stated u (GUM eq. 10) and names every input; the
    one-record worn captures take their repeatability from the 3 baseline records."""
    health = client.get(f"/api/v1/machines/{MACHINE}/axes/Z/health").json()
    lf, budget = health["load_factor"], health["load_factor"]["budget"]
    rows = {r["symbol"]: r for r in budget["rows"]}
    assert {"RMS", "RMS_0", "k"} <= set(rows) and sum(s.startswith("K_") for s in rows) == 8
    total = np.sqrt(sum(r["contribution"] ** 2 for r in rows.values()))
    assert total == pytest.approx(lf["u"], rel=1e-9) and budget["u"] == pytest.approx(lf["u"])
    assert sum(r["share"] for r in rows.values()) == pytest.approx(1.0)
    assert rows["RMS"]["dof"] == 2 and "3 baseline records" in rows["RMS"]["source"]
    assert rows["RMS_0"]["dof"] == 2 and rows["RMS_0"]["value"] == z_history["baseline"]["value"]
    assert rows["k"]["sensitivity"] == 0.0 and rows["k"]["u"] == pytest.approx(0.0581)
    assert rows["K_temperature"]["contribution"] == pytest.approx(0.081 * lf["value"])
    assert rows["K_remounting"]["sensitivity"] == 0.0 and rows["K_remounting"]["dof"] is None
    assert all(r["source"] for r in rows.values())
    lo, hi = lf["interval_95"]
    assert lo < lf["value"] < hi and 1.95 < lf["coverage_factor"] < 2.2
    work = health["normal_work"]
    (reason,) = work["reasons"]  # 10000 mm/min is fine, the AE is not
    assert work["state"] == "flagged" and reason.startswith("AE ")
    assert reason.endswith("x baseline above 2x")
    assert work["counts"] == {"normal": 3, "flagged": 5, "unknown": 0}
    assert work["limits"] == {"feed_mm_min": 30000.0, "load_factor": 2.0}
    assert "8.1.4" in work["source"]
    assert z_history["before"]["normal_work"]["state"] == "normal"


def test_alarm_raised_after_debounce_explains_itself(client: httpx.Client, z_history: dict) -> None:
    alarms = [
        a
        for a in client.get("/api/v1/alarms").json()
        if a["machine"] == MACHINE and a["axis"] == "Z"
    ]
    sources = {a["source"]: a for a in alarms}
    assert {"ae_high_wear", "ae_elevated"} <= set(sources)
    alarm = sources["ae_high_wear"]
    assert alarm["severity"] == "alarm" and alarm["status"] == "active"
    refs = alarm["explanation"]["records"]
    assert len(refs) == 3  # the default rule: 3 of the last 5 records
    assert {r["upload_id"] for r in refs} <= set(z_history["worn"])
    causes = {c["key"] for c in alarm["explanation"]["likely_causes"]}
    assert causes, "an AE alarm names the failure modes AE detects"

    acked = client.post(f"/api/v1/alarms/{alarm['id']}/ack")
    assert acked.status_code == 200 and acked.json()["status"] == "acknowledged"
    cleared = client.post(f"/api/v1/alarms/{alarm['id']}/clear")
    assert cleared.json()["status"] == "cleared"
    assert client.post(f"/api/v1/alarms/{alarm['id']}/ack").status_code == 409


def test_trends_carry_baseline_and_threshold_bands(client: httpx.Client, z_history: dict) -> None:
    body = client.get(
        f"/api/v1/machines/{MACHINE}/axes/Z/trends", params={"feature": "rms", "direction": "+"}
    ).json()
    assert len(body["points"]) == 8
    assert body["points"][0]["time"] < body["points"][-1]["time"]
    b = body["baseline"]["value"]
    assert body["thresholds"] == pytest.approx({"2x": 2 * b, "3x": 3 * b, "5x": 5 * b})
    assert [p["cls"] for p in body["points"]][-5:] == ["high_wear"] * 5


def test_life_and_rul_appear_once_there_is_a_trend(client: httpx.Client, z_history: dict) -> None:
    """Two named lives. Z has AE only: no duty (fatigue life empty), and a load factor
    already past 5x: the wear forecast is overdue, its crossing before the request time."""
    before = datetime.now(UTC)
    life = client.get(f"/api/v1/machines/{MACHINE}/axes/Z/health").json()["life"]
    after = datetime.now(UTC)
    fatigue, wear = life["fatigue"], life["wear_forecast"]
    assert fatigue["status"] == "no_duty" and fatigue["consumed_fraction"] is None
    assert fatigue["C_a_N"] > 0 and fatigue["standard"] == "ISO 3408-5"
    assert fatigue["f_w_now"] == pytest.approx(1.5 + (6.0 - 5.0) / 5.0, rel=0.05)  # Table 8-3
    assert wear["status"] == "overdue" and wear["overdue"] is True
    assert wear["rul_h"] == 0.0 and wear["overdue_h"] > 0
    now = datetime.fromisoformat(wear["now"])
    assert before <= now <= after  # counted from the request, not from the last capture
    assert datetime.fromisoformat(wear["crossing_date"]) < now
    assert wear["captures"] == len(z_history["healthy"]) + len(z_history["worn"])
    assert f"AE trend of {wear['captures']} captures to the 5x class" in wear["basis"]


def test_each_demo_trace_spends_life_at_the_class_of_its_own_time(client: httpx.Client) -> None:
    """Y1's demo traces (January, before any AE; July) against its monthly AE captures:
    each duty record's f_w is that of the newest capture at or before its end."""
    for u in client.get("/api/v1/uploads", params={"machine": "GEISS", "axis": "Y1"}).json():
        wait_done(client, u["id"])
    fatigue = client.get("/api/v1/machines/GEISS/axes/Y1/health").json()["life"]["fatigue"]
    points = client.get("/api/v1/machines/GEISS/axes/Y1/trends", params={"feature": "a"})
    captures = [
        (datetime.fromisoformat(p["time"]), p["a"])
        for p in points.json()["points"]
        if p["a"] is not None and not p["spike"]
    ]
    assert fatigue["status"] == "ok" and fatigue["records"] >= 2
    assert fatigue["records_before_first_class"] >= 1  # the January trace
    for rec in fatigue["history"]:  # the newest records (other tests may add Y1 traces)
        end = datetime.fromisoformat(rec["start"]) + timedelta(seconds=rec["duration_s"])
        valid = [a for t, a in captures if t <= end]
        expected = f_w_from_load_factor(valid[-1]) if valid else 1.0
        assert rec["f_w"] == pytest.approx(expected, rel=1e-9), rec
    if fatigue["f_w_now"] > 1.0:  # the January record at 1.0 keeps the mean below the newest
        assert fatigue["f_w_m"] < fatigue["f_w_now"]
    if fatigue["records"] == len(fatigue["history"]):
        total = sum(r["consumed_fraction"] for r in fatigue["history"])
        assert fatigue["consumed_fraction"] == pytest.approx(total, rel=1e-9)
    assert (
        fatigue["consumed_band"][0] <= fatigue["consumed_fraction"] <= fatigue["consumed_band"][1]
    )


def test_bad_baseline_and_rules_are_422(client: httpx.Client, z_history: dict) -> None:
    y1 = next(u for u in client.get("/api/v1/uploads").json() if u["axis"] == "Y1")
    bad = client.post(
        f"/api/v1/machines/{MACHINE}/axes/Z/baselines", json={"upload_ids": [y1["id"]]}
    )
    assert bad.status_code == 422 and "not an upload of axis Z" in bad.json()["detail"]
    rules = client.put(
        f"/api/v1/machines/{MACHINE}/axes/Z/alarm-rules", json={"ae_high_wear": {"n": 9, "m": 5}}
    )
    assert rules.status_code == 422
    unknown = client.put(
        f"/api/v1/machines/{MACHINE}/axes/Z/alarm-rules", json={"vibes": {"limit": 2.0}}
    )
    assert unknown.status_code == 422 and "vibes" in unknown.json()["detail"]
    ok = client.put(
        f"/api/v1/machines/{MACHINE}/axes/Z/alarm-rules", json={"ae_high_wear": {"limit": 6.5}}
    )
    assert ok.status_code == 200 and ok.json()["ae_high_wear"]["limit"] == 6.5


def test_sensor_checks_raise_the_fault_probability(client: httpx.Client) -> None:
    first = client.post(
        "/api/v1/machines/GEISS/axes/C/sensor-checks", json={"amplitude_v": 1.0, "duration_s": 2e-3}
    ).json()
    weak = client.post(
        "/api/v1/machines/GEISS/axes/C/sensor-checks",
        json={"amplitude_v": 0.45, "duration_s": 1.1e-3},
    ).json()
    assert weak["p_faulty"] > first["p_faulty"]
    assert weak["checks"] == 2


def test_failure_mode_table(client: httpx.Client) -> None:
    modes = client.get("/api/v1/failure-modes").json()
    assert len(modes) >= 8
    assert all(m["detection"] or m["key"] for m in modes)
