"""Keep the server's memory flat: large buffers go back to the OS when they are freed.

glibc's ``malloc`` raises its mmap threshold to the size of the last large block freed (up
to 32 MiB), so after a few 1-30 MiB upload chunks and AE records those blocks come from
the heap, and with one arena per busy thread (up to 8 per core) the freed space stays
mapped: under 20 concurrent uploaders the server's RSS climbed from 0.3 to 1.4 GB and
stayed there. A fixed 1 MiB threshold (every larger block mmap'd, unmapped on free) and two
arenas keep it near what is in use. Linux/glibc only; elsewhere this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

log = logging.getLogger(__name__)

# mallopt parameters (glibc malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_M_ARENA_MAX = -8

MMAP_THRESHOLD_BYTES = 1 << 20  # chosen: a 1 MiB upload chunk and anything larger is mmap'd
TRIM_THRESHOLD_BYTES = 8 << 20  # heap top above 8 MiB free is given back
ARENAS = 2  # chosen: one per core here; the GIL serialises most allocation anyway


def return_freed_memory() -> bool:
    """Set glibc's malloc to give large freed blocks back to the OS; ``False`` if not glibc."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    ok = all(
        mallopt(param, value) == 1
        for param, value in (
            (_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
            (_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
            (_M_ARENA_MAX, ARENAS),
        )
    )
    if not ok:
        log.warning("mallopt refused a setting; memory may not return to the OS promptly")
    return ok
