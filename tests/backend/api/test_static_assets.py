"""Static assets over real HTTP: content-hashed names cached a year, the page and the modules
revalidated, text responses gzipped, binary downloads and small answers sent as they are;
the partial Plotly bundle with its licence and build files, shipped as package data."""

from __future__ import annotations

import fnmatch
import gzip
import hashlib
import json
import re
import tomllib

import httpx

from backend.api.security_headers import CSP
from tests.conftest import REPO, Server

FRONTEND = REPO / "frontend"
VENDOR = FRONTEND / "vendor"
BUNDLE = VENDOR / "plotly-axiswatch.min.js"
IMMUTABLE = "public, max-age=31536000, immutable"


def _digest(path_in_frontend: str) -> str:
    return hashlib.sha256((FRONTEND / path_in_frontend).read_bytes()).hexdigest()[:12]


def _refs(html: str) -> list[str]:
    return re.findall(r'(?:href|src)="(/static/[^"]+)"', html)


def test_the_page_names_its_stylesheet_and_plotly_by_content_hash(server: Server) -> None:
    r = httpx.get(server.url + "/")
    assert r.status_code == 200
    assert r.headers["cache-control"] == "no-cache"
    assert r.headers["content-type"].startswith("text/html")
    refs = _refs(r.text)
    css = f"/static/app.{_digest('app.css')}.css"
    plotly = f"/static/vendor/plotly-axiswatch.{_digest('vendor/plotly-axiswatch.min.js')}.min.js"
    assert css in refs and plotly in refs, refs
    # The ES module entry keeps its name (its imports are relative): revalidated instead.
    assert "/static/js/app.js" in refs
    assert "/static/app.css" not in refs and "/vendor/plotly.min.js" not in r.text
    # The preload that plot.js takes the bundle's URL from (frontend/js/api.js).
    assert re.search(rf'<link rel="preload" id="plotly-bundle" href="{re.escape(plotly)}"', r.text)
    # Revalidation: the same page is a 304 for its ETag.
    again = httpx.get(server.url + "/", headers={"If-None-Match": r.headers["etag"]})
    assert again.status_code == 304 and again.content == b""


def test_hashed_assets_are_gzipped_immutable_and_the_exact_file(server: Server) -> None:
    page = httpx.get(server.url + "/").text
    for ref in _refs(page):
        if ref == "/static/js/app.js":
            continue
        plain = re.sub(r"\.[0-9a-f]{12}\.", ".", ref.removeprefix("/static/"), count=1)
        raw = (FRONTEND / plain).read_bytes()
        r = httpx.get(server.url + ref, headers={"Accept-Encoding": "gzip"})
        assert r.status_code == 200, ref
        assert r.headers["cache-control"] == IMMUTABLE, ref
        assert r.headers["content-encoding"] == "gzip", ref
        assert "accept-encoding" in r.headers["vary"].lower()
        assert int(r.headers["content-length"]) < len(raw) / 2, ref  # gzipped on the wire
        assert r.content == raw, ref  # httpx decoded it: byte for byte the file
        assert r.headers["content-security-policy"] == CSP
        # A client without gzip gets the plain bytes; a revalidation gets a 304.
        identity = httpx.get(server.url + ref, headers={"Accept-Encoding": "identity"})
        assert "content-encoding" not in identity.headers and identity.content == raw
        etag = r.headers["etag"]
        assert httpx.get(server.url + ref, headers={"If-None-Match": etag}).status_code == 304
    bundle = httpx.get(server.url + "/static/vendor/plotly-axiswatch.min.js")
    assert bundle.headers["content-type"].startswith("text/javascript")


def test_a_stale_hash_is_not_found_and_plain_files_are_revalidated(server: Server) -> None:
    stale = httpx.get(server.url + "/static/vendor/plotly-axiswatch.000000000000.min.js")
    assert stale.status_code == 404
    for path in ("/static/js/app.js", "/static/vendor/plotly-axiswatch.min.js"):
        r = httpx.get(server.url + path, headers={"Accept-Encoding": "gzip"})
        assert r.status_code == 200
        assert r.headers["cache-control"] == "no-cache", path
        assert r.headers["content-encoding"] == "gzip", path
        assert r.content == (REPO / "frontend" / path.removeprefix("/static/")).read_bytes()
        not_modified = httpx.get(server.url + path, headers={"If-None-Match": r.headers["etag"]})
        assert not_modified.status_code == 304


def test_json_is_gzipped_above_the_threshold_binary_and_small_answers_are_not(
    client: httpx.Client,
) -> None:
    trace = client.get("/api/v1/uploads/1/trace", params={"max_points": 2000})
    assert trace.status_code == 200
    assert trace.headers["content-encoding"] == "gzip"
    assert trace.json()["signals"]  # decoded fine
    health = client.get("/api/v1/health")
    assert len(health.content) < 1024 and "content-encoding" not in health.headers
    # A stored upload is sent as stored (octet-stream), with its length.
    upload = client.get("/api/v1/uploads/1").json()
    content = client.get("/api/v1/uploads/1/content", headers={"Accept-Encoding": "gzip"})
    assert content.status_code == 200
    assert "content-encoding" not in content.headers
    assert int(content.headers["content-length"]) == upload["size_bytes"] == len(content.content)


def test_the_partial_bundle_ships_with_its_licence_and_pinned_build() -> None:
    head = BUNDLE.read_text(encoding="utf-8")[:400]
    build = VENDOR / "plotly_build"
    package = json.loads((build / "package.json").read_text(encoding="utf-8"))
    version = package["dependencies"]["plotly.js"]
    assert f"plotly.js v{version}, AxisWatch partial bundle: scatter, scattergl, bar" in head
    # Exact versions, and a lockfile for the whole tree that names no registry host.
    assert all(re.fullmatch(r"\d+\.\d+\.\d+", v) for v in package["dependencies"].values())
    lock = json.loads((build / "package-lock.json").read_text(encoding="utf-8"))
    assert lock["packages"]["node_modules/plotly.js"]["version"] == version
    assert not any("resolved" in p for p in lock["packages"].values())
    script = (VENDOR / "build_plotly.sh").read_text(encoding="utf-8")
    assert re.search(r'^\(cd "\$work" && npm ci ', script, re.M)  # exactly the lockfile's tree
    licence = (VENDOR / "plotly-axiswatch.LICENSE.txt").read_text(encoding="utf-8")
    assert f"plotly.js@{version} (MIT)" in licence and "Permission is hereby granted" in licence
    # ~1.4 MB: a third of the full 4.8 MB bundle, under 500 KB gzipped.
    assert 0.8e6 < BUNDLE.stat().st_size < 2.0e6
    assert len(gzip.compress(BUNDLE.read_bytes(), 6)) < 550_000

    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = config["tool"]["setuptools"]["package-data"]["frontend"]
    for shipped in ("vendor/plotly-axiswatch.min.js", "vendor/plotly-axiswatch.LICENSE.txt"):
        assert any(
            len(p.split("/")) == len(shipped.split("/")) and fnmatch.fnmatchcase(shipped, p)
            for p in patterns
        ), shipped
