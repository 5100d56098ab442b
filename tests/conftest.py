"""Shared fixtures: a real AxisWatch server (uvicorn, real HTTP) on a real SQLite file."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


PASSWORD = "correct horse battery staple"
ROLES = ("admin", "engineer", "viewer")  # one user of each, named like the role


def create_users(data_dir: Path, database_url: str | None = None) -> None:
    """The test users, written straight into the server's database before it runs (the data
    dir's SQLite file unless ``database_url`` names another)."""
    from backend import migrations
    from backend.api.routes.auth import create_user
    from backend.db import Database

    data_dir.mkdir(parents=True, exist_ok=True)
    db = Database(database_url or f"sqlite:///{data_dir / 'axiswatch.db'}")
    migrations.upgrade(db.engine)
    for role in ROLES:
        create_user(db, role, PASSWORD, role)
    db.dispose()


_SESSIONS: dict[tuple[str, str], tuple[httpx.Cookies, str]] = {}


def login(url: str, username: str = "admin", timeout: float = 60.0) -> httpx.Client:
    """An httpx client with a browser session: the cookie, and the CSRF header it needs.

    One login per server and user for the whole run (the server rate-limits logins).
    """
    if (url, username) not in _SESSIONS:
        response = httpx.post(
            f"{url}/api/v1/auth/login",
            timeout=timeout,
            json={"username": username, "password": PASSWORD},
        )
        response.raise_for_status()
        _SESSIONS[url, username] = (response.cookies, response.json()["csrf_token"])
    cookies, csrf = _SESSIONS[url, username]
    return httpx.Client(
        base_url=url, timeout=timeout, cookies=cookies, headers={"X-CSRF-Token": csrf}
    )


@dataclass
class Server:
    url: str
    data_dir: Path
    process: subprocess.Popen[bytes]
    log_path: Path
    database_url: str | None = None  # None: the SQLite file in data_dir

    def client(self, username: str = "admin", timeout: float = 60.0) -> httpx.Client:
        return login(self.url, username, timeout)

    @property
    def db_path(self) -> Path:
        return self.data_dir / "axiswatch.db"

    @property
    def spool_dir(self) -> Path:
        return self.data_dir / "spool"

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def stop(self) -> None:
        # A later server may get this port again: its sessions must not be this one's (a
        # cached cookie of a stopped server answered 401 on the next one at the same port).
        for key in [k for k in _SESSIONS if k[0] == self.url]:
            del _SESSIONS[key]
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start_server(
    data_dir: Path,
    *,
    demo: bool = True,
    demo_uploads: bool = False,
    env: dict[str, str] | None = None,
    timeout_s: float = 90.0,
) -> Server:
    """Run ``axiswatch serve`` in a child process and wait until /api/v1/health answers.

    ``demo`` creates the GEISS machine; its generated uploads (and their jobs, seconds of
    work per start) only with ``demo_uploads`` — the shared session server has them.
    """
    env = {**(env or {}), "AXISWATCH_DEMO_UPLOADS": "1" if demo_uploads else "0"}
    port = free_port()
    database_url = (env or {}).get("AXISWATCH_DATABASE_URL")
    if database_url:
        if not data_dir.exists():  # a first start on this (fresh) database
            create_users(data_dir, database_url)
    elif not (data_dir / "axiswatch.db").exists():
        create_users(data_dir)
    log_path = data_dir.parent / f"server-{port}.log"
    args = [
        sys.executable,
        "-m",
        "backend.cli",
        "serve",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--data-dir",
        str(data_dir),
    ]
    if demo:
        args.append("--demo")
    child_env = {**os.environ, **(env or {})}
    with log_path.open("wb") as log:
        process = subprocess.Popen(
            args, stdout=log, stderr=subprocess.STDOUT, cwd=REPO, env=child_env
        )
    server = Server(f"http://127.0.0.1:{port}", data_dir, process, log_path, database_url)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"server exited with {process.returncode}:\n{server.log()}")
        try:
            if httpx.get(server.url + "/api/v1/health", timeout=2).status_code == 200:
                return server
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    server.stop()
    raise RuntimeError(f"server did not become healthy in {timeout_s} s:\n{server.log()}")


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """The demo server shared by the API and browser tests."""
    # Many logins from one address in a test run; the limit itself is tested separately.
    srv = start_server(
        tmp_path_factory.mktemp("axiswatch") / "data",
        demo_uploads=True,
        env={"AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000"},
    )
    try:
        wait_for_demo(srv)
    except BaseException:
        srv.stop()
        raise
    yield srv
    srv.stop()


def wait_for_demo(server: Server, timeout_s: float = 900.0) -> None:
    """Block until the server's demo year is stored (a background thread of the server) and
    every job has run, so tests see the whole demo and their own uploads queue behind
    nothing."""
    from backend.demo_plan import expected_uploads

    expected = expected_uploads()
    deadline = time.monotonic() + timeout_s
    with server.client() as c:
        while time.monotonic() < deadline:
            demo = [
                u for u in c.get("/api/v1/uploads", params={"limit": 1000}).json() if u["is_demo"]
            ]
            jobs = c.get("/api/v1/jobs", params={"limit": 1000}).json()
            if len(demo) >= expected and not any(
                j["status"] in ("queued", "processing") for j in jobs
            ):
                return
            time.sleep(1.0)
    raise RuntimeError(f"the demo was not seeded and processed in {timeout_s} s:\n{server.log()}")


@pytest.fixture()
def client(server: Server) -> Iterator[httpx.Client]:
    """Logged in as admin (every role's routes)."""
    with server.client() as c:
        yield c


# PostgreSQL (127.0.0.1:5432 here): each test session makes its own database and drops it.
POSTGRES_ADMIN_URL = os.environ.get(
    "AXISWATCH_TEST_POSTGRES", "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
)


@contextmanager
def postgres_database() -> Iterator[str]:
    """A new empty database ``axiswatch_test_<random>``; its URL, dropped afterwards.

    Skips when no server answers, unless ``AXISWATCH_REQUIRE_POSTGRES=1`` (CI), then fails.
    """
    from sqlalchemy import create_engine, text

    name = f"axiswatch_test_{uuid.uuid4().hex[:12]}"
    admin = create_engine(POSTGRES_ADMIN_URL, isolation_level="AUTOCOMMIT")
    try:
        with admin.connect() as conn:
            conn.execute(text(f'CREATE DATABASE "{name}"'))
    except Exception as exc:
        admin.dispose()
        reason = f"PostgreSQL not reachable at {POSTGRES_ADMIN_URL} ({type(exc).__name__})"
        if os.environ.get("AXISWATCH_REQUIRE_POSTGRES") == "1":
            pytest.fail(f"{reason}; AXISWATCH_REQUIRE_POSTGRES=1 requires it")
        pytest.skip(f"{reason}; set AXISWATCH_TEST_POSTGRES to an admin URL to run these")
    try:
        yield POSTGRES_ADMIN_URL.rsplit("/", 1)[0] + f"/{name}"
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@pytest.fixture(scope="session")
def pg_url() -> Iterator[str]:
    """An empty PostgreSQL database for the session."""
    with postgres_database() as url:
        yield url


@pytest.fixture(scope="session")
def pg_server(tmp_path_factory: pytest.TempPathFactory, pg_url: str) -> Iterator[Server]:
    """The demo server again, on PostgreSQL (the API tests re-run against it)."""
    srv = start_server(
        tmp_path_factory.mktemp("axiswatch-pg") / "data",
        demo_uploads=True,
        env={"AXISWATCH_DATABASE_URL": pg_url, "AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000"},
    )
    try:
        wait_for_demo(srv)
    except BaseException:
        srv.stop()
        raise
    yield srv
    srv.stop()
