"""Ingest parsers: one module per file format, each raising :class:`IngestError`."""

from backend.ingest.errors import IngestError

__all__ = ["IngestError"]
