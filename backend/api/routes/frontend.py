"""The dashboard's page and static files, with content-hashed names for what it loads first.

``index.html`` names its stylesheet and the Plotly bundle by their plain paths
(``/static/app.css``); this module serves it with each of :data:`HASHED` replaced by a name
holding a hash of the file's bytes (``/static/vendor/plotly-axiswatch.<hash>.min.js``).
Browsers keep those a year without asking again (``immutable``), and a changed file is a new
URL. The page itself and every other static file (the ES modules, imported by plain relative
paths) are revalidated on each load (``no-cache``: a 304 while unchanged), so an upgrade is
never half-seen.

The Plotly bundle is ``frontend/vendor/plotly-axiswatch.min.js``: plotly.js with only the
trace types the charts draw (scatter, scattergl, bar; ~1.4 MB, against the full bundle's
4.8 MB), built by ``frontend/vendor/build_plotly.sh`` and committed; no CDN.
"""

from __future__ import annotations

import gzip
import hashlib
import mimetypes
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path, PurePosixPath

from fastapi import APIRouter, Request
from fastapi.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

import frontend

router = APIRouter(include_in_schema=False)

FRONTEND_DIR = Path(frontend.__file__).resolve().parent
# What index.html loads by a plain name and is served under a hashed one (paths under /static/).
HASHED = ("app.css", "vendor/plotly-axiswatch.min.js")
IMMUTABLE = "public, max-age=31536000, immutable"
REVALIDATE = "no-cache"
HASH_CHARS = 12  # of the SHA-256 hex digest: 48 bits, no collision among a handful of files


@dataclass(frozen=True)
class Asset:
    """One file served under its content-hashed name."""

    name: str  # "vendor/plotly-axiswatch.min.js", relative to FRONTEND_DIR
    hashed: str  # "vendor/plotly-axiswatch.3f0c9d2a1b7e.min.js"
    digest: str
    body: bytes
    media_type: str

    @property
    def etag(self) -> str:
        return f'"{self.digest}"'


def hashed_name(name: str, body: bytes) -> tuple[str, str]:
    """``("dir/stem.<digest>.ext", digest)``: the digest after the first dot of the file name,
    so ``plotly-axiswatch.min.js`` keeps its ``.min.js`` ending."""
    digest = hashlib.sha256(body).hexdigest()[:HASH_CHARS]
    path = PurePosixPath(name)
    stem, dot, rest = path.name.partition(".")
    if not dot:
        raise ValueError(f"{name!r} has no extension to keep after the hash")
    return str(path.with_name(f"{stem}.{digest}.{rest}")), digest


@cache
def assets() -> dict[str, Asset]:
    """The :data:`HASHED` files by hashed name, read and hashed once per process (the
    installed package does not change while the app runs)."""
    out = {}
    for name in HASHED:
        body = (FRONTEND_DIR / name).read_bytes()
        hashed, digest = hashed_name(name, body)
        media_type = mimetypes.guess_type(name)[0] or "application/octet-stream"
        if media_type.startswith("text/"):
            media_type += "; charset=utf-8"
        out[hashed] = Asset(name, hashed, digest, body, media_type)
    return out


@cache
def _gzipped(hashed: str) -> bytes:
    """An asset's gzip encoding, made on its first request (~60 ms for the Plotly bundle)
    rather than for every one (the compression middleware passes encoded bodies through)."""
    return gzip.compress(assets()[hashed].body, compresslevel=9)


def static_url(name: str) -> str:
    """The URL the page uses for ``name`` (one of :data:`HASHED`)."""
    for asset in assets().values():
        if asset.name == name:
            return f"/static/{asset.hashed}"
    raise KeyError(f"{name!r} is not served under a hashed name")


@cache
def index_html() -> bytes:
    """index.html with its references to the :data:`HASHED` files pointing at their hashed
    names. Each must be referenced: a renamed tag would otherwise load the file unhashed."""
    html = (FRONTEND_DIR / "index.html").read_text(encoding="utf-8")
    for name in HASHED:
        plain = f'"/static/{name}"'
        if plain not in html:
            raise RuntimeError(f"frontend/index.html no longer references {plain}")
        html = html.replace(plain, f'"{static_url(name)}"')
    return html.encode("utf-8")


def _not_modified(request: Request, etag: str) -> bool:
    tags = request.headers.get("if-none-match", "")
    return etag in re.split(r"\s*,\s*", tags) or tags.strip() == "*"


@router.get("/")
def index(request: Request) -> Response:
    body = index_html()
    etag = f'"{hashlib.sha256(body).hexdigest()[:HASH_CHARS]}"'
    headers = {"Cache-Control": REVALIDATE, "ETag": etag}
    if _not_modified(request, etag):
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="text/html; charset=utf-8", headers=headers)


class DashboardStatic(StaticFiles):
    """``/static/``: the hashed assets with a year's immutable caching (gzipped once, when
    the browser accepts it), every other file as StaticFiles serves it, revalidated."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        asset = assets().get(PurePosixPath(path).as_posix())
        if asset is None:
            response = await super().get_response(path, scope)
            if response.status_code in (200, 304):
                response.headers["Cache-Control"] = REVALIDATE
            return response
        request = Request(scope)
        headers = {"Cache-Control": IMMUTABLE, "ETag": asset.etag, "Vary": "Accept-Encoding"}
        if _not_modified(request, asset.etag):
            return Response(status_code=304, headers=headers)
        if "gzip" in request.headers.get("accept-encoding", ""):
            headers["Content-Encoding"] = "gzip"
            return Response(_gzipped(asset.hashed), media_type=asset.media_type, headers=headers)
        return Response(asset.body, media_type=asset.media_type, headers=headers)


def static_files() -> DashboardStatic:
    """What app.py mounts at ``/static``."""
    return DashboardStatic(directory=FRONTEND_DIR)
