"""The uploader agent: watch a folder, queue each complete file durably, send it once.

The loop, one thread, every ``poll_s``:

1. **scan** the folder (``os.scandir``; dot-files and temporary names skipped) and note
   each file's size and mtime;
2. a file is **complete** when its size and mtime have not changed for ``settle_s`` —
   the CNC and the AE software write in bursts, and a half-written trace must not go out;
3. a complete file is hashed and **queued** (:class:`~backend.agent.queue.Queue`, fsync'd)
   with its metadata and a stable ``Idempotency-Key`` before anything is sent;
4. due queue entries are **sent** one at a time. A 2xx marks the entry stored; a 4xx
   marks it rejected with the server's message (final — logged, never retried); anything
   else (no connection, 5xx, 503 with ``Retry-After``...) defers it with exponential
   backoff and full jitter, and pauses sending until then, since the server is down for
   every file alike.
"""

from __future__ import annotations

import logging
import os
import random
import re
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from backend.agent.client import Outcome, file_sha256, idempotency_key, read_token, send_file
from backend.agent.progress import ProgressLine
from backend.agent.queue import Entry, Queue

log = logging.getLogger("axiswatch.agent")

# Names that are still being written by their producer (browsers, editors, rsync, Office).
TEMP_NAME = re.compile(r"(\.(tmp|part|partial|crdownload|swp)$)|(~$)|(^~\$)", re.IGNORECASE)
DIRECTIONS = {"+": "+", "p": "+", "pos": "+", "plus": "+", "-": "-", "n": "-", "m": "-"}
DIRECTIONS |= {"neg": "-", "minus": "-"}


@dataclass(frozen=True)
class Backoff:
    """Exponential backoff with full jitter: attempt ``n`` waits
    ``uniform(0, min(max_s, base_s * 2**(n-1)))``, at least ``min_s``; a server's
    ``Retry-After`` is honoured (never earlier, up to 10 % later to spread the herd)."""

    base_s: float = 1.0
    max_s: float = 60.0
    min_s: float = 0.1

    def delay(self, attempt: int, retry_after_s: float | None = None) -> float:
        if retry_after_s is not None:
            return retry_after_s * random.uniform(1.0, 1.1)
        ceiling = min(self.max_s, self.base_s * 2.0 ** max(attempt - 1, 0))
        return max(self.min_s, random.uniform(0.0, ceiling))


@dataclass(frozen=True)
class AgentConfig:
    url: str
    token_file: Path
    watch: Path
    machine: str
    state_dir: Path
    axis: str | None = None
    axis_from_name: re.Pattern[str] | None = None
    extra_fields: dict[str, str] = field(default_factory=dict)
    settle_s: float = 5.0
    poll_s: float = 1.0
    recursive: bool = False
    backoff: Backoff = field(default_factory=Backoff)
    timeout_s: float = 300.0


def fields_for(config: AgentConfig, path: Path) -> dict[str, str]:
    """The form fields of one file: machine, axis (fixed or from the name), and the
    optional ``direction`` / ``feed`` groups of the name pattern."""
    fields = {"machine": config.machine, **config.extra_fields}
    if config.axis:
        fields["axis"] = config.axis
    if config.axis_from_name is not None:
        match = config.axis_from_name.search(path.name)
        if match is None:
            log.warning("%s: name does not match --axis-from-name; sent without axis", path.name)
            return fields
        groups = match.groupdict()
        if groups.get("axis"):
            fields["axis"] = groups["axis"]
        if raw := groups.get("direction"):
            if (direction := DIRECTIONS.get(raw.lower())) is not None:
                fields["direction"] = direction
            else:
                log.warning("%s: direction %r in the name not understood", path.name, raw)
        if raw := groups.get("feed"):
            fields["feed_mm_min"] = raw
    return fields


def scan(folder: Path, *, recursive: bool = False) -> Iterator[tuple[Path, int, int]]:
    """``(path, size, mtime_ns)`` of the regular files in ``folder`` worth uploading."""
    try:
        with os.scandir(folder) as it:
            entries = list(it)
    except FileNotFoundError:
        return
    for e in entries:
        if e.name.startswith(".") or TEMP_NAME.search(e.name):
            continue
        try:
            if e.is_dir(follow_symlinks=False):
                if recursive:
                    yield from scan(Path(e.path), recursive=True)
                continue
            if not e.is_file():
                continue
            st = e.stat()
        except OSError:  # vanished between listing and stat
            continue
        yield Path(e.path).resolve(), st.st_size, st.st_mtime_ns


class Agent:
    """One watched folder, one queue, one server."""

    def __init__(
        self,
        config: AgentConfig,
        queue: Queue,
        *,
        client: httpx.Client | None = None,
        progress: Callable[[str], Callable[[int, int], None]] | None = None,
    ) -> None:
        self.config = config
        self.queue = queue
        self.client = client or httpx.Client(timeout=httpx.Timeout(config.timeout_s, connect=10.0))
        self.progress = progress or (lambda name: ProgressLine(name))
        self._known = queue.latest_by_path()
        self._settling: dict[Path, tuple[int, int, float]] = {}
        self._failures = 0  # consecutive failed attempts: the server's state, not a file's
        self._paused_until = 0.0

    # -- scanning -------------------------------------------------------------------

    def scan_once(self, now: float | None = None) -> int:
        """Queue every file that has become complete. Returns how many were queued."""
        now = time.monotonic() if now is None else now
        queued = 0
        seen = set()
        for path, size, mtime_ns in scan(self.config.watch, recursive=self.config.recursive):
            seen.add(path)
            if self._known.get(path) == (size, mtime_ns):
                continue
            last = self._settling.get(path)
            if last is None or last[:2] != (size, mtime_ns):
                self._settling[path] = (size, mtime_ns, now)
                continue
            if now - last[2] < self.config.settle_s:
                continue
            del self._settling[path]
            if self._enqueue(path, size, mtime_ns):
                queued += 1
        for gone in set(self._settling) - seen:
            del self._settling[gone]
        return queued

    def _enqueue(self, path: Path, size: int, mtime_ns: int) -> bool:
        if size == 0:
            log.info("%s: empty file, skipped", path.name)
            self._known[path] = (size, mtime_ns)
            return False
        try:
            sha = file_sha256(path)
            st = path.stat()
        except OSError as exc:
            log.warning("%s: cannot read (%s); will look again", path.name, exc)
            return False
        if (st.st_size, st.st_mtime_ns) != (size, mtime_ns):
            return False  # changed while hashing: not complete after all
        fields = fields_for(self.config, path)
        key = idempotency_key(sha, fields)
        entry_id = self.queue.enqueue(path, size, mtime_ns, sha, key, fields)
        self._known[path] = (size, mtime_ns)
        if entry_id is None:
            log.info("%s: same content queued before, not sent again", path.name)
            return False
        log.info("queued %s (%d bytes, sha256 %s…)", path.name, size, sha[:12])
        return True

    # -- sending --------------------------------------------------------------------

    def send_due(self, stop: threading.Event | None = None) -> int:
        """Send due entries until none is due, the server fails, or ``stop`` is set.
        Returns the number of entries finished (stored, rejected or gone)."""
        finished = 0
        while not (stop is not None and stop.is_set()):
            if time.time() < self._paused_until:
                break
            due = self.queue.due(limit=1)
            if not due:
                break
            if self._send(due[0]):
                finished += 1
            else:
                break
        return finished

    def _send(self, entry: Entry) -> bool:
        """One attempt; True if the entry is finished, False if it was deferred."""
        name = entry.path.name
        try:
            st = entry.path.stat()
        except FileNotFoundError:
            log.warning("%s: deleted before it could be sent", name)
            self.queue.finish(entry.id, "gone", status=None, message="file deleted before upload")
            return True
        if (st.st_size, st.st_mtime_ns) != (entry.size, entry.mtime_ns):
            # The content we hashed is gone; the scan queues the new content by itself.
            log.warning("%s: changed after it was queued; the new content is queued anew", name)
            self.queue.finish(entry.id, "gone", status=None, message="file changed before upload")
            self._known.pop(entry.path, None)
            return True
        try:
            token: str | None = read_token(self.config.token_file)
        except (OSError, ValueError) as exc:
            return self._defer(entry, Outcome("retry", None, f"cannot read token: {exc}"))
        log.info("sending %s (%d bytes, attempt %d)", name, entry.size, entry.attempts + 1)
        t0 = time.monotonic()
        outcome = send_file(
            self.client,
            self.config.url,
            entry.path,
            entry.fields,
            token=token,
            key=entry.key,
            progress=self.progress(name),
        )
        elapsed = time.monotonic() - t0
        if outcome.kind == "stored":
            if outcome.sha256 and outcome.sha256 != entry.sha256:
                log.warning(
                    "%s: the server hashed %s…, the queue %s… — the file changed while sent",
                    name,
                    outcome.sha256[:12],
                    entry.sha256[:12],
                )
            self.queue.finish(
                entry.id,
                "stored",
                status=outcome.status,
                message=outcome.message,
                upload_id=outcome.upload_id,
            )
            self._failures = 0
            log.info(
                "%s %s: upload %s, %s (%.1f s)",
                "stored" if outcome.created else "already stored",
                name,
                outcome.upload_id,
                outcome.body.get("status", "?"),
                elapsed,
            )
            return True
        if outcome.kind == "rejected":
            self.queue.finish(entry.id, "rejected", status=outcome.status, message=outcome.message)
            self._failures = 0
            log.error("rejected %s: %s %s — not retried", name, outcome.status, outcome.message)
            return True
        return self._defer(entry, outcome)

    def _defer(self, entry: Entry, outcome: Outcome) -> bool:
        self._failures += 1
        delay = self.config.backoff.delay(self._failures, outcome.retry_after_s)
        self._paused_until = time.time() + delay
        self.queue.defer(
            entry.id, self._paused_until, status=outcome.status, message=outcome.message
        )
        status = outcome.status if outcome.status is not None else "no answer"
        log.warning(
            "%s not sent (%s: %s); retry in %.1f s", entry.path.name, status, outcome.message, delay
        )
        return False

    # -- the loop ---------------------------------------------------------------------

    def run(self, stop: threading.Event, *, once: bool = False) -> int:
        """Poll until ``stop`` is set. With ``once``, return as soon as every file present
        has settled and the queue holds nothing pending (rejected files count as done).
        Returns the number of entries finished."""
        log.info(
            "watching %s for %s (settle %.1f s, poll %.1f s), queue %s",
            self.config.watch,
            self.config.url,
            self.config.settle_s,
            self.config.poll_s,
            self.queue.path,
        )
        finished = 0
        while not stop.is_set():
            self.scan_once()
            finished += self.send_due(stop)
            if once and not self._settling and self.queue.next_due_at() is None:
                break
            wait = self.config.poll_s
            if (due := self.queue.next_due_at()) is not None:
                next_send = max(due, self._paused_until)
                wait = min(wait, max(next_send - time.time(), 0.0))
            stop.wait(max(wait, 0.05))
        return finished

    def close(self) -> None:
        self.client.close()
