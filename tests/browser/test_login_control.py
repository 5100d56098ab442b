"""Issue 17, the first look: logging in is possible from every page, in every mode.

Under ``--local-viewer`` an anonymous visitor on this computer reads as a viewer; the header
must still offer "Log in", a role refusal must offer it too, and logging in as an engineer
must then let the same visitor acknowledge an alarm. On a first run (no user yet) the login
page must say exactly which command creates one — and that command must work.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from backend import migrations
from backend.db import Database
from tests.browser.conftest import PageWatch
from tests.conftest import PASSWORD, REPO, Server, start_server

pytestmark = pytest.mark.browser

# Every page of the dashboard's router (frontend/js/app.js PAGES), and the login page.
HASHES = ["#/", "#/3d", "#/axis", "#/params", "#/ae", "#/uploads", "#/alarms", "#/machines",
          "#/login"]  # fmt: skip
# Quiet servers: no 3D viewer thread, many logins allowed (the limit is tested elsewhere).
QUIET = {"AXISWATCH_VIEWER_ENABLED": "0", "AXISWATCH_LOGIN_RATE_PER_MINUTE": "10000"}


@pytest.fixture(scope="module")
def local_viewer(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """``serve --demo --local-viewer`` with the test users, and one active alarm on Y1."""
    srv = start_server(
        tmp_path_factory.mktemp("login") / "data", env={**QUIET, "AXISWATCH_LOCAL_VIEWER": "1"}
    )
    yield srv
    srv.stop()


def _raise_alarm(server: Server) -> int:
    """An active alarm on GEISS Y1, written beside the running server (as the CLI does)."""
    from sqlalchemy import select

    from backend.models import Alarm, Axis, Machine

    db = Database(f"sqlite:///{server.db_path}", checkpoints=False)
    try:
        with db.write() as session:
            axis_id = session.scalar(
                select(Axis.id).join(Machine).where(Machine.name == "GEISS", Axis.name == "Y1")
            )
            assert axis_id is not None, "the demo machine has no axis Y1"
            alarm = Alarm(
                axis_id=axis_id,
                source="test:login",
                severity="warning",
                message="raised by test_login_control",
                explanation={"likely_causes": []},
            )
            session.add(alarm)
            session.flush()
            return int(alarm.id)
    finally:
        db.dispose()


def _open(page: Any, server: Server, hash_: str) -> None:
    """A fresh load of the page (a goto that changes only the hash would not reload)."""
    page.goto("about:blank")
    page.goto(f"{server.url}/{hash_}", wait_until="load", timeout=60_000)
    page.wait_for_selector("body[data-ready='true']", timeout=60_000)


def test_the_login_link_is_on_every_page_of_a_local_viewer(
    local_viewer: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    page, outside = page_and_outside_requests
    watch = PageWatch(page)
    watch.expect_errors_from(r"/api/v1/viewer\b")  # 503: QUIET turns the 3D viewer off
    for hash_ in HASHES:
        _open(page, local_viewer, hash_)
        link = page.locator("header #user a#login-link")
        assert link.is_visible(), f"{hash_}: no Log in link in the header"
        assert "local viewer (viewer)" in page.locator("#user").inner_text()
        href = link.get_attribute("href") or ""
        assert href.startswith("#/login"), href
        if hash_ not in ("#/", "#/login"):  # it returns to the page it was opened from
            assert f"next={hash_.replace('#', '%23').replace('/', '%2F')}" in href, href
    # #/login itself is a page in this mode (it was 'No page "login"').
    assert page.locator("body[data-page='login'] #login h2").inner_text() == "Log in"
    assert "read-only" in page.locator("#login").inner_text()
    assert page.locator("#first-run").count() == 0  # users exist
    watch.assert_clean()
    assert outside == [], outside


def test_a_local_viewer_logs_in_as_engineer_from_the_role_refusal_and_acknowledges(
    local_viewer: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    from playwright.sync_api import expect

    page, outside = page_and_outside_requests
    watch = PageWatch(page)
    alarm = _raise_alarm(local_viewer)
    _open(page, local_viewer, "#/alarms")
    row = page.locator(f"#alarm-table tr[data-alarm='{alarm}']")
    expect(row).to_contain_text("active")

    # As the local viewer: refused, and the refusal offers the login link.
    watch.expect_errors_from(rf"/api/v1/alarms/{alarm}/ack")  # Chromium logs the 403
    page.get_by_role("button", name=f"Acknowledge alarm {alarm}").click()
    hint = page.locator("#role-hint")
    expect(hint).to_contain_text("needs the engineer role; you are viewer", timeout=30_000)
    expect(row).to_contain_text("active")
    hint.get_by_role("link", name="Log in").click()

    page.wait_for_selector("body[data-page='login'][data-ready='true']", timeout=60_000)
    assert page.locator("#role-hint").count() == 0
    page.get_by_label("Username").fill("engineer")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Log in").click()

    # Back on the alarms page, as the engineer, and now the acknowledgement goes through.
    page.wait_for_selector("body[data-page='alarms'][data-ready='true']", timeout=60_000)
    expect(page.locator("#logout")).to_have_text("Log out (engineer, engineer)")
    page.get_by_role("button", name=f"Acknowledge alarm {alarm}").click()
    expect(row.locator("td").nth(5)).to_contain_text("acknowledged", timeout=30_000)
    stored = page.request.get(f"{local_viewer.url}/api/v1/alarms/{alarm}")
    assert stored.ok and stored.json()["status"] == "acknowledged", stored.text()
    assert page.locator("#role-hint").count() == 0

    # Logging out returns to the read-only local viewer, with the link again.
    page.locator("#logout").click()
    expect(page.locator("#user")).to_contain_text("local viewer (viewer)", timeout=30_000)
    expect(page.locator("header #login-link")).to_be_visible()
    watch.assert_clean()
    assert outside == [], outside


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    """A server on a fresh database with no user at all (start_server adds none when the
    database file exists already)."""
    data = tmp_path_factory.mktemp("first-run") / "data"
    data.mkdir()
    db = Database(f"sqlite:///{data / 'axiswatch.db'}")
    migrations.upgrade(db.engine)
    db.dispose()
    srv = start_server(data, demo=False, env=QUIET)
    yield srv
    srv.stop()


def test_the_first_run_hint_names_the_command_that_creates_the_first_user(
    first_run: Server, page_and_outside_requests: tuple[Any, list[str]]
) -> None:
    from playwright.sync_api import expect

    page, outside = page_and_outside_requests
    watch = PageWatch(page)
    watch.expect_errors_from(r"/api/v1/auth/me$")  # anonymous: "who am I" answers 401
    for hash_ in ("#/", "#/login"):  # shown in place of a page, and as #/login
        _open(page, first_run, hash_)
        expect(page.locator("body[data-page='login'] #first-run")).to_contain_text(
            "No user exists yet"
        )
    command = page.locator("#first-user-command").inner_text()
    data_dir = str(Path(first_run.data_dir).resolve())
    assert command == shlex.join(
        ["axiswatch", "user", "create", "--data-dir", data_dir, "--username", "admin",
         "--role", "admin"]
    )  # fmt: skip

    # The command as shown, run beside the server (this checkout's CLI for `axiswatch`).
    words = shlex.split(command)
    assert words[0] == "axiswatch"
    done = subprocess.run(
        [sys.executable, "-m", "backend.cli", *words[1:], "--password-stdin"],
        input=PASSWORD + "\n", text=True, capture_output=True, cwd=REPO, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "created user admin (admin)" in done.stdout

    _open(page, first_run, "#/login")
    assert page.locator("#first-run").count() == 0  # a user exists now
    page.get_by_label("Username").fill("admin")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_role("button", name="Log in").click()
    page.wait_for_selector("body[data-page='overview'][data-ready='true']", timeout=60_000)
    expect(page.locator("#logout")).to_have_text("Log out (admin, admin)")
    watch.assert_clean()
    assert outside == [], outside
