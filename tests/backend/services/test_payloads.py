"""The stored payload models (backend.payloads): one serialiser per result, nothing lost.

The AE features payload is checked against sim_core's own serialisation of the same record
(``AEFeatures.to_dict``, ``Hits.as_rows``): the same numbers under the API's names.
"""

from __future__ import annotations

import numpy as np
import pytest

from backend.payloads.ae import AEFeaturesPayload, AEHit, AERecord, AERecordFeatures
from backend.payloads.comparison import ComparisonDone
from backend.payloads.health import HealthPayload
from backend.services import comparison, health
from backend.services.ae_record_features import feature_fields, feature_payload
from sim_core import ae

FS = 1e6  # 1 MHz (thesis sec. 7.3.1.1)


@pytest.fixture(scope="module")
def features() -> ae.AEFeatures:
    """A 32768-sample record of noise with four 150 kHz bursts: a record with hits."""
    rng = np.random.default_rng(7)
    x = 1e-3 * rng.standard_normal(32768)
    t = np.arange(2000) / FS
    burst = 0.05 * np.exp(-t / 2e-4) * np.sin(2 * np.pi * 150e3 * t)
    for start in (1000, 9000, 17000, 25000):
        x[start : start + 2000] += burst
    return ae.compute_features(x, FS, threshold=0.01)


def test_the_model_holds_every_feature_sim_core_computes(features: ae.AEFeatures) -> None:
    """A scalar sim_core adds must be added to the model too (model_validate would drop it)."""
    assert set(AERecordFeatures.model_fields) == set(features.scalars()) | {
        "rms_windows",
        "bands",
        "hits",
    }
    assert set(AERecord.model_fields) - set(AERecordFeatures.model_fields) == {
        "index",
        "channel",
        "time",
        "time_s",
        "pretrigger",
    }


def test_feature_payload_is_sim_cores_numbers_under_the_api_names(
    features: ae.AEFeatures,
) -> None:
    model = feature_payload(features)
    assert len(model.hits) == features.hits.start.size >= 4
    dumped = model.model_dump(mode="json")
    assert dumped == feature_fields(features)  # validation changes nothing
    reference = features.to_dict()
    assert [(b["f_lo_hz"], b["f_hi_hz"], b["energy"]) for b in dumped["bands"]] == [
        (b["low_hz"], b["high_hz"], b["energy"]) for b in reference["bands"]
    ]
    names = set(AEHit.__annotations__)
    assert dumped["hits"] == [{k: v for k, v in h.items() if k in names} for h in reference["hits"]]
    assert dumped["rms"] == features.rms and dumped["n_samples"] == features.n_samples
    assert dumped["rms_windows"] == features.rms_windows.tolist()


def test_non_finite_features_are_null() -> None:
    """An all-zero record: ASL is -inf and kurtosis NaN, stored as null (JSON has no inf)."""
    f = ae.compute_features(np.zeros(4096), FS, threshold=0.01)
    fields = feature_fields(f)
    assert fields["asl"] is None and fields["hits"] == []
    payload = AEFeaturesPayload.model_validate(
        {
            "units": {"rms": "V"},
            "records": [
                {"index": 0, "channel": "1", "time": None, "time_s": 0.0, "pretrigger": 0} | fields
            ],
        }
    )
    assert payload.records[0].asl is None


def test_a_comparison_without_a_partner_stores_no_skew_keys() -> None:
    payload = ComparisonDone.model_validate(
        {
            "status": "done",
            "axis": "X",
            "model": "reduced",
            "parameter_set_id": None,
            "duration_s": 1.0,
            "kind": "linear",
            "signals": ["e"],
            "units": {"e": "m"},
            "position_signal": None,
            "e_derived": True,
            "n_samples": 10,
            "metrics": {"e": {"rms": 1e-6, "explained": None}},
            "moves_measured": {"moves": []},
            "moves_model": {"moves": []},
        }
    )
    kept = comparison.stored(payload)
    assert "skew_partner" not in kept and "overrides" not in kept and "warnings" not in kept
    payload.skew_partner = "Y2"
    assert comparison.stored(payload)["skew_partner"] == "Y2"
    assert comparison.stored(comparison.no_reference_payload("M", "X", 3, []))["action"][
        "body"
    ] == {"upload_id": 3, "reference": True}


def test_a_record_without_a_baseline_stores_no_load_factor() -> None:
    bare = {
        "index": 0,
        "time": "2026-03-01T08:00:00+00:00",
        "rms": 1e-3,
        "spike": False,
        "normal_work": {"state": "unknown", "reasons": ["no baseline"]},
    }
    payload = HealthPayload.model_validate(
        {
            "baseline_id": None,
            "direction": "+",
            "feed_mm_min": None,
            "budget_inputs": None,
            "records": [bare],
        }
    )
    record = health.stored(payload)["records"][0]
    assert "a" not in record and "cls" not in record  # readers test "a" in record
    assert record["normal_work"]["state"] == "unknown"
