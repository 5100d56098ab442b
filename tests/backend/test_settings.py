from pathlib import Path

import pytest

from backend.settings import Settings, get_settings


def test_environment_variables_configure(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("AXISWATCH_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("AXISWATCH_MAX_UPLOAD_BYTES", "12345")
    settings = get_settings()
    assert settings.data_dir == tmp_path
    assert settings.max_upload_bytes == 12345
    assert settings.resolved_database_url == f"sqlite:///{tmp_path.resolve() / 'axiswatch.db'}"


def test_explicit_overrides_win(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AXISWATCH_PORT", "9000")
    assert get_settings(port=8123).port == 8123
    assert get_settings(port=None).port == 9000


def test_in_memory_database_refused_in_production() -> None:
    with pytest.raises(ValueError, match="in-memory"):
        Settings(environment="production", database_url="sqlite://")
    Settings(environment="development", database_url="sqlite://")


def test_bad_port_refused() -> None:
    with pytest.raises(ValueError, match="port"):
        Settings(port=70000)
