"""The public AE API: importable without the web stack, documented, JSON-ready."""

import inspect
import json
import subprocess
import sys

import numpy as np

from sim_core import ae


def test_sim_core_ae_imports_without_the_web_stack() -> None:
    web = "('fastapi', 'sqlalchemy', 'pydantic', 'starlette')"
    code = f"import sys, sim_core.ae; bad = [m for m in {web} if m in sys.modules]; assert not bad"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_every_public_function_documents_its_parameters() -> None:
    undocumented = []
    for name in ae.__all__:
        obj = getattr(ae, name)
        if not inspect.isfunction(obj):
            continue
        doc = inspect.getdoc(obj) or ""
        assert doc, f"{name} has no docstring"
        params = [p for p in inspect.signature(obj).parameters if p not in ("x", "kwargs")]
        # one-line docstrings of one-argument features name their input in the formula
        missing = [p for p in params if p not in doc]
        if missing:
            undocumented.append((name, missing))
    assert not undocumented


def test_features_to_json() -> None:
    x = np.random.default_rng(0).standard_normal(20_000) * 1e-3
    x[5000:5050] += 0.05
    f = ae.compute_features(x, 1e6, threshold=0.01)
    d = json.loads(json.dumps(f.to_dict(arrays=True)))
    assert d["energy"] > 0 and d["energy_eu"] == d["energy"] / 1e-14
    assert len(d["bands"]) == 10 and d["bands"][1] == {
        "low_hz": 50e3,
        "high_hz": 100e3,
        "energy": f.band_energies[1],
    }
    assert d["hits"] and {"arrival_s", "amplitude_db", "counts"} <= d["hits"][0].keys()
    assert len(d["envelope"]) == x.size and len(d["rms_windows"]) == 2
    assert set(f.scalars()) <= set(ae.UNITS) | {"n_samples"}
