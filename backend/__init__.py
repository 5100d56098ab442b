"""AxisWatch backend: FastAPI app, storage, ingest parsers, services, CLI."""

__version__ = "0.1.0"
