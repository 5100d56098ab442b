"""Admission of upload bodies: bounded, first come first served, big files rationed.

Receiving an upload costs CPU for every byte (multipart parsing, hashing, writing), so the
number received at once is bounded (``max_concurrent_uploads``). Beyond that a request
waits its turn, in arrival order, for up to ``upload_slot_wait_s`` before it gets 503 +
Retry-After: a shop-floor agent that retries after a fixed pause would otherwise lose its
place to whoever asks next, and a 10 MB trace could wait many pauses behind 50 MB captures.
Files above ``large_upload_bytes`` (by ``Content-Length``; unknown length counts as large)
also need one of ``max_large_uploads`` slots, so a batch of big AE captures from one
machine cannot take every slot from the small, frequent files of the others.

A slot must not be held by a sender that barely sends: 16 clients trickling a byte a second
held every slot for as long as they liked (the idle timeout only sees silence). So every
request body is paced (:class:`BodyPace`): after each ``upload_rate_window_s`` that the
server spent *waiting for the client* (time the server itself spends between reads is not
the sender's fault) at least ``upload_min_rate_bytes_s`` per second must have come, and the
whole body must be in ``upload_deadline_s`` after its first read, or the request ends with
408 and ``Connection: close`` and its slot is free again (like Apache's ``mod_reqtimeout``
``MinRate`` and nginx's ``client_body_timeout``).
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.settings import Settings

RETRY_AFTER_S = 5  # chosen: a few seconds of the queue draining at ~100 MB/s


class UploadSlots:
    """The receive slots of one app (one event loop: uvicorn runs one worker)."""

    def __init__(self, settings: Settings) -> None:
        self._total = asyncio.Semaphore(settings.max_concurrent_uploads)
        large = min(settings.max_large_uploads, settings.max_concurrent_uploads)
        self._large = asyncio.Semaphore(large)
        self.large_bytes = settings.large_upload_bytes
        self.wait_s = settings.upload_slot_wait_s
        self.max_waiting = 4 * settings.max_concurrent_uploads  # chosen: bounded sockets
        self.waiting = 0
        self.receiving = 0

    @asynccontextmanager
    async def admit(self, content_length: int | None) -> AsyncIterator[None]:
        """Hold a slot while the body is received; 503 when none frees up in time."""
        large = content_length is None or content_length > self.large_bytes
        gates = [self._large, self._total] if large else [self._total]
        if self.waiting >= self.max_waiting:
            raise _busy(f"busy: {self.receiving} uploads are being received, {self.waiting} wait")
        held: list[asyncio.Semaphore] = []
        self.waiting += 1
        try:
            loop = asyncio.get_running_loop()
            deadline = loop.time() + self.wait_s
            for gate in gates:
                if not gate.locked():
                    await gate.acquire()  # free: no wait (wait_for(timeout=0) would refuse)
                else:
                    left = deadline - loop.time()
                    if left <= 0:
                        raise TimeoutError
                    await asyncio.wait_for(gate.acquire(), timeout=left)
                held.append(gate)
        except TimeoutError:
            for gate in held:
                gate.release()
            raise _busy(f"busy: {self.receiving} uploads are being received; retry soon") from None
        finally:
            self.waiting -= 1
        self.receiving += 1
        try:
            yield
        finally:
            self.receiving -= 1
            for gate in held:
                gate.release()


def _busy(message: str) -> HTTPException:
    return HTTPException(503, message, headers={"Retry-After": str(RETRY_AFTER_S)})


class BodyPace:
    """Pure ASGI middleware: cut off request bodies that come too slowly or too long.

    The 408 is raised from ``receive()``, i.e. inside whatever reads the body (the upload
    spool, FastAPI's JSON body), so the route unwinds as for any other error: the spool file
    is removed and the upload slot released.
    """

    def __init__(
        self, app: ASGIApp, *, min_rate_bytes_s: int, window_s: float, deadline_s: float
    ) -> None:
        self.app = app
        self.min_rate_bytes_s = min_rate_bytes_s
        self.window_s = window_s
        self.deadline_s = deadline_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        paced = _PacedBody(receive, self.min_rate_bytes_s, self.window_s, self.deadline_s)
        await self.app(scope, paced.receive, send)


class _PacedBody:
    """One request's ``receive``, timed while the body is still coming."""

    def __init__(
        self, receive: Receive, min_rate_bytes_s: int, window_s: float, deadline_s: float
    ) -> None:
        self._receive = receive
        self.min_bytes = min_rate_bytes_s * window_s  # per window
        self.window_s = window_s
        self.deadline_s = deadline_s
        self.deadline: float | None = None  # loop time; set at the first read
        self.waited = 0.0  # seconds spent waiting for the client in this window
        self.got = 0  # bytes received in this window
        self.complete = False

    async def receive(self) -> Message:
        if self.complete:  # the body is in (or there was none): e.g. waiting for a disconnect
            return await self._receive()
        loop = asyncio.get_running_loop()
        if self.deadline is None:
            self.deadline = loop.time() + self.deadline_s
        deadline = self.deadline
        while True:
            started = loop.time()
            message: Message | None = None
            try:
                async with asyncio.timeout_at(min(started + self.window_s - self.waited, deadline)):
                    message = await self._receive()
            except TimeoutError:
                pass
            now = loop.time()
            self.waited += now - started
            if message is not None:
                if message["type"] == "http.request":
                    self.got += len(message.get("body", b""))
                    self.complete = not message.get("more_body", False)
                else:  # http.disconnect
                    self.complete = True
                if self.complete:
                    return message
            self._check(now, deadline)
            if message is not None:
                return message
            # A window ended while waiting, with enough bytes in it: wait on.

    def _check(self, now: float, deadline: float) -> None:
        if now >= deadline:
            raise _slow(
                f"request body not complete {self.deadline_s:g} s after it started; "
                "aborted (AXISWATCH_UPLOAD_DEADLINE_S)"
            )
        if self.waited >= self.window_s:
            if self.got < self.min_bytes:
                raise _slow(
                    f"request body too slow: {self.got} bytes in {self.waited:.1f} s, below "
                    f"the minimum of {self.min_bytes / self.window_s:g} bytes/s; aborted "
                    "(AXISWATCH_UPLOAD_MIN_RATE_BYTES_S)"
                )
            self.waited, self.got = 0.0, 0


def _slow(message: str) -> HTTPException:
    # Connection: close: the rest of a body we no longer read must not be parsed as the
    # next request, and the socket is freed too.
    return HTTPException(408, message, headers={"Connection": "close"})
