"""gzip for the app's text responses: JSON, the page, its scripts and stylesheets.

Starlette's :class:`~starlette.middleware.gzip.GZipMiddleware`, which leaves alone
responses that are small, already encoded (the hashed static assets and the API docs'
assets come gzipped once, see ``routes/frontend.py``), partial (206), server-sent events,
and the binary types below: a stored upload or a viser recording (``octet-stream``) is
sent as stored, and compressing it would cost CPU for little. A streamed response is
compressed chunk by chunk (each chunk flushed), so nothing is held back; request bodies
(uploads) are not touched.
"""

from __future__ import annotations

from fastapi import FastAPI
from starlette.middleware.gzip import DEFAULT_EXCLUDED_CONTENT_TYPES, GZipMiddleware

# Below ~1 KB the gzip header and the CPU cost more than the bytes saved.
MINIMUM_SIZE = 1024
# Level 1, chosen because the responses are compressed per request and the trace JSON
# (float text) gains little from more effort: 1.8 MB of it went to 708 KB in 62 ms at
# level 1, 664 KB in 279 ms at level 5, 658 KB in 1.2 s at level 9 (zlib on this 2-core
# machine, loaded). The static assets are compressed once, at level 9, elsewhere.
COMPRESS_LEVEL = 1
EXCLUDED = (*DEFAULT_EXCLUDED_CONTENT_TYPES, "application/octet-stream")


def install(app: FastAPI) -> None:
    app.add_middleware(
        GZipMiddleware,
        minimum_size=MINIMUM_SIZE,
        compresslevel=COMPRESS_LEVEL,
        exclude_content_types=EXCLUDED,
    )
