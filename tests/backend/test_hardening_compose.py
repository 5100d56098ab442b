"""Issue 14, hardening, in the compose plant profile: the app believes forwarded headers
from its nginx proxy only (no more ``FORWARDED_ALLOW_IPS: "*"``) and names its hosts."""

from __future__ import annotations

import ipaddress
import json

from backend.settings import Settings
from tests.backend.test_compose_plant import compose
from tests.conftest import REPO


def plant(**env: str) -> dict:
    result = compose(
        "--profile",
        "plant",
        "config",
        "--format",
        "json",
        file=REPO / "docker-compose.yml",
        env=env,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def proxy_and_app(config: dict) -> tuple[str, dict]:
    """The proxy's address and the app's environment."""
    services = config["services"]
    assert set(services["proxy"]["networks"]) == {"plant-edge"}  # reaches the app one way
    assert "plant-edge" in services["plant-app"]["networks"]
    address = services["proxy"]["networks"]["plant-edge"]["ipv4_address"]
    (pool,) = config["networks"]["plant-edge"]["ipam"]["config"]
    assert ipaddress.ip_address(address) in ipaddress.ip_network(pool["subnet"])
    return address, services["plant-app"]["environment"]


def test_the_app_trusts_forwarded_headers_from_its_proxy_only() -> None:
    address, env = proxy_and_app(plant())
    assert "FORWARDED_ALLOW_IPS" not in env  # was "*": anyone on the network
    assert env["AXISWATCH_TRUSTED_PROXIES"] == address
    assert Settings(trusted_proxies=env["AXISWATCH_TRUSTED_PROXIES"]).trusted_proxy_list == [
        address
    ]


def test_the_proxy_address_and_subnet_can_move_together() -> None:
    address, env = proxy_and_app(
        plant(AXISWATCH_EDGE_SUBNET="10.99.0.0/29", AXISWATCH_PROXY_IP="10.99.0.3")
    )
    assert address == env["AXISWATCH_TRUSTED_PROXIES"] == "10.99.0.3"


def test_the_app_names_its_hosts_from_the_environment() -> None:
    assert plant()["services"]["plant-app"]["environment"]["AXISWATCH_ALLOWED_HOSTS"]
    env = plant(AXISWATCH_ALLOWED_HOSTS="axiswatch.plant.example,axiswatch")
    hosts = env["services"]["plant-app"]["environment"]["AXISWATCH_ALLOWED_HOSTS"]
    assert Settings(allowed_hosts=hosts).allowed_host_list[:2] == [
        "axiswatch.plant.example",
        "axiswatch",
    ]
