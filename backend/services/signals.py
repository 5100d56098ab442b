"""Parsed trace signals in and out of the database, columnar (one BLOB per array)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.ingest.trace import SignalKind, TraceSignal
from backend.models import Signal

_F64 = np.dtype("<f8")


def _is_uniform(sig: TraceSignal) -> bool:
    if sig.time.size < 2:
        return True
    grid = sig.time[0] + sig.interval * np.arange(sig.time.size)
    return bool(np.allclose(sig.time, grid, rtol=0.0, atol=1e-9 + 1e-6 * sig.interval))


def store_signals(session: Session, upload_id: int, signals: Iterable[TraceSignal]) -> int:
    """Insert the signals of one upload; return how many."""
    count = 0
    for sig in signals:
        uniform = _is_uniform(sig)
        session.add(
            Signal(
                upload_id=upload_id,
                signal_id=sig.id,
                name=sig.name,
                variable=sig.variable,
                axis_number=sig.axis,
                axis_name=sig.axis_name,
                kind=str(sig.kind),
                unit=sig.unit,
                file_unit=sig.file_unit,
                interval_s=float(sig.interval),
                n=int(sig.value.size),
                t0_s=float(sig.time[0]) if sig.time.size else 0.0,
                time=None if uniform else sig.time.astype(_F64).tobytes(),
                value=sig.value.astype(_F64).tobytes(),
            )
        )
        count += 1
    return count


def signal_rows(session: Session, upload_id: int) -> Sequence[Signal]:
    return session.scalars(
        select(Signal).where(Signal.upload_id == upload_id).order_by(Signal.id)
    ).all()


def to_trace_signal(row: Signal) -> TraceSignal:
    """Rebuild the SI arrays of a stored signal."""
    value = np.frombuffer(row.value, dtype=_F64).copy()
    if row.time is None:
        time = row.t0_s + row.interval_s * np.arange(row.n, dtype=np.float64)
    else:
        time = np.frombuffer(row.time, dtype=_F64).copy()
    try:
        kind = SignalKind(row.kind)
    except ValueError:
        kind = SignalKind.UNKNOWN
    return TraceSignal(
        id=row.signal_id,
        name=row.name,
        variable=row.variable,
        axis=row.axis_number,
        axis_name=row.axis_name,
        description="",
        kind=kind,
        unit=row.unit,
        interval=row.interval_s,
        time=time,
        value=value,
        file_unit=row.file_unit,
    )


def load_signals(session: Session, upload_id: int) -> list[TraceSignal]:
    return [to_trace_signal(r) for r in signal_rows(session, upload_id)]
