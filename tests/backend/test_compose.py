"""docker-compose.yml validated by a real Compose v2 (the compose-go wheel ships one)."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.conftest import REPO


def compose_binary() -> str:
    """The Go binary inside the compose-go wheel.

    Not the ``docker-compose`` script the wheel puts on PATH: that Python wrapper drops the
    binary's exit status (an invalid file exits 0), so it cannot fail a test.
    """
    spec = importlib.util.find_spec("compose")
    if spec is not None and spec.origin is not None:
        binary = Path(spec.origin).parent / "docker-compose"
        if binary.exists():
            return str(binary)
    found = shutil.which("docker-compose")
    if found is None:
        pytest.fail("no Compose v2 binary: install the dev extra (compose-go)")
    return found


def compose(*args: str, file: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [compose_binary(), "-f", str(file), *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=file.parent,
    )


def test_compose_file_is_valid() -> None:
    result = compose("config", "-q", file=REPO / "docker-compose.yml")
    assert result.returncode == 0, result.stderr


def test_compose_app_has_volume_healthcheck_and_restart() -> None:
    result = compose("config", "--format", "json", file=REPO / "docker-compose.yml")
    assert result.returncode == 0, result.stderr
    config = json.loads(result.stdout)
    app = config["services"]["app"]
    assert app["restart"] == "unless-stopped"
    assert "/api/v1/health" in " ".join(app["healthcheck"]["test"])
    (volume,) = app["volumes"]
    assert volume["type"] == "volume" and volume["target"] == "/data"
    assert volume["source"] in config["volumes"]
    assert (REPO / app["build"]["dockerfile"]).exists()


def test_the_validator_rejects_a_broken_file(tmp_path: Path) -> None:
    """The check above can fail: a service with a misspelt key is refused."""
    broken = tmp_path / "docker-compose.yml"
    text = (REPO / "docker-compose.yml").read_text().replace("restart:", "restrat:")
    broken.write_text(text)
    shutil.copytree(
        REPO / "backend",
        tmp_path / "backend",
        dirs_exist_ok=True,
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    assert compose("config", "-q", file=broken).returncode != 0
