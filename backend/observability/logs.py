"""Structured JSON logs: one object per line with time, level, logger, message, request id."""

from __future__ import annotations

import json
import logging
from datetime import UTC, datetime

from backend.observability.requests import request_id

# Attributes every LogRecord has; anything else was passed in ``extra=`` and is kept.
_STANDARD = set(vars(logging.makeLogRecord({}))) | {"message", "asctime", "taskName"}


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, object] = {
            "time": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        rid = request_id.get()
        if rid is not None:
            out["request_id"] = rid
        for key, value in vars(record).items():
            if key not in _STANDARD and not key.startswith("_"):
                out[key] = value if isinstance(value, int | float | bool | str) else str(value)
        if record.exc_info:
            out["exception"] = self.formatException(record.exc_info)
        return json.dumps(out, ensure_ascii=False)


def use_json(logger_names: tuple[str, ...] = ("", "uvicorn", "uvicorn.error")) -> None:
    """Give the handlers of these loggers (root and uvicorn's) the JSON formatter.

    uvicorn's own access log is switched off: :mod:`backend.observability.requests` writes a
    richer one (route, duration, request id).
    """
    formatter = JsonFormatter()
    for name in logger_names:
        for handler in logging.getLogger(name).handlers:
            handler.setFormatter(formatter)
    if not logging.getLogger("").handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(formatter)
        logging.getLogger("").addHandler(handler)
    logging.getLogger("uvicorn.access").disabled = True
