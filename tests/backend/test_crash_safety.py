"""Crash safety: SIGKILL the server under concurrent uploads, round after round.

The harness runs a real server on a real SQLite file, several uploader threads posting
valid files (``.npy`` AE records with ``sample_rate_hz``, some of them ~3 MiB, and
SINUMERIK trace XML), and kills the server with SIGKILL at a random moment in each
round. Right after each kill,
before anything restarts, a copy of the database file (with its WAL) is opened and checked:

- ``PRAGMA integrity_check`` is ``ok``;
- every upload that got a 2xx is there, under its SHA-256, with complete content (its
  blob file, or ``upload_chunks`` in ``seq`` order, re-hashed), its AE samples files whole,
  and its ``Idempotency-Key`` row;
- no content is stored twice.

After each restart every uploader first re-sends one already acknowledged request with
the same ``Idempotency-Key`` (it must come back 200 with the first upload's id), then the
requests the kill cut off, byte for byte (200 when the killed request had committed, 201
when not) — never a second row.

A harness that cannot fail proves nothing, so it has a knob read only here:
``AXISWATCH_HARNESS_UNSAFE_ACK=1`` makes the harness count a request as acknowledged as soon
as it is sent — what a server that answers before its commit would make a client believe —
and :func:`test_the_harness_detects_loss_when_acknowledging_before_commit` shows that the
same checks then report lost uploads. ``AXISWATCH_HARNESS_SERVER_ENV="K=V K2=V2"`` passes
extra environment to the server (for a server-side unsafe knob, e.g.
``AXISWATCH_UNSAFE_ACK_BEFORE_COMMIT=1``), and ``AXISWATCH_CRASH_ROUNDS`` sets the number
of rounds (default 3, about 30 s; e.g. 15 for a long run).
"""

from __future__ import annotations

import hashlib
import os
import random
import shutil
import signal
import sqlite3
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest

from backend.agent.client import read_token
from backend.demo_traces import simulated_trace_xml
from backend.services.uploads import scoped_key
from tests.backend.agent_support import make_token_file, npy_bytes
from tests.backend.stored import stored_content
from tests.conftest import Server, start_server

ROUNDS = int(os.environ.get("AXISWATCH_CRASH_ROUNDS", "3"))


@dataclass(frozen=True)
class Attempt:
    """One upload request, kept so that it can be re-sent byte for byte."""

    key: str
    filename: str
    content: bytes
    fields: dict[str, str]

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.content).hexdigest()


@dataclass
class Report:
    rounds: int = 0
    acked: int = 0
    unanswered: int = 0  # requests cut off by a kill (no response)
    retried_200: int = 0  # re-sent after a restart: the killed request had committed
    retried_201: int = 0  # re-sent after a restart: it had not
    resent_acked: int = 0  # acknowledged requests re-sent with the same key
    lost: list[str] = field(default_factory=list)
    corrupt: list[str] = field(default_factory=list)
    integrity: list[str] = field(default_factory=list)
    duplicates: list[str] = field(default_factory=list)
    key_failures: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def failures(self) -> list[str]:
        return [
            *(f"lost {k}" for k in self.lost),
            *(f"corrupt {k}" for k in self.corrupt),
            *(f"integrity {k}" for k in self.integrity),
            *(f"duplicate {k}" for k in self.duplicates),
            *(f"idempotency {k}" for k in self.key_failures),
            *(f"error {k}" for k in self.errors),
        ]

    def summary(self) -> str:
        return (
            f"rounds={self.rounds} acked={self.acked} unanswered={self.unanswered} "
            f"retried_200={self.retried_200} retried_201={self.retried_201} "
            f"resent_acked={self.resent_acked} lost={len(self.lost)} "
            f"corrupt={len(self.corrupt)} integrity_failures={len(self.integrity)} "
            f"duplicates={len(self.duplicates)} key_failures={len(self.key_failures)} "
            f"errors={len(self.errors)}"
        )


class Harness:
    def __init__(self, tmp: Path, *, uploaders: int = 4, seed: int | None = None) -> None:
        self.tmp = tmp
        self.data_dir = tmp / "data"
        self.uploaders = uploaders
        self.rng = random.Random(seed)
        self.unsafe_ack = os.environ.get("AXISWATCH_HARNESS_UNSAFE_ACK") == "1"
        extra = os.environ.get("AXISWATCH_HARNESS_SERVER_ENV", "").split()
        self.server_env = dict(kv.split("=", 1) for kv in extra if "=" in kv)
        self.report = Report()
        self.acked: dict[str, tuple[Attempt, int | None]] = {}  # key -> (attempt, upload id)
        self.unanswered: list[Attempt] = []
        self.lock = threading.Lock()
        self.answered = threading.Event()  # a 2xx arrived in this round
        self.counter = 0
        self.url = ""
        self.token = ""
        # Trace XML is slow to simulate: two made once, each upload made unique by
        # trailing whitespace after the root element (still the same valid document).
        self.traces = [simulated_trace_xml("Y1", duration_s=1.0, seed=s) for s in (1, 2)]

    # -- one request ----------------------------------------------------------------

    def new_attempt(self) -> Attempt:
        with self.lock:
            self.counter += 1
            n = self.counter
        key = f"crash-{os.getpid()}-{n:06d}-{self.rng.getrandbits(32):08x}"
        if n % 8 == 0:
            content = self.traces[n % 2] + b"\n" * n
            return Attempt(key, f"Y1_{n}.xml", content, {"machine": "GEISS", "axis": "Y1"})
        # Mostly small; every 5th ~3 MiB, i.e. several 1 MiB content rows, so a kill can
        # land mid-body and the audit checks multi-row content.
        samples = 750_000 if n % 5 == 0 else self.rng.randrange(500, 20_000)
        content = npy_bytes(seed=10_000 * os.getpid() + n, n=samples)
        fields = {"machine": "GEISS", "axis": "Y1", "sample_rate_hz": "1000000"}
        return Attempt(key, f"ae_{n}.npy", content, fields)

    def post(self, client: httpx.Client, attempt: Attempt) -> httpx.Response | None:
        headers = {"Idempotency-Key": attempt.key, "Authorization": f"Bearer {self.token}"}
        try:
            return client.post(
                self.url + "/api/v1/uploads",
                data=attempt.fields,
                files={"file": (attempt.filename, attempt.content)},
                headers=headers,
            )
        except httpx.HTTPError:
            return None

    def send_new(self, client: httpx.Client) -> None:
        attempt = self.new_attempt()
        if self.unsafe_ack:  # the deliberate bug: believed stored before any answer
            with self.lock:
                self.acked[attempt.key] = (attempt, None)
        response = self.post(client, attempt)
        if response is None or response.status_code >= 500:
            if not self.unsafe_ack:
                with self.lock:
                    self.unanswered.append(attempt)
                    self.report.unanswered += 1
            return
        self.record(attempt, response, retried=False)

    def record(self, attempt: Attempt, response: httpx.Response, *, retried: bool) -> None:
        if response.status_code not in (200, 201):
            with self.lock:
                self.report.errors.append(f"{attempt.key}: {response.status_code} {response.text}")
            return
        body = response.json()
        with self.lock:
            if body.get("sha256") != attempt.sha256:
                self.report.corrupt.append(f"{attempt.key}: answered sha256 {body.get('sha256')}")
            if retried:
                if response.status_code == 200:
                    self.report.retried_200 += 1
                else:
                    self.report.retried_201 += 1
            self.acked[attempt.key] = (attempt, int(body["id"]))
        self.answered.set()

    def uploader(self, stop: threading.Event, retry: list[Attempt], resend: Attempt | None) -> None:
        with httpx.Client(timeout=20) as client:
            if resend is not None:
                first_id = self.acked[resend.key][1]
                response = self.post(client, resend)
                if response is not None and response.status_code < 500:
                    with self.lock:
                        self.report.resent_acked += 1
                        got = response.json().get("id") if response.status_code == 200 else None
                        if response.status_code != 200 or got != first_id:
                            self.report.key_failures.append(
                                f"{resend.key}: re-sent got {response.status_code} id {got}, "
                                f"first id {first_id}"
                            )
            for attempt in retry:  # requests the last kill cut off, byte for byte
                response = self.post(client, attempt)
                if response is None or response.status_code >= 500:
                    with self.lock:
                        self.unanswered.append(attempt)
                    continue
                self.record(attempt, response, retried=True)
            while not stop.is_set():
                self.send_new(client)

    # -- rounds ---------------------------------------------------------------------

    def start(self) -> Server:
        server = start_server(self.data_dir, env=self.server_env)
        self.url = server.url
        if not self.token:
            self.token = read_token(make_token_file(self.data_dir, self.tmp / "token"))
        return server

    def round(self, n: int) -> None:
        server = self.start()
        with self.lock:
            retry, self.unanswered = self.unanswered, []
            acked_keys = [k for k, (_, uid) in self.acked.items() if uid is not None]
        stop = threading.Event()
        threads = []
        for i in range(self.uploaders):
            resend = None
            if acked_keys and not self.unsafe_ack:
                resend = self.acked[self.rng.choice(acked_keys)][0]
            threads.append(
                threading.Thread(
                    target=self.uploader, args=(stop, retry[i :: self.uploaders], resend)
                )
            )
        self.answered.clear()
        for t in threads:
            t.start()
        # Traffic first (a loaded machine can take seconds for the first answer), then a
        # random moment in it.
        self.answered.wait(timeout=60)
        time.sleep(self.rng.uniform(0.3, 2.0))
        # No new request after this; the ones in flight are cut off by the kill.
        stop.set()
        server.process.send_signal(signal.SIGKILL)
        server.process.wait()
        for t in threads:
            t.join()
        self.report.rounds = n
        self.check(f"round {n}")

    def check(self, when: str) -> None:
        """Open a copy of the killed server's files (WAL included) and audit it."""
        copy = self.tmp / "audit"
        shutil.rmtree(copy, ignore_errors=True)
        copy.mkdir()
        for suffix in ("", "-wal"):
            src = self.data_dir / f"axiswatch.db{suffix}"
            if src.exists():
                shutil.copyfile(src, copy / src.name)
        if (self.data_dir / "blobs").exists():  # immutable files: audited where they are
            (copy / "blobs").symlink_to(self.data_dir / "blobs")
        con = sqlite3.connect(copy / "axiswatch.db")  # read-write: replays the WAL copy
        try:
            result = con.execute("PRAGMA integrity_check").fetchone()[0]
            if result != "ok":
                self.report.integrity.append(f"{when}: {result}")
            for sha, count in con.execute(
                "SELECT sha256, count(*) FROM uploads GROUP BY sha256 HAVING count(*) > 1"
            ):
                self.report.duplicates.append(f"{when}: {sha} x{count}")
            with self.lock:
                acked = list(self.acked.items())
            self.report.acked = len(acked)
            lost = set(self.report.lost)
            for key, (attempt, upload_id) in acked:
                if key in lost:
                    continue
                row = con.execute(
                    "SELECT id, size_bytes FROM uploads WHERE sha256 = ?", (attempt.sha256,)
                ).fetchone()
                if row is None:
                    self.report.lost.append(key)
                    continue
                data = stored_content(con, row[0])
                if hashlib.sha256(data).hexdigest() != attempt.sha256 or row[1] != len(data):
                    self.report.corrupt.append(f"{when}: {key} content does not match")
                for samples_key, first, n in con.execute(
                    "SELECT samples_key, samples_offset, n FROM ae_records "
                    "WHERE upload_id = ? AND samples_key IS NOT NULL",
                    (row[0],),
                ):
                    path = copy / "blobs" / samples_key
                    if not path.exists() or path.stat().st_size < 4 * (first + n):
                        self.report.corrupt.append(f"{when}: {key} samples file short/missing")
                if upload_id is not None and row[0] != upload_id:
                    self.report.corrupt.append(f"{when}: {key} id {row[0]}, answered {upload_id}")
                if upload_id is not None:
                    # stored scoped to the client, the token known by its name or prefix
                    (owner,) = con.execute(
                        "SELECT coalesce(nullif(name, ''), prefix) FROM api_tokens "
                        "WHERE prefix = ?",
                        (self.token[:10],),
                    ).fetchone()
                    scoped = scoped_key(key, f"token:{owner}")
                    mapped = con.execute(
                        "SELECT upload_id FROM idempotency_keys WHERE key = ?", (scoped,)
                    ).fetchone()
                    if mapped is None or mapped[0] != row[0]:
                        self.report.key_failures.append(f"{when}: {key} -> {mapped}")
        finally:
            con.close()

    def run(self, rounds: int, *, stop_at_first_loss: bool = False) -> Report:
        """``rounds`` kill rounds; the audit after the last kill is the final one. The
        requests the last kill cut off stay in :attr:`unanswered` (each earlier round's
        were re-sent at the start of the next)."""
        for n in range(1, rounds + 1):
            self.round(n)
            if stop_at_first_loss and self.report.lost:
                break
        return self.report


def test_no_acknowledged_upload_is_lost_across_sigkills(tmp_path: Path) -> None:
    harness = Harness(tmp_path)
    report = harness.run(ROUNDS)
    print("CRASH", report.summary())
    assert report.failures() == [], report.summary()
    assert report.acked >= 2 * ROUNDS, report.summary()
    # The kills must have landed mid-request, or the rounds tested nothing.
    assert report.unanswered >= 1, report.summary()
    assert report.retried_200 + report.retried_201 + len(harness.unanswered) == report.unanswered
    assert report.resent_acked >= 1, report.summary()  # the key check really ran


def test_the_harness_detects_loss_when_acknowledging_before_commit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("AXISWATCH_HARNESS_UNSAFE_ACK", "1")
    report = Harness(tmp_path).run(3, stop_at_first_loss=True)
    print("CRASH(unsafe)", report.summary())
    assert report.lost, f"the harness missed the deliberate loss: {report.summary()}"
