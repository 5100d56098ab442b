"""The uploader agent against a real server: once, complete files only, 4xx final."""

from __future__ import annotations

import hashlib
import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from backend.agent import Agent, AgentConfig, Backoff, Queue, read_token, send_file
from tests.backend.agent_support import make_token_file, npy_bytes, upload_rows
from tests.conftest import Server, start_server


@pytest.fixture(scope="module")
def agent_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(tmp_path_factory.mktemp("agent") / "data")
    yield srv
    srv.stop()


class CountingClient(httpx.Client):
    """An httpx client that counts the upload requests it sends, per Idempotency-Key."""

    def __init__(self) -> None:
        super().__init__(timeout=60, event_hooks={"request": [self._count]})
        self.sent: list[str] = []

    def _count(self, request: httpx.Request) -> None:
        if request.method == "POST":
            self.sent.append(request.headers.get("idempotency-key", ""))


def make_agent(
    server_url: str, token: Path, watch: Path, state: Path, **overrides: object
) -> tuple[Agent, CountingClient, Queue]:
    options: dict[str, object] = {
        "axis": "Y1",
        "extra_fields": {"sample_rate_hz": "1000000"},
        "settle_s": 0.3,
        "poll_s": 0.05,
        "backoff": Backoff(base_s=0.2, max_s=0.5, min_s=0.05),
        **overrides,
    }
    config = AgentConfig(
        url=server_url,
        token_file=token,
        watch=watch,
        machine="GEISS",
        state_dir=state,
        **options,  # type: ignore[arg-type]
    )
    queue = Queue(state)
    client = CountingClient()
    return (
        Agent(config, queue, client=client, progress=lambda name: lambda s, t: None),
        client,
        queue,
    )


def run_once(agent: Agent, timeout_s: float = 30.0) -> None:
    """Run the agent until everything present is done, failing the test on a hang."""
    stop = threading.Event()
    thread = threading.Thread(target=agent.run, args=(stop,), kwargs={"once": True})
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        stop.set()
        thread.join()
        pytest.fail(f"agent did not finish within {timeout_s} s")


def shas(server: Server) -> list[str]:
    return [sha for _, sha, _ in upload_rows(server.db_path)]


@pytest.fixture()
def setup(tmp_path: Path, agent_server: Server) -> tuple[Path, Path, Path]:
    watch = tmp_path / "watch"
    watch.mkdir()
    token = make_token_file(agent_server.data_dir, tmp_path / "token")
    return watch, tmp_path / "state", token


def test_a_dropped_file_is_uploaded_once_even_across_restarts(
    agent_server: Server, setup: tuple[Path, Path, Path]
) -> None:
    watch, state, token = setup
    content = npy_bytes(seed=9001)
    (watch / "Y1_capture.npy").write_bytes(content)
    agent, client, queue = make_agent(agent_server.url, token, watch, state)
    with queue:
        run_once(agent)
        agent.close()
        [entry] = queue.entries()
    assert entry.state == "stored", entry
    assert len(client.sent) == 1
    assert shas(agent_server).count(hashlib.sha256(content).hexdigest()) == 1
    # A restarted agent on the same state dir sends nothing again.
    agent, client, queue = make_agent(agent_server.url, token, watch, state)
    with queue:
        run_once(agent)
        agent.close()
        assert [e.state for e in queue.entries()] == ["stored"]
    assert client.sent == []


def test_a_growing_file_is_sent_only_once_complete(
    agent_server: Server, setup: tuple[Path, Path, Path]
) -> None:
    watch, state, token = setup
    content = npy_bytes(seed=9002, n=40_000)
    path = watch / "growing.npy"
    agent, client, queue = make_agent(agent_server.url, token, watch, state, settle_s=0.6)
    stop = threading.Event()
    thread = threading.Thread(target=agent.run, args=(stop,))
    thread.start()
    try:
        # The writer pauses 0.2 s between pieces: shorter than the settle time.
        with path.open("wb") as f:
            for i in range(0, len(content), len(content) // 8):
                f.write(content[i : i + len(content) // 8])
                f.flush()
                time.sleep(0.2)
                assert client.sent == [], "sent while still growing"
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not client.sent:
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        stop.set()
        thread.join()
        agent.close()
    with queue:
        entries = queue.entries()
    assert [e.state for e in entries] == ["stored"], entries
    assert entries[0].sha256 == hashlib.sha256(content).hexdigest()
    assert len(client.sent) == 1
    assert shas(agent_server).count(entries[0].sha256) == 1


def test_a_rejected_file_is_logged_and_not_retried(
    agent_server: Server, setup: tuple[Path, Path, Path], caplog: pytest.LogCaptureFixture
) -> None:
    watch, state, token = setup
    (watch / "notes.npy").write_bytes(b"this is not an array, just text\n")
    (watch / "good.npy").write_bytes(npy_bytes(seed=9003))
    before = len(upload_rows(agent_server.db_path))
    agent, client, queue = make_agent(agent_server.url, token, watch, state)
    with caplog.at_level(logging.INFO, logger="axiswatch.agent"), queue:
        run_once(agent)
        agent.close()
        by_name = {e.path.name: e for e in queue.entries()}
    bad = by_name["notes.npy"]
    assert bad.state == "rejected" and bad.status == 415, bad
    assert "not a supported format" in bad.message
    assert "rejected notes.npy: 415" in caplog.text and "not a supported format" in caplog.text
    assert by_name["good.npy"].state == "stored"
    assert len(client.sent) == 2  # one attempt each: the 415 was final
    assert len(upload_rows(agent_server.db_path)) == before + 1
    # Restarted: the rejected file stays rejected, nothing is sent.
    agent, client, queue = make_agent(agent_server.url, token, watch, state)
    with queue:
        run_once(agent)
        agent.close()
    assert client.sent == []


def test_unknown_axis_from_the_name_is_a_final_422_with_the_servers_message(
    agent_server: Server, setup: tuple[Path, Path, Path]
) -> None:
    import re

    watch, state, token = setup
    (watch / "Q9_run.npy").write_bytes(npy_bytes(seed=9004))
    agent, _, queue = make_agent(agent_server.url, token, watch, state)
    agent.config = AgentConfig(
        **{**agent.config.__dict__, "axis": None, "axis_from_name": re.compile(r"(?P<axis>\w\d)_")}
    )
    with queue:
        run_once(agent)
        agent.close()
        [entry] = queue.entries()
    assert entry.fields["axis"] == "Q9"
    assert entry.state == "rejected" and entry.status == 422
    assert "unknown axis 'Q9'" in entry.message and "(field axis)" in entry.message


def test_a_crash_between_send_and_bookkeeping_does_not_store_twice(
    agent_server: Server, setup: tuple[Path, Path, Path]
) -> None:
    """The window a durable queue cannot close: the server committed, the agent died
    before marking the entry stored. The resend carries the same Idempotency-Key."""
    watch, state, token = setup
    content = npy_bytes(seed=9005)
    path = watch / "sent_then_crashed.npy"
    path.write_bytes(content)
    agent, client, queue = make_agent(agent_server.url, token, watch, state)
    with queue:
        agent.scan_once(now=0.0)
        agent.scan_once(now=10.0)  # settled: queued, not sent
        [entry] = queue.due()
        first = send_file(
            client, agent_server.url, path, entry.fields, token=read_token(token), key=entry.key
        )
        assert first.kind == "stored" and first.created
        run_once(agent)  # "after the restart": the entry is still pending
        agent.close()
        [entry] = queue.entries()
    assert entry.state == "stored" and entry.status == 200
    assert entry.upload_id == first.upload_id
    assert shas(agent_server).count(hashlib.sha256(content).hexdigest()) == 1


def test_a_refused_token_keeps_files_queued_until_the_token_file_is_fixed(
    agent_server: Server, setup: tuple[Path, Path, Path], caplog: pytest.LogCaptureFixture
) -> None:
    """401/403 is the operator's to fix, not the file's fault: nothing is dropped, and a
    corrected token file is picked up without a restart."""
    watch, state, token = setup
    good = token.read_text()
    token.write_text("not-a-valid-token-at-all\n")
    content = npy_bytes(seed=9006)
    (watch / "Y1_token.npy").write_bytes(content)
    agent, client, queue = make_agent(agent_server.url, token, watch, state)
    stop = threading.Event()
    thread = threading.Thread(target=agent.run, args=(stop,))
    with caplog.at_level(logging.INFO, logger="axiswatch.agent"):
        thread.start()
        try:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and len(client.sent) < 2:
                time.sleep(0.05)
            assert queue.counts() == {"pending": 1}
            assert "401" in caplog.text
            token.write_text(good)
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and queue.counts() != {"stored": 1}:
                time.sleep(0.05)
        finally:
            stop.set()
            thread.join()
            agent.close()
    with queue:
        assert queue.counts() == {"stored": 1}
    assert shas(agent_server).count(hashlib.sha256(content).hexdigest()) == 1
