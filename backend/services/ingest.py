"""Parse an upload before it is acknowledged, and say what to store and run with it.

A file is only accepted (201) if it parses in full: a malformed trace gets its 4xx with
the parser's message and nothing is stored. What parsing produced (the SI signals) is
written in the same transaction as the upload itself, with the jobs that process it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session

from backend.ingest.ae_sandbox import SpooledCapture, read_ae_spooled
from backend.ingest.axes import AxisInfo, MappedTrace, map_axes, parse_axis_map
from backend.ingest.csv_columns import parse_columns
from backend.ingest.csv_trace import parse_csv_trace
from backend.ingest.errors import IngestError
from backend.ingest.sinumerik import parse_sinumerik
from backend.ingest.trace import Trace
from backend.services.ae_store import store_capture
from backend.services.signals import store_signals
from backend.states import JobKind

_AXIS_INDEX = re.compile(rb"\[u1,\s*(\d+)\s*\]")


__all__ = ["PARSE_OPTIONS", "AxisInfo", "Ingested", "ingest", "parse_units", "samples_path"]

PARSE_OPTIONS = (
    "axis_map",
    "units",
    "columns",
    "time_column",
    "sample_period_s",
    "content",
    "sample_rate_hz",
    "threshold_v",
)
"""The form fields that decide how a file is parsed and processed, kept with the upload."""

# Column names that say a CSV is a drive trace, not an AE capture (see csv_trace).
_TRACE_NAMES = re.compile(
    rb"(command|actual)[ _.]?(position|velocity)|currentfeedback|/nck/|nckservo", re.IGNORECASE
)


@dataclass
class Ingested:
    """The parse result of one upload: its resolved kind, a summary, what to persist in the
    upload's transaction, and which jobs to queue.

    ``persist(session, upload_id, samples_key, content_key)`` writes the parsed rows;
    ``samples_file`` is the AE sandbox's samples file (``None`` when every record's samples
    are the file's own bytes), which the caller may move into the blob store first and name
    by ``samples_key``, the upload's own file being ``content_key`` (both ``None``: the
    samples are copied into the database).
    """

    kind: str
    summary: dict[str, Any]
    persist: Callable[[Session, int, str | None, str | None], object]
    jobs: tuple[JobKind, ...] = field(default=())
    job_args: dict[str, dict[str, Any]] = field(default_factory=dict)
    samples_file: Path | None = None
    axes: tuple[str, ...] = ()
    """A trace's machine axes, the upload's own first: one upload each."""


def ingest(
    path: Path, kind: str, head: bytes, fields: Mapping[str, str], axes: AxisInfo
) -> Ingested:
    """Parse ``path`` (a spooled upload whose content sniffed as ``kind``) in full.

    Raises :class:`IngestError` (4xx) for content that cannot be accepted.
    """
    if kind == "sinumerik_trace":
        names = parse_axis_map(fields.get("axis_map", ""), axes)
        return _trace(kind, map_axes(_sinumerik(path, head, names, axes), names, axes))
    if kind == "csv" and _is_trace_csv(head, fields):
        names = parse_axis_map(fields.get("axis_map", ""), axes)
        trace = parse_csv_trace(
            path,
            units=parse_units(fields.get("units", "")),
            time_column=fields.get("time_column") or None,
            columns=parse_columns(fields.get("columns", "")),
            sample_period_s=_number(fields, "sample_period_s"),
            axis_name=axes.upload_axis,
            rotary_axes=_rotary_file_axes(names, axes),
        )
        return _trace("csv_trace", map_axes(trace, names, axes))
    ae_kind = "tiepie_csv" if kind == "csv" else kind
    capture = read_ae_spooled(
        path, samples_path(path), kind=ae_kind, sample_rate_hz=_number(fields, "sample_rate_hz")
    )
    ingested = _ae(capture)
    threshold = _number(fields, "threshold_v")
    if threshold is not None:
        ingested.job_args[JobKind.AE_FEATURES] = {"threshold_v": threshold}
    return ingested


def samples_path(spooled: Path) -> Path:
    """Where the AE sandbox puts a spooled upload's samples: beside it, swept like it."""
    return spooled.with_name(spooled.name.removesuffix(".part") + ".samples.part")


def _is_trace_csv(head: bytes, fields: Mapping[str, str]) -> bool:
    """A CSV is a drive trace when the form says so (or gives trace options) or when its
    column names say so; otherwise it is read as a TiePie AE capture."""
    content = fields.get("content", "").strip()
    if content:
        if content not in ("trace", "ae"):
            raise IngestError(f"form field 'content' must be 'trace' or 'ae', got {content!r}")
        return content == "trace"
    trace_fields = ("units", "columns", "sample_period_s", "time_column", "axis_map")
    return any(fields.get(f, "").strip() for f in trace_fields) or bool(_TRACE_NAMES.search(head))


def _rotary_file_axes(names: Mapping[str, str], axes: AxisInfo) -> frozenset[str]:
    """The file axes that are rotary machine axes: mapped to one, or named like one."""
    mapped = {label for label, axis in names.items() if axis in axes.rotary}
    return frozenset(mapped | axes.rotary)


def _trace(kind: str, mapped: MappedTrace) -> Ingested:
    trace = mapped.trace
    signals = list(trace)
    summary: dict[str, Any] = {
        "signals": len(signals),
        "samples": int(sum(s.value.size for s in signals)),
        "axes": list(mapped.axes),
        "file_axes": list(mapped.file_axes),
    }
    notes = list(mapped.notes)
    for key, what in (("assumed_units", "units assumed"), ("ignored_columns", "text columns")):
        if value := trace.metadata.get(key):
            notes.append(f"{what}: {value}")
    if notes:
        summary["notes"] = notes
    return Ingested(
        kind,
        summary,
        lambda session, upload_id, _samples, _content: store_signals(session, upload_id, trace),
        jobs=(JobKind.COMPARE,),
        axes=mapped.axes,
    )


def _ae(capture: SpooledCapture) -> Ingested:
    summary = {
        "records": len(capture.records),
        "sample_rate_hz": sorted({r.sample_rate_hz for r in capture.records}),
        "channels": sorted({r.channel for r in capture.records}),
        "instrument_hits": None
        if capture.instrument_hits is None
        else len(capture.instrument_hits),
    }
    return Ingested(
        capture.kind,
        summary,
        lambda session, upload_id, samples_key, content_key: store_capture(
            session, upload_id, capture, samples_key, content_key
        ),
        jobs=(JobKind.AE_FEATURES,) if capture.records else (),
        samples_file=capture.samples_path if capture.copied else None,
    )


def _number(fields: Mapping[str, str], name: str) -> float | None:
    """An optional positive number from the form fields."""
    raw = fields.get(name, "").strip()
    if not raw:
        return None
    try:
        value = float(raw)
    except ValueError:
        raise IngestError(f"form field {name!r} is not a number: {raw!r}", 422) from None
    if not (math.isfinite(value) and value > 0):
        raise IngestError(f"form field {name!r} must be a finite number > 0, got {raw}", 422)
    return value


def _sinumerik(path: Path, head: bytes, names: Mapping[str, str], axes: AxisInfo) -> Trace:
    """Parse with the rotary axes known, so their positions are read in degrees."""
    numbers = sorted({int(n) for n in _AXIS_INDEX.findall(head)})
    by_number = {int(k): v for k, v in names.items() if k.isdigit()}
    if not by_number and axes.upload_axis and len(numbers) == 1:
        # One axis in the file, one named in the upload: they are the same.
        by_number = {numbers[0]: axes.upload_axis}
    rotary = [n for n, name in by_number.items() if name in axes.rotary]
    return parse_sinumerik(path, rotary_axes=rotary, axis_names=by_number)


def parse_units(text: str) -> dict[str, str]:
    """Column units given with a CSV upload: a JSON object or ``"col=unit, col=unit"``."""
    text = text.strip()
    if not text:
        return {}
    if text.startswith("{"):
        try:
            value = json.loads(text)
        except json.JSONDecodeError as exc:
            raise IngestError(f"form field 'units' is not valid JSON: {exc}", 422) from exc
        if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
            raise IngestError("form field 'units' must map column names to unit strings", 422)
        return {str(k): v for k, v in value.items()}
    pairs = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        column, sep, unit = item.rpartition("=")
        if not sep:
            raise IngestError(f"form field 'units': entry {item!r} is not 'column=unit'", 422)
        pairs[column.strip()] = unit.strip()
    return pairs
