"""Baselines: healthy references per axis, direction and feed band, with provenance."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.models import Axis, Baseline, Upload
from backend.storage import results
from backend.storage.results import ResultKind
from sim_core import uncertainty

# A record is compared with the baseline of its own direction whose feed band holds its
# feed; when none holds it, the nearest by feed ratio, feed-normalised (sim_core.health).
FEED_BAND = (0.8, 1.25)  # chosen: +-25 % around the baseline feed counts as "the same feed"


class BaselineError(ValueError):
    """A baseline that cannot be made from the uploads given; names the upload at fault."""


def record_values(session: Session, upload_id: int, feature: str) -> list[float]:
    result = results.get(session, upload_id, ResultKind.AE_FEATURES)
    if result is None:
        raise BaselineError(f"upload {upload_id} has no AE features (yet)")
    values = [r.get(feature) for r in result.payload.get("records", [])]
    if any(not isinstance(v, int | float) for v in values):
        raise BaselineError(f"upload {upload_id}: feature {feature!r} missing in its records")
    return [float(v) for v in values if v is not None]


def create(
    session: Session,
    axis: Axis,
    upload_ids: Sequence[int],
    feature: str = "rms",
    direction: str | None = None,
) -> Baseline:
    """A baseline from the records of ``upload_ids`` (AE uploads of ``axis``)."""
    if not upload_ids:
        raise BaselineError("upload_ids: give at least one healthy upload")
    values: list[float] = []
    feeds: list[float] = []
    directions = set()
    for uid in upload_ids:
        upload = session.get(Upload, uid)
        if upload is None or upload.axis_id != axis.id:
            raise BaselineError(f"upload {uid} is not an upload of axis {axis.name}")
        values += record_values(session, uid, feature)
        if upload.feed_m_s:
            feeds.append(upload.feed_m_s)
        directions.add(upload.direction)
    if direction is None and len(directions) == 1:
        direction = directions.pop()
    if len(values) < 2:
        raise BaselineError(
            f"a baseline needs at least 2 records, these uploads hold {len(values)}"
        )
    est = uncertainty.mean_with_uncertainty(np.asarray(values))
    feed = float(np.median(feeds)) if feeds else None
    baseline = Baseline(
        axis_id=axis.id,
        feature=feature,
        direction=direction,
        feed_m_s=feed,
        feed_min_m_s=feed * FEED_BAND[0] if feed else None,
        feed_max_m_s=feed * FEED_BAND[1] if feed else None,
        value=est.value,
        u=est.u,
        n=len(values),
        upload_ids=list(upload_ids),
    )
    session.add(baseline)
    session.flush()
    return baseline


def matching(
    session: Session,
    axis_id: int,
    direction: str | None,
    feed_m_s: float | None,
    feature: str = "rms",
) -> Baseline | None:
    """The active baseline for a record: same direction (or one without), feed in band,
    else nearest feed; newest first among equals."""
    rows = session.scalars(
        select(Baseline)
        .where(Baseline.axis_id == axis_id, Baseline.feature == feature, Baseline.active.is_(True))
        .order_by(Baseline.created_at.desc(), Baseline.id.desc())
    ).all()
    rows = [b for b in rows if b.direction in (direction, None)]
    if not rows:
        return None
    if feed_m_s is None:
        return rows[0]

    def distance(b: Baseline) -> float:
        if b.feed_m_s is None:
            return float("inf")
        return abs(float(np.log(feed_m_s / b.feed_m_s)))

    return min(rows, key=distance)
