"""The agent through outages: server down then up, 503 + Retry-After, the agent killed.

Counts come from the server's SQLite file (read-only) and the agent's queue file, not from
what either process says about itself.
"""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from backend.agent import Agent, AgentConfig, Backoff, Queue, fields_for
from backend.agent.client import MultipartBody, classify, idempotency_key, parse_retry_after
from tests import conftest
from tests.backend.agent_support import REPO, make_token_file, npy_bytes, upload_rows
from tests.conftest import Server, start_server


def start_on_port(data_dir: Path, port: int, monkeypatch: pytest.MonkeyPatch) -> Server:
    """``start_server`` on a chosen port, so a restarted server keeps the agent's URL."""
    monkeypatch.setattr(conftest, "free_port", lambda: port)
    return start_server(data_dir)


def kill(server: Server) -> None:
    server.process.send_signal(signal.SIGKILL)
    server.process.wait()


def wait_until(predicate: object, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


def queue_states(state_dir: Path) -> dict[str, int]:
    path = state_dir / "queue.db"
    if not path.exists():
        return {}
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return dict(con.execute("SELECT state, count(*) FROM files GROUP BY state").fetchall())
    except sqlite3.OperationalError:  # schema not there yet
        return {}
    finally:
        con.close()


def test_server_down_then_up_resumes_with_nothing_lost_or_duplicated(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    port = conftest.free_port()
    server = start_on_port(tmp_path / "data", port, monkeypatch)
    token = make_token_file(server.data_dir, tmp_path / "token")
    before = upload_rows(server.db_path)
    kill(server)  # down before the files arrive
    watch, state = tmp_path / "watch", tmp_path / "state"
    watch.mkdir()
    contents = {f"Y1_{i}.npy": npy_bytes(seed=7000 + i) for i in range(4)}
    for name, content in contents.items():
        (watch / name).write_bytes(content)
    config = AgentConfig(
        url=server.url,
        token_file=token,
        watch=watch,
        machine="GEISS",
        state_dir=state,
        axis="Y1",
        extra_fields={"sample_rate_hz": "1000000"},
        settle_s=0.2,
        poll_s=0.05,
        backoff=Backoff(base_s=0.2, max_s=0.8, min_s=0.05),
    )
    queue = Queue(state)
    agent = Agent(config, queue, progress=lambda name: lambda s, t: None)
    stop = threading.Event()
    thread = threading.Thread(target=agent.run, args=(stop,))
    thread.start()
    try:
        wait_until(
            lambda: len(queue.entries()) == 4 and sum(e.attempts for e in queue.entries()) >= 2,
            20,
            "the agent to queue the files and retry against the dead server",
        )
        assert queue.counts() == {"pending": 4}
        server = start_on_port(server.data_dir, port, monkeypatch)
        wait_until(lambda: queue.counts() == {"stored": 4}, 60, "every file stored")
    finally:
        stop.set()
        thread.join()
        agent.close()
        queue.close()
        server.stop()
    after = upload_rows(server.db_path)
    new = [sha for _, sha, _ in after[len(before) :]]
    assert sorted(new) == sorted(hashlib.sha256(c).hexdigest() for c in contents.values())


def test_503_with_retry_after_is_honoured_then_the_upload_goes_through(tmp_path: Path) -> None:
    answers = [
        httpx.Response(503, json={"detail": "busy", "field": None}, headers={"Retry-After": "1"}),
        httpx.Response(201, json={"id": 7, "kind": "npy", "sha256": "x", "status": "queued"}),
    ]
    seen: list[tuple[float, str]] = []

    def handler(request: httpx.Request) -> httpx.Response:
        body = request.read()
        assert len(body) == int(request.headers["content-length"])
        seen.append((time.monotonic(), request.headers["idempotency-key"]))
        return answers.pop(0)

    watch = tmp_path / "watch"
    watch.mkdir()
    (watch / "a.npy").write_bytes(npy_bytes(seed=1))
    (tmp_path / "token").write_text("tok\n")
    config = AgentConfig(
        url="http://axiswatch.invalid",
        token_file=tmp_path / "token",
        watch=watch,
        machine="GEISS",
        state_dir=tmp_path / "state",
        settle_s=0.0,
        poll_s=0.05,
        backoff=Backoff(base_s=0.01, max_s=0.01, min_s=0.01),  # Retry-After must win
    )
    with Queue(config.state_dir) as queue:
        client = httpx.Client(transport=httpx.MockTransport(handler))
        agent = Agent(config, queue, client=client, progress=lambda n: lambda s, t: None)
        agent.scan_once(now=0.0)
        agent.scan_once(now=1.0)
        stop = threading.Event()
        timer = threading.Timer(10, stop.set)
        timer.start()
        agent.run(stop, once=True)
        timer.cancel()
        [entry] = queue.entries()
    assert entry.state == "stored" and entry.upload_id == 7
    assert len(seen) == 2 and seen[0][1] == seen[1][1], "the retry reuses the key"
    assert seen[1][0] - seen[0][0] >= 1.0


def test_agent_killed_mid_run_and_restarted_loses_and_duplicates_nothing(
    tmp_path: Path,
) -> None:
    server = start_server(tmp_path / "data")
    try:
        token = make_token_file(server.data_dir, tmp_path / "token")
        before = len(upload_rows(server.db_path))
        watch, state = tmp_path / "watch", tmp_path / "state"
        watch.mkdir()
        contents = [npy_bytes(seed=8000 + i, n=200_000) for i in range(12)]
        for i, content in enumerate(contents):
            (watch / f"X_{i:02}.npy").write_bytes(content)
        args = [
            *(sys.executable, "-m", "backend.cli", "agent", "--url", server.url),
            *("--token-file", str(token), "--watch", str(watch), "--machine", "GEISS"),
            *("--axis-from-name", r"(?P<axis>X|Y1|Z)_", "--state-dir", str(state)),
            *("--sample-rate-hz", "1000000", "--settle-s", "0.3", "--poll-s", "0.05"),
        ]
        log = (tmp_path / "agent.log").open("wb")
        agent = subprocess.Popen(args, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
        wait_until(lambda: queue_states(state).get("stored", 0) >= 3, 60, "3 files stored")
        agent.send_signal(signal.SIGKILL)  # mid-run: some stored, some pending
        agent.wait()
        states = queue_states(state)
        assert states.get("pending", 0) > 0, states
        done = subprocess.run(
            [*args, "--once"], cwd=REPO, capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        assert queue_states(state) == {"stored": 12}
    finally:
        server.stop()
    rows = upload_rows(server.db_path)
    new = sorted(sha for _, sha, _ in rows[before:])
    assert new == sorted(hashlib.sha256(c).hexdigest() for c in contents)  # once each
    assert "queued X_00.npy" in (tmp_path / "agent.log").read_text()


# -- units --------------------------------------------------------------------------------


def test_multipart_body_length_is_exact_and_streams_in_chunks(tmp_path: Path) -> None:
    path = tmp_path / 'we"ird\r\nname.npy'
    path.write_bytes(os.urandom(300_000))
    body = MultipartBody(path, {"machine": "GEISS", "axis": "Y1"}, chunk_bytes=65536)
    progress: list[int] = []
    chunks = list(body.chunks(lambda sent, total: progress.append(sent)))
    assert sum(len(c) for c in chunks) == body.length
    assert max(len(c) for c in chunks) <= 65536 + len(body.head)
    assert progress[-1] == 300_000 and progress == sorted(progress)
    assert b"\r\nname" not in body.head  # the name cannot inject a header line


def test_key_is_stable_and_depends_on_content_and_metadata() -> None:
    a = idempotency_key("ab" * 32, {"machine": "GEISS", "axis": "Y1"})
    assert a == idempotency_key("ab" * 32, {"axis": "Y1", "machine": "GEISS"})
    assert a != idempotency_key("ab" * 32, {"machine": "GEISS", "axis": "Y2"})
    assert a != idempotency_key("cd" * 32, {"machine": "GEISS", "axis": "Y1"})
    assert 8 <= len(a) <= 128


def test_axis_direction_and_feed_from_the_file_name(tmp_path: Path) -> None:
    import re

    config = AgentConfig(
        url="http://x",
        token_file=tmp_path,
        watch=tmp_path,
        machine="GEISS",
        state_dir=tmp_path,
        axis_from_name=re.compile(r"(?P<axis>Y1|Y2|X)_(?P<direction>pos|neg)_F(?P<feed>\d+)"),
    )
    fields = fields_for(config, Path("trace_Y2_neg_F12000_0001.xml"))
    assert fields == {"machine": "GEISS", "axis": "Y2", "direction": "-", "feed_mm_min": "12000"}
    assert fields_for(config, Path("other.xml")) == {"machine": "GEISS"}


def test_outcome_classes_and_retry_after() -> None:
    def r(status: int, **headers: str) -> httpx.Response:
        return httpx.Response(status, json={"detail": "msg", "field": "file"}, headers=headers)

    assert classify(r(201)).kind == "stored"
    assert classify(r(415)).kind == "rejected"
    assert classify(r(415)).message == "msg (field file)"
    assert classify(r(413)).kind == "rejected"
    for status in (401, 403, 408, 429, 500, 502, 503):
        assert classify(r(status)).kind == "retry", status
    assert classify(r(503, **{"Retry-After": "7"})).retry_after_s == 7.0
    assert parse_retry_after("Wed, 21 Oct 2015 07:28:00 GMT") == 0.0
    assert parse_retry_after("soon") is None


def test_backoff_grows_is_capped_and_jittered() -> None:
    b = Backoff(base_s=1.0, max_s=8.0, min_s=0.0)
    delays = [b.delay(n) for n in range(1, 9) for _ in range(200)]
    assert max(delays) <= 8.0
    assert len({round(d, 3) for d in delays}) > 100  # jitter
    late = [b.delay(8) for _ in range(500)]
    assert 3.0 < sum(late) / len(late) < 5.0  # uniform(0, cap): mean cap/2
    assert b.delay(1, retry_after_s=30.0) >= 30.0


def test_agent_command_refuses_bad_options_and_prints_its_queue(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from backend.cli import main

    watch = tmp_path / "watch"
    watch.mkdir()
    (tmp_path / "token").write_text("t\n")
    base = ["agent", "--url", "http://127.0.0.1:9", "--token-file", str(tmp_path / "token")]
    base += ["--watch", str(watch), "--machine", "GEISS"]
    assert main([*base, "--axis-from-name", "(Y1|Y2)_"]) == 2
    assert "named group 'axis'" in capsys.readouterr().err
    assert main([*base, "--axis-from-name", "(?P<axis>"]) == 2
    assert "not a valid regex" in capsys.readouterr().err
    assert main([*base[:4], str(tmp_path / "missing"), *base[5:]]) == 2
    assert "does not exist" in capsys.readouterr().err
    with Queue(watch / ".axiswatch-agent") as queue:
        queue.enqueue(watch / "a.npy", 10, 1, "ab" * 32, "aw1-x", {"machine": "GEISS"})
        # A second agent on the same state dir is refused while the first holds it.
        assert main(base) == 2
        assert "another axiswatch agent" in capsys.readouterr().err
    assert main([*base, "--status"]) == 0
    out = capsys.readouterr().out
    assert "pending" in out and "a.npy" in out
