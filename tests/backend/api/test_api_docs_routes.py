"""Issue 17: the API docs' pages and assets come from this app, and their CSP relaxation is
scoped to /docs; the login page's first-run status."""

from __future__ import annotations

import base64
import fnmatch
import hashlib
import re
import tomllib
from pathlib import Path

import httpx
import pytest

from backend.api import security_headers
from backend.api.routes import docs
from backend.api.routes.auth import first_user_command
from backend.settings import Settings
from tests.conftest import REPO, Server


def _script_src(csp: str) -> list[str]:
    (directive,) = [d.strip() for d in csp.split(";") if d.strip().startswith("script-src ")]
    return directive.split()[1:]


def test_docs_allow_exactly_their_inline_script_and_nothing_from_elsewhere(
    server: Server,
) -> None:
    page = httpx.get(f"{server.url}/docs", timeout=30)
    assert page.status_code == 200
    inline = re.findall(r"<script>(.*?)</script>", page.text, flags=re.S)
    assert len(inline) == 1 and "SwaggerUIBundle(" in inline[0]
    digest = base64.b64encode(hashlib.sha256(inline[0].encode()).digest()).decode()
    sources = _script_src(page.headers["content-security-policy"])
    assert sources == ["'self'", "'unsafe-eval'", f"'sha256-{digest}'"]
    # Every script, stylesheet and icon from this origin (or none at all).
    for url in re.findall(r'(?:src|href)="([^"]+)"', page.text):
        assert url.startswith("/docs/assets/") or url == "data:,", url
    assert "validator.swagger.io" not in page.text and '"validatorUrl": null' in page.text


def test_the_relaxation_is_on_the_docs_only(server: Server) -> None:
    for path in ("/", "/redoc", "/api/v1/health", "/docs/assets/redoc/redoc.standalone.js"):
        csp = httpx.get(f"{server.url}{path}", timeout=30).headers["content-security-policy"]
        assert csp == security_headers.CSP, path
        assert not any(s.startswith("'sha256-") for s in _script_src(csp)), path


def test_redoc_loads_its_bundle_from_this_app(server: Server) -> None:
    page = httpx.get(f"{server.url}/redoc", timeout=30)
    assert page.status_code == 200
    assert "<script>" not in page.text  # nothing inline: the app's own CSP serves it
    assert not re.search(r"https?://", page.text), "ReDoc's page names an outside URL"
    assert '<script src="/docs/assets/redoc/redoc.standalone.js?v=2.5.4">' in page.text


@pytest.mark.parametrize("name", sorted(docs.ASSETS))
def test_each_asset_is_the_vendored_file_gzipped_or_not(server: Server, name: str) -> None:
    on_disk = (REPO / "frontend" / "vendor" / "docs" / name).read_bytes()
    if name == "redoc/redoc.standalone.js":  # its CDN logo is left out (routes/docs.py)
        logo = b'src:"https://cdn.redoc.ly/redoc/logo-mini.svg"'
        assert on_disk.count(logo) == 1
        on_disk = on_disk.replace(logo, b'src:"data:,"')
        assert b"cdn.redoc.ly" not in on_disk
    url = f"{server.url}/docs/assets/{name}"
    zipped = httpx.get(url, headers={"Accept-Encoding": "gzip"}, timeout=60)
    assert zipped.status_code == 200 and zipped.headers["content-encoding"] == "gzip"
    assert zipped.content == on_disk  # httpx undoes the gzip
    plain = httpx.get(url, headers={"Accept-Encoding": "identity"}, timeout=60)
    assert "content-encoding" not in plain.headers and plain.content == on_disk
    if name.endswith((".js", ".css")):  # the bundles travel gzipped: a third of their size
        assert zipped.num_bytes_downloaded < 0.35 * len(on_disk), zipped.num_bytes_downloaded
    assert zipped.headers["cache-control"] == docs.ASSET_CACHE
    assert zipped.headers["content-type"].startswith(docs.ASSETS[name])


@pytest.mark.parametrize(
    "path",
    ["swagger-ui/swagger-ui.css.map", "swagger-ui/..%2F..%2Fapp.css", "redoc/README.md",
     "docs/README.md"],
)  # fmt: skip
def test_only_the_listed_assets_are_served(server: Server, path: str) -> None:
    response = httpx.get(f"{server.url}/docs/assets/{path}", timeout=30)
    assert response.status_code == 404


def test_the_vendored_files_and_licences_ship_as_package_data() -> None:
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = config["tool"]["setuptools"]["package-data"]["frontend"]
    root = REPO / "frontend"
    files = [p.relative_to(root).as_posix() for p in (root / "vendor" / "docs").rglob("*")]
    files = [f for f in files if (root / f).is_file()]
    assert {f"vendor/docs/{n}" for n in docs.ASSETS} <= set(files)
    for f in files:  # glob: "*" never crosses a "/"
        parts = f.split("/")
        assert any(
            len(parts) == len(p.split("/")) and all(map(fnmatch.fnmatchcase, parts, p.split("/")))
            for p in patterns
        ), f


def test_the_status_says_users_exist_on_the_shared_server(server: Server) -> None:
    status = httpx.get(f"{server.url}/api/v1/auth/status", timeout=30)  # no credentials
    assert status.status_code == 200
    assert status.json() == {"users_exist": True, "local_viewer": False, "first_user_command": None}


def test_the_first_user_command_names_this_servers_database(tmp_path: Path) -> None:
    data = tmp_path / "data dir"  # a space: the command must still be one argument
    sqlite = first_user_command(Settings(data_dir=data))
    assert sqlite == (
        f"axiswatch user create --data-dir '{data.resolve()}' --username admin --role admin"
    )
    elsewhere = Settings(data_dir=data, database_url="postgresql+psycopg://u:secret@db/axiswatch")
    command = first_user_command(elsewhere)
    assert command == "axiswatch user create --username admin --role admin"
    assert "secret" not in command
