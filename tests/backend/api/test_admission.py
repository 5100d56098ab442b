"""Upload admission: bounded, first come first served, big files rationed, 503 on timeout."""

from __future__ import annotations

import asyncio

import pytest
from fastapi import HTTPException

from backend.api.admission import UploadSlots
from backend.settings import Settings


def slots(total: int, large: int, wait_s: float) -> UploadSlots:
    return UploadSlots(
        Settings(
            max_concurrent_uploads=total,
            max_large_uploads=large,
            large_upload_bytes=1000,
            upload_slot_wait_s=wait_s,
        )
    )


def test_a_waiting_request_gets_the_next_free_slot_in_arrival_order() -> None:
    async def run() -> list[str]:
        s = slots(1, 1, 5.0)
        order: list[str] = []

        async def upload(name: str, hold_s: float) -> None:
            async with s.admit(10):
                order.append(name)
                await asyncio.sleep(hold_s)

        first = asyncio.create_task(upload("a", 0.2))
        await asyncio.sleep(0.01)
        rest = [asyncio.create_task(upload(n, 0.01)) for n in "bcd"]
        await asyncio.gather(first, *rest)
        return order

    assert asyncio.run(run()) == ["a", "b", "c", "d"]


def test_no_slot_in_time_is_503_with_retry_after() -> None:
    async def run() -> HTTPException:
        s = slots(1, 1, 0.1)
        async with s.admit(10):
            with pytest.raises(HTTPException) as busy:
                async with s.admit(10):
                    pass
        async with s.admit(10):  # the refused request left no slot taken
            pass
        return busy.value

    busy = asyncio.run(run())
    assert busy.status_code == 503 and busy.headers == {"Retry-After": "5"}


def test_big_files_share_their_own_slots_small_ones_pass() -> None:
    async def run() -> tuple[bool, bool]:
        s = slots(4, 1, 0.1)
        async with s.admit(5000):  # one large upload holds the only large slot
            async with s.admit(500):  # a small one still gets in at once
                small_in = True
            try:
                async with s.admit(None):  # unknown length counts as large
                    large_in = True
            except HTTPException:
                large_in = False
        return small_in, large_in

    assert asyncio.run(run()) == (True, False)
