"""The compose ``plant`` profile, validated by a real Compose v2 (as in test_compose.py)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.backend.test_compose import compose_binary
from tests.conftest import REPO

PLANT = {"plant-app", "worker", "postgres", "redis", "proxy"}
NGINX = REPO / "backend" / "deploy" / "nginx.conf"


def compose(
    *args: str, file: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [compose_binary(), "-f", str(file), *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=file.parent,
        env={**os.environ, "AXISWATCH_DB_PASSWORD": "test-only", **(env or {})},
    )


@pytest.fixture(scope="module")
def plant() -> dict:
    result = compose(
        "--profile", "plant", "config", "--format", "json", file=REPO / "docker-compose.yml"
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_default_profile_is_still_the_single_sqlite_app() -> None:
    result = compose("config", "--format", "json", file=REPO / "docker-compose.yml")
    assert result.returncode == 0, result.stderr
    services = json.loads(result.stdout)["services"]
    assert set(services) == {"app"}
    assert "AXISWATCH_DATABASE_URL" not in services["app"]["environment"]


def test_plant_profile_services_healthchecks_and_named_volumes(plant: dict) -> None:
    services = plant["services"]
    assert set(services) >= PLANT
    for name in PLANT:
        assert services[name]["healthcheck"]["test"], f"{name} has no healthcheck"
        for volume in services[name].get("volumes", []):
            if volume["type"] == "volume":
                assert volume["source"] in plant["volumes"], (name, volume)
    app_env = services["plant-app"]["environment"]
    assert app_env["AXISWATCH_DATABASE_URL"].startswith(
        "postgresql+psycopg://axiswatch:test-only@postgres:"
    )
    assert app_env["AXISWATCH_QUEUE_URL"].startswith("redis://redis:")
    assert services["worker"]["environment"] == app_env
    assert services["worker"]["command"][:2] == ["axiswatch", "worker"]
    assert services["worker"]["deploy"]["replicas"] == 2
    assert "/api/v1/health/ready" in " ".join(services["plant-app"]["healthcheck"]["test"])
    # Only the proxy is published; the app is reachable on the compose network only.
    assert "ports" not in services["plant-app"]
    assert {p["target"] for p in services["proxy"]["ports"]} == {80, 443}
    (conf,) = [v for v in services["proxy"]["volumes"] if v["type"] == "bind"]
    assert Path(conf["source"]) == NGINX and conf["read_only"]
    assert services["proxy"]["depends_on"]["plant-app"]["condition"] == "service_healthy"


def test_worker_count_is_configurable(plant: dict) -> None:
    result = compose(
        "--profile",
        "plant",
        "config",
        "--format",
        "json",
        file=REPO / "docker-compose.yml",
        env={"AXISWATCH_WORKERS": "6"},
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["services"]["worker"]["deploy"]["replicas"] == 6


def test_nginx_config_tls_upload_limit_websocket_and_forwarded_proto() -> None:
    conf = NGINX.read_text()
    assert re.search(r"listen 443 ssl;", conf)
    assert "ssl_certificate /etc/nginx/tls/fullchain.pem;" in conf
    assert re.search(r"client_max_body_size 2g;", conf)
    assert "proxy_request_buffering off;" in conf
    viser = conf[conf.index("location = /viser") :]
    viser = viser[: viser.index("}")]
    assert "proxy_set_header Upgrade $http_upgrade;" in viser
    assert "proxy_set_header Connection $connection_upgrade;" in viser
    assert "proxy_set_header X-Forwarded-Proto $scheme;" in viser
    # Once for the HTTPS server (inherited by its locations) and once in /viser.
    assert conf.count("proxy_set_header X-Forwarded-Proto $scheme;") == 2
    metrics = conf[conf.index("location = /metrics") :]
    assert "return 404" in metrics[: metrics.index("}")]
    assert conf.count("{") == conf.count("}")
    # Every server block that proxies must reach the upstream compose service.
    assert "server plant-app:8000;" in conf


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("    profiles: [plant]\n    image: redis:7", "    profiles: [plant]\n    imag: redis:7"),
        ("replicas: ${AXISWATCH_WORKERS:-2}", "replicas: two"),
        ("condition: service_healthy  # the app", "condition: service_happy  # the app"),
    ],
)
def test_the_validator_rejects_a_broken_plant_profile(tmp_path: Path, old: str, new: str) -> None:
    text = (REPO / "docker-compose.yml").read_text()
    assert old in text
    broken = tmp_path / "docker-compose.yml"
    broken.write_text(text.replace(old, new))
    shutil.copytree(
        REPO / "backend",
        tmp_path / "backend",
        dirs_exist_ok=True,
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    assert compose("--profile", "plant", "config", "-q", file=broken).returncode != 0
