"""``axiswatch upload`` end to end, and the 413 of an oversize file as a final answer."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from backend.agent import Agent, AgentConfig, Backoff, Queue
from tests.backend.agent_support import REPO, make_token_file, npy_bytes
from tests.conftest import Server, start_server

LIMIT = 8 * 1024 * 1024


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Server, Path]]:
    tmp = tmp_path_factory.mktemp("upload-cli")
    server = start_server(tmp / "data", env={"AXISWATCH_MAX_UPLOAD_BYTES": str(LIMIT)})
    token = make_token_file(server.data_dir, tmp / "token")
    yield server, token
    server.stop()


def big_npy(path: Path, mib: float, seed: int) -> Path:
    n = int(mib * 1024 * 1024) // 4
    np.save(path, np.random.default_rng(seed).normal(0, 0.004, n).astype(np.float32))
    return path


def upload(
    server: Server, token: Path, *files: Path, extra: tuple[str, ...] = ()
) -> subprocess.CompletedProcess[str]:
    args = [sys.executable, "-m", "backend.cli", "upload", *map(str, files), "--url", server.url]
    args += ["--token-file", str(token), "--machine", "GEISS", "--axis", "Y1"]
    args += ["--sample-rate-hz", "1000000", "--retries", "2", *extra]
    return subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=120)


def test_upload_stores_shows_progress_and_is_idempotent(
    limited: tuple[Server, Path], tmp_path: Path
) -> None:
    server, token = limited
    path = big_npy(tmp_path / "capture.npy", 5, seed=1)
    first = upload(server, token, path, extra=("--direction", "+", "--feed-mm-min", "10000"))
    assert first.returncode == 0, first.stderr
    assert "stored as upload" in first.stdout and "already" not in first.stdout
    assert "capture.npy:" in first.stderr and "100%" in first.stderr  # the progress line
    again = upload(server, token, path, extra=("--direction", "+", "--feed-mm-min", "10000"))
    assert again.returncode == 0 and "already stored" in again.stdout


def test_upload_exits_non_zero_and_prints_the_servers_message(
    limited: tuple[Server, Path], tmp_path: Path
) -> None:
    server, token = limited
    good = tmp_path / "good.npy"
    good.write_bytes(npy_bytes(seed=2))
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"plain text\n")
    done = upload(server, token, bad, good)
    assert done.returncode == 1
    assert "good.npy: stored as upload" in done.stdout
    assert "bad.npy: rejected (415): file content is not a supported format" in done.stderr


def test_an_oversize_file_is_a_final_413_not_a_retry_loop(
    limited: tuple[Server, Path], tmp_path: Path
) -> None:
    server, token = limited
    path = big_npy(tmp_path / "huge.npy", 9, seed=3)
    t0 = time.monotonic()
    done = upload(server, token, path)
    assert done.returncode == 1
    assert "rejected (413)" in done.stderr, done.stderr
    assert "retry" not in done.stderr
    assert time.monotonic() - t0 < 60
    # The agent too: rejected once, not retried.
    watch = tmp_path / "watch"
    watch.mkdir()
    path.rename(watch / "huge.npy")
    config = AgentConfig(
        url=server.url,
        token_file=token,
        watch=watch,
        machine="GEISS",
        state_dir=tmp_path / "state",
        settle_s=0.1,
        poll_s=0.05,
        backoff=Backoff(base_s=0.1, max_s=0.2, min_s=0.05),
    )
    with Queue(config.state_dir) as queue:
        agent = Agent(config, queue, progress=lambda n: lambda s, t: None)
        stop = threading.Event()
        timer = threading.Timer(60, stop.set)
        timer.start()
        agent.run(stop, once=True)
        timer.cancel()
        agent.close()
        assert not stop.is_set(), "the agent kept retrying"
        [entry] = queue.entries()
    assert entry.state == "rejected" and entry.status == 413 and entry.attempts == 1
