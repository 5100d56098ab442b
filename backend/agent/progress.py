"""A progress line on stderr for large transfers.

On a terminal one line is redrawn in place (at most every 0.2 s); in a log file (not a
TTY) a line is written every 25 % so the log shows the transfer advancing without
flooding it.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

MiB = 1024 * 1024
LARGE_BYTES = 4 * MiB  # chosen because smaller files take well under a second on a LAN


class ProgressLine:
    """Callable ``(sent, total)`` that draws ``name: 12.0/50.0 MiB 24% 9.8 MiB/s``."""

    def __init__(
        self, name: str, *, stream: TextIO | None = None, min_bytes: int = LARGE_BYTES
    ) -> None:
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.min_bytes = min_bytes
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._t0 = time.monotonic()
        self._last_draw = 0.0
        self._last_quarter = -1
        self._drawn = False

    def __call__(self, sent: int, total: int) -> None:
        if total < self.min_bytes:
            return
        now = time.monotonic()
        done = sent >= total
        if self.tty:
            if not done and now - self._last_draw < 0.2:
                return
            self._last_draw = now
            self.stream.write("\r" + self._text(sent, total, now) + ("\n" if done else ""))
        else:
            quarter = 4 * sent // total
            if quarter == self._last_quarter:
                return
            self._last_quarter = quarter
            self.stream.write(self._text(sent, total, now) + "\n")
        self._drawn = True
        self.stream.flush()

    def _text(self, sent: int, total: int, now: float) -> str:
        rate = sent / max(now - self._t0, 1e-6) / MiB
        return (
            f"{self.name}: {sent / MiB:.1f}/{total / MiB:.1f} MiB "
            f"{100 * sent / total:3.0f}% {rate:.1f} MiB/s"
        )
