"""SQLite opened for durability and one writer at a time; migrations match the models."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory
from sqlalchemy import event, text

from backend import migrations
from backend.db import Database
from backend.models import Base


@pytest.fixture()
def db(tmp_path: Path) -> Database:
    database = Database(f"sqlite:///{tmp_path / 'aw.db'}", busy_timeout_ms=5000)
    migrations.upgrade(database.engine)
    return database


def test_pragmas(db: Database) -> None:
    with db.read() as session:
        assert session.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert session.execute(text("PRAGMA synchronous")).scalar() == 2  # FULL
        assert session.execute(text("PRAGMA foreign_keys")).scalar() == 1
        assert session.execute(text("PRAGMA busy_timeout")).scalar() == 5000


def test_write_transactions_begin_immediate_reads_deferred(db: Database) -> None:
    statements: list[str] = []
    db.engine.pool.dispose()  # new connections from here on carry the trace callback
    event.listen(
        db.engine,
        "connect",
        lambda dbapi_conn, _record: dbapi_conn.set_trace_callback(statements.append),
    )
    with db.write() as session:
        session.execute(text("SELECT count(*) FROM machines"))
    with db.read() as session:
        session.execute(text("SELECT count(*) FROM machines"))
    begins = [s for s in statements if s.startswith("BEGIN")]
    assert begins == ["BEGIN IMMEDIATE", "BEGIN"]


def test_foreign_keys_are_enforced(db: Database) -> None:
    with pytest.raises(Exception, match="FOREIGN KEY"), db.write() as session:
        session.execute(
            text(
                "INSERT INTO axes (machine_id, name, position, kind, role, travel_min, travel_max,"
                " drive) VALUES (999, 'X', 0, 'linear', '', 0, 1, '')"
            )
        )


def test_concurrent_read_then_write_transactions_never_fail(db: Database) -> None:
    """Plain BEGIN fails most of these with 'database is locked' (shared/NOTES.md)."""
    with db.write() as session:
        session.execute(
            text(
                "INSERT INTO machines (name, description, control, is_demo,"
                " created_at) VALUES ('M', '', '', 0, '2026-01-01')"
            )
        )
    errors: list[BaseException] = []

    def worker(n: int) -> None:
        try:
            for i in range(25):
                with db.write() as session:
                    count = session.execute(text("SELECT count(*) FROM axes")).scalar_one()
                    session.execute(
                        text(
                            "INSERT INTO axes (machine_id, name, position, kind, role, travel_min,"
                            " travel_max, drive) VALUES (1, :name, :pos, 'linear', '', 0, 1, '')"
                        ),
                        {"name": f"A{n}-{i}", "pos": count},
                    )
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(n,)) for n in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with db.read() as session:
        assert session.execute(text("SELECT count(*) FROM axes")).scalar() == 100


def test_migrations_match_the_models(db: Database) -> None:
    with db.engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    assert diff == []


def test_migrations_are_idempotent(db: Database) -> None:
    migrations.upgrade(db.engine)
    with db.read() as session:
        current = session.execute(text("SELECT version_num FROM alembic_version")).scalar()
    assert current == ScriptDirectory.from_config(migrations.alembic_config()).get_current_head()
