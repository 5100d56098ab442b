import httpx
import pytest


def test_demo_machine_has_the_six_geiss_axes(client: httpx.Client) -> None:
    machines = client.get("/api/v1/machines").json()
    # other tests add machines of their own (machines are data since issue 13)
    (geiss,) = [m for m in machines if m["name"] == "GEISS"]
    assert geiss["is_demo"] is True
    assert [a["name"] for a in geiss["axes"]] == ["X", "Y1", "Y2", "Z", "B", "C"]


@pytest.mark.parametrize(
    ("axis", "kind", "travel_max", "unit"),
    [
        ("X", "linear", 2450.0, "mm"),
        ("Y1", "linear", 1502.0, "mm"),
        ("Y2", "linear", 1502.0, "mm"),
        ("Z", "linear", 700.0, "mm"),
        ("B", "rotary", 100.0, "deg"),
        ("C", "rotary", 360.0, "deg"),
    ],
)
def test_axis_travel_matches_the_thesis(
    client: httpx.Client, axis: str, kind: str, travel_max: float, unit: str
) -> None:
    """Travel from thesis sec. 4.3 (X 2450, Y 1502, Z 700 mm); B/C ranges are our choice."""
    geiss = client.get("/api/v1/machines/GEISS").json()
    found = {a["name"]: a for a in geiss["axes"]}[axis]
    assert found["kind"] == kind
    assert found["travel_unit"] == unit
    assert found["travel_max"] == pytest.approx(travel_max, abs=1e-6)


def test_gantry_slave_names_its_master(client: httpx.Client) -> None:
    axes = {a["name"]: a for a in client.get("/api/v1/machines/GEISS").json()["axes"]}
    assert axes["Y1"]["role"] == "gantry master"
    assert axes["Y2"]["role"] == "gantry slave"
    assert axes["Y2"]["master_axis"] == "Y1"


def test_unknown_machine_is_404_naming_it(client: httpx.Client) -> None:
    response = client.get("/api/v1/machines/NOPE")
    assert response.status_code == 404
    assert "NOPE" in response.json()["detail"]
