"""Machines and axes as data through the API (issue 13), on a server of its own (these
tests add machines, which the shared demo server's tests must not see), and migration 0007
on a database stored at revision 0006 (SQLite and PostgreSQL)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import create_engine, text

from backend import migrations
from backend.db import Database
from tests.conftest import DATA, Server, postgres_database, start_server

MACHINE_DATA = DATA / "sinumerik-machine-data" / "AX1_AX7.txt"
KV_SI_PER_SIEMENS = 1000.0 / 60.0  # 1 (m/min)/mm in 1/s

NEW_MACHINE: dict[str, Any] = {
    "name": "DMU-T1",
    "description": "test machine",
    "control": "SINUMERIK 840D sl",
    "axes": [
        {
            "name": "AX1",
            "kind": "linear",
            "drive": "ballscrew",
            "travel_min": -5.0,
            "travel_max": 855.0,
            "parameters": {"m_L": 350.0, "lead": 0.01},
            "role": "carriage",
            "description": "1FK7 on a 32x10 screw",
        },
        {"name": "X1", "drive": "belt-ballscrew", "role": "gantry slave", "master_axis": "AX1"},
        {"name": "C", "drive": "rotary-direct", "travel_min": 0.0, "travel_max": 360.0},
    ],
}


@pytest.fixture(scope="module")
def srv(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    server = start_server(
        tmp_path_factory.mktemp("machines") / "data",
        env={"AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000"},
    )
    yield server
    server.stop()


@pytest.fixture(scope="module")
def eng(srv: Server) -> Iterator[httpx.Client]:
    with srv.client("engineer") as c:
        yield c


@pytest.fixture(scope="module")
def created(eng: httpx.Client) -> dict[str, Any]:
    response = eng.post("/api/v1/machines", json=NEW_MACHINE)
    assert response.status_code == 201, response.text
    return dict(response.json())


def _axes(machine: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {a["name"]: a for a in machine["axes"]}


def test_create_answers_what_get_returns(eng: httpx.Client, created: dict[str, Any]) -> None:
    assert eng.get("/api/v1/machines/DMU-T1").json() == created
    axes = _axes(created)
    assert list(axes) == ["AX1", "X1", "C"]
    ax1 = axes["AX1"]
    assert (ax1["kind"], ax1["drive"], ax1["description"]) == (
        "linear",
        "ballscrew",
        "1FK7 on a 32x10 screw",
    )
    # the same numbers and units as sent
    assert (ax1["travel_min"], ax1["travel_max"], ax1["travel_unit"]) == (-5.0, 855.0, "mm")
    assert ax1["travel_source"] == "given"
    assert ax1["parameters"] == {"m_L": 350.0, "lead": 0.01}
    assert ax1["parameter_sources"] == {"m_L": "user", "lead": "user"}
    assert ax1["has_reference"] is False and ax1["machine_data"] is None
    # kind from the template; unknown travel stays unknown
    assert (axes["X1"]["kind"], axes["X1"]["travel_min"], axes["X1"]["travel_source"]) == (
        "linear",
        None,
        "unknown",
    )
    assert axes["X1"]["master_axis"] == "AX1"
    assert (axes["C"]["kind"], axes["C"]["travel_max"], axes["C"]["travel_unit"]) == (
        "rotary",
        360.0,
        "deg",
    )
    names = [m["name"] for m in eng.get("/api/v1/machines").json()]
    assert names == sorted(names) and {"GEISS", "DMU-T1"} <= set(names)


def test_travel_is_stored_in_si(srv: Server, created: dict[str, Any]) -> None:
    engine = create_engine(f"sqlite:///{srv.db_path}")
    with engine.connect() as conn:
        rows = dict(
            conn.execute(
                text(
                    "SELECT a.name, a.travel_max FROM axes a JOIN machines m ON m.id = "
                    "a.machine_id WHERE m.name = 'DMU-T1'"
                )
            ).all()
        )
    engine.dispose()
    assert rows["AX1"] == pytest.approx(0.855)
    assert rows["C"] == pytest.approx(2.0 * math.pi)


def test_a_second_machine_of_the_same_name_is_409(
    eng: httpx.Client, created: dict[str, Any]
) -> None:
    response = eng.post("/api/v1/machines", json={"name": "DMU-T1", "axes": []})
    assert response.status_code == 409
    assert response.json()["field"] == "name"
    assert "exists" in response.json()["detail"]


def _axis(**changes: Any) -> dict[str, Any]:
    return {"name": "Z9", "drive": "ballscrew", **changes}


@pytest.mark.parametrize(
    ("axis", "field", "words"),
    [
        (_axis(drive="screwdriver"), "axes[1].drive", ["screwdriver", "ballscrew"]),
        (_axis(kind="rotary"), "axes[1].drive", ["rotary", "rotary-direct"]),
        (_axis(parameters={"warp": 1.0}), "axes[1].parameters.warp", ["warp", "valid names"]),
        (_axis(travel_min=10.0, travel_max=10.0), "axes[1].travel_max", ["below"]),
        (_axis(travel_min=10.0), "axes[1].travel_max", ["together"]),
        (_axis(name="9Z"), "axes[1].name", ["9Z", "letter"]),
        (_axis(name="Z" * 17), "axes[1].name", ["1-16"]),
        (_axis(kind="helical", drive=None), "axes[1].kind", ["helical"]),
        (_axis(master_axis="Q"), "axes[1].master_axis", ["Q", "not an axis"]),
        (_axis(parameters={"m_L": -5.0}), "axes[1].parameters", ["invalid", "m_L"]),
    ],
)
def test_invalid_axes_are_422_naming_the_field(
    eng: httpx.Client, axis: dict[str, Any], field: str, words: list[str]
) -> None:
    body = {"name": "BAD-1", "axes": [{"name": "A1", "drive": "ballscrew"}, axis]}
    response = eng.post("/api/v1/machines", json=body)
    assert response.status_code == 422, response.text
    # a value the model refuses: the one it names, or (derived values) the parameters
    assert response.json()["field"] in (field, f"{field}.m_L")
    for word in words:
        assert word in response.json()["detail"]
    # nothing half-stored
    assert eng.get("/api/v1/machines/BAD-1").status_code == 404


def test_viewers_may_read_but_not_create(srv: Server, created: dict[str, Any]) -> None:
    with srv.client("viewer") as viewer:
        assert viewer.get("/api/v1/machines/DMU-T1").status_code == 200
        assert viewer.get("/api/v1/drive-templates").status_code == 200
        assert viewer.post("/api/v1/machines", json={"name": "V1"}).status_code == 403
        assert viewer.post("/api/v1/machines/DMU-T1/axes", json={"name": "V1"}).status_code == 403
        assert viewer.delete("/api/v1/machines/DMU-T1/axes/C").status_code == 403


def test_drive_templates_list_the_five_with_sourced_parameters(eng: httpx.Client) -> None:
    found = {t["name"]: t for t in eng.get("/api/v1/drive-templates").json()}
    assert set(found) == {
        "ballscrew",
        "belt-ballscrew",
        "linear-motor",
        "rotary-direct",
        "rotary-geared",
    }
    assert found["rotary-direct"]["kind"] == "rotary"
    for t in found.values():
        assert t["title"] and t["parameters"]
        for p in t["parameters"]:
            assert p["unit"] and p["source"] and p["meaning"], p
            assert math.isfinite(p["default"])
    kv = {p["name"]: p for p in found["ballscrew"]["parameters"]}["kv"]
    assert kv["unit"] == "1/s" and kv["default"] == pytest.approx(1.5 * KV_SI_PER_SIEMENS)


def test_add_patch_and_delete_an_axis(eng: httpx.Client, created: dict[str, Any]) -> None:
    added = eng.post(
        "/api/v1/machines/DMU-T1/axes",
        json={"name": "Y2", "drive": "linear-motor", "travel_min": 0, "travel_max": 500},
    )
    assert added.status_code == 201, added.text
    assert added.json()["drive"] == "linear-motor"
    assert eng.post("/api/v1/machines/DMU-T1/axes", json={"name": "Y2"}).status_code == 409

    patched = eng.patch(
        "/api/v1/machines/DMU-T1/axes/Y2",
        json={"parameters": {"F_c": 80.0, "m_L": 120.0}, "role": "table"},
    )
    assert patched.status_code == 200, patched.text
    assert patched.json()["parameters"] == {"F_c": 80.0, "m_L": 120.0}
    assert patched.json()["role"] == "table"
    # merged; null removes one; the travel is untouched by a patch without it
    patched = eng.patch("/api/v1/machines/DMU-T1/axes/Y2", json={"parameters": {"F_c": None}})
    assert patched.json()["parameters"] == {"m_L": 120.0}
    assert patched.json()["parameter_sources"] == {"m_L": "user"}
    assert patched.json()["travel_max"] == 500.0
    refused = eng.patch("/api/v1/machines/DMU-T1/axes/Y2", json={"travel_max": -1.0})
    assert refused.status_code == 422 and refused.json()["field"] == "travel_max"
    refused = eng.patch("/api/v1/machines/DMU-T1/axes/Y2", json={"kind": "rotary"})
    assert refused.status_code == 422 and refused.json()["field"] == "drive"
    refused = eng.patch("/api/v1/machines/DMU-T1/axes/Y2", json={"name": "Y3"})
    assert refused.status_code == 422 and refused.json()["field"] == "name"
    machine = eng.get("/api/v1/machines/DMU-T1").json()
    assert _axes(machine)["Y2"] == patched.json()  # refused patches changed nothing

    assert eng.delete("/api/v1/machines/DMU-T1/axes/Y2").status_code == 204
    assert eng.delete("/api/v1/machines/DMU-T1/axes/Y2").status_code == 404
    assert "Y2" not in _axes(eng.get("/api/v1/machines/DMU-T1").json())


def test_axes_with_uploads_or_followers_and_demo_axes_are_not_deleted(
    eng: httpx.Client, created: dict[str, Any]
) -> None:
    demo = eng.delete("/api/v1/machines/GEISS/axes/X")
    assert demo.status_code == 409 and "demo machine" in demo.json()["detail"]
    master = eng.delete("/api/v1/machines/DMU-T1/axes/AX1")
    assert master.status_code == 409 and "X1" in master.json()["detail"]
    csv = b"t,x,x_act\n" + b"".join(
        b"%g,%g,%g\n" % (i * 1e-3, i * 1e-3, i * 1e-3 - 1e-4) for i in range(200)
    )
    upload = eng.post(
        "/api/v1/uploads",
        files={"file": ("c.csv", csv, "text/csv")},
        data={
            "machine": "DMU-T1",
            "axis": "C",
            "units": "t=s",
            "columns": "position_setpoint=x:deg,position_actual=x_act:deg",
        },
    )
    assert upload.status_code == 201, upload.text
    refused = eng.delete("/api/v1/machines/DMU-T1/axes/C")
    assert refused.status_code == 409
    assert (
        "1 upload(s)" in refused.json()["detail"]
        and "delete them first" in refused.json()["detail"]
    )


def test_machine_data_sets_kv_feedforward_and_lead_with_their_sources(
    eng: httpx.Client, created: dict[str, Any]
) -> None:
    body = MACHINE_DATA.read_bytes()
    url = "/api/v1/machines/DMU-T1/axes/X1/machine-data"
    headers = {"Content-Type": "application/octet-stream"}
    ambiguous = eng.post(url, content=body, headers=headers)
    assert ambiguous.status_code == 422
    assert ambiguous.json()["field"] == "md_axis"
    assert "AX1" in ambiguous.json()["detail"] and "AX7" in ambiguous.json()["detail"]
    conflict = eng.post(url, params={"md_axis": "AX7"}, content=body, headers=headers)
    assert conflict.status_code == 422
    assert "rotary" in conflict.json()["detail"] and "linear" in conflict.json()["detail"]

    # a value typed by the user is kept
    eng.patch("/api/v1/machines/DMU-T1/axes/X1", json={"parameters": {"lead": 0.02}})
    response = eng.post(
        url, params={"md_axis": "AX1", "filename": "AX1_AX7.txt"}, content=body, headers=headers
    )
    assert response.status_code == 200, response.text
    axis = response.json()
    assert axis["parameters"]["kv"] == pytest.approx(2.0 * KV_SI_PER_SIEMENS)
    assert axis["parameter_sources"]["kv"].startswith("MD32200 POSCTRL_GAIN[0] = 2")
    assert axis["parameters"]["speed_feedforward"] == 1.0
    assert "MD32620 FFW_MODE = 3" in axis["parameter_sources"]["speed_feedforward"]
    assert axis["kept"] == ["lead"]
    assert axis["parameters"]["lead"] == 0.02 and axis["parameter_sources"]["lead"] == "user"
    # the axis had no travel: the software limits are its travel now
    assert (axis["travel_min"], axis["travel_max"], axis["travel_source"]) == (
        -5.0,
        855.0,
        "machine data",
    )
    assert axis["machine_data"]["filename"] == "AX1_AX7.txt"
    assert axis["machine_data"]["axis"] == "AX1"
    assert axis["machine_data"]["n_unused"] > 0
    stored = _axes(eng.get("/api/v1/machines/DMU-T1").json())["X1"]
    assert {k: stored[k] for k in ("parameters", "parameter_sources", "travel_source")} == {
        k: axis[k] for k in ("parameters", "parameter_sources", "travel_source")
    }

    # the lead from the file on an axis where nobody typed one; its travel was given: kept
    response = eng.post(
        "/api/v1/machines/DMU-T1/axes/AX1/machine-data",
        params={"md_axis": "ax1"},
        content=body,
        headers={"Content-Type": "text/plain"},
    )
    assert response.status_code == 200, response.text
    ax1 = response.json()
    assert ax1["kept"] == ["lead", "m_L"] or ax1["kept"] == ["lead"]
    assert ax1["travel_source"] == "given" and ax1["travel"] == "kept: given"


def test_machine_data_that_is_not_machine_data_or_too_big_is_refused(
    eng: httpx.Client, created: dict[str, Any]
) -> None:
    url = "/api/v1/machines/DMU-T1/axes/C/machine-data"
    junk = eng.post(url, content=b"hello", headers={"Content-Type": "text/plain"})
    assert junk.status_code == 415 and junk.json()["field"] == "file"
    big = eng.post(url, content=b";" * (1024 * 1024 + 1), headers={"Content-Type": "text/plain"})
    assert big.status_code == 413
    wrong_type = eng.post(url, json={"a": 1})
    assert wrong_type.status_code == 415


def test_has_reference_follows_the_reference_parameter_sets(
    srv: Server, eng: httpx.Client, created: dict[str, Any]
) -> None:
    db = Database(f"sqlite:///{srv.db_path}", checkpoints=False)
    try:
        with db.write() as session:
            session.execute(
                text(
                    "INSERT INTO parameter_sets (axis_id, name, source, is_reference, "
                    "model_version, \"values\", ci, fit, created_at) SELECT a.id, 'ref', "
                    "'user', 1, '', '{}', '{}', '{}', '2026-01-01 00:00:00' FROM axes a JOIN "
                    "machines m ON m.id = a.machine_id WHERE m.name = 'DMU-T1' AND a.name = 'C'"
                )
            )
    finally:
        db.dispose()
    axes = _axes(eng.get("/api/v1/machines/DMU-T1").json())
    assert axes["C"]["has_reference"] is True
    assert axes["AX1"]["has_reference"] is False


def test_the_demo_axes_point_at_their_presets(eng: httpx.Client) -> None:
    axes = _axes(eng.get("/api/v1/machines/GEISS").json())
    assert {n: (a["preset"], a["drive"]) for n, a in axes.items()} == {
        "X": ("GEISS:X", "belt-ballscrew"),
        "Y1": ("GEISS:Y1", "belt-ballscrew"),
        "Y2": ("GEISS:Y2", "belt-ballscrew"),
        "Z": ("GEISS:Z", "belt-ballscrew"),
        "B": ("GEISS:B", "rotary-geared"),
        "C": ("GEISS:C", "rotary-geared"),
    }
    assert all(a["travel_source"] == "given" for a in axes.values())
    assert "1FK7083" in axes["X"]["description"]


# ---- migration 0007 on a database stored at revision 0006 ------------------------------


def _fill_0006(url: str) -> None:
    """A 0006 database: the GEISS and another machine, an upload and a parameter set that
    reference an axis (a rebuilt axes table would cascade or refuse)."""
    db = Database(url)
    migrations.upgrade(db.engine, "0006")
    now = "2026-01-01 00:00:00+00:00"
    with db.write() as session:
        run = session.execute
        run(
            text(
                "INSERT INTO machines (id, name, description, control, is_demo, created_at) "
                "VALUES (1, 'GEISS', '', '', true, :t), (2, 'OTHER', '', '', false, :t)"
            ),
            {"t": now},
        )
        for i, (name, kind) in enumerate(
            [("X", "linear"), ("Y1", "linear"), ("Y2", "linear"), ("Z", "linear"),
             ("B", "rotary"), ("C", "rotary")], start=1,
        ):  # fmt: skip
            run(
                text(
                    "INSERT INTO axes (id, machine_id, name, position, kind, role, travel_min,"
                    " travel_max, drive) VALUES (:id, 1, :n, :id, :k, '', 0, 1, 'text')"
                ),
                {"id": i, "n": name, "k": kind},
            )
        run(
            text(
                "INSERT INTO axes (id, machine_id, name, position, kind, role, travel_min, "
                "travel_max, drive) VALUES (7, 2, 'X', 0, 'linear', '', 0, 1, '')"
            )
        )
        run(
            text(
                "INSERT INTO uploads (id, machine_id, axis_id, original_filename, kind, "
                "size_bytes, sha256, received_at, status, is_demo, label, summary) VALUES "
                "(1, 1, 2, 'a.csv', 'trace', 1, :h, :t, 'stored', false, '', '{}')"
            ),
            {"h": "0" * 64, "t": now},
        )
        run(
            text(
                "INSERT INTO parameter_sets (axis_id, name, source, is_reference, "
                'model_version, "values", ci, fit, created_at) VALUES '
                "(2, 'ref', 'user', true, '', '{}', '{}', '{}', :t)"
            ),
            {"t": now},
        )
    migrations.upgrade(db.engine)
    db.dispose()


def _check_0007(url: str) -> None:
    engine = create_engine(url)
    with engine.begin() as conn:
        rows = conn.execute(
            text(
                "SELECT m.name, a.name, a.preset, a.template, a.travel_source, a.travel_max, "
                "a.drive FROM axes a JOIN machines m ON m.id = a.machine_id ORDER BY a.id"
            )
        ).all()
        assert [tuple(r[:5]) for r in rows] == [
            ("GEISS", "X", "GEISS:X", "belt-ballscrew", "given"),
            ("GEISS", "Y1", "GEISS:Y1", "belt-ballscrew", "given"),
            ("GEISS", "Y2", "GEISS:Y2", "belt-ballscrew", "given"),
            ("GEISS", "Z", "GEISS:Z", "belt-ballscrew", "given"),
            ("GEISS", "B", "GEISS:B", "rotary-geared", "given"),
            ("GEISS", "C", "GEISS:C", "rotary-geared", "given"),
            ("OTHER", "X", None, None, "given"),
        ]
        assert all(r[5] == 1.0 and r[6] in ("text", "") for r in rows)
        # nothing hanging on the axes was lost
        assert conn.execute(text("SELECT axis_id FROM uploads")).scalar() == 2
        assert conn.execute(text("SELECT count(*) FROM parameter_sets")).scalar() == 1
        # the travel may be unknown now; the new JSON columns default to {}
        conn.execute(
            text(
                "INSERT INTO axes (id, machine_id, name, position, kind, role, drive, "
                "travel_min, travel_max) VALUES (100, 2, 'U', 1, 'linear', '', '', NULL, NULL)"
            )
        )
        params = conn.execute(text("SELECT parameters FROM axes WHERE name = 'U'")).scalar()
        assert params in ({}, "{}")
        version = conn.execute(text("SELECT version_num FROM alembic_version")).scalar()
        assert version == _head()
    engine.dispose()


def test_migration_0007_gives_the_geiss_axes_their_presets(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'old.db'}"
    _fill_0006(url)
    _check_0007(url)
    engine = create_engine(url)
    with engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA integrity_check").scalar() == "ok"
        assert conn.exec_driver_sql("PRAGMA foreign_key_check").all() == []
    engine.dispose()


def test_migration_0007_on_postgres() -> None:
    with postgres_database() as url:
        _fill_0006(url)
        _check_0007(url)


def _head() -> str:
    """The newest migration (these tests migrate through 0007 to it)."""
    from alembic.script import ScriptDirectory

    from backend.migrations import alembic_config

    return str(ScriptDirectory.from_config(alembic_config()).get_current_head())
