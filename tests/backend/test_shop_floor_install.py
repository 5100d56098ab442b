"""The shop-floor commands work from the README's install, which has no dev extra.

The test environment has every extra installed, so the commands run in a child Python
that cannot import any module outside what ``pip install axiswatch`` (no extras) brings:
the closure of the project's own requirements, computed from the installed metadata. A
command that needs a dev-only package (as ``upload`` and ``agent`` needed httpx) fails
here with the ``ModuleNotFoundError`` a shop-floor PC would show.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import httpx
from packaging.requirements import Requirement

from tests.backend.agent_support import REPO, make_token_file, npy_bytes
from tests.conftest import Server

OWN = {"backend", "sim_core", "frontend", "tests"}


def core_distributions() -> set[str]:
    """The distributions an install of axiswatch without extras pulls in."""
    seen: set[str] = set()
    todo = ["axiswatch"]
    while todo:
        name = todo.pop()
        key = re.sub(r"[-_.]+", "-", name).lower()
        if key in seen:
            continue
        seen.add(key)
        try:
            requires = metadata.distribution(name).requires or []
        except metadata.PackageNotFoundError:
            continue  # an optional platform requirement not installed here
        for text in requires:
            req = Requirement(text)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(req.name)
    return seen


def blocked_modules() -> list[str]:
    """Top-level modules installed here only by extras (dev, fftw, plant)."""
    core = core_distributions()
    blocked = []
    for module, dists in metadata.packages_distributions().items():
        keys = {re.sub(r"[-_.]+", "-", d).lower() for d in dists}
        if module not in OWN and module not in sys.stdlib_module_names and not keys & core:
            blocked.append(module)
    return sorted(blocked)


_NO_EXTRAS = """
import importlib.abc, sys
BLOCKED = set({blocked})
class NoExtras(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}} (not in a plain install)")
        return None
sys.meta_path.insert(0, NoExtras())
"""
_CLI = """
from backend.cli import main
sys.argv = ["axiswatch", *{argv}]
raise SystemExit(main())
"""


def python_without_extras(code: str) -> subprocess.CompletedProcess[str]:
    prelude = _NO_EXTRAS.format(blocked=json.dumps(blocked_modules()))
    return subprocess.run(
        [sys.executable, "-c", prelude + code],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )


def run_without_extras(*argv: str) -> subprocess.CompletedProcess[str]:
    return python_without_extras(_CLI.format(argv=json.dumps(list(argv))))


def test_the_dev_packages_really_are_hidden() -> None:
    blocked = blocked_modules()
    assert {"pytest", "playwright", "hypothesis"} <= set(blocked)
    assert "httpx" not in blocked and "numpy" not in blocked  # in the plain install
    probe = python_without_extras("import pytest\n")
    assert probe.returncode != 0 and "ModuleNotFoundError" in probe.stderr  # it can fail


def test_upload_and_agent_run_from_a_plain_install(
    server: Server, client: httpx.Client, tmp_path: Path
) -> None:
    token = make_token_file(server.data_dir, tmp_path / "token")
    capture = tmp_path / "plain-install-capture.npy"
    capture.write_bytes(npy_bytes(seed=4242))
    common = ["--url", server.url, "--token-file", str(token), "--machine", "GEISS"]
    common += ["--sample-rate-hz", "1000000"]
    done = run_without_extras("upload", str(capture), *common, "--axis", "Y1")
    assert done.returncode == 0, done.stderr
    assert "stored as upload" in done.stdout
    watch = tmp_path / "watch"
    watch.mkdir()
    (watch / "Y1_agent-capture.npy").write_bytes(npy_bytes(seed=4243))
    agent = run_without_extras(
        "agent", *common, "--watch", str(watch), "--axis", "Y1", "--settle-s", "0.2", "--once"
    )
    assert agent.returncode == 0, agent.stderr
    assert "ModuleNotFoundError" not in agent.stderr
    names = {u["original_filename"] for u in client.get("/api/v1/uploads").json()}
    assert {"plain-install-capture.npy", "Y1_agent-capture.npy"} <= names
