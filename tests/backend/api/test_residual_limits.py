"""Residual limits in the comparison answer: the ``residual`` alarm rule's factor x the
reference calibration's residual rms, read independently from the parameter sets."""

from __future__ import annotations

import time

import httpx
import pytest

from backend.services.alarm_rules import DEFAULT_RULES


def _reference_noise(client: httpx.Client, signal: str) -> tuple[int, float]:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        jobs = client.get("/api/v1/jobs", params={"limit": 200}).json()
        if not any(j["status"] in ("queued", "processing") for j in jobs):
            break
        time.sleep(0.5)
    sets = client.get("/api/v1/axes/GEISS/Y1/parameters").json()["sets"]
    ref = max((s for s in sets if s["is_reference"]), key=lambda s: (s["created_at"], s["id"]))
    return ref["id"], ref["fit"]["residual_rms"][signal]


def test_comparison_carries_the_residual_rms_limit(client: httpx.Client) -> None:
    rule = DEFAULT_RULES["residual"]
    ref_id, noise = _reference_noise(client, rule["signal"])
    for body in (
        client.get("/api/v1/uploads/1/comparison").json(),
        client.post("/api/v1/uploads/1/compare", json={}).json(),
    ):
        limits = body["limits"]
        assert limits["reference_set_id"] == ref_id and limits["why"] is None
        assert list(limits["signals"]) == [rule["signal"]]
        lim = limits["signals"][rule["signal"]]
        assert lim["rms_limit"] == pytest.approx(rule["factor"] * noise, rel=1e-12)
        assert lim["unit"] == body["metrics"]["units"][rule["signal"]] == "A"
