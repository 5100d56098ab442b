"""The shop-floor uploader: a folder-watching agent and one-off uploads to AxisWatch.

- :mod:`backend.agent.client` — one streamed multipart upload and its classified outcome;
- :mod:`backend.agent.queue` — the durable queue (SQLite, fsync'd) in the state directory;
- :mod:`backend.agent.agent` — the polling loop: settle, queue, send with backoff;
- :mod:`backend.agent.progress` — the stderr progress line for large files.

Talks to the server only over HTTP; imports nothing of the server.
"""

from backend.agent.agent import Agent, AgentConfig, Backoff, fields_for, scan
from backend.agent.client import Outcome, file_sha256, idempotency_key, read_token, send_file
from backend.agent.queue import Entry, Queue, QueueLockedError

__all__ = [
    "Agent",
    "AgentConfig",
    "Backoff",
    "Entry",
    "Outcome",
    "Queue",
    "QueueLockedError",
    "fields_for",
    "file_sha256",
    "idempotency_key",
    "read_token",
    "scan",
    "send_file",
]
