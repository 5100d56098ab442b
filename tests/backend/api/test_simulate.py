"""``axiswatch simulate`` and ``POST /api/v1/simulate``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.conftest import REPO


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", "simulate", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )


def test_cli_writes_signals_with_units_and_kv_sets_the_following_error(tmp_path: Path) -> None:
    out = tmp_path / "ramp.csv"
    result = cli(
        "--axis",
        "X",
        "--profile",
        "ramp",
        "--to-mm",
        "300",
        "--feed-mm-min",
        "6000",
        "--set",
        "kv=20",
        "--set",
        "speed_feedforward=0",
        "--out",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert {"t_s", "x_ref_mm", "x_mm", "following_error_um", "i_q_A"} <= set(header)
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    col = {name: data[:, i] for i, name in enumerate(header)}
    t = col["t_s"]
    cruise = (t > 1.5) & (t < 2.5)  # 6000 mm/min = 0.1 m/s: at constant feed by 1.5 s
    # P position loop, no feedforward: steady following error v / kv = 0.1 / 20 = 5 mm.
    assert np.median(col["following_error_um"][cruise]) == pytest.approx(5000, rel=0.02)


def test_cli_csv_columns_are_aligned_in_time(tmp_path: Path) -> None:
    # issue 15: x_ref and e were one position cycle (1 ms) behind t and x: at 10 m/min
    # x_ref - x read 6500 um against a following error of 6666.7 um
    out = tmp_path / "y1.csv"
    result = cli(
        "--axis", "Y1", "--profile", "ramp", "--to-mm", "300", "--feed-mm-min", "10000",
        "--duration-s", "1.2", "--out", str(out),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    header = out.read_text().splitlines()[0].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    col = {name: data[:, i] for i, name in enumerate(header)}
    t, x_ref, x = col["t_s"], col["x_ref_mm"], col["x_mm"]
    cruise = (t > 0.6) & (t < 1.2)  # 10 m/min from t = 0.01 s to 1.21 s, settled by 0.6 s
    # the setpoint's own speed, from its column (mm/s), and Kv of the Y1 preset: 25 1/s
    v = np.median(np.diff(x_ref[cruise]) / np.diff(t[cruise]))
    assert v == pytest.approx(10000.0 / 60.0, rel=1e-6)
    gap_um = (x_ref - x)[cruise] * 1e3
    e_um = col["following_error_um"][cruise]
    np.testing.assert_allclose(gap_um, e_um, rtol=0, atol=0.01)  # 10 nm scale, CSV digits
    np.testing.assert_allclose(gap_um, v / 25.0 * 1e3, rtol=1e-3)  # v / Kv = 6666.7 um


def test_cli_rejects_an_unknown_parameter_naming_it(tmp_path: Path) -> None:
    result = cli(
        "--axis", "X", "--profile", "step", "--set", "flux=3", "--out", str(tmp_path / "x.csv")
    )
    assert result.returncode == 2
    assert "flux" in result.stderr and "valid names" in result.stderr


def test_cli_refuses_degrees_on_a_linear_axis(tmp_path: Path) -> None:
    result = cli(
        "--axis", "X", "--profile", "step", "--to-deg", "10", "--out", str(tmp_path / "x.csv")
    )
    assert result.returncode == 2
    assert "--to-mm" in result.stderr


def test_api_simulates_the_coupled_gantry(client: httpx.Client) -> None:
    response = client.post(
        "/api/v1/simulate",
        json={"axis": "Y", "profile": "step", "to_mm": 5, "duration_s": 0.5, "max_points": 200},
    )
    assert response.status_code == 200, response.text
    columns = response.json()["columns"]
    assert {"t_s", "Y1_x_mm", "Y2_x_mm", "skew_um"} <= set(columns)
    assert len(columns["t_s"]) <= 200
    assert columns["Y1_x_mm"][-1] == pytest.approx(columns["Y1_x_ref_mm"][-1], abs=0.05)


def test_api_errors_name_the_problem(client: httpx.Client) -> None:
    bad = client.post(
        "/api/v1/simulate", json={"axis": "X", "profile": "step", "overrides": {"nope": 1}}
    )
    assert bad.status_code == 422
    assert "nope" in bad.json()["detail"]
    both = client.post(
        "/api/v1/simulate", json={"axis": "X", "profile": "step", "to_mm": 1, "target": 0.001}
    )
    assert both.status_code == 422
    assert "one of" in both.json()["detail"]
    axis = client.post("/api/v1/simulate", json={"axis": "W", "profile": "step"})
    assert axis.status_code == 422 and axis.json()["field"] == "axis"
