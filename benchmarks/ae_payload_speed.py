"""Serialising an AE capture's features payload: the pydantic payload against plain dicts.

One capture of ``--records`` records (default 2000; 20 distinct 131072-sample 1 MHz records
with bursts, repeated) goes through what the ``ae_features`` job and ``GET .../features``
do with it, two ways in the same process, interleaved so machine load hits them alike:

- ``dict_baseline``: the dict serialiser the backend had before the payload models
  (``float(hits.x[i])`` per hit, stored dicts, served as ``dict[str, Any]``);
- ``model``: what the job does now: :func:`backend.services.ae_record_features.
  feature_fields` per record (pickled, as from the child process), one validation of the
  capture into :class:`backend.payloads.ae.AEFeaturesPayload`, stored as its
  ``model_dump(mode="json")``.

Stages, each the median of ``--repeats`` runs for the whole capture (ms):
``build`` (features -> records, incl. the pickle a child process sends each one through;
for ``model`` also the validation), ``store`` (-> the JSON text SQLAlchemy writes),
``serve`` (the JSON read back -> the response bytes: ``dict`` as FastAPI served the
``dict[str, Any]`` before, ``model`` validated into the response model and dumped, as
``GET .../features`` does now).
Last line: ``RESULT build_ms_dict=.. build_ms_model=.. store_ms_dict=.. ...``.

Run: ``.venv/bin/python benchmarks/ae_payload_speed.py [--records 2000] [--repeats 5]``
"""

from __future__ import annotations

import argparse
import json
import pickle
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import TypeAdapter

from backend.payloads.ae import AEFeaturesPayload
from backend.services.ae_record_features import feature_fields, num
from sim_core import ae

FS = 1e6  # 1 MHz, the thesis's AE sample rate (sec. 7.3.1.1)
N = 131072  # samples per record, as benchmarks/ae_speed.py


def burst_record(seed: int) -> np.ndarray:
    """Gaussian noise with 12 decaying 150 kHz bursts: a record with hits to serialise."""
    rng = np.random.default_rng(seed)
    x = 1e-3 * rng.standard_normal(N)
    t = np.arange(2000) / FS
    burst = 0.05 * np.exp(-t / 2e-4) * np.sin(2 * np.pi * 150e3 * t)
    for start in rng.integers(0, N - 2000, 12):
        x[start : start + 2000] += burst
    return x


def dict_baseline(f: ae.AEFeatures) -> dict[str, Any]:
    """The backend's feature payload before the pydantic models (kept here as the baseline)."""
    scalars = {k: num(v) for k, v in f.scalars().items() if k != "band_hz"}
    edges = f.band_edges_hz
    hits = f.hits
    return {
        **scalars,
        "band_hz": [num(b) for b in f.band_hz],
        "rms_windows": [num(v) for v in f.rms_windows],
        "bands": [
            {"f_lo_hz": float(lo), "f_hi_hz": float(hi), "energy": float(e)}
            for lo, hi, e in zip(edges[:-1], edges[1:], f.band_energies, strict=True)
        ],
        "hits": [
            {
                "arrival_s": float(hits.arrival_s[i]),
                "amplitude_v": float(hits.amplitude_v[i]),
                "amplitude_db": float(hits.amplitude_db[i]),
                "rise_time_s": float(hits.rise_time_s[i]),
                "duration_s": float(hits.duration_s[i]),
                "counts": int(hits.counts[i]),
                "counts_to_peak": int(hits.counts_to_peak[i]),
                "energy": float(hits.energy[i]),
                "energy_eu": float(hits.energy[i] / ae.EU_V2S),
                "signal_strength": float(hits.signal_strength[i]),
            }
            for i in range(hits.start.size)
        ],
    }


ROW = {"channel": "1", "time": None, "time_s": 0.0, "pretrigger": 0}
UNITS = {"rms": "V"}


def build_dict(features: list[ae.AEFeatures]) -> dict[str, Any]:
    records = [
        {"index": k, **ROW, **pickle.loads(pickle.dumps(dict_baseline(f))), "time_s": 0.1 * k}
        for k, f in enumerate(features)
    ]
    return {"units": UNITS, "records": records}


def build_model(features: list[ae.AEFeatures]) -> AEFeaturesPayload:
    """What the ``ae_features`` job does: fields per record (sent pickled from the child),
    then one validation of the whole capture into the payload model."""
    records = [
        {"index": k, **ROW, **pickle.loads(pickle.dumps(feature_fields(f))), "time_s": 0.1 * k}
        for k, f in enumerate(features)
    ]
    return AEFeaturesPayload.model_validate({"units": UNITS, "records": records})


ANY = TypeAdapter(dict[str, Any])
MODEL = TypeAdapter(AEFeaturesPayload)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--records", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    distinct = [  # a fixed 10 mV threshold: the bursts' hits, not the noise
        ae.compute_features(burst_record(s), FS, threshold=0.01, envelope_step=1) for s in range(20)
    ]
    features = [distinct[k % len(distinct)] for k in range(args.records)]
    hits = sum(f.hits.start.size for f in features)
    print(f"{args.records} records, {hits} hits ({hits / args.records:.1f} per record)")

    built_d, built_m = build_dict(features), build_model(features)
    stored = json.dumps(built_m.model_dump(mode="json"))
    stages: dict[str, dict[str, Callable[[], Any]]] = {
        "build": {"dict": lambda: build_dict(features), "model": lambda: build_model(features)},
        "store": {
            "dict": lambda: json.dumps(built_d),
            "model": lambda: json.dumps(built_m.model_dump(mode="json")),
        },
        "serve": {
            "dict": lambda: ANY.dump_json(ANY.validate_python(json.loads(stored))),
            "model": lambda: MODEL.dump_json(MODEL.validate_python(json.loads(stored))),
        },
    }
    figures: dict[str, float] = {}
    for stage, ways in stages.items():
        times: dict[str, list[float]] = {name: [] for name in ways}
        for _ in range(args.repeats):  # the two ways alternate: load changes hit both
            for name, fn in ways.items():
                t0 = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - t0)
        for name, ts in times.items():
            figures[f"{stage}_ms_{name}"] = 1e3 * statistics.median(ts)
        print(
            f"{stage:6s} dict {figures[f'{stage}_ms_dict']:8.1f} ms   "
            f"model {figures[f'{stage}_ms_model']:8.1f} ms"
        )
    same = json.loads(json.dumps(build_dict(features))) == json.loads(
        json.dumps(build_model(features).model_dump(mode="json"))
    )
    print(f"stored JSON identical: {same}")
    print("RESULT " + " ".join(f"{k}={v:.1f}" for k, v in figures.items()) + f" same_json={same}")


if __name__ == "__main__":
    main()
