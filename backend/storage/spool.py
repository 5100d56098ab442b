"""Stream a multipart upload to a spool file, hashing as it goes.

The request body is never held in memory: the ``file`` part goes to
``<data_dir>/spool/<random>.part`` in 1 MiB writes while its SHA-256 is computed; the
small form fields are collected (each capped). A body over the route's limit is refused
with 413 as soon as ``Content-Length`` says so, or as soon as the counted bytes pass it
for a chunked body.

The writing and hashing run in a worker thread, a MiB at a time (both release the GIL):
on the event loop they took ~70 % of its time under 20 concurrent uploaders, and every
other request waited behind them. The spool file is not fsync'd here: it is not
acknowledged data (the blob store fsyncs it before the commit that names it, and on
PostgreSQL its bytes go into the database).
"""

from __future__ import annotations

import asyncio
import hashlib
import secrets
import shutil
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.exceptions import HTTPException

from backend.ingest.sniff import HEAD_BYTES

SPOOL_SUFFIX = ".part"
MAX_FIELD_BYTES = 4096
MAX_FIELDS = 32


class SpoolError(Exception):
    """A request that cannot be spooled; carries the HTTP status and a message."""

    def __init__(self, status_code: int, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.status_code = status_code
        self.message = message
        self.field = field


@dataclass
class SpooledFile:
    path: Path
    filename: str
    size: int
    sha256: str
    head: bytes


@dataclass
class SpooledRequest:
    fields: dict[str, str] = field(default_factory=dict)
    file: SpooledFile | None = None

    def discard(self) -> None:
        if self.file is not None:
            self.file.path.unlink(missing_ok=True)


def sweep(spool_dir: Path) -> int:
    """Delete spool files left by a crash (they were never acknowledged). Returns the count."""
    spool_dir.mkdir(parents=True, exist_ok=True)
    removed = 0
    for leftover in spool_dir.glob("*" + SPOOL_SUFFIX):
        leftover.unlink(missing_ok=True)
        removed += 1
    for scratch in spool_dir.glob("axiswatch-*"):  # a parser's scratch dir (symlinks only)
        if scratch.is_dir():
            shutil.rmtree(scratch, ignore_errors=True)
    return removed


FLUSH_BYTES = 1 << 20  # chosen: one thread hand-off per MiB (~0.1 ms) against ~5 ms of work


class _PartCollector:
    """Callbacks for python-multipart's streaming parser."""

    def __init__(self, spool_dir: Path, file_field: str) -> None:
        self.spool_dir = spool_dir
        self.file_field = file_field
        self.result = SpooledRequest()
        self._header_field = b""
        self._header_value = b""
        self._headers: dict[bytes, bytes] = {}
        self._name: str | None = None
        self._filename: str | None = None
        self._value = bytearray()
        self._out: BinaryIO | None = None
        self._path: Path | None = None
        self._hash = hashlib.sha256()
        self._size = 0
        self._head = bytearray()
        self._pending = bytearray()  # file bytes not yet written and hashed

    def callbacks(self) -> dict[str, object]:
        return {
            "on_part_begin": self.on_part_begin,
            "on_header_field": self.on_header_field,
            "on_header_value": self.on_header_value,
            "on_header_end": self.on_header_end,
            "on_headers_finished": self.on_headers_finished,
            "on_part_data": self.on_part_data,
            "on_part_end": self.on_part_end,
        }

    def on_part_begin(self) -> None:
        self._headers = {}
        self._name = None
        self._filename = None
        self._value = bytearray()

    def on_header_field(self, data: bytes, start: int, end: int) -> None:
        self._header_field += data[start:end]

    def on_header_value(self, data: bytes, start: int, end: int) -> None:
        self._header_value += data[start:end]

    def on_header_end(self) -> None:
        self._headers[self._header_field.lower()] = self._header_value
        self._header_field = b""
        self._header_value = b""

    def on_headers_finished(self) -> None:
        disposition, options = parse_options_header(self._headers.get(b"content-disposition", b""))
        if disposition != b"form-data" or b"name" not in options:
            raise SpoolError(400, "multipart part without a Content-Disposition name")
        self._name = options[b"name"].decode("utf-8", "replace")
        if self._name == self.file_field:
            if self.result.file is not None or self._out is not None:
                raise SpoolError(422, "more than one 'file' part; send one file per request")
            raw = options.get(b"filename", b"")
            self._filename = raw.decode("utf-8", "replace")
            self.spool_dir.mkdir(parents=True, exist_ok=True)
            self._path = self.spool_dir / (secrets.token_hex(16) + SPOOL_SUFFIX)
            self._out = open(self._path, "xb")  # noqa: SIM115 - closed in on_part_end/close
        elif b"filename" in options:
            raise SpoolError(
                422,
                f"unexpected file part '{self._name}'; send the file in the part named "
                f"'{self.file_field}'",
                field=self.file_field,
            )
        elif len(self.result.fields) >= MAX_FIELDS:
            raise SpoolError(422, f"too many form fields (at most {MAX_FIELDS})")

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self._out is not None:
            chunk = memoryview(data)[start:end]
            self._pending += chunk
            self._size += len(chunk)
            if len(self._head) < HEAD_BYTES:
                self._head += chunk[: HEAD_BYTES - len(self._head)]
        else:
            self._value += data[start:end]
            if len(self._value) > MAX_FIELD_BYTES:
                raise SpoolError(
                    422,
                    f"form field '{self._name}' is longer than {MAX_FIELD_BYTES} bytes",
                    field=self._name,
                )

    @property
    def pending_bytes(self) -> int:
        return len(self._pending)

    def flush(self) -> None:
        """Write and hash the pending file bytes (in a worker thread: no event loop state)."""
        if self._out is not None and self._pending:
            self._out.write(self._pending)
            self._hash.update(self._pending)
            self._pending.clear()

    def on_part_end(self) -> None:
        if self._out is not None and self._path is not None:
            self.flush()
            self._out.close()
            self._out = None
            self.result.file = SpooledFile(
                path=self._path,
                filename=self._filename or "",
                size=self._size,
                sha256=self._hash.hexdigest(),
                head=bytes(self._head),
            )
        elif self._name is not None:
            self.result.fields[self._name] = self._value.decode("utf-8", "replace").strip()

    def close(self) -> None:
        """Remove a half-written spool file (on error)."""
        if self._out is not None:
            self._out.close()
            self._out = None
        if self._path is not None and self.result.file is None:
            self._path.unlink(missing_ok=True)


async def spool_multipart(
    content_type: str | None,
    content_length: str | None,
    body: AsyncIterator[bytes],
    *,
    spool_dir: Path,
    max_bytes: int,
    file_field: str = "file",
    idle_timeout_s: float | None = None,
) -> SpooledRequest:
    """Parse a ``multipart/form-data`` body as it arrives; the file part goes to disk."""
    media, options = parse_options_header(content_type or "")
    if media != b"multipart/form-data" or b"boundary" not in options:
        raise SpoolError(415, "expected a multipart/form-data body with a 'file' part")
    if content_length is not None:
        try:
            declared = int(content_length)
        except ValueError as exc:
            raise SpoolError(400, "Content-Length is not an integer") from exc
        if declared > max_bytes:
            raise SpoolError(
                413, f"request body of {declared} bytes exceeds the limit of {max_bytes}"
            )

    collector = _PartCollector(spool_dir, file_field)
    parser = MultipartParser(options[b"boundary"], collector.callbacks())  # type: ignore[arg-type]
    received = 0
    chunks = aiter(body)
    try:
        while True:
            try:
                chunk = await asyncio.wait_for(anext(chunks), idle_timeout_s)
            except StopAsyncIteration:
                break
            except TimeoutError:
                raise SpoolError(
                    408, f"no data received for {idle_timeout_s:g} s; upload aborted"
                ) from None
            received += len(chunk)
            if received > max_bytes:
                raise SpoolError(413, f"request body exceeds the limit of {max_bytes} bytes")
            parser.write(chunk)
            if collector.pending_bytes >= FLUSH_BYTES:
                await asyncio.to_thread(collector.flush)
        parser.finalize()
    except (SpoolError, HTTPException):  # HTTPException: from receive(), e.g. a 408 (BodyPace)
        collector.close()
        collector.result.discard()
        raise
    except Exception as exc:  # python-multipart raises its own errors for malformed bodies
        collector.close()
        collector.result.discard()
        raise SpoolError(400, f"malformed multipart body: {exc}") from exc
    collector.close()
    return collector.result
