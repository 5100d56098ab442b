"""One server process per SQLite data dir (storage.single_writer)."""

from __future__ import annotations

import subprocess
import sys

from backend.storage import single_writer
from tests.conftest import REPO, Server, free_port


def test_a_second_server_on_the_same_data_dir_is_refused(server: Server) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "backend.cli",
            "serve",
            "--port",
            str(free_port()),
            "--data-dir",
            str(server.data_dir),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert result.returncode == 2
    assert "in use by AxisWatch pid" in result.stderr
    assert "PostgreSQL" in result.stderr
    if not single_writer.multiprocess_safe():  # Debian 12: 3.40.1
        assert "3.51.3" in result.stderr
