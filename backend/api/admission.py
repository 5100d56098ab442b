"""Admission of upload bodies: bounded, first come first served, big files rationed.

Receiving an upload costs CPU for every byte (multipart parsing, hashing, writing), so the
number received at once is bounded (``max_concurrent_uploads``). Beyond that a request
waits its turn, in arrival order, for up to ``upload_slot_wait_s`` before it gets 503 +
Retry-After: a shop-floor agent that retries after a fixed pause would otherwise lose its
place to whoever asks next, and a 10 MB trace could wait many pauses behind 50 MB captures.
Files above ``large_upload_bytes`` (by ``Content-Length``; unknown length counts as large)
also need one of ``max_large_uploads`` slots, so a batch of big AE captures from one
machine cannot take every slot from the small, frequent files of the others.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import HTTPException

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
