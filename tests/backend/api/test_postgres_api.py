"""The upload, trace, AE, health and auth API tests again, on PostgreSQL.

The same test functions, collected here with ``server`` pointing at a server whose
``AXISWATCH_DATABASE_URL`` is a fresh PostgreSQL database (``pg_server`` in conftest). The
helpers that read the SQLite file straight are swapped for ones that read PostgreSQL. Skips
without a PostgreSQL server unless ``AXISWATCH_REQUIRE_POSTGRES=1``.
"""

from __future__ import annotations

from collections.abc import Iterator
from types import ModuleType

import httpx
import pytest
from sqlalchemy import create_engine, text

from tests.backend.agent_support import cli_token
from tests.backend.api import test_ae_api, test_auth, test_health_api, test_traces, test_uploads
from tests.backend.api.test_ae_api import tiepie, wait_done  # noqa: F401  (module fixtures)
from tests.backend.api.test_health_api import z_history  # noqa: F401
from tests.backend.api.test_traces import sample_upload  # noqa: F401
from tests.backend.api.test_upload_corrections import machine, post, remove, sinumerik  # noqa: F401
from tests.conftest import Server

# Tests that need a server of their own (a strict login limit, the loopback viewer) or the
# data dir's SQLite file from a CLI; the token CLI is tested on PostgreSQL below instead.
NOT_HERE = {
    "test_logins_are_rate_limited",
    "test_local_viewer_reads_from_loopback_only",
    "test_uploader_token_scope_and_revocation",
}
MODULES: tuple[ModuleType, ...] = (
    test_uploads,
    test_traces,
    test_ae_api,
    test_health_api,
    test_auth,
)


def _collect() -> dict[str, object]:
    found: dict[str, object] = {}
    for module in MODULES:
        for name, obj in vars(module).items():
            if name.startswith("test_") and callable(obj) and name not in NOT_HERE:
                assert name not in found, f"{name} is in two modules"
                found[name] = obj
    return found


globals().update(_collect())


@pytest.fixture(scope="module")
def server(pg_server: Server) -> Iterator[Server]:
    """Every collected test's ``server`` (and so ``client``) is the PostgreSQL one."""
    engine = create_engine(pg_server.database_url or "")

    def db_counts(srv: Server) -> tuple[int, int]:
        with engine.connect() as conn:
            uploads = conn.execute(text("SELECT count(*) FROM uploads")).scalar_one()
            chunks = conn.execute(text("SELECT count(*) FROM upload_chunks")).scalar_one()
        return int(uploads), int(chunks)

    def stored_bytes(srv: Server, upload_id: int) -> bytes:
        with engine.connect() as conn:
            rows = conn.execute(
                text("SELECT data FROM upload_chunks WHERE upload_id = :u ORDER BY seq"),
                {"u": upload_id},
            ).all()
        return b"".join(bytes(r[0]) for r in rows)

    with pytest.MonkeyPatch.context() as mp:
        for module in (test_uploads, test_traces, test_ae_api):
            mp.setattr(module, "db_counts", db_counts)
        mp.setattr(test_uploads, "stored_bytes", stored_bytes)
        yield pg_server
    engine.dispose()


def test_the_server_really_runs_on_postgresql(server: Server) -> None:
    assert server.database_url and server.database_url.startswith("postgresql")
    assert not server.db_path.exists(), "a SQLite file appeared beside a PostgreSQL server"
    engine = create_engine(server.database_url)
    with engine.connect() as conn:
        users = set(conn.execute(text("SELECT username FROM users")).scalars())
        assert {"admin", "engineer", "viewer"} <= users
        revision = conn.execute(text("SELECT version_num FROM alembic_version")).scalar_one()
    engine.dispose()
    from alembic.script import ScriptDirectory

    from backend.migrations import alembic_config

    assert revision == ScriptDirectory.from_config(alembic_config()).get_current_head()


def test_uploader_token_from_the_cli_on_postgresql(server: Server) -> None:
    token = cli_token(
        server.data_dir,
        role="uploader",
        machine="GEISS",
        name="PC-PG",
        env={"AXISWATCH_DATABASE_URL": server.database_url or ""},
    )
    response = httpx.get(
        server.url + "/api/v1/uploads", headers={"Authorization": f"Bearer {token}"}, timeout=30
    )
    # An uploader token may not read the list; what matters is that it is known (not 401).
    assert response.status_code in (200, 403), response.text


def test_correct_and_delete_on_postgresql(machine: httpx.Client, server: Server) -> None:  # noqa: F811
    """The file re-read from ``upload_chunks`` rows for a correction; the rows go with it."""
    created = post(machine, sinumerik(7, seed=11), "pg-correct.xml", axis="X")
    assert created.status_code == 201, created.text
    upload_id = created.json()["id"]
    wait_done(machine, upload_id)
    fixed = machine.patch(f"/api/v1/uploads/{upload_id}", json={"axis": "C", "axis_map": "7=C"})
    assert fixed.status_code == 200, fixed.text
    after = wait_done(machine, upload_id)
    assert after["axis"] == "C" and {s["axis"] for s in after["signals"]} == {"C"}
    remove(machine, upload_id)
    engine = create_engine(server.database_url or "")
    with engine.connect() as conn:
        for table in ("upload_chunks", "signals", "jobs"):
            left = conn.execute(
                text(f"SELECT count(*) FROM {table} WHERE upload_id = :u"), {"u": upload_id}
            ).scalar_one()
            assert left == 0, table
    engine.dispose()
