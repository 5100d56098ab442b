"""The dashboard's static files and the vendored Plotly bundle (no CDN)."""

from __future__ import annotations

import gzip
from functools import cache
from importlib import resources
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, Response

import frontend

router = APIRouter(include_in_schema=False)

FRONTEND_DIR = Path(frontend.__file__).resolve().parent
# plotly.js changes only with the installed wheel: let browsers keep it a day.
VENDOR_CACHE = "public, max-age=86400"


@cache
def _plotly_js() -> tuple[bytes, bytes]:
    """plotly.min.js as shipped in the installed ``plotly`` wheel, raw and gzipped once."""
    raw = resources.files("plotly").joinpath("package_data", "plotly.min.js").read_bytes()
    return raw, gzip.compress(raw, compresslevel=6)


@router.get("/")
def index() -> FileResponse:
    return FileResponse(FRONTEND_DIR / "index.html", headers={"Cache-Control": "no-cache"})


@router.get("/vendor/plotly.min.js")
def plotly_js(request: Request) -> Response:
    raw, gz = _plotly_js()
    headers = {"Cache-Control": VENDOR_CACHE, "Vary": "Accept-Encoding"}
    if "gzip" in request.headers.get("accept-encoding", ""):
        headers["Content-Encoding"] = "gzip"
        return Response(gz, media_type="text/javascript", headers=headers)
    return Response(raw, media_type="text/javascript", headers=headers)
