"""One upload over HTTP: a streamed multipart body, a Bearer token, a classified outcome.

The file is never read whole: the multipart body is a generator of fixed-size chunks with
an exact ``Content-Length`` computed up front (so the server can refuse an oversize body
with 413 before reading it), and each chunk advances a progress callback.

Outcomes are sorted into three kinds, because an agent must act differently on each:

- ``stored``: a 2xx — the server committed the upload (201 new, 200 seen before);
- ``rejected``: a 4xx about the request itself — final, retrying cannot help;
- ``retry``: the server was unreachable, timed out, answered 5xx/503, 408 or 429, or
  refused the credentials (401/403: a token problem is fixed by an operator, not by
  dropping files) — the same request, with the same ``Idempotency-Key``, is sent later.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from email.utils import parsedate_to_datetime
from pathlib import Path
from typing import Literal
from urllib.parse import quote

import httpx

CHUNK_BYTES = 256 * 1024
UPLOADS_PATH = "/api/v1/uploads"
# Statuses that say "not now" rather than "never".
RETRY_STATUSES = frozenset({401, 403, 408, 425, 429})
MAX_RETRY_AFTER_S = 3600.0  # chosen because a longer hint is a misconfiguration, not a plan

Progress = Callable[[int, int], None]  # (bytes sent, total bytes)


@dataclass(frozen=True)
class Outcome:
    """What became of one attempt."""

    kind: Literal["stored", "rejected", "retry"]
    status: int | None  # HTTP status, None when no response arrived
    message: str
    upload_id: int | None = None
    sha256: str | None = None
    created: bool = False
    retry_after_s: float | None = None
    body: dict[str, object] = field(default_factory=dict)


def file_sha256(path: Path, chunk_bytes: int = 1024 * 1024) -> str:
    """SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while chunk := f.read(chunk_bytes):
            digest.update(chunk)
    return digest.hexdigest()


def idempotency_key(sha256: str, fields: Mapping[str, str]) -> str:
    """A stable key for "this content with this metadata": the same file retried after a
    crash or restart carries the same key, so the server stores it once.

    ``aw1-`` + 64 hex digits: inside the server's 8-128 characters of ``A-Za-z0-9._:-``.
    """
    meta = "\n".join(f"{k}={v}" for k, v in sorted(fields.items()))
    return "aw1-" + hashlib.sha256(f"{sha256}\n{meta}".encode()).hexdigest()


def read_token(token_file: Path) -> str:
    """The Bearer token: the file's first non-empty line. Re-read on every request, so a
    replaced token takes effect without restarting the agent."""
    for line in token_file.read_text(encoding="utf-8").splitlines():
        if line.strip():
            return line.strip()
    raise ValueError(f"token file {token_file} is empty")


def parse_retry_after(value: str | None) -> float | None:
    """``Retry-After`` in seconds (delta-seconds or an HTTP date), None if absent or bad."""
    if not value:
        return None
    value = value.strip()
    if re.fullmatch(r"\d+(\.\d+)?", value):
        return min(float(value), MAX_RETRY_AFTER_S)
    try:
        when = parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return min(max((when - datetime.now(UTC)).total_seconds(), 0.0), MAX_RETRY_AFTER_S)


class MultipartBody:
    """A ``multipart/form-data`` body streamed from a file: fields first, then ``file``."""

    def __init__(
        self,
        path: Path,
        fields: Mapping[str, str],
        *,
        filename: str | None = None,
        chunk_bytes: int = CHUNK_BYTES,
    ) -> None:
        self.path = path
        self.boundary = "axiswatch-" + secrets.token_hex(16)
        self.chunk_bytes = chunk_bytes
        name = filename if filename is not None else path.name
        parts = []
        for key, value in fields.items():
            parts.append(
                f'--{self.boundary}\r\nContent-Disposition: form-data; name="{_q(key)}"'
                f"\r\n\r\n{value}\r\n".encode()
            )
        parts.append(
            f'--{self.boundary}\r\nContent-Disposition: form-data; name="file"; '
            f"filename=\"{_q(name)}\"; filename*=UTF-8''{quote(name)}\r\n"
            "Content-Type: application/octet-stream\r\n\r\n".encode()
        )
        self.head = b"".join(parts)
        self.tail = f"\r\n--{self.boundary}--\r\n".encode()
        self.file_size = path.stat().st_size
        self.length = len(self.head) + self.file_size + len(self.tail)

    @property
    def content_type(self) -> str:
        return f"multipart/form-data; boundary={self.boundary}"

    def chunks(self, progress: Progress | None = None) -> Iterator[bytes]:
        sent = 0
        yield self.head
        with self.path.open("rb") as f:
            remaining = self.file_size  # never more than the announced length
            while remaining > 0 and (chunk := f.read(min(self.chunk_bytes, remaining))):
                remaining -= len(chunk)
                sent += len(chunk)
                if progress is not None:
                    progress(sent, self.file_size)
                yield chunk
        if remaining:
            raise OSError(f"{self.path} shrank while it was being sent")
        yield self.tail


def _q(text: str) -> str:
    """Quote a header parameter value (no CR/LF/quote can break out of it)."""
    return text.replace("\\", "\\\\").replace('"', "%22").replace("\r", "").replace("\n", "")


def send_file(
    client: httpx.Client,
    url: str,
    path: Path,
    fields: Mapping[str, str],
    *,
    token: str | None,
    key: str,
    progress: Progress | None = None,
) -> Outcome:
    """POST one file to ``url`` + ``/api/v1/uploads`` and classify the answer."""
    body = MultipartBody(path, fields)
    headers = {
        "Content-Type": body.content_type,
        "Content-Length": str(body.length),
        "Idempotency-Key": key,
        "Accept": "application/json",
    }
    if token:
        headers["Authorization"] = f"Bearer {token}"
    try:
        response = client.post(
            url.rstrip("/") + UPLOADS_PATH, content=body.chunks(progress), headers=headers
        )
    except httpx.HTTPError as exc:  # refused, reset, timed out, DNS...
        return Outcome("retry", None, f"{type(exc).__name__}: {exc}".strip(": "))
    except OSError as exc:  # the file itself failed us mid-send (shrank, unreadable)
        return Outcome("retry", None, f"reading {path.name}: {exc}")
    return classify(response)


def classify(response: httpx.Response) -> Outcome:
    """Sort a response into stored / rejected / retry, keeping the server's message."""
    status = response.status_code
    try:
        payload = response.json()
    except ValueError:
        payload = None
    body = payload if isinstance(payload, dict) else {}
    if 200 <= status < 300:
        upload_id = body.get("id")
        return Outcome(
            "stored",
            status,
            "stored" if status == 201 else "already stored",
            upload_id=upload_id if isinstance(upload_id, int) else None,
            sha256=str(body.get("sha256")) if body.get("sha256") else None,
            created=status == 201,
            body=body,
        )
    message = _message(body, response.text)
    retry_after = parse_retry_after(response.headers.get("retry-after"))
    if status >= 500 or status in RETRY_STATUSES:
        return Outcome("retry", status, message, retry_after_s=retry_after, body=body)
    return Outcome("rejected", status, message, body=body)


def _message(body: Mapping[str, object], text: str) -> str:
    detail = body.get("detail")
    if detail is None:
        return text.strip()[:500] or "(no message)"
    message = detail if isinstance(detail, str) else repr(detail)
    if body.get("field"):
        message += f" (field {body['field']})"
    return message
