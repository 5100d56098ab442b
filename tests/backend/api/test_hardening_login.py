"""Issue 14, hardening: X-Forwarded-For only from a trusted proxy; lockout tells nothing.

The server trusts one proxy, 127.0.0.2: loopback is all of 127.0.0.0/8, so a test can
connect from 127.0.0.2 (the "proxy") or from 127.0.0.1 (any other local process, the
attacker), each its own client address for the login rate limit (10 per minute).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator

import httpx
import pytest

from backend.commands.serve import proxy_options
from backend.settings import Settings
from tests.conftest import PASSWORD, Server, start_server

PROXY = "127.0.0.2"


@pytest.fixture(scope="module")
def proxied(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    srv = start_server(
        tmp_path_factory.mktemp("proxied") / "data",
        demo=False,
        env={"AXISWATCH_TRUSTED_PROXIES": PROXY},
    )
    yield srv
    srv.stop()


def from_address(address: str) -> httpx.Client:
    return httpx.Client(transport=httpx.HTTPTransport(local_address=address), timeout=30)


def login(c: httpx.Client, server: Server, username: str, password: str, **headers: str):
    return c.post(
        server.url + "/api/v1/auth/login",
        json={"username": username, "password": password},
        headers=headers,
    )


def test_forwarded_for_from_an_untrusted_client_does_not_escape_the_rate_limit(
    proxied: Server,
) -> None:
    """Before: uvicorn believed X-Forwarded-For from loopback, so a new made-up address per
    attempt was a new client each time and 15 guesses were never limited."""
    with from_address("127.0.0.1") as c:
        codes = [
            login(c, proxied, "nobody", "guess guess", **{"X-Forwarded-For": f"203.0.113.{i}"})
            for i in range(15)
        ]
    assert [r.status_code for r in codes] == [401] * 10 + [429] * 5
    assert "too many login attempts" in codes[-1].json()["detail"]


def test_forwarded_for_from_the_trusted_proxy_names_the_client(proxied: Server) -> None:
    """Behind the configured proxy each real client has its own limit, not the proxy's."""
    with from_address(PROXY) as c:
        others = [
            login(c, proxied, "nobody", "guess guess", **{"X-Forwarded-For": f"198.51.100.{i}"})
            for i in range(12)
        ]
        one = [
            login(c, proxied, "nobody", "guess guess", **{"X-Forwarded-For": "192.0.2.7"})
            for _ in range(11)
        ]
    assert [r.status_code for r in others] == [401] * 12  # twelve clients, none limited
    assert [r.status_code for r in one] == [401] * 10 + [429]  # one client, limited


def test_proxy_headers_are_off_unless_proxies_are_named() -> None:
    assert proxy_options(Settings()) == {"proxy_headers": False, "forwarded_allow_ips": []}
    named = Settings(trusted_proxies="172.30.250.2, fd00::/64")
    assert proxy_options(named) == {
        "proxy_headers": True,
        "forwarded_allow_ips": ["172.30.250.2", "fd00::/64"],
    }
    with pytest.raises(ValueError, match="AXISWATCH_TRUSTED_PROXIES: 'proxy' is not an IP"):
        Settings(trusted_proxies="proxy")  # uvicorn would silently never match a name


def timed(c: httpx.Client, server: Server, username: str, password: str) -> tuple[float, dict]:
    started = time.perf_counter()
    response = login(c, server, username, password)
    took = time.perf_counter() - started
    assert response.status_code == 401, response.text
    assert "set-cookie" not in response.headers
    return took, response.json()


def test_a_locked_account_answers_like_an_unknown_name(proxied: Server) -> None:
    """Before: a locked real user got 423 "account locked ... until", at once (no password
    hash checked); an unknown name 401 after an Argon2 verification. Now both are the same
    401 in about the same time, and the right password does not open a locked account."""
    with from_address("127.0.0.3") as c:
        for _ in range(5):  # login_max_failures
            assert login(c, proxied, "viewer", "wrong password!").status_code == 401
    with from_address("127.0.0.4") as c:  # a fresh rate-limit budget: 10 attempts
        samples = [
            (timed(c, proxied, "viewer", PASSWORD), timed(c, proxied, "no-such-user", PASSWORD))
            for _ in range(5)
        ]
    locked = [s[0] for s in samples]
    unknown = [s[1] for s in samples]
    assert {json_body == unknown[0][1] for _, json_body in locked + unknown} == {True}
    assert "locked" in unknown[0][1]["detail"]  # the hint is the same for everyone
    t_locked = statistics.median(t for t, _ in locked)
    t_unknown = statistics.median(t for t, _ in unknown)
    # Argon2 dominates both (tens of ms); 423 came back in ~1-2 ms.
    assert 0.3 < t_locked / t_unknown < 3.0, (t_locked, t_unknown)
