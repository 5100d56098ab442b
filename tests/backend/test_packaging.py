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
