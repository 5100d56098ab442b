"""The distribution's shape: sim_core stands alone; the frontend ships as package data."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO


def test_sim_core_imports_without_the_web_stack() -> None:
    code = (
        "import sys, sim_core\n"
        "web = {'fastapi', 'sqlalchemy', 'pydantic', 'starlette', 'uvicorn'}\n"
        "loaded = sorted(web & {m.split('.')[0] for m in sys.modules})\n"
        "assert not loaded, loaded\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert result.returncode == 0, result.stderr


def test_console_command_is_installed() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "backend.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0
    assert "serve" in result.stdout


def test_cli_rejects_bad_settings_with_a_message() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", "--port", "99999"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "port" in result.stderr


def test_every_frontend_file_ships_as_package_data() -> None:
    """A non-editable install (the Docker image's) serves only what package-data names:
    each page module must match a pattern, or the dashboard is blank there."""
    import fnmatch
    import tomllib

    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = config["tool"]["setuptools"]["package-data"]["frontend"]
    root = REPO / "frontend"
    served = [
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.is_file() and p.suffix in (".js", ".css", ".html", ".svg", ".png")
    ]

    def matches(path: str, pattern: str) -> bool:  # glob: "*" never crosses a "/"
        parts, pats = path.split("/"), pattern.split("/")
        return len(parts) == len(pats) and all(map(fnmatch.fnmatchcase, parts, pats))

    missing = [f for f in served if not any(matches(f, pat) for pat in patterns)]
    assert served and not missing, missing
