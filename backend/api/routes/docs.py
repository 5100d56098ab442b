"""The API documentation, offline: Swagger UI at /docs and ReDoc at /redoc.

FastAPI's default pages load both from a CDN, which a shop-floor network without Internet
access cannot reach and which the app's CSP refuses anyway. These pages load the copies in
``frontend/vendor/docs/`` (versions and licences in its README) from this origin. Swagger
UI's page starts with one inline script (its configuration); its CSP allows exactly that
script by its SHA-256 — on this route only, the rest of the app allows no inline script.
"""

from __future__ import annotations

import base64
import gzip
import hashlib
import re
from functools import cache
from pathlib import Path

from fastapi import APIRouter, HTTPException, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, Response

from backend.api import security_headers
from backend.api.routes.frontend import FRONTEND_DIR

router = APIRouter(include_in_schema=False)

ASSET_DIR = FRONTEND_DIR / "vendor" / "docs"
# Bumped with the copies in ASSET_DIR: the query string makes a browser fetch a new copy.
SWAGGER_UI_VERSION = "5.36.0"
REDOC_VERSION = "2.5.4"
# What /docs/assets/ serves (nothing else from that folder): name -> media type.
ASSETS = {
    "swagger-ui/swagger-ui-bundle.js": "text/javascript",
    "swagger-ui/swagger-ui.css": "text/css",
    "swagger-ui/LICENSE": "text/plain",
    "swagger-ui/NOTICE": "text/plain",
    "swagger-ui/swagger-ui-bundle.js.LICENSE.txt": "text/plain",
    "redoc/redoc.standalone.js": "text/javascript",
    "redoc/LICENSE": "text/plain",
    "redoc/redoc.standalone.js.LICENSE.txt": "text/plain",
}
# The assets change only with the installed AxisWatch: let browsers keep them a day.
ASSET_CACHE = "public, max-age=86400"
# No favicon request at all (the app has none to offer).
NO_FAVICON = "data:,"
TITLE = "AxisWatch API"


def asset_url(name: str) -> str:
    version = SWAGGER_UI_VERSION if name.startswith("swagger-ui/") else REDOC_VERSION
    return f"/docs/assets/{name}?v={version}"


# ReDoc's side menu always shows the vendor's logo from its CDN (an <img> that hides itself
# when it fails to load). Served with an empty data: URL instead, it fails at once without
# a request leaving this network or a CSP refusal; the file on disk stays npm's.
OUTSIDE_REFERENCES = {
    "redoc/redoc.standalone.js": (
        b'src:"https://cdn.redoc.ly/redoc/logo-mini.svg"',
        b'src:"data:,"',
    ),
}


@cache
def _asset(name: str) -> tuple[bytes, bytes]:
    """One vendored file as served (outside references removed), raw and gzipped once."""
    raw = (ASSET_DIR / Path(name)).read_bytes()
    if name in OUTSIDE_REFERENCES:
        old, new = OUTSIDE_REFERENCES[name]
        if raw.count(old) != 1:  # an update moved it: fail here, not silently reach out
            raise RuntimeError(f"{name}: expected one {old.decode()!r} to replace")
        raw = raw.replace(old, new)
    return raw, gzip.compress(raw, compresslevel=6)


def _inline_script_hashes(html: str) -> list[str]:
    """CSP source expressions for each inline (src-less) script of ``html``."""
    bodies = re.findall(r"<script>(.*?)</script>", html, flags=re.S)
    return [
        "'sha256-" + base64.b64encode(hashlib.sha256(b.encode()).digest()).decode() + "'"
        for b in bodies
    ]


@cache
def _swagger_page(openapi_url: str) -> tuple[bytes, str]:
    """Swagger UI's page and the CSP that allows its one inline script."""
    page = get_swagger_ui_html(
        openapi_url=openapi_url,
        title=f"{TITLE} · Swagger UI",
        swagger_js_url=asset_url("swagger-ui/swagger-ui-bundle.js"),
        swagger_css_url=asset_url("swagger-ui/swagger-ui.css"),
        swagger_favicon_url=NO_FAVICON,
        oauth2_redirect_url=None,
        # Swagger UI's default posts the spec to validator.swagger.io for a badge: never here.
        swagger_ui_parameters={"validatorUrl": None},
    )
    body = bytes(page.body)
    hashes = _inline_script_hashes(body.decode("utf-8"))
    if not hashes:  # a FastAPI upgrade changed the page: say so instead of a blank page
        raise RuntimeError("get_swagger_ui_html produced no inline script to allow")
    return body, security_headers.csp_with_script_sources(*hashes)


@router.get("/docs")
def swagger_ui(request: Request) -> Response:
    body, csp = _swagger_page(request.app.openapi_url or "/openapi.json")
    return HTMLResponse(body, headers={"Cache-Control": "no-cache", "Content-Security-Policy": csp})


@router.get("/redoc")
def redoc(request: Request) -> Response:
    # ReDoc's page has no inline script: the app's own CSP serves it as it is.
    page = get_redoc_html(
        openapi_url=request.app.openapi_url or "/openapi.json",
        title=f"{TITLE} · ReDoc",
        redoc_js_url=asset_url("redoc/redoc.standalone.js"),
        redoc_favicon_url=NO_FAVICON,
        with_google_fonts=False,
    )
    page.headers["Cache-Control"] = "no-cache"
    return page


@router.get("/docs/assets/{package}/{name}")
def docs_asset(package: str, name: str, request: Request) -> Response:
    key = f"{package}/{name}"
    media_type = ASSETS.get(key)
    if media_type is None:
        raise HTTPException(404, f"no documentation asset {key!r}")
    raw, gz = _asset(key)
    headers = {"Cache-Control": ASSET_CACHE, "Vary": "Accept-Encoding"}
    if "gzip" in request.headers.get("accept-encoding", ""):
        headers["Content-Encoding"] = "gzip"
        return Response(gz, media_type=media_type, headers=headers)
    return Response(raw, media_type=media_type, headers=headers)
